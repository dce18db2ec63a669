All figures below were measured on the development machine (2 CPU cores, shared between
several runs, so wall-clock figures of the long runs are pessimistic); each comes with the
command that produced it.

**Re-measured with exploration as TorchRL primitives** (the collector a TorchRL
``BaseCollector`` over any restorable TorchRL env, workers on processes or Ray, the archive
split into table, selection rules, log and file I/O). Every quality figure below was run
again with the same commands, seeds and defaults, three or four runs at once on the two
cores beside other work (so the seconds are not comparable), and came out the same:

* Montezuma's Revenge, domain knowledge, 12M frames, seeds 0 / 1 / 2: 1,882 / 1,999 /
  2,131 cells, 22 rooms each, best scores 7,100 / 7,900 / 5,700 (median **7,100**), the
  same cells and scores as the table below; the runs are deterministic per seed.
* Pitfall, domain knowledge, 12M frames, seeds 0 / 1 / 2: 2,529 / 2,255 / 2,599 cells,
  30 / 26 / 30 rooms, best 2,000 / 2,000 / 1,900 (median 30 rooms and **2,000**), as
  below (seeds 0 and 1 had been measured in a session whose outputs were lost: now seen
  again).
* Montezuma's Revenge, downscaled cells with the dynamic representation, 12M frames,
  seed 0: 393 cells, best **3,600** reached at 5,576,628 frames, the representation going
  (9, 1, 32) -> (55, 4, 4) -> (11, 5, 11) -> (10, 1, 108) -> (4, 2, 118) -> (5, 2, 49) ->
  (7, 2, 28) -> (7, 2, 27), as below.
* FetchPickAndPlace, ``--stop-score 1``, seeds 0 / 1 / 2: success after **4,775 /
  137,253 / 42,696** steps with trajectories of 63 / 118 / 63 steps, as below.
* Memory (``python benchmarks/archive_memory.py --archive runs/mr0/archive.npz``):
  Montezuma's Revenge at 1,883 cells 9,391 bytes per cell, 7,761 of them the ALE state
  (below: 9,340 and 7,758 at 1,173 cells; the trajectory log per cell grows with the
  archive). Fetch: see "Memory" at the end, re-measured after MuJoCo snapshots were
  compressed.

**Throughput** (``python benchmarks/explore_throughput.py --env ALE/MontezumaRevenge-v5
--frames 1200000 --workers W``, other runs paused during the measurement; both sides read
the default cells, 8 pixels wide):

* one worker, twice: the collector runs at 10,807 and 11,261 frames/s, the plain Python
  loop over one ALE instance doing the same work at 12,740 and 13,049 frames/s:
  **0.848x and 0.863x** (target 0.8x);
* two workers: 20,481 frames/s, **1.86x** the mean of the one-worker runs (target 1.7x).

This machine's speed drifts (the plain loop alone ran at 10,800-13,000 frames/s within a
few minutes), and 400,000 frames are too few to average it out: one run each at that
length gave 0.75x (8-pixel cells) and 0.92x (16-pixel cells, ``--x-repeat 1``) for one
worker, so the 1.2M-frame runs above are the figures to read. With the 16-pixel cells of
earlier versions an earlier session measured 0.856x and 1.85x at 400,000 frames.

**Fetch throughput** (``python benchmarks/robot_explore_throughput.py --steps 15000 --repeats 3``,
medians of three alternating runs in one process). The benchmark also splits each side's
time per step into MuJoCo's integration (the time inside ``mujoco.mj_step``) and
everything else:

.. list-table::
   :header-rows: 1

   * - run
     - collector
     - raw, exploration actions
     - raw, uniform actions
     - ratio to raw (same actions / uniform)
   * - beside one robustification run on the other core
     - 840 steps/s (0.86 + 0.33 ms)
     - 876 (0.74 + 0.40 ms)
     - 972 (0.64 + 0.39 ms)
     - **0.96x / 0.865x**
   * - beside other agents' light work (load about 1.5)
     - 936 (0.78 + 0.29 ms)
     - 1,015 (0.65 + 0.34 ms)
     - 1,094 (0.57 + 0.34 ms)
     - **0.92x / 0.855x**
   * - an earlier version of the benchmark (no split), beside one exploration run
     - 799
     - 935
     - 1,075
     - 0.86x / 0.74x

