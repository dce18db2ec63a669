**PointMaze_Large, seed 0's ten demonstrations, a larger entropy bonus (1e-3) and half
the rate (2.5e-4): 0.77 at 1M steps, under the 0.9 target.** ::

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

**The same settings, training seed 1: 0.00 at 1M steps.** (``--seed 1 --out
runs/pm-rob1``, side by side with seed 0, 1,002,240 steps in 45 minutes.) The start points
came down to 19-67 steps after the demonstrations' beginnings by 350k steps and stayed
there for the remaining 650k; the evaluations were 0.00 at every 100k steps but 0.05 at
1M, and the 100-episode evaluation of the final policy 0.00 (every episode ran the 800-step
limit). The first 20-70 steps of each demonstration leave the start cell (7, 1) through
the zig-zag of cells (7, 2), (6, 2), (5, 2), (5, 1): seed 0 learnt the turns between 500k
and 830k steps, seed 1 did not in 1M, and the first try above stalled at the same place.
**So the target (0.9 on 2 of 3 training seeds within 1M steps) is not met: 0.77 and
0.00.**

.. image:: images/maze_pointlarge_rob_s1_curriculum.png
   :width: 48%

**The first try, Fetch's preset (lr 5e-4, entropy 1e-5): stopped at 417k steps.** ``goexplore robustify --demos
runs/pm0-demos --frames 1000000 --seed 0 --threads 1 --out runs/pm-rob0``: the start
points moved from the demonstrations' ends (297-453 steps) to 37-106 steps after their
beginnings by 140k steps, then stayed there; the 20-episode evaluations from the true
start at 100k, 200k, 300k and 400k steps all scored 0.00. From 280k steps on the policy
collapsed: its entropy fell from -0.3 to -5.3 (the tanh-Gaussian's sample estimate) while
the approximate KL of an update grew from 0.003 to 0.54, the saturated actions of a
policy that always pushes at full force. Fetch's preset does not carry over to the mazes,
whose best actions sit at the bounds of the action box.
