**PointMaze_Large, the discount 0.999 (now the maze's default), seed 0's ten
demonstrations: 1.00, 0.92 and 0.82 from the true start at 1M steps on training seeds 0,
1 and 2: the target (0.9 on 2 of 3 seeds within 1M steps) is met** (median 0.92). ::

    goexplore explore --env PointMaze_Large-v3 --cells maze --frames 200000 --seed 0 --out runs/pm0
    goexplore demos --archive runs/pm0 --count 10 --out runs/pm0-demos
    goexplore robustify --demos runs/pm0-demos --frames 1000000 --seed S --threads 1 --out runs/pm-robS
    goexplore evaluate --checkpoint runs/pm-robS --episodes 100 --out runs/pm-robS-eval

A demonstration of PointMaze_Large is 298-454 steps long and earns its one reward at the
end; with the discount 0.99 of Fetch (whose episodes are 50 steps) the return at the start
is 0.99 ** 400 = 0.018 of it, and a detour of 20 steps there changes it by 0.003, under the
noise of the value estimates. With 0.999 the return at the start is 0.67 and the same
detour costs 0.013. (``goexplore demos`` stores the demonstrations' returns with the
task's discount, which SIL reads; the runs below used demonstrations stored with 0.999,
and seed 1 was started with ``--gamma 0.999`` before it became the default, the same
configuration.)
Measured 2026-12-25, the three runs one after the other, each beside a two-worker
exploration run on the 2-core machine:

.. list-table::
   :header-rows: 1

   * - training seed
     - 100 episodes from the true start (95% CI), mean length
     - 20-episode evaluations every 100k steps
     - start points at the end (steps after each demonstration's start)
     - wall time, steps/s (collection, optimisation)
   * - 0
     - **1.00** (1.00-1.00), 337 steps
     - 0.00, 0.05, 0.90, 0.95, 0.95, 0.85, 0.90, 1.00, 1.00, 1.00
     - 0 on 9 demonstrations, 74 on demo 6
     - 1,181 s, 849 (3,152; 1,161)
   * - 1
     - **0.92** (0.86-0.97), 359 steps
     - 0.00, 0.15, 0.50, 0.90, 0.85, 1.00, 0.50, 0.95, 0.95, 1.00
     - 0 on 9 demonstrations, 28 on demo 0
     - 1,229 s, 815 (2,966; 1,124)
   * - 2
     - 0.82 (0.75-0.89), 407 steps
     - 0.00, 0.65, 0.30, 0.65, 0.95, 0.85, 0.90, 0.70, 0.80, 0.75
     - 0 on every demonstration (from 730k steps)
     - 1,265 s, 792 (2,881; 1,093)

The evaluation samples the policy's actions, starts from the true start with the start's
position noise, repeats the previous action with probability 0.25 and adds actuator noise
of std 0.1. Training seed 1, which stalled for 650k steps with 0.99 (below), had its start
points at 0 on 8 of 10 demonstrations by 500k steps. Its curriculum and evaluations:

.. image:: images/maze_pointlarge_rob_g999_s1_curriculum.png
   :width: 48%

.. image:: images/maze_pointlarge_rob_g999_s1_evaluation.png
   :width: 48%

Training seed 0:

.. image:: images/maze_pointlarge_rob_g999_s0_curriculum.png
   :width: 48%

.. image:: images/maze_pointlarge_rob_g999_s0_evaluation.png
   :width: 48%

The runs with the discount 0.99 (before 2026-12-25), kept for the comparison (their
commands reproduce them with ``--gamma 0.99`` given to ``goexplore demos`` and to
``goexplore robustify``):

**Discount 0.99, seed 0's ten demonstrations, a larger entropy bonus (1e-3) and half
the rate (2.5e-4): 0.77 at 1M steps.** ::

    goexplore robustify --demos runs/pm0-demos --frames 1000000 --seed 0 --threads 1 \
        --entropy 1e-3 --lr 2.5e-4 --out runs/pm-rob0
    goexplore evaluate --checkpoint runs/pm-rob0 --episodes 100 --out runs/pm-rob0-eval

The rest is the measured preset of the time (Fetch's), which now holds these two values.
1,002,240 steps in 46 minutes (363 steps/s overall;
collection 1,494, optimisation 480 steps/s), beside a second run and other work on the
2-core machine. Every demonstration's start point reached 0 to 17 (demo 0 at 17, demo 6
at 5, the others 0) by 830k steps; the entropy stayed between -0.6 and 0.6 and the
approximate KL below 0.01. The 20-episode evaluations from the true start rose from 0.00
(100k-500k) through 0.05, 0.30, 0.55 to 0.70 at 900k and 1M steps; the 100-episode
evaluation of the final policy (start noise, sticky actions 0.25, actuator noise std 0.1,
sampled actions) succeeds in **0.77** (95% CI 0.68-0.85), mean episode length 435 steps.

Resumed past the target's budget (``goexplore robustify --resume runs/pm-rob0 --frames
1500000``, stopped with SIGTERM at 1,529,856 steps, which committed its checkpoint): every
start point at 0 (the curriculum reached the true start), 20-episode evaluations 0.95,
0.80, 0.80, 0.80 and 0.90 at 1.1M-1.5M steps, and the 100-episode evaluation **0.81**
(0.74-0.88), mean length 431 steps: still under 0.9.

.. image:: images/maze_pointlarge_rob_s0_curriculum.png
   :width: 48%

.. image:: images/maze_pointlarge_rob_s0_evaluation.png
   :width: 48%

**Discount 0.99, training seed 1: 0.00 at 1M steps.** (``--seed 1 --out
runs/pm-rob1``, side by side with seed 0, 1,002,240 steps in 45 minutes.) The start points
came down to 19-67 steps after the demonstrations' beginnings by 350k steps and stayed
there for the remaining 650k; the evaluations were 0.00 at every 100k steps but 0.05 at
1M, and the 100-episode evaluation of the final policy 0.00 (every episode ran the 800-step
limit). The first 20-70 steps of each demonstration leave the start cell (7, 1) through
the zig-zag of cells (7, 2), (6, 2), (5, 2), (5, 1): seed 0 learnt the turns between 500k
and 830k steps, seed 1 did not in 1M, and the first try above stalled at the same place.
With the discount 0.99 the target was not met: 0.77 and 0.00.

.. image:: images/maze_pointlarge_rob_s1_curriculum.png
   :width: 48%

**Discount 0.99, the first try, Fetch's preset (lr 5e-4, entropy 1e-5): stopped at 417k steps.** ``goexplore robustify --demos
runs/pm0-demos --frames 1000000 --seed 0 --threads 1 --out runs/pm-rob0``: the start
points moved from the demonstrations' ends (297-453 steps) to 37-106 steps after their
beginnings by 140k steps, then stayed there; the 20-episode evaluations from the true
start at 100k, 200k, 300k and 400k steps all scored 0.00. From 280k steps on the policy
collapsed: its entropy fell from -0.3 to -5.3 (the tanh-Gaussian's sample estimate) while
the approximate KL of an update grew from 0.003 to 0.54, the saturated actions of a
policy that always pushes at full force. Fetch's preset does not carry over to the mazes,
whose best actions sit at the bounds of the action box.