Target (>= 0.8x the raw env) **met** in both of this version's runs, against either
baseline; the earlier 0.74x was one median of three beside an exploration run, where the
two sides met different load. The split says where the difference lies: the collector's
own work per step (restores, snapshots, cells, the archive, TorchRL's step: 0.29-0.33 ms)
is *less* than the raw env's outside the integration (0.34-0.40 ms: the factory's env
reads its observation once and caches name lookups), and what remains is MuJoCo's
integration of the exploration policy's held, saturated actions (``tanh`` of a Gaussian
of std 2, the published runs' setting) in the states exploration visits: 0.78-0.86 ms a
step against 0.57-0.64 for uniform actions near the initial pose. Before the factory's
changes (refresh in the env's step callback, so the observation is read once; cached
name lookups): 0.70x and 0.64x (684 steps/s, same run length and machine).

**Montezuma's Revenge, domain knowledge, 12M frames** (``goexplore explore --env
ALE/MontezumaRevenge-v5 --cells montezuma --frames 12000000 --seed S``, summary with
``benchmarks/explore_quality.py --read``), with the paper's cells (8 pixels wide, 16 high:
``--x-repeat 2``, the default) and its domain selection weights:

=====  =====  =====  ==========
seed   rooms  cells  best score
=====  =====  =====  ==========
0      22     1,882  7,100
1      22     1,999  7,900
2      22     2,131  5,700
=====  =====  =====  ==========

Median: 22 rooms (target 20: met), **best score 7,100** (target 6,000: met), about 1,570 s
per run (three runs at once on the two cores). Seeds 3 and 4, run the same way for a wider
view: 5,700 (1,911 cells) and 8,100 (2,285 cells), 22 rooms each; over the five seeds the
median is 7,100, and two of the five stop at 5,700.

How the default got there, all on seeds 0, 1, 2 at 12M frames (best scores):

=========================================================  =====================  ======
cells and selection                                        seeds 0 / 1 / 2        median
=========================================================  =====================  ======
16-pixel columns, earlier neighbour rule                   6,700 / 5,700 / 5,700  5,700
8-pixel columns, earlier neighbour rule                    7,100 / 3,900 / 5,700  5,700
16-pixel columns, wrapping neighbours, reset after counts  6,100 / 5,700 / 5,700  5,700
8-pixel columns, wrapping neighbours, reset after counts   7,100 / 7,900 / 5,700  7,100
=========================================================  =====================  ======

The earlier neighbour rule looked for the missing horizontal neighbour only inside the
room, so a cell in the rightmost column kept a permanent +0.1 and one in the leftmost
column never got it; now, as in the published runs, the neighbour of the archive's
outermost column is the cell at the other end of the adjacent room of the level's pyramid
(and a room with nothing beside it always misses it). The counters of a cell stored by an
iteration are now reset after that iteration's seen counts, so a new or improved cell
starts at weight 1 + pos rather than 0.71 + pos, as in the published runs. With 16-pixel
columns (``--x-repeat 1``) 1,197, 1,034 and 1,004 cells; 22 rooms on every run of the
table. Each run is deterministic per seed (seed 0 of the first row, run again with later
code, gave the same 1,113 cells and 6,700). Where the score stops is the same on most
runs: 5,700 is the first key and door, the sword, the enemy it kills (2,000), two more keys
and the three jewels of room 23, and the next reward is a door, to which the two keys
must be carried back across the pyramid; the scores climb in steps with long plateaus,
so three seeds remain a coarse measure of a 6,000 median.

Other changes measured (earlier neighbour rule, 16-pixel columns):

* episodes that keep their lives (``--keep-lives``): the shortest trajectory to a place is
  often one that loses a life (a lost life respawns the player where the room was
  entered), ISBETTER keeps it, and the archive stayed at 53 cells in one room from 0.4M to
  0.8M frames (seed 0); with the spare lives in the cell as well (``--cell-lives``), 1,035
  cells, 10 rooms and 2,500 at 3M frames against 486 cells, 11 rooms and 5,500 with the
  defaults of then. The paper's exploration, too, ends the episode on a death;
