Measured results
----------------

* Montezuma's Revenge, the 12M-frame archive of seed 1
  (``python benchmarks/demo_restore.py --run runs/mr1 --samples 100``): the demonstration
  (1,430 steps) replays to the archive's score, 5,700, in a fresh env, and 100 of 100 random
  ``RESTOREDEMO`` steps return the stored RGB observation bit for bit.
* Memory and disk per 1,000 demonstration steps with RGB 210x160 observations: 101.5 MB
  (the frames are 100.8 kB a step; a snapshot every 100 steps costs 656 bytes a step).
* Fetch, seed 1, explored to 100,000 steps (``goexplore explore --resume runs/fetch1
  --frames 100000``): the archive holds 3 successful trajectories, all extracted (lengths
  150, 164 and 154), all replay to success and restore bit for bit (100 of 100); their mean
  pairwise action difference is 0.162, i.e. they share most of their history. Memory per
  1,000 steps: 1.1 MB.
