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

**Pitfall, domain knowledge, 12M frames** (``goexplore explore --env ALE/Pitfall-v5 --cells
pitfall --frames 12000000 --seed S``):

* with cells of (room, x, y) and episodes ended on the first lost life (the first
  version): seeds 0, 1, 2 found 40, 25 and 32 rooms (median 32) with 1,266, 843 and 1,023
  cells, but the best score was 0 on every seed: Pitfall respawns a lost life at the left
  edge of the same room, so without lives in the episode the hazards left of every
  treasure could not be passed, and with lives but without them in the cell ISBETTER kept
  the shorter trajectories that had spent them;
* with the spare lives in the cell and episodes that keep their lives (now the default):

  =====  =====  =====  ==========  ========
  seed   rooms  cells  best score  frames/s
  =====  =====  =====  ==========  ========
  0      30     2,529  2,000       10,835
  1      26     2,255  2,000       9,970
  2      30     2,599  1,900       9,876
  =====  =====  =====  ==========  ========

  Median: 30 rooms and a **best score of 2,000** (targets 20 rooms and a positive score:
  met). Seeds 0 and 1 were measured in an earlier session whose output folders were lost
  with its machine; seed 2 in the next one.

**Montezuma's Revenge, downscaled cells with the dynamic representation, 12M frames**,
seed 0 (``goexplore explore --env ALE/MontezumaRevenge-v5 --cells downscaled --frames
12000000 --seed 0``):

* with the paper's schedule (first search at 10,000 steps, then every 10M steps or past
  50,000 cells) the first search, on the 88 frames pooled by then, picks (w, h, d) =
  (9, 1, 32), which makes about 24 cells, and nothing triggers another search within 12M
  frames: best score 0;
* with a search every 250,000 steps (``--recompute-every 250000``, now the CLI default):
  **best score 3,600** (target 2,500: met), reached at 5.6M frames; 393 cells at the end.
  (w, h, d) went (9, 1, 32) -> (55, 4, 4) -> (11, 5, 11) -> (10, 1, 108) -> (4, 2, 118) ->
  (5, 2, 49) -> (7, 2, 28) and stayed near (7, 2, 27-28), on pools of about 2,500 frames.

**Fetch** (``goexplore explore --env FetchPickAndPlace-v4 --cells fetch --frames 200000
--seed S --stop-score 1``, the goal fixed by the seed):

* with the object on a 4 cm grid: seed 0 (goal on the table, 0.36 m from the object) found no
  success in 200,000 steps (20k+ cells); seed 1 (goal 0.37 m above the table) succeeded
  after 64,302 steps (a 154-step trajectory), seed 2 (goal 0.12 m up) after 54,219 (125);
* with an 8 cm grid (``--fetch-grid 0.08``, now the default): seed 0 after **4,775** steps
  (63-step trajectory), seed 1 after **137,253** (118), seed 2 after **42,696** (63): all
  three within 200,000 steps (met).

**Memory** (``python benchmarks/archive_memory.py``): Montezuma's Revenge at 1,173 cells,
9,340 bytes per cell (7,758 of them the serialized ALE state); Fetch at 1,028 cells 2,654
bytes per cell and at 10,000 cells 2,657 bytes per cell.