* the state of the rooms' objects in the cell (a hash of ``ram[67:79]``, which holds one
  nibble per room whose bits clear as its key, jewel, door or enemy goes; tried on a
  scratch copy, not in the library): 107 cells, 1 room and 100 at 1.7M frames against 164
  cells, 5 rooms and 500.

The selection weights and the exploration settings are those of the published runs (count
weight 1 on times seen, 0.1 per missing horizontal neighbour, 1 when no cell at the same
place holds more keys, 0.1 per level below the top, counters reset on improvement, 100
cells of 100 steps an iteration, actions repeated 20 steps on average). With them the
selection is close to uniform (the +1 of the keys term outweighs the count term, whose
mean is about 0.2). A run can also stall for a while: seed 2 with 16-pixel columns and the
wrapping neighbours stayed at 79 cells in room 1 from 1.8M to 2.3M frames, holding the
first key but not past the rolling skull (one stored state per cell, and with it one
position of the skull), before it went on.

**Montezuma's Revenge, domain knowledge, 50M frames, the defaults on three seeds**
(8-pixel columns, the wrapping neighbours, counters reset after the iteration; two worker
processes; ``goexplore explore --env ALE/MontezumaRevenge-v5 --cells montezuma --frames
50000000 --seed S --workers 2 --out runs/mr-sS-50m``; seed 0 run again on 2026-12-25 with two
workers from the start, and stopped at its first level-2 cell):

