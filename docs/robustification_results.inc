Fast end-to-end check (runs in the test suite)
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~

The toy corridor (:class:`~torchrl_goexplore.envs.toy.CodeCorridorEnv`, 20 positions, 4
actions, a wrong action steps back): Go-Explore finds a 30-step demonstration in 6,691
steps; from it, 30,000 training steps of robustification reach a success rate of 1.00
(95% CI 1.00-1.00) over 100 episodes from the true start with sticky actions 0.25, and the
start point reaches the true start; plain PPO with the same budget succeeds in 0 of 100.
``python benchmarks/robustify_corridor.py --frames 30000`` (48 s on 2 cores, with other
runs sharing them).
