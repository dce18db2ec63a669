All figures below were measured on the development machine (2 CPU cores, shared between
several runs, so wall-clock figures of the long runs are pessimistic); each comes with the
command that produced it.

**Throughput** (``python benchmarks/explore_throughput.py --env ALE/MontezumaRevenge-v5
--frames 400000 --workers W``, other runs paused during the measurement):

* one worker: the collector runs at 11,683 frames/s, the plain Python loop over one ALE
  instance doing the same work at 13,648 frames/s: **0.856x** (target 0.8x);
* two workers: 21,571 frames/s, **1.85x** one worker (target 1.7x).

**Montezuma's Revenge, domain knowledge, 12M frames** (``goexplore explore --env
ALE/MontezumaRevenge-v5 --cells montezuma --frames 12000000 --seed S``, summary with
``benchmarks/explore_quality.py --read``):

=====  =====  =====  ==========
seed   rooms  cells  best score
=====  =====  =====  ==========
0      22     1,113  6,700
1      22     1,172  5,700
2      22     1,031  5,700
=====  =====  =====  ==========

Median: 22 rooms (target 20: met), best score 5,700 (target 6,000: **not met**). Continuing
seed 0 (``--resume``) reached 9,100 at 22.0M frames (1,237 cells, still level 1); the run was
stopped there for lack of time, so 50M frames is not measured yet.

**Pitfall, domain knowledge, 12M frames**, seed 0: 40 rooms, 1,266 cells, best score 0
(target: positive, **not met**; no treasure found). Seeds 1 and 2 not run yet.

**Fetch** (``goexplore explore --env FetchPickAndPlace-v4 --cells fetch --frames 200000
--seed S --stop-score 1``, the goal fixed by the seed):

* seed 0, goal on the table 0.36 m from the object: no success in 200,000 steps (20k+ cells;
  **not met**);
* seed 1, goal 0.37 m above the table: success after 64,302 steps, a 154-step trajectory;
* seed 2, goal 0.12 m above the table: success after 54,219 steps, a 125-step trajectory.

**Memory** (``python benchmarks/archive_memory.py``): Montezuma's Revenge at 1,173 cells,
9,340 bytes per cell (7,758 of them the serialized ALE state); Fetch at 1,028 cells 2,654
bytes per cell and at 10,000 cells 2,657 bytes per cell.