.. list-table::
   :header-rows: 1

   * - seed
     - level 1 solved (first cell on level 2)
     - at 50M frames: best score, cells, rooms
     - wall time, frames/s
   * - 0
     - **28.3M frames** (the first history entry on level 2 at 28,268,912; the run stopped
       at 28.56M and was resumed to 50M)
     - 28,300 (best cell 49,500); 6,062 cells; 46 rooms (24 + 22 of level 2)
     - 2,563 s (19,511 frames/s, alone). An earlier run of seed 0 (one worker to
       12M, then resumed with two, before the resumes were bit-exact) had not solved it by
       50M: 14,500, 2,960 cells, 22 rooms
   * - 1
     - **35.9M frames** (74 minutes; run again on 2026-12-25: the first history entry on
       level 2 at 35,943,164 frames both times, 52 minutes the second)
     - 29,400; 6,236 cells; 46 rooms (24 + 22 of level 2)
     - 5,274 s (9,484 frames/s; paused and shared, 15-19k alone); again: 3,128 s to its
       level-2 stop at 36.4M (11,641 frames/s beside a policy-based run and tests), then
       resumed to 50M, 4,073 s in all (12,281 frames/s): the same 29,400, 6,236 cells and
       46 rooms at 50M as the unbroken run of 12-22
   * - 2
     - **40.7M frames** (the cell's ``found_at`` 40,729,428)
     - 26,300 (best cell 28,500); 5,483 cells; 44 rooms (24 + 20 of level 2)
     - 4,490 s (11,139 frames/s, shared with other runs throughout; 30k alone)

**Issue 34's target is met: level 1 solved within 50M frames on all three seeds, the
median frames to level 1 35.9M** (28.3M, 35.9M, 40.7M), below the preprint's 57.6M on
average; at 50M frames the median score is 28,300 (26,300, 28,300, 29,400), 44-46 rooms.
The three seeds of the defaults, each curve with their median and range (``goexplore plot
docs/data/mr_50m/seed0_defaults.json docs/data/mr_50m/seed1_defaults.json
docs/data/mr_50m/seed2_defaults.json --out docs/images/mr_50m_defaults_seeds.png``; seed
1's history from its run of 2026-12-25, stopped at its level-2 cell and resumed to 50M
with ``goexplore explore --resume runs/mr-d-s1 --frames 50000000``):

.. image:: images/mr_50m_defaults_seeds.png
   :width: 100%

**The defaults against the rules of the runs that solved level 1 before 12-16** (two
workers, 50M frames, each run stopped at its first level-2 cell where it finds one, which
``--resume`` continues bit-exactly; seed 1 of ``x-repeat 1`` was started on 12-24 and
resumed on 12-25 from its checkpoint at 633k frames, its progress line at 776k-951k frames
the same as the interrupted process's)::

    goexplore explore --env ALE/MontezumaRevenge-v5 --cells montezuma --frames 50000000 --seed S --workers 2 --x-repeat 1 --edge-neighbours same-room --counter-reset store --out runs/mr-c-sS
    goexplore explore --env ALE/MontezumaRevenge-v5 --cells montezuma --frames 50000000 --seed 0 --workers 2 --edge-neighbours same-room --counter-reset store --out runs/mr-b-s0

.. list-table::
   :header-rows: 1

   * - variant, seed
     - level 1 solved
     - at the end: best score, cells, rooms
     - wall time, frames/s
   * - defaults (8-pixel columns, wrap, counters reset after the iteration), seed 0
     - **28.3M frames**
     - 18,500 at 28.56M; 3,421 cells; 24 rooms + level 2
     - (the table above)
   * - defaults, seed 1
     - **35.9M frames**
     - 29,400; 6,236 cells; 46 rooms
     - (the table above)
   * - defaults, seed 2
     - **40.7M frames**
     - 26,300; 5,483 cells; 44 rooms
     - (the table above)
   * - ``--x-repeat 1 --edge-neighbours same-room --counter-reset store`` (16-pixel
       columns), seed 0
     - **41.6M frames** (the first history entry on level 2 at 41,577,236; the run stopped
       there)
     - 17,500 (a cell of level 2); 1,902 cells; 24 rooms + 1 of level 2 at 41.67M
     - 2,194 s to 41.67M (18,994 frames/s, alone)
   * - the same, seed 1
     - **not by 50M**
     - 11,500 (from 37.7M frames); 1,626 cells; 22 rooms (from 3.2M frames)
     - about 53 minutes of running (15.7k frames/s, beside benchmarks, and paused 8
       minutes for one)
   * - the same, seed 2
     - **not by 50M**
     - 13,500 (from 46.7M frames); 1,624 cells; 22 rooms (from 10.1M frames)
     - 3,401 s (14,706 frames/s; beside the test suite and ``make demo`` for 30 minutes)
   * - ``--edge-neighbours same-room --counter-reset store`` (8-pixel columns), seed 0
     - **not by 50M**
     - 12,500; 3,042 cells; 22 rooms (score at 12,500 from 24.0M frames)
     - 4,095 s (12,210 frames/s; paused about 10 minutes for benchmarks, shared with
       profiling)

**The defaults stay, by the measured rule** (the variant that solves level 1 on the most
seeds, ties to fewer frames): the defaults solve level 1 on all three seeds (median
35.9M frames), the 16-pixel rules of before 12-16 on one (seed 0, 41.6M), and the 8-pixel
rules of before 12-16 not on seed 0. On seeds 1 and 2 the 16-pixel rules stay in level
1's 22 rooms with a third of the defaults' cells (1,624-1,626 against 5,483-6,236 for the
defaults, which reached level 2 there), climbing the score in steps (seed 1: 5,700 from 8.0M
to 29.3M frames, then 6,000 to 11,500 by 37.7M; seed 2: 7,100 from 18.6M to 32.2M, then
8,000 to 13,500 by 46.7M). No other variant can reach the defaults' three seeds: the 8-pixel rules of before
12-16 already failed seed 0 (seeds 1 and 2 of it are not run). (The one-worker 8-pixel run below,
with the rules of before 12-16, solved seed 0 at 32.1M: the worker count changes every
draw, so it is another sample of the same seed number.) The histories are in
``docs/data/mr_50m/`` (``seed0_defaults.json`` and ``seed2_defaults.json``; the variants'
``seedS_<variant>.json``; seed 1's run of the defaults predates them), for ``goexplore plot ... --out`` comparisons. The 16-pixel
variant's three seeds (``goexplore plot docs/data/mr_50m/seed{0,1,2}_x1_same-room_store.json
--out docs/images/mr_50m_x1_seeds.png``: each curve, their median and range; seed 0 stops
at its level-2 cell at 41.7M frames):

.. image:: images/mr_50m_x1_seeds.png
   :width: 100%

The defaults' seed 2 (2026-12-24): the score stayed at 6,700 from 5.4M to 9.0M frames and at 13,500 from
31.2M to 40.7M, with 22 rooms from 5.3M frames; the last two rooms of level 1 and the
first cell of level 2 came within 0.1M frames at 40.7M, and the score went from 13,500 to
20,500 by 41.2M:

.. image:: images/mr_s2_50m_progress.png
   :width: 100%

.. image:: images/mr_s2_50m_rooms.png
   :width: 80%

**A 50M run assembled from resumes equals the unbroken one** (issue 34, item 4): seed 2's
checkpoint at 40,285,992 frames, copied while the unbroken run went on, resumed with
``goexplore explore --resume runs/mr-s2-resumed --frames 45000000``, stopped there and
resumed again with ``--frames 50000000``: at 50,015,120 frames its ``archive.npz`` equals
the unbroken run's in every array (5,484 rows, the trajectory log, the snapshots); its
history has one record more (the stop at 45M). Same machine and day; a resume on another
machine is not measured.

**Montezuma's Revenge, domain knowledge, 50M frames**, seed 0:

With the current defaults and two workers from the start (2026-12-25, ``goexplore explore
--env ALE/MontezumaRevenge-v5 --cells montezuma --frames 50000000 --seed 0 --workers 2 --out
runs/mr-d-s0``, alone on the machine): **level 1 solved at 28.3M frames** (25 minutes); the
22 rooms of level 1 by 4.0M frames, the score at 5,700 from 4.0M to 18.2M frames and at
7,100 from 22.6M to 28.3M, then 17,500 at the first level-2 cell and 18,500 at 28.5M. The
earlier run of the same seed number, one worker to 12M frames and then resumed with two
(``goexplore explore --resume runs/mr-wrapx2-s0 --frames 50000000``), had not solved it by
50M: best score 14,500, 2,960 cells, 22 rooms (the worker count changes every draw).
The rooms of the fastest seed at its stop, 28.56M frames (level 1's 24 and the first room
of level 2):

.. image:: images/mr_s0_defaults_rooms.png
   :width: 80%

With the current defaults on **seed 1**, two worker processes, one unbroken run
(2026-12-22, ``goexplore explore --env ALE/MontezumaRevenge-v5 --cells montezuma --frames
50000000 --seed 1 --workers 2 --out runs/mr-s1-50m``): **level 1 solved at 35.9M frames**
(the first cell on level 2 in the history entry at 35,943,164 frames; the score went from
9,100 to 18,300 there), after 74 minutes; at 50.0M frames **29,400**, 6,236 cells, 46
rooms (level 1's 24 and 22 of level 2's), in 5,274 s: 9,484 frames/s on average, but the
run was paused (``kill -STOP``) for about 25 minutes of benchmarks and shared the two
cores with other work for much of the rest; alone it ran at 15-19k frames/s. The score
stayed at 6,700 from 3.6M to 20.1M frames and at 9,100 from 23.9M to 35.9M (issue 34's
table of seeds above):

.. image:: images/mr_s1_50m_progress.png
   :width: 100%

.. image:: images/mr_s1_50m_rooms.png
   :width: 80%

The two runs below predate the wrapping neighbours and the 8-pixel default; both solved
level 1 on the same seed:

* 16-pixel cells (then the default, now ``--x-repeat 1``; ``goexplore explore --env
  ALE/MontezumaRevenge-v5 --cells montezuma --frames 50000000 --seed 0 --out runs/mr0-50m``,
  resumed at 22.6M frames with
  ``--resume runs/mr0-50m --frames 50000000 --workers 2``): best end-of-episode score
  **25,600** and best cell score 42,500 at 50.0M frames, 3,040 cells, level 1 solved at
  38.2M frames, 43 rooms in all (level 1's 24 and 19 of level 2). The end-of-episode score
  stayed at 11,100 from 23.8M to 38.2M frames, then went to 19,500 within 0.1M frames.
  In 3,575 s (one worker to 22.6M frames, next to another run, then two workers):

  .. image:: images/mr0_50m_progress.png
     :width: 100%

* 8-pixel cells (``--x-repeat 2``, the 12M run above resumed to 50M): **27,600**, 6,265
  cells, level 1 solved and 22 of level 2's 24 rooms found (46 rooms in all). The score
  stayed at 7,100 from 11.9M to 23.8M frames; level 2 was reached at 32.1M frames, where
  the score went from 10,500 to 19,500 within 0.2M frames, and 27,600 at 49.9M. In 76 minutes on one core (10,960
  frames/s):

  .. image:: images/mr_x2_50m_progress.png
     :width: 100%

  .. image:: images/mr_x2_50m_rooms.png
     :width: 80%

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

**Pitfall, domain knowledge, 50M frames, the defaults, seed 0, two workers** (issue 34;
2026-12-25, ``goexplore explore --env ALE/Pitfall-v5 --cells pitfall --frames 50000000
--seed 0 --workers 2 --out runs/pf-s0-50m``): **42 rooms, 3,373 cells, best score 6,652**
at 50,013,740 frames, in 5,056 s (9,892 frames/s, beside three PointMaze robustification
runs and tests on the 2-core machine throughout; 14-19k frames/s in its first minutes).
Rooms 21 by 1.7M frames, 25 by 9.1M, 36 by 25.0M, 41 by 30.1M and 42 from 44.3M; the best
score 1,800 from 4.6M frames, 1,975 from 27.2M and 6,652 from 45.2M (at 12M frames: 25
rooms, 2,016 cells, 1,800; the one-worker 12M run above is another sample of the seed
number). The published exploration run found all 255 rooms in 1B frames; 50M frames here
reach 42 of them, with the rate of new rooms falling (one room in the last 20M frames).
The history is ``docs/data/pitfall_50m/seed0_defaults.json``.

.. image:: images/pitfall_50m_s0_progress.png
   :width: 100%

.. image:: images/pitfall_50m_s0_rooms.png
   :width: 80%

**Montezuma's Revenge, downscaled cells, 50M frames, the defaults, seed 0, two workers**
(issue 34; ``goexplore explore --env ALE/MontezumaRevenge-v5 --cells downscaled --frames
50000000 --seed 0 --workers 2 --out runs/ds-s0-50m``, stopped with SIGTERM at 27,218,500
frames at the end of one session and continued in the next with ``goexplore explore
--resume runs/ds-s0-50m --frames 50000000``): **21 rooms, 427 cells, best score 6,600** at
50,009,504 frames, 9,161 s in all (5,459 frames/s, beside the other 50M runs, robustification
runs and tests throughout; about 11k frames/s alone). The rooms are counted through the
game's domain cells in each cell's stored state (``goexplore plot runs/ds-s0-50m`` draws
them; see "Rooms" under the downscaled cells in :doc:`exploration`): level 1's rooms but
15, 16 and 19, no cell on level 2. The score went 100 at 1.3M frames, 1,400 at 2.8M,
3,400 at 4.4M, 3,600 at 6.3M, 3,900 at 11.9M, 5,600 at 14.7M and 6,600 from 15.0M, where
it stayed for the last 35M frames. From 17M frames the searches chose (w, h, d) = (4, 1,
176-224) most of the time (4 x 1 pixels of grey in about 180 levels: position along the
screen's width), with excursions to (3-7, 1-6, 30-90), and ended at (4, 1, 177); each made
170-470 cells on the archive's states, against the 12M run's (7, 2, 27). With domain knowledge the
same seed number solved level 1 at 28.3M frames (above), so on this game 50M frames of
generic cells reach about what 4M frames of domain cells do (22 rooms, 5,700). The
history is ``docs/data/mr_downscaled_50m/seed0_defaults.json``.

.. image:: images/mr_downscaled_50m_s0_progress.png
   :width: 100%

.. image:: images/mr_downscaled_50m_s0_rooms.png
   :width: 80%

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
bytes per cell and at 10,000 cells 2,657 bytes per cell. With the MuJoCo snapshots
compressed (their integration state is mostly zeros) and the refresh computing every
derived quantity (``python benchmarks/archive_memory.py --cells fetch --sizes 1000
10000``): Fetch at 1,047 cells **971 bytes per cell** (715 of them the snapshot) and at
10,010 cells **1,004** (716), after the same 9,095 and 130,652 steps as without
compression: 2.6 times less.
