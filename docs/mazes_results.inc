**PointMaze_Large, seed 0's ten demonstrations, the measured preset (lr 5e-4, entropy
1e-5): stopped at 417k steps, target not met.** ``goexplore robustify --demos
runs/pm0-demos --frames 1000000 --seed 0 --threads 1 --out runs/pm-rob0``: the start
points moved from the demonstrations' ends (297-453 steps) to 37-106 steps after their
beginnings by 140k steps, then stayed there; the 20-episode evaluations from the true
start at 100k, 200k, 300k and 400k steps all scored 0.00. From 280k steps on the policy
collapsed: its entropy fell from -0.3 to -5.3 (the tanh-Gaussian's sample estimate) while
the approximate KL of an update grew from 0.003 to 0.54, the saturated actions of a
policy that always pushes at full force. Fetch's preset does not carry over to the mazes,
whose best actions sit at the bounds of the action box.
