Measured on 2026-12-16 on the 2-core machine, beside other work (load average about 8), so
the exploration ran at about 4,700 frames/s instead of its usual 11,000
(``python benchmarks/kill_resume.py --runs 20``):

.. list-table::
   :header-rows: 1
   :widths: 50 50

   * - figure
     - value
   * - kills (7 at a random time, 7 while a checkpoint was being written, 6 during a
       resume's start)
     - 20
   * - resumes attempted / succeeded (the last one ran to its target, exit code 0)
     - 20 / 20
   * - cells of a committed checkpoint missing after a kill (``cells_lost_beyond_interval``)
     - 0
   * - frames explored before a kill but after the checkpoint that the resume read, summed
       over the 20 kills (``frames_lost``)
     - 66,756 (of 173,888 in the end)
   * - the most frames lost to one kill (``max_frames_lost``)
     - 13,440
   * - one checkpoint interval at the run's mean speed (``interval_frames``, 1.5 s)
     - 7,075

The most lost to one kill is one interval and the iteration in flight (20 cells x 50 steps
x 4 frames = 4,000 frames) at the speed of that moment, which on a loaded machine varied
around the mean. ``tests/benchmarks/test_kill_resume.py`` runs the same with three kills
(one of each kind) in the test suite.

The learning runs (2026-12-22, the same machine, nothing else running;
``python benchmarks/kill_resume_learning.py --command C --runs 20``, a checkpoint every
second; robustify on a corridor demonstration with 4 training envs and a SIL actor,
policy-explore a tiny network on Montezuma's Revenge):

.. list-table::
   :header-rows: 1
   :widths: 50 25 25

   * - figure
     - robustify
     - policy-explore
   * - kills (7 random, 7 while a checkpoint was being written, 6 during a resume's start)
     - 20
     - 20
   * - resumes attempted / succeeded (the last one ran to its target, exit code 0)
     - 20 / 20
     - 20 / 20
   * - frames trained after the checkpoint a resume read, summed over the kills
     - 14,880 (of 68,000)
     - 6,400 (of 9,856)
   * - the most lost to one kill, in checkpoint intervals (``max_lost_intervals``)
     - 1,920 frames, 1.13 intervals of 1,696
     - 640 frames, 1.47 intervals of 434
   * - log rows whose step is not above the row before (``duplicate_log_rows``)
     - 0
     - 0

One kill loses at most one interval and the batch in flight (robustify: 5 envs x 32
steps; policy-explore: 2 envs x 16 steps x 4 frames at about 430 frames/s, so one batch
is a third of an interval).

Damaged files (``python benchmarks/corruption.py --trials 20``: 64 random bytes flipped in
one file of a copy, every file of a corridor demonstration buffer and of the current
checkpoint of a short robustify, policy-explore and exploration run, 20 copies each;
the readers are ``robustify``'s ``load_demos``, ``goexplore evaluate``, ``evaluate --goal
best`` and the exploration checkpoint reader, the exploration file damaged in every kept
checkpoint since that reader falls back to the one before): refused, naming the file,
with nothing written, in **340 of 340** trials on the 17 buffer files, **60 of 60** on the
3 robustify checkpoint files, **100 of 100** on the 5 policy-explore files and **80 of 80**
on the 4 exploration files. ``tests/benchmarks/test_kill_resume_learning.py`` and
``tests/benchmarks/test_corruption.py`` run both short in the suite.
