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
