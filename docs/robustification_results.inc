Fast end-to-end check (runs in the test suite)
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~

The toy corridor (:class:`~torchrl_goexplore.envs.toy.CodeCorridorEnv`, 20 positions, 4
actions, a wrong action steps back): Go-Explore finds a 30-step demonstration in 6,691
steps; from it, 30,000 training steps of robustification reach a success rate of 1.00
(95% CI 1.00-1.00) over 100 episodes from the true start with sticky actions 0.25, and the
start point reaches the true start; plain PPO with the same budget succeeds in 0 of 100.
``python benchmarks/robustify_corridor.py --frames 30000`` (48 s on 2 cores, with other
runs sharing them).

All figures below come from the development machine (2 CPU cores shared by two to four
runs at a time, so throughput figures are pessimistic). On Atari a training "frame" of
these logs is one agent step (4 emulator frames). Evaluations run from the true start with
the stochasticity of the task: on Atari ALE's sticky actions (0.25) and up to 30 no-ops, on
Fetch sticky actions 0.25 and Gaussian actuator noise of std 0.05.

Montezuma's Revenge, first key
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~

The demonstration is the exploration run ``goexplore explore --env ALE/MontezumaRevenge-v5
--cells montezuma --frames 3000000 --seed 1 --out runs/mr1`` (5,500 points, 12 rooms; run
with the exploration defaults of then, 16-pixel columns and the earlier neighbour rule, so
the same command now gives another archive), cut
at the first key: ``goexplore demos --archive runs/mr1 --until-score 100 --out runs/mr-key``
(195 steps; it jumps from the start platform straight onto the rope at step 13). One hour
of training, with the bfloat16 convolutions, next to one Fetch run on the other core::

    goexplore robustify --demos runs/mr-key --minutes 60 --out runs/mrkey-bf16 \
        --hidden 256 --widths 32,64,64 --grey --conv-dtype bfloat16 --lr 2.5e-4 \
        --threshold 0.2 --eval-every 100000 --eval-episodes 10 --eval-max-steps 400 \
        --eval-stop-score 100 --threads 1
    goexplore evaluate --checkpoint runs/mrkey-bf16 --episodes 100 --out runs/mrkey-bf16-eval \
        --max-steps 400 --stop-score 100

* 906,624 agent steps (3.6M emulator frames) in the hour: 258 steps/s overall (collection
  559, optimisation 480). The start point went from 194 to 79 in 60k steps, to 2 at 92k
  and to the true start at 247k steps (about 16 minutes), where it stayed.
* **70 of 100** evaluation episodes from the true start, with sticky actions and up to 30
  no-ops, collected the key (mean score 70, 95% CI 61-78): the target of 50% in one hour
  is **met**. The 10-episode evaluations during the run: 0, 3, 0, 2, 5, 2, 1, 6 and 6 of
  10 at 100k, 200k, ..., 900k steps.

.. image:: images/mr_key_curriculum_bf16.png
   :width: 48%
.. image:: images/mr_key_evaluation_bf16.png
   :width: 48%

The same settings in float32, before the training loop was made faster (channels-last
convolutions, shared transforms on the batched env) and with two to four runs sharing the
cores, made 83-99 steps/s: 291,456 steps in the hour, start point stuck at 16 (just after
the rope jump) from 155k steps, **27 of 100** with the key (95% CI 19-36). Resumed, it
reached the true start at 301k steps and 41 of 100 at 609k steps (105 minutes), 54 of 100
(95% CI 45-64) at 775k steps (122 minutes). Per agent step the two runs learn at a similar
rate (about 50% near 800k steps); the hour is won by throughput.

.. image:: images/mr_key_curriculum_long.png
   :width: 48%
.. image:: images/mr_key_evaluation_long.png
   :width: 48%

Montezuma's Revenge, through the first door (400 points), no flags
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~

The demonstration: ``goexplore explore --env ALE/MontezumaRevenge-v5 --cells montezuma
--frames 2000000 --seed 0 --out runs/mr0``, cut where it reaches 400 points (the key, then
the door): ``goexplore demos --archive runs/mr0 --until-score 400 --out runs/mr-door``, one
demonstration of 200 steps. Robustified for two hours with the defaults (the measured
preset, printed at the start: 8 envs and 1 SIL actor, the 256-wide grey network with
bfloat16 convolutions, lr 2.5e-4, threshold 0.2, evaluations stopped at 400 points or 400
steps), with the transform stack of before the batched env, while two or three other jobs
shared the two cores the whole time (load 3 to 6)::

    goexplore robustify --demos runs/mr-door --minutes 120 --seed 0 --out runs/mrdoor
    goexplore evaluate --checkpoint runs/mrdoor --episodes 100 --out runs/mrdoor-eval

* 618,624 agent steps in the two hours, 90 steps/s (collection 431, optimisation 113:
  the update is the bottleneck on this CPU). The start point went from 199 to 71 at 110k
  steps, to 8 at 210k and to the true start at about 300k steps (50 minutes).
* The 10-episode evaluations at 100k, 200k, ..., 600k steps: mean scores 0, 0, 40, 160,
  80, 160.
* **4 of 100** evaluation episodes from the true start (sticky actions, up to 30 no-ops)
  scored 400, mean 17 (95% CI 4-33; every score 0, 100 or 400): the target of 50% in two
  hours is **not met** on a shared machine at this throughput.

**Again on 2026-12-20, on an AVX2 CPU (no AMX).** The same commands (``--frames 2000000
--seed 0`` exploration, ``--until-score 400``: again one demonstration of 200 steps), then
``goexplore robustify --demos runs/mr-door --minutes 120 --seed 0 --conv-dtype float32
--out runs/mrdoor`` with the batched env and the thread fix, on one core beside one Fetch
run and, for about 35 of the 120 minutes, a fresh-clone CI run (load 4 to 5). The
``--conv-dtype float32`` is what the preset now picks on this CPU (see "bfloat16" in the
method above): its first try with the preset's bfloat16 made 17 steps/s.

* 646,272 agent steps in 118 minutes, 92 steps/s (collection 368, optimisation 122: the
  update of the 256-wide network in float32 is the bottleneck on this CPU). The start
  point went from 199 to 61 in 113k steps, stayed there until 352k, and reached 14 at
  597k steps; it did not reach the true start.
* 10-episode evaluations at 100k, 200k, ..., 600k steps: mean scores 0, 0, 0, 40, 40, 40.
* ``goexplore evaluate --checkpoint runs/mrdoor --episodes 100 --out runs/mrdoor-eval``:
  **5 of 100** scored 400 (every other episode 0), mean 20 (95% CI 4-40). Target (50%)
  **not met**: in two hours this CPU gives the run about a third of the steps the first-key
  run had in one hour on an AMX machine (906k), and the start point is still 14 steps
  from the true start.

.. image:: images/mr_door_fp32_curriculum.png
   :width: 48%
.. image:: images/mr_door_fp32_evaluation.png
   :width: 48%

**The whole machine for one run (2026-12-21, the same AVX2 CPU).** The same demonstration
(made again with the two commands above: 200 steps, the key at step 82, the door at step
199), robustified with the preset and the update on two threads, alone on the two cores
except for a few minutes of unit tests and one benchmark::

    goexplore robustify --demos runs/mr-door --minutes 120 --seed 0 --threads 2 --out runs/mrdoor-t2
    goexplore evaluate --checkpoint runs/mrdoor-t2 --episodes 100 --threads 2 --out runs/mrdoor-t2-eval

* 1,011,456 agent steps in 117 minutes, 144 steps/s (collection 460, optimisation 210 on
  two threads): 1.6 times the steps of the one-core run above.
* The start point went from 199 to 56 in about 105k steps and stayed there until about
  298k: step 56 is where the demonstration jumps the rolling skull on the bottom floor
  (frames below). It reached the true start at about 335k steps (45 minutes) and stayed
  there.
* 10-episode evaluations at 100k, 200k, ..., 1M steps: mean scores 0, 0, 0, 80, 90, 40,
  90, 50, 40, 60.
* The final test: **18 of 100** episodes scored 400 (one scored 100, 81 scored 0), mean 73
  (95% CI 44-105). The target (50%) is **not met**; it is 18% against 5% and 4% before.
  Per agent step at the true start the door is slower to make robust than the first key
  (which reached 70% after 660k steps there; the door has 18% after 680k): its
  demonstration passes the skull twice, on the way to the key and back.

.. image:: images/mr_door_t2_curriculum.png
   :width: 48%
.. image:: images/mr_door_t2_evaluation.png
   :width: 48%

.. image:: images/mr_door_demo_steps.png
   :width: 100%

The door demonstration at the steps shown (its stored frames): down the right ladder by step
48, the skull jumped at steps 56-60, the key at step 82, back past the skull, up the
ladders and over the rope to the right door at step 199.

**Four minibatches (2026-12-21, the same AVX2 CPU, whole machine).** The same two commands
made the same demonstration (200 steps, 400 points); robustified as in the run above with
each epoch split into four minibatches of two training envs (the SIL actor's rows in every
minibatch), four times the updates for about the same arithmetic, the lever Fetch's preset
uses. Alone on the machine except for about 7 minutes of unit tests at ``nice 19``
around minute 10::

    goexplore robustify --demos runs/mr-door --minutes 115 --seed 0 --threads 2 --minibatches 4 --out runs/mrdoor-mb4
    goexplore evaluate --checkpoint runs/mrdoor-mb4 --episodes 100 --threads 2 --out runs/mrdoor-mb4-eval

* 820,224 agent steps in 113 minutes, 121 steps/s (collection 469, optimisation 163: the
  SIL rows repeated in each minibatch add a third to the update).
* The start point went from 199 to 48 in 50k steps (the one-minibatch run took 105k to
  reach 56), to 17 by 314k, and stayed at 16 from 432k to the end, the success rate
  there falling from 0.13 to 0.08 (the threshold is 0.2): it never reached the true start.
* 10-episode evaluations at 100k, ..., 800k steps: mean scores 10, 20, 50, 40, 10, 50,
  50, 40.
* The final test: **1 of 100** episodes scored 400 (7 scored 100, 92 scored 0), mean 11
  (95% CI 3-21), against 18 of 100 with one minibatch. More, smaller updates move the
  start back faster at first and then stall 16 steps from the true start; the preset keeps
  one minibatch on Atari.

.. image:: images/mr_door_mb4_curriculum.png
   :width: 48%
.. image:: images/mr_door_mb4_evaluation.png
   :width: 48%

**Bootstrapping truncated episodes (2026-12-21, the same AVX2 CPU, whole machine).** The
one-minibatch run above (``runs/mrdoor-t2``, no bootstrap: the published runs' choice)
again, with the one change ``--bootstrap-truncated``: the ends of episodes cut by the
curriculum's budget or lag test take ``gamma * V(s_T)`` instead of zero. Alone on the
machine except for a one-test pytest run at ``nice 19`` for its first minutes::

    goexplore robustify --demos runs/mr-door --minutes 115 --seed 0 --threads 2 --bootstrap-truncated --out runs/mrdoor-boot
    goexplore evaluate --checkpoint runs/mrdoor-boot --episodes 100 --threads 2 --out runs/mrdoor-boot-eval

* 963,072 agent steps in 112 minutes, 143 steps/s (collection 424, optimisation 216), as
  fast as the run without it (144).
* The start point went from 199 to 37 in 182k steps (the run without bootstrap was at 56
  then), then stayed at 36-37 for 700k steps: the success rate there stayed near 0 while
  the starts one or two steps later succeeded about 40% of the time (the curriculum's
  counts in the checkpoint). It reached 9 at 888k steps and the true start at 937k, 26k
  steps before the end. Without bootstrap the start reached 0 at 335k steps.
* 10-episode evaluations from the true start at 100k, ..., 900k steps: mean scores 0, 90,
  0, 50, 100, 170, 0, 170, 80 (without bootstrap: 0, 0, 0, 80, 90, 40, 90, 50, 40, 60).
* The final test: **5 of 100** episodes scored 400 (4 scored 100, 91 scored 0), mean 24
  (95% CI 9-43), against 18 of 100 without bootstrap. On this demonstration bootstrapping
  the truncations did not help: the curriculum stalled one step earlier in the demo, the
  evaluations were no better, and the run ended with 26k steps at the true start against
  680k. The Atari presets keep ``bootstrap_truncated`` off. Between the two test runs of
  100 episodes the gap (5 against 18) is beyond test-episode noise (two-proportion z = 2.9),
  but each side is one training seed, and how far a curriculum stalls varies between
  seeds; neither run is near the target.

.. image:: images/mr_door_boot_vs_t2.png
   :width: 100%

**On an AMX CPU, one core, beside the full-demonstration run (2026-12-21).** The same two
commands on an Intel Xeon with AMX-BF16 made the same 200-step, 400-point demonstration
(exploration 2.0M frames in 155 s, 853 cells, 15 rooms, best 3,600); robustified with no
flag but the time, where the preset picks bfloat16 convolutions on this CPU, one thread,
while the full-demonstration run below had the other core::

    goexplore robustify --demos runs/mr-door --minutes 115 --seed 0 --out runs/mrdoor-amx

* About 330 steps/s on one core (2.3 times the AVX2 whole-machine run): about 2,146,000
  agent steps by minute 114.
* The start point reached the true start by about 262k steps (13 minutes) and stayed there.
* 10-episode evaluations at 100k, 200k, ..., 1.7M steps, mean scores: 0, 160, 80, 200, 40,
  160, 120, 280, 200, 160, 120, 80, 240, 200, 320, 120, 280 (a mean of 280 is at most 7 of
  10 episodes at 400).
* **Not finished:** the machine was stopped as the run ended, before ``goexplore evaluate
  --checkpoint runs/mrdoor-amx --episodes 100``, and its files were lost. The figures above
  are the ones the run printed. With twice the agent steps of the AVX2 runs, the evaluations
  after 1M steps are higher than any before, but without the 100-episode test the target
  cannot be called met. The run also had one core of an AMX machine, not the 2-core AVX2
  machine the target names.

**Two epochs per batch (2026-12-21, the AVX2 CPU, whole machine).** The AMX run above got
twice the agent steps and the better evaluations, so on the AVX2 CPU the update was halved
for more steps: the same two commands made the same demonstration (2.0M frames in 465 s,
853 cells, 15 rooms, best 3,600; 200 steps, 400 points), robustified with the one change
``--epochs 2``, nothing else running::

    goexplore robustify --demos runs/mr-door --minutes 112 --seed 0 --threads 2 --epochs 2 --out runs/mrdoor-e2
    goexplore evaluate --checkpoint runs/mrdoor-e2 --episodes 100 --threads 2 --out runs/mrdoor-e2-eval

* 890,496 agent steps in 108 minutes, 137 steps/s (collection 305, optimisation 248).
  This day's machine was slower than the one of the four-epoch run (collection 305 against
  460), so the halved update bought no more steps than that run had (1.01M).
* The start point went from 199 to 147 at 46k steps, 69 at 127k, 14 at 196k and the true
  start at 232k steps (the four-epoch run: 335k), where it stayed.
* 10-episode evaluations at 100k, ..., 800k steps: mean scores 0, 0, 40, 80, 140, 80, 120, 50.
* The final test: **25 of 100** episodes scored 400 (75 scored 0), mean 100 (95% CI
  68-136), against 18 of 100 with four epochs. The target (50%) is **not met**; it is the
  best of the six two-hour attempts with a 100-episode test (4 of 100 on the shared AMX
  machine; 5, 18, 1, 5 and now 25 on the AVX2 one). Playing the policy's mode instead of
  sampling (``goexplore evaluate --checkpoint runs/mrdoor-e2 --episodes 100 --threads 2
  --deterministic --out runs/mrdoor-e2-evaldet``; sticky actions and no-ops unchanged):
  **41 of 100** scored 400 (one 100, 58 scored 0), mean 165 (95% CI 126-204), still short
  of 50%.

.. image:: images/mr_door_e2_curriculum.png
   :width: 48%
.. image:: images/mr_door_e2_evaluation.png
   :width: 48%

Montezuma's Revenge, full demonstration
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~

The whole demonstration of the same run (``goexplore demos --archive runs/mr1 --out
runs/mr-full``: 1,107 steps, 5,500 points, reward multiplier 0.00368), one hour with the
settings above (``goexplore robustify --demos runs/mr-full --minutes 60 --out runs/mrfull-rob
--hidden 256 --widths 32,64,64 --grey --lr 2.5e-4 --threshold 0.2``): 425,088 steps (1.70M
emulator frames); the start point went from 1,106 to 888 in the first 75k steps and to 779
at 266k, where it stayed until the end (327 of the 1,107 steps robustified; the true-start
evaluations score 0). Collection 404 steps/s, optimisation 170 steps/s, 120 steps/s overall
(sharing the cores with one other run). A longer run was not made in this session.

.. image:: images/mr_full_curriculum.png
   :width: 48%

With the faster training loop (``--conv-dtype bfloat16 --threads 1``, ``--minutes 55``,
``--out runs/mrfull-bf16``, next to one Fetch run): 822,528 steps (3.3M emulator frames) in
55 minutes, 249 steps/s; the start point went from 1,106 to 831 in 167k steps, stayed there
for 570k steps and reached 781 at 760k (326 of the 1,107 steps robustified, about as far as
the slower hour got). The stall after 831 is where the demonstration climbs down into the
second room; longer runs were not made.

.. image:: images/mr_full_curriculum_bf16.png
   :width: 48%

**A 12M-frame exploration, two hours (2026-12-21, an AMX CPU, one core).** The exploration
``goexplore explore --env ALE/MontezumaRevenge-v5 --cells montezuma --frames 12000000
--seed 0 --out runs/mr12m``: 12,007,460 frames in 888 s (13,519 frames/s, beside other
runs), 1,882 cells in 22 rooms, best score 7,100. Its best trajectory (``goexplore demos
--archive runs/mr12m --out runs/mr12m-full``) is one demonstration of 1,523 steps and
7,100 points (reward multiplier 0.00381); it scores at steps 82 (100, the key), 199 (400,
the door), 332, 547, 599, 902, 1232, 1393, 1497 and 1515. Robustified with no flag but the
time (the preset; evaluations of up to 3,100 steps, stopped at 7,100 points), beside the
door run above::

    goexplore robustify --demos runs/mr12m-full --minutes 115 --seed 0 --out runs/mrfull12m

* 300-330 steps/s on one core, about 2,070,000 agent steps by minute 112.
* The start point went from 1,482 to 1,373 at 214k steps, 1,338 at 412k, 1,323 at 606k,
  1,317 at 954k, 1,288 at 1.18M and 1,283 at about 1.5M, where it stayed until the end:
  about 240 of the 1,523 steps robustified. The stall is in the room with the purple
  rolling skull (the demonstration's frames 1,317-1,340: the agent at the bottom ladder
  with the skull rolling towards it), between the rewards at steps 1,232 and 1,393.
* Every 10-episode evaluation from the true start scored 0.
* As with the door run, the machine stopped before the 100-episode test and the files
  (curves included) were lost; the figures are the ones the run printed. In two hours the
  curriculum covers the last sixth of this demonstration, as the earlier runs covered the
  last 30% of the 1,107-step one: the full demonstration is far from robust in two hours.

Fetch pick-and-place, with and without SIL
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~

Ten demonstrations from one exploration run (``goexplore explore --env
FetchPickAndPlace-v4 --cells fetch --frames 150000 --seed 0 --out runs/fetch0_demos``: first
success after 4,775 steps, 22 successful trajectories), extracted with ``goexplore demos
--archive runs/fetch0_demos --count 10 --out runs/fetch0-demos10`` (lengths 49, 72, 96, 85,
129, 90, 75, 105, 79, 84). The two runs had the same budget of 500,000 steps, side by side::

    goexplore robustify --demos runs/fetch0-demos10 --frames 200000 --out runs/fetch-sil \
        --lr 1e-3 --eval-every 50000 --eval-episodes 20
    goexplore robustify --resume runs/fetch-sil --frames 300000
    # the same with --no-sil --out runs/fetch-nosil
    goexplore evaluate --checkpoint runs/fetch-sil --episodes 100 --out runs/fetch-sil-eval

.. list-table::
   :header-rows: 1

   * - run
     - start points after 500k steps (demo 0-9)
     - success from the start, 100 episodes
   * - with SIL
     - 0 for all ten (all of them from 467k steps)
     - **0.07** (95% CI 0.03-0.13)
   * - without SIL
     - 25, 38, 55, 44, 78, 49, 34, 64, 64, 48 (one move after 165k steps)
     - **0.00** (0.00-0.00)

A longer run with SIL and the faster loop (``goexplore robustify --demos runs/fetch0-demos10
--minutes 85 --out runs/fetch-sil-long --lr 1e-3 --eval-every 100000 --eval-episodes 20
--threads 1``, then ``--resume runs/fetch-sil-long --minutes 28``; 250-310 steps/s next to
one Atari run): all start points reached 0 at 308k steps; 100-episode evaluations from the
start give **0.40** (95% CI 0.30-0.49) at 1.32M steps and **0.30** (0.21-0.40) at 1.70M
steps. The 20-episode evaluations of the run rose to 0.30-0.45 by 800k steps and then
wandered between 0.25 and 0.60 without a trend: with raw inputs the policy stopped improving, and 50% is
**not met**. The same 1.70M-step checkpoint playing its mode (``goexplore evaluate
--checkpoint runs/fetch-sil-long --episodes 100 --deterministic --out
runs/fetch-sil-long-eval-det``, sticky actions and noise unchanged) succeeds in **0.43**
(0.34-0.52) of 100 episodes.

.. image:: images/fetch_sil_curriculum_long.png
   :width: 48%
.. image:: images/fetch_sil_evaluation_long.png
   :width: 70%

**Standardised inputs: 50% met.** The runs above feed Fetch's raw observation to the
network: positions of about 1 m next to velocities and finger widths of about 0.01. With
the inputs standardised by the demonstrations' mean and standard deviation
(``--obs-norm``), 16 training envs and 2 SIL actors, and 4 minibatches per PPO epoch (16
gradient steps per batch instead of 4)::

    goexplore robustify --demos runs/fetch0-demos10 --minutes 80 --out runs/fetch-mb4-norm \
        --num-envs 16 --sil-envs 2 --minibatches 4 --epochs 4 --lr 5e-4 --obs-norm \
        --eval-every 100000 --eval-episodes 20 --threads 1
    goexplore evaluate --checkpoint runs/fetch-mb4-norm --episodes 100 --out runs/fetch-mb4-norm-eval
    goexplore evaluate --checkpoint runs/fetch-mb4-norm --episodes 100 --deterministic \
        --out runs/fetch-mb4-norm-eval-det

80 minutes, 988,416 steps (213 steps/s: collection 279, optimisation 907, next to another
Fetch run): nine of the ten start points reached 0 by 400k steps (demo 4, which flings the
object onto the goal from 1.2 m up, stayed at step 88), and the policy succeeds from the
true start in **0.88** of 100 episodes (95% CI 0.81-0.94) sampling its actions and
**0.95** (0.90-0.99) playing its mode, under sticky actions 0.25 and action noise 0.05,
mean episode length 63 and 43 steps. Target (>= 50%) **met**. The same command without
``--obs-norm`` (``--minutes 100 --out runs/fetch-mb4``, side by side): 1,255,680 steps,
start points as above, **0.10** (0.05-0.17) over 100 episodes: the standardisation, not the
larger batch, made the difference.

Without SIL, same settings (``--no-sil --minutes 48 --out runs/fetch-mb4-norm-nosil``):
630,784 steps, the start points stopped at 17, 31, 55, 44, 70, 14, 14, 64, 15, 18 and
every 20-episode evaluation gave 0; 100 episodes from the start: **0.00** (0.00-0.00). With
SIL the same run had all but demo 4 at 0 and 0.55 at 600k steps: SIL matters a great deal,
as SI 3.7 reports. A second SIL seed (``--seed 1 --minutes 46 --out runs/fetch-mb4-norm-s1``,
cut by the session's time) reached the same start points by 560k steps and **0.16**
(0.09-0.23) over 100 episodes there, behind seed 0 at that budget; it was not run to 1M
steps.

**The command with no flags, two seeds to 1M steps (2026-12-20, with the preset of that
day): 0.01 and 0.38, target not met.** (The preset has since changed: see "Fetch: the
preset that meets the target" below.) Demonstrations made again on this day's machine (an AMD EPYC with AVX2)::

    goexplore explore --env FetchPickAndPlace-v4 --cells fetch --frames 150000 --seed 0 --out runs/fetch0_demos
    goexplore demos --archive runs/fetch0_demos --count 10 --out runs/fetch0-demos10
    goexplore robustify --demos runs/fetch0-demos10 --frames 1000000 --seed S --out runs/fetch-sS
    goexplore evaluate --checkpoint runs/fetch-sS --episodes 100 --out runs/fetch-sS-eval

The exploration found its first success after 4,775 steps, as before, but then went
another way (14 successful trajectories instead of 22; it is not bit-identical across
machines), so the ten demonstrations differ from the ones above: lengths 54, 96, 115, 191,
78, 96, 67, 56, 65, 65. ``robustify`` printed the measured preset (16 envs, 2 SIL actors, 4
minibatches, 4 epochs, lr 5e-4, ``--obs-norm``, evaluations of 20 episodes every 100k
steps). Seeds 0 and 2 ran side by side, one core each; both were stopped once (at 438k and
327k steps) and resumed with ``--resume`` to pick up the thread fix below, which tripled
their optimisation rate.

.. list-table::
   :header-rows: 1
   :widths: 10 18 30 42

   * - seed
     - steps
     - start points at the end
     - success from the true start, 100 episodes (95% CI)
   * - 0
     - 1,002,240
     - 2, 0, 1, 119, 0, 0, 0, 1, 2, 0
     - **0.01** (0.00-0.03); 20-episode evaluations 0.00-0.20, no trend
   * - 2
     - 1,002,240
     - 0, 0, 0, 150, 0, 0, 0, 0, 0, 0
     - **0.38** (0.29-0.48); 20-episode evaluations rising 0.10, 0.20, 0.25, 0.30 over the
       last 300k steps
   * - 1
     - not run
     -
     -

In both runs the curriculum brought nine of the ten start points within three steps of the
true start (by 696k steps for seed 0, 606k for seed 2); the fourth demonstration (191 steps)
stayed at 119 and 150. The policy from the true start is what differs: seed 0 never turned its start-point
successes into a robust policy, seed 2 was still improving at 1M steps. With the 0.88 of
seed 0 on last month's demonstrations and 0.16 of seed 1 at 560k steps, the result depends
strongly on the seed and on the demonstrations; 1M steps is not enough for a reliable 50%.

.. image:: images/fetch_noflags_s0_curriculum.png
   :width: 48%

.. image:: images/fetch_noflags_s2_curriculum.png
   :width: 48%

.. image:: images/fetch_noflags_s2_evaluation.png
   :width: 70%

Fetch: bootstrapping truncated episodes
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~

The same demonstrations (made again on 2026-12-20 with the commands above; the same ten
lengths), the no-flag command of seed 0 with one switch, on one core next to one
Montezuma's Revenge run::

    goexplore robustify --demos runs/fetch0-demos10 --frames 1000000 --seed 0 \
        --bootstrap-truncated --out runs/fetch-s0-boot
    goexplore evaluate --checkpoint runs/fetch-s0-boot --episodes 100 --out runs/fetch-s0-boot-eval
    goexplore evaluate --checkpoint runs/fetch-s0-boot --episodes 100 --deterministic \
        --out runs/fetch-s0-boot-evaldet

.. list-table::
   :header-rows: 1
   :widths: 24 30 46

   * - seed 0, 1M steps
     - start points at the end
     - success from the true start, 100 episodes (95% CI)
   * - terminal (default)
     - 2, 0, 1, 119, 0, 0, 0, 1, 2, 0
     - **0.01** (0.00-0.03)
   * - ``--bootstrap-truncated``
     - all ten at 0 (nine by 159k steps, demo 3 at 862k)
     - **0.27** (0.18-0.35) sampling actions; **0.61** (0.51-0.70) playing the mode

1,002,240 steps in 68 minutes (245 steps/s; collection 386, optimisation 666). The
20-episode evaluations of the run: 0.10, 0.05, 0.05, 0.10, 0.20, 0.10, 0.20, 0.25, 0.15,
0.20 at 100k, 200k, ..., 1M steps. With bootstrapping the curriculum moved faster (nine
start points at 0 by 159k steps; without, the plot above shows them within 5 steps of
the start only at about 250k) and
brought even the 191-step demonstration back to the start. One seed: a second pair
(seed 2) and the Montezuma's Revenge key are the comparisons still to make. The gap
between the sampled and the deterministic success (0.27 against 0.61) says the policy's
mean action is the better part of it: at 1M steps the Gaussian's spread still costs
more than half of the successes (last month's 0.88 run had 0.88 against 0.95).

.. image:: images/fetch_boot_s0_curriculum.png
   :width: 48%
.. image:: images/fetch_boot_s0_evaluation.png
   :width: 70%

The seed-2 pair was started (``--seed 2 --bootstrap-truncated --out runs/fetch-s2-boot``)
and stopped at 465k steps to free the machine for the session's last CI run; its
20-episode evaluations at 100k, 200k, 300k and 400k steps were 0.00, 0.30, 0.05 and 0.20,
against 0.00, 0.05, 0.10 and 0.00 for seed 2 without bootstrapping at the same steps (20
episodes each, so a hint, not a result). It has to be run again to 1M steps.

Fetch: the preset that meets the target
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~

The run above played its mode twice as well as it sampled (0.61 against 0.27): the mean
action was learnt, and the Gaussian's spread around it cost most of the successes. The policy's
scale is a biased softplus of the network's output, 1.0 where the output is zero, so
training starts from an action distribution close to uniform on [-1, 1] (a pre-tanh
standard deviation of 1). ``--init-scale 0.3`` starts it at 0.3 instead; the env's sticky
actions and actuator noise are unchanged. The same demonstrations, seeds 0 and 2 side by
side, one core each (2026-12-20, third session)::

    goexplore robustify --demos runs/fetch0-demos10 --frames 1000000 --seed S \
        --bootstrap-truncated --init-scale 0.3 --out runs/fetch-sS-b03
    goexplore evaluate --checkpoint runs/fetch-sS-b03 --episodes 100 --out runs/fetch-sS-b03-eval
    goexplore evaluate --checkpoint runs/fetch-sS-b03 --episodes 100 --deterministic \
        --out runs/fetch-sS-b03-evaldet

These two switches are now part of Fetch's measured preset, so the command with no flags
(``goexplore robustify --demos runs/fetch0-demos10 --frames 1000000 --seed S --out
runs/fetch-sS``) runs the same settings; it printed the same settings line for seed 1,
which ran with no flags after the preset changed.

.. list-table::
   :header-rows: 1
   :widths: 22 14 24 40

   * - run (1M steps)
     - steps/s (collection, optimisation)
     - start points at the end
     - success from the true start, 100 episodes (95% CI): sampled; mode
   * - seed 0, neither switch (above)
     - see above
     - 2, 0, 1, 119, 0, 0, 0, 1, 2, 0
     - 0.01 (0.00-0.03); not measured
   * - seed 0, ``--bootstrap-truncated`` (above)
     - 245 (386, 666)
     - all ten at 0
     - 0.27 (0.18-0.35); 0.61 (0.51-0.70)
   * - seed 0, both switches
     - 294 (453, 837)
     - 0, 0, 0, 150, 0, 0, 0, 0, 0, 0
     - **0.88** (0.81-0.94); 0.95 (0.90-0.99)
   * - seed 2, both switches
     - 292 (454, 822)
     - all ten at 0
     - **0.86** (0.79-0.93); 0.93 (0.87-0.98)
   * - seed 0, ``--no-bootstrap-truncated`` (the narrower start alone)
     - 273 (428, 753)
     - 0, 0, 0, 97, 0, 0, 0, 0, 0, 0
     - **0.99** (0.97-1.00); 1.00 (1.00-1.00)
   * - seed 1, no flags (the new preset)
     - 254 (396, 704)
     - 0, 0, 0, 119, 0, 0, 0, 0, 0, 0
     - **0.98** (0.95-1.00); 1.00 (1.00-1.00)

20-episode evaluations during the runs, at 100k, 200k, ..., 1M steps: seed 0 0.05, 0.25,
0.20, 0.75, 0.60, 0.80, 0.85, 0.85, 0.95, 0.90; seed 2 0.05, 0.15, 0.50, 0.55, 0.55, 0.90,
0.90, 0.60, 0.85, 0.85. Mean episode lengths from the true start: 53 and 67 steps sampled,
35 and 46 playing the mode. Seed 1 (no flags): 0.05, 0.00, 0.15, 0.35, 0.60, 0.45, 0.75,
0.90, 1.00, 0.95; mean episode lengths 29 sampled, 23 playing the mode.

**Target met: 0.88, 0.98 and 0.86 for seeds 0, 1 and 2** (>= 0.5 on at least two of the
three). Seed 1 ran the command with no flags, 1,002,240 steps in 66 minutes, beside a
fresh-clone CI run for its first 18 minutes and beside another Fetch run for the rest; the
seeds 0 and 2 runs shared the machine with each other. In all three runs the 191-step demo 3
kept a start point between 119 and 150 (seed 2 brought it to 0 at the end), so the policy
from the true start learnt from the nine others. The bootstrapping comparison of item 1 on
Fetch, seed 0, is now: neither switch 0.01, bootstrapping 0.27, bootstrapping and the
narrower start 0.88, the narrower start alone **0.99** (``goexplore robustify --demos
runs/fetch0-demos10 --frames 1000000 --seed 0 --no-bootstrap-truncated --out
runs/fetch-s0-noboot``, run after the preset changed; 20-episode evaluations 0.05, 0.30,
0.35, 0.60, 0.50, 0.75, 0.90, 0.95, 0.95, 1.00). So the policy's starting spread is what
mattered: bootstrapping helped the wide start (0.01 to 0.27) and did not help the narrow
one on this seed (0.88 against 0.99). The preset keeps both, the settings measured on all
three seeds; whether it should drop bootstrapping needs seeds 1 and 2 without it.

.. image:: images/fetch_preset_s0_curriculum.png
   :width: 32%
.. image:: images/fetch_preset_s1_curriculum.png
   :width: 32%
.. image:: images/fetch_preset_s2_curriculum.png
   :width: 32%

.. image:: images/fetch_preset_s1_evaluation.png
   :width: 70%

.. image:: images/fetch_nosil_norm_curriculum.png
   :width: 48%

.. image:: images/fetch_sil_norm_curriculum.png
   :width: 48%
.. image:: images/fetch_sil_norm_evaluation.png
   :width: 70%

SIL matters a great deal, as SI 3.7 found: without it the start points stop a few steps
back from where the object is grasped, with it they all reach the true start. The success
rate of 50% is **not met** at 500k steps (the paper reports 96.5% after 1 billion frames).
Throughput, with SIL: collection 186 steps/s (one MuJoCo step is about 2.7 ms, and the
observation is computed twice per step by gymnasium-robotics), optimisation 1,016 steps/s,
157 steps/s overall.

.. image:: images/fetch_sil_curriculum.png
   :width: 48%
.. image:: images/fetch_nosil_curriculum.png
   :width: 48%
.. image:: images/fetch_sil_evaluation.png
   :width: 70%

Torch's thread count after in-run evaluations
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~

TorchRL's ``SerialEnv.close()`` raises torch's intra-op thread count by its number of
sub-envs, up to the count torch had when TorchRL was imported: it gives back the threads a
``ParallelEnv`` takes from the main process, and a ``SerialEnv``, which took none, does the
same. The trainer's in-run evaluations play in a ``SerialEnv`` and close it, so from the
first evaluation on a run limited to one thread (``--threads 1``, the default) updated its
networks with every core, and two runs side by side on the two cores had their OpenMP
threads spin against each other. Collection was not affected (it runs under one thread
whatever the count). Found on 2026-12-20 in two Fetch runs of the measured preset side by
side (an AMD EPYC with AVX2 and no AMX, nothing else running): optimisation 25-170 steps/s
per run with two threads, **580-820 steps/s** once the running processes were set back to
one thread (with ``gdb``, ``omp_set_num_threads(1)``), collection 270-420 steps/s in both.
The trainers and evaluations now close their envs through
:func:`~torchrl_goexplore.envs.threads.close_batched_env`, which keeps the count
(``tests/envs/test_threads.py``, and a trainer test). Optimisation figures above from runs
with in-run evaluations (the door run's 113 steps/s among them) may have been taken with
two threads after the first evaluation; the throughput benchmark below runs no evaluation,
but its "before" runs swap the env stack by closing it and so optimised with two threads
(their collection figures are unaffected).

Throughput of the training loop
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~

``python benchmarks/robustify_throughput.py --demos DIR --iterations 4`` (8 training envs and
1 SIL actor, T = 128, 4 epochs; one torch thread; nothing else running; steps per second).
Four iterations are a short sample that includes the first demo restores: over whole runs
the figures are higher (the last column, from the runs' ``summary.json``, with one other
run on the second core).

.. list-table::
   :header-rows: 1

   * - task
     - collection
     - optimisation
     - overall
     - over a run
   * - Montezuma's Revenge (``--hidden 256 --widths 32,64,64 --grey``), before this
       session's changes
     - 328
     - 163
     - 109
     - 83-99 (shared by 2-4 runs)
   * - the same, channels-last and shared transforms (float32)
     - 281
     - 234
     - 128
     -
   * - the same with ``--conv-dtype bfloat16``
     - 347
     - 433
     - 193
     - 559 / 480 / 258 (``runs/mrkey-bf16``)
   * - Fetch (FC 256, FC 128, GRU 128)
     - 257
     - 1,274
     - 214
     - 313 / 1,567 / 261 (``runs/fetch-sil-long``)
   * - Fetch, 16 envs + 2 SIL actors, 4 minibatches, ``--obs-norm``
     -
     -
     -
     - 279 / 907 / 213 (``runs/fetch-mb4-norm``)

Collection was bound by Python per step (TorchRL's ``SerialEnv`` of transformed envs: about
2 ms per env step on top of the simulator's 0.3 ms on ALE and 1.4 ms on Fetch);
optimisation of the Atari network by the convolutions' backward pass, which bfloat16
makes about 2.6 times faster on this CPU (AMX).

Collection against the raw simulator
^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^

Issue 13's target: collection at >= 0.6 times the raw simulator, the task's gymnasium env
(``RobustifyTask.gym_env()``) stepped alone with random actions on one core, measured in
the same run. The benchmark now does so: before each of the ``--iterations`` iterations it
steps the raw env 1,000 times, and prints the mean raw rate and the ratio of collection to
it, overall and per iteration. ``--stack serial --plain-policy`` collects with the stack
of before (a ``SerialEnv`` of transformed envs, the ``TensorDictSequential`` policy).

What changed: the training envs and SIL actors are one
:class:`~torchrl_goexplore.robustify.batched.RobustifyBatchedEnv` (the work of
``StochasticActions``, ``BackwardStartTransform`` and ``NoopStart`` on numpy values, one
tensordict per step for all envs) instead of a ``SerialEnv`` of ``TransformedEnv`` s, the
collection policy runs through :class:`~torchrl_goexplore.modules.step_policy.StepPolicy`
(the modules on plain tensors, one tensordict write per step), and grey Atari frames are
computed in integers. Outputs are unchanged: for the same seeds and actions the batched env
gives the transform stack's observations, rewards, dones and episode entries, and the
collector's batches are identical, tested on the corridor, Fetch and Montezuma's Revenge
(``tests/robustify/test_batched_env.py``; ``tests/modules/test_step_policy.py``).

Measured on the 2-core machine *beside other work* (two other agents' runs and tests; load
average 3.6-5.4), so each figure is a ratio taken in its own run; before and after
alternate, twice (steps per second; 8 training envs + 1 SIL actor, T = 128, 4 iterations,
one torch thread). Demonstrations: ``goexplore demos --archive runs/fetch0 --count 10``
(the seed-0 exploration run gave one demonstration, 63 steps) and ``goexplore demos
--archive runs/mr0 --until-score 400`` (one, 200 steps)::

    python benchmarks/robustify_throughput.py --demos DIR --iterations 4 [--stack serial --plain-policy]
    # Montezuma: ... --hidden 256 --widths 32,64,64 --grey --conv-dtype bfloat16

.. list-table::
   :header-rows: 1

   * - task, stack
     - collection
     - optimisation
     - raw env
     - collection / raw (per iteration)
   * - Fetch, before (run 1 / run 2)
     - 338 / 323
     - 1,420 / 1,391
     - 1,017 / 866
     - 0.33 (0.29-0.39) / 0.37 (0.31-0.55)
   * - Fetch, after
     - 595 / 550
     - 1,385 / 1,320
     - 954 / 961
     - **0.62** (0.56-0.68) / **0.57** (0.48-0.67)
   * - Montezuma's Revenge, before
     - 380 / 381
     - 330 / 333
     - 2,366 / 2,155
     - 0.16 (0.14-0.20) / 0.18 (0.16-0.19)
   * - Montezuma's Revenge, after
     - 590 / 624
     - 349 / 328
     - 2,212 / 2,174
     - **0.27** (0.24-0.28) / **0.29** (0.26-0.32)
   * - Fetch, after, ``--workers 2``
     - 428
     - 1,322
     - 908
     - 0.47 (0.44-0.53)
   * - Montezuma's Revenge, after, ``--workers 2``
     - 518
     - 387
     - 2,840
     - 0.18 (0.17-0.22)

Collection is 1.6-1.8 times faster on both tasks; optimisation is unchanged (it was not
touched). The target is **met on Fetch only at the margin** (0.62 and 0.57 in two runs on
the loaded machine; per iteration 0.48-0.68) and **not met on Montezuma's Revenge**
(0.27-0.29). What is left per step is no longer TorchRL's env machinery (cProfile: the
batched env adds about 4% to the simulator's step) but the work the algorithm adds to the
simulator: the policy's forward pass for every step (on Montezuma's Revenge the convolutions
and the GRU take longer than ALE's 0.3 ms step: 0.5-0.8 ms per env step for 9 envs, measured
beside the simulator), the demo restores at every reset (a snapshot every 100 steps on
Atari, every 10 on Fetch, replayed up to the start: steps that are not counted as collected)
and the frame pipeline (downsampling, frame stack). On a core of its own the raw ALE steps
about 3,300 times a second, so 0.6 would need the whole loop, network included, at
0.5 ms per step. ``--workers 2`` (TorchRL's ``MultiSyncCollector``, the learner in the
driver) is slower here: the two workers share two cores with the driver and the other
agents' work; it is meant for machines with cores to spare.

**Again on 2026-12-21, an AVX2 CPU, the machine otherwise idle** (after the door run
above), float32 convolutions (what the preset picks without BF16), one after the other::

    python benchmarks/robustify_throughput.py --demos runs/mr-door --iterations 4 \
        --hidden 256 --widths 32,64,64 --grey --conv-dtype float32 [--workers 2]

The raw ALE rate moved between runs minutes apart (1,161, 1,330 and 1,729 steps per second:
the host's load on this virtual machine), so only each run's ratio compares.

.. list-table::
   :header-rows: 1

   * - Montezuma's Revenge
     - collection
     - raw env
     - collection / raw (per iteration)
   * - before the grey frames on numpy (``f52b7a8``)
     - 375
     - 1,330
     - 0.28 (0.25-0.33)
   * - grey frames on numpy
     - 345
     - 1,161
     - 0.30 (0.29-0.33)
   * - grey frames on numpy, ``--workers 2``
     - 527
     - 1,729
     - 0.31 (0.28-0.35)

Grey frames now come from numpy (the same values; 0.16 against 0.87 ms for the nine
frames of a step, timed beside a training run), a gain within the noise of these runs. Two collector workers on
the two cores collect 1.5 times the one-process rate of the run before, but their ratio to
the raw env (stepped in the driver while the workers wait) stays at 0.31. Still **not
met on Montezuma's Revenge**: on this CPU the policy's forward pass alone (three
convolutions, about 20 MFLOP per frame stack) costs about 1.3 times ALE's step
(``cProfile`` of the collector: 10.2 s in the policy against 7.9 s in ALE's steps), which
bounds one process below 0.45 of the raw rate however lean the rest; 0.6 needs the forward
pass on other cores than the simulators, and two workers on this machine's two virtual
CPUs did not give it.

Against pure compute
--------------------

``benchmarks/learning_ceiling.py`` puts the loop beside what the simulator and the
networks alone allow, in one process: the raw env with random actions, the collection
policy's forward alone at the collection batch (envs and SIL actors), and bare forward +
backward + Adam on the update's own minibatches (a policy-gradient term and a squared
value error, nothing else). The collection ceiling is ``1 / (1 / raw + 1 / forward)`` env
steps a second. Measured beside other work on the 2-core machine, 16 envs, 2 SIL actors,
4 minibatches, 4 epochs, one torch thread::

    python benchmarks/learning_ceiling.py --demos runs/fetch0-demos10 --num-envs 16 --sil-envs 2 --minibatches 4 --iterations 2
    python benchmarks/learning_ceiling.py --demos runs/pm0-demos --num-envs 16 --sil-envs 2 --minibatches 4 --iterations 2

.. list-table::
   :header-rows: 1

   * - task
     - raw env
     - forward alone
     - collection ceiling
     - collection
     - pure update
     - optimisation
   * - FetchPickAndPlace (beside ``make demo``)
     - 1,005 steps/s
     - 12,062 steps/s
     - 928
     - 639 (**0.69**)
     - 1,327 frames/s
     - 1,044 (**0.79**)
   * - PointMaze_Large (beside two runs)
     - 7,081
     - 6,426
     - 3,369
     - 1,758 (**0.52**)
     - 570
     - 537 (**0.94**)

Both are under the 0.85 (collection) and 0.9 (optimisation, Fetch) targets of issue 35.

Where the rest goes, measured on 2026-12-22 (one run each, beside a helper's benchmark on
the other core), with the simulator now also timed inside the collection
(``SimulatorClock``: every gymnasium ``step`` of the batched env) and the starts restored
from memory (``StartSnapshots``)::

    python benchmarks/learning_ceiling.py --demos runs/fetch0-demos10 --num-envs 16 --sil-envs 2 --minibatches 4 --iterations 2
    python benchmarks/learning_ceiling.py --demos runs/mr-key --iterations 2

.. list-table::
   :header-rows: 1

   * - task
     - raw env
     - simulator in collection
     - simulator steps a frame
     - ceiling (raw / in situ)
     - collection
     - pure update
     - optimisation
   * - FetchPickAndPlace, 16 + 2 envs
     - 802 steps/s
     - 733 steps/s
     - 1.059
     - 746 / 650
     - 560 (**0.75** / **0.86**)
     - 1,126 frames/s
     - 946 (**0.84**)
   * - Montezuma's Revenge (first key, 83 steps), 8 + 1 envs, the paper's network
     - 1,981
     - 1,916
     - 1.058
     - 346 / 340
     - 277 (**0.80** / **0.81**)
     - 35.0
     - 37.9 (**1.08**)

Two things the raw env's figure does not see. The simulator steps about 6% more often than
frames are collected: a curriculum start is restored from the stored snapshot before it
and the demonstration's actions are replayed from there (``snapshot_every`` 10 on Fetch,
100 on Atari); ``StartSnapshots`` keeps the state of every start restored once, which cut
the extra steps on Fetch from 6.7-8.5% to 2.7-4.5% of a batch (one trainer, four batches
with the memory and four without it, alternated: 2,368-2,413 against 2,458-2,491
simulator steps for 2,304 frames, 587 against 560 frames/s), and the outputs stay
equal to the transform stack's (``tests/robustify/test_batched_env.py`` asserts restores
from memory happened). And on Fetch a step costs more in the curriculum's states (the block
in the gripper, contacts) than under random actions from the reset state: 733 against 802
steps/s here. Against the in-situ ceiling, Fetch collection is at 0.86; by the issue's
definition (random actions from reset) at 0.75. What remains in the profile of one Fetch
batch (cProfile, 2,304 frames): the transforms and ``TensorDict`` traffic of 128 batched
steps (about 0.2 ms a frame), the policy beyond its bare forward, and the restores. On
Montezuma's Revenge the network dominates (the forward alone allows 419 steps/s against
1,981 for the emulator), and the library's update is as fast as the bare one (it runs the
PPO and SIL terms on the rows they need; the bare pass runs every row through both
networks). Fetch's optimisation is at 0.84 of the bare update: the loss runs the actor and
the critic twice a minibatch (the PPO rows and the SIL rows apart), four GRU passes where
the bare update makes two.

One pass over the PPO and SIL rows (2026-12-22, commit dfbd9e6):
:class:`~torchrl_goexplore.objectives.PPOSILLoss` now runs the actor and the critic once
over all rows of a minibatch (``PPOSILLoss.network_outputs``) and both terms read those
outputs; a test (``tests/objectives/test_ppo_sil.py``) checks that the terms and the
gradients equal those of the separate passes (to 1e-6) and that each GRU runs once. A
GRU's cost on this CPU grows with the number of calls more than with their rows (GRU 128
over 128 steps, forward + backward: rows 4 + 2 apart 61.8 ms, 6 together 40.2 ms). Same
batch, same weights, the two losses alternated on five Fetch batches (16 + 2 envs, 4
minibatches; the exploration run beside it paused): **1,193 against 990 frames/s (1.21x)**.
On Montezuma's Revenge (8 + 1 envs, one minibatch: one pass either way for the training
rows, and the SIL row now computed to the full rollout length) 35 against 38 frames/s over
three batches, within the noise.

Fetch robustification with the defaults after the one-pass loss (issue 35's "unchanged"
target), 2026-12-24, the demonstrations made again with the commands of the preset
section above (first success at 4,775 steps; the same ten lengths 54, 96, 115, 191, 78,
96, 67, 56, 65, 65), on one core beside a 50M exploration run::

    goexplore robustify --demos runs/fetch0-demos10 --frames 1000000 --seed 0 --out runs/fetch-s0
    goexplore evaluate --checkpoint runs/fetch-s0 --episodes 100 --out runs/fetch-s0-eval

**0.92 (95% CI 0.86-0.96)** from the true start over 100 episodes, sampling its actions
(the split loss, same seed and demonstrations: 0.88, 0.81-0.94); start points at the end
0, 0, 0, 100, 0, 0, 0, 0, 0, 0; 1,002,240 steps in 2,611 s (collection 563 frames/s,
optimisation 1,206, both shared with the exploration run).

.. image:: images/fetch_onepass_s0_evaluation.png
   :width: 70%

The ceiling benchmarks now measure the bare update on each measured batch right after the
library's optimisation of it (weights and Adam state put back), and report the median of
the per-batch ratios; measured before on separate batches, minutes apart, the ratio moved
by 0.2 between runs on this machine. The same commands, 2026-12-22, the 50M exploration
run of issue 34 paused (``kill -STOP``) during each measurement, nothing else running::

    python benchmarks/learning_ceiling.py --demos runs/fetch0-demos10 --num-envs 16 --sil-envs 2 --minibatches 4 --iterations 3
    python benchmarks/learning_ceiling.py --demos runs/mr-key --iterations 2
    python benchmarks/policy_explore_ceiling.py --env ALE/MontezumaRevenge-v5 --cells montezuma --fill 1 --iterations 2
    python benchmarks/policy_explore_ceiling.py --env PointMaze_Medium-v3 --cells maze

.. list-table::
   :header-rows: 1

   * - system, task
     - raw env
     - forward alone
     - ceiling (raw / in situ)
     - collection
     - pure update
     - optimisation (per batch)
   * - robustification, FetchPickAndPlace, 16 + 2 envs
     - 705 steps/s
     - 5,433
     - 624 / 592
     - 537 (**0.86** / **0.91**)
     - 1,044 frames/s
     - 1,081 (**1.04**: 1.00, 1.04, 1.10)
   * - robustification, Montezuma's Revenge, 8 + 1 envs, the paper's network
     - 2,128
     - 384
     - 325 / 310
     - 270 (**0.83** / **0.87**)
     - 29.6
     - 36.6 (**1.24**: 1.24, 1.23)
   * - policy-based, Montezuma's Revenge, 8 + 1 envs
     - 1,210
     - 443
     - 324
     - 283 (**0.87**)
     - 36.4 steps/s
     - 39.5 (**1.09**: 1.08, 1.09)
   * - policy-based, PointMaze_Medium, 8 + 1 envs
     - 15,876
     - 5,865
     - 4,283
     - 1,587 (**0.37**)
     - 1,875
     - 1,868 (**0.97**: 1.04, 0.95, 0.97)

Optimisation is at or above 0.9 of the bare update everywhere; above 1 where the bare
update does more than the library's (it clones each minibatch, and on Montezuma's Revenge
copies the 9 x 128 frame stacks every epoch). Collection meets 0.85 for policy-based
Go-Explore on Montezuma's Revenge, and for robustification measured against the simulator's
cost inside the collection (0.87, 0.91); against the raw env with random actions from the
reset state, the issue's definition, Fetch is at 0.86 in this run but was at 0.70 and 0.59
in two runs of the same day (its raw env measured 880 and 963 steps/s there, 705 here:
this figure moves most), and Montezuma's Revenge at 0.83. Policy-based Go-Explore on the
point maze is far below (0.37): its simulator steps nine envs in 0.6 ms, and the goal
transforms and TorchRL's per-step ``TensorDict`` work of its transform stack take about
3.5 ms a batched step (cProfile of one batch: 1.29 s for 128 batched steps, of which 0.16 s
in the simulator and 0.35 s in the policy); closing it needs the numpy fast path that
exploration has (``explore/steps.py``) for the goal-conditioned env.

The ceiling beside each batch, 2026-12-24
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~

On 2026-12-24's machine (a 2-core AMD EPYC with AVX-512 and bf16, where the policy's
convolutions run in bf16 and the forward pass is twice 12-22's) the speed of the same work
moved by up to 30% from one batch to the next, with the exploration run paused
(``kill -STOP``) and nothing else running: the raw env and the collection, measured minutes
apart, no longer compare. ``learning_ceiling.py`` now also collects ``--collect-batches``
batches one after the other, each right after the ceiling is measured again (1,000 raw env
steps and as many forward env steps), and reports the median of the per-batch fractions
(``collection_fraction_beside``). Two changes to the loop were measured that way, each
before and after in one pause of the exploration run:

* the in-process collector now yields its own buffer (TorchRL's ``return_same_td``) and
  :meth:`~torchrl_goexplore.robustify.Robustifier.iteration` takes it as it is, where
  TorchRL's collector copies every batch by default (0.095 s of a 2.5 s Montezuma batch in
  ``cProfile``); ``collect()`` still returns a copy the caller may keep
  (``tests/robustify/test_trainer.py``);
* :meth:`~torchrl_goexplore.learning.trainer.LearningLoop.train_and_close` (the command
  line's loop) runs with the setup's ~400k objects frozen out of the garbage collector
  (:func:`~torchrl_goexplore.learning.trainer.frozen_heap`): on Fetch a full collection
  walked them for 0.28-0.34 s once every 3-6 batches. Timed with ``gc.callbacks`` over six
  Fetch iterations each (16 + 2 envs): 0.374 s in the collector (84 collections, one full)
  without, 0.031 s (82, none full) with.

::

    python benchmarks/learning_ceiling.py --demos runs/mr-key --iterations 1 --collect-batches 10
    python benchmarks/learning_ceiling.py --demos runs/fetch0-demos10 --num-envs 16 --sil-envs 2 --minibatches 4 --iterations 1 --collect-batches 12

.. list-table::
   :header-rows: 1

   * - task
     - raw env
     - simulator in collection
     - forward alone
     - collection / ceiling beside (median; range)
     - in situ
   * - Montezuma's Revenge, 8 + 1 envs, before
     - 3,478 steps/s
     - 3,016
     - 763
     - **0.800** (0.780-0.833)
     - 0.758
   * - Montezuma's Revenge, after (buffer kept)
     - 3,558
     - 3,057
     - 839
     - **0.836** (0.755-0.844)
     - 0.721
   * - FetchPickAndPlace, 16 + 2 envs, before
     - 1,436
     - 969
     - 22,344
     - **0.606** (0.521-0.789)
     - 0.826
   * - FetchPickAndPlace, after (buffer kept, heap frozen)
     - 1,288
     - 669
     - 19,810
     - **0.613** (0.453-0.723)
     - 0.822

(The in-situ column divides the collection of the one trained batch after the ten by the
simulator's cost in it; with one batch it moves with the machine as the table shows.)
Montezuma's Revenge gains the 0.036 the copy cost and is at 0.84, under the 0.85 of
issue 35; Fetch's change is inside the noise. On Fetch the raw-env ceiling cannot be met
by any loop: MuJoCo steps the curriculum's states (the block in the gripper, contacts)
at 669-969 steps/s against 1,288-1,436 for random actions from the reset state, so with no
overhead at all collection would reach 1 / (1.026 / 969 + 1 / 22,344) = 906 steps/s, 0.67
of the raw ceiling of 1,349. Against the simulator's cost in the states it visits, Fetch
collection is at 0.82-0.83; the rest (0.23 ms a frame) is TorchRL's per-step tensordict
work of 128 batched steps, the batched env's per-env Python (action perturbation,
curriculum bookkeeping: about 0.6 ms a batched step) and the restores of the curriculum's
starts.

A curriculum start on Montezuma's Revenge no longer resets the emulator before restoring
the demonstration's state: ALE's reset runs about 17 emulator steps (5 ms), and the
restored state holds the episode's frame counters, so where the gymnasium env is a bare
``AtariEnv`` without sticky actions (:meth:`SnapshotBackend.restore_starts_episode
<torchrl_goexplore.envs.snapshot.SnapshotBackend.restore_starts_episode>`) the batched env
restores alone; each env's first reset, seeded resets and starts from the true start still
reset. The episodes are the same (``tests/robustify/test_batched_env.py`` compares every
step with the transform stack, which resets first, and counts the resets). The profile of
2026-12-24 put those resets at 1.7% of a batch. Measured 2026-12-25 (the exploration run
paused, two rounds alternating the code before and after, ``learning_ceiling.py --demos
runs/mr-key --iterations 1 --collect-batches 10`` as above): ``collection_fraction_beside``
0.849 and 0.803 before, 0.826 and 0.835 after; the 20 per-batch fractions of each side
have medians 0.829 and 0.835, ranges 0.71-0.98 and 0.70-1.06, and the raw env moved from
3,072 to 2,044 steps/s between the rounds. The change is under the machine's noise that
day; Montezuma's Revenge stays at about 0.83-0.84 of the ceiling.

Where the rest of a Montezuma's Revenge batch goes after these changes (``python
benchmarks/learning_ceiling.py --demos runs/mr-key --iterations 1 --profile``, the
collection profiled as the training loop runs it, with the collector's own buffer;
2026-12-25, beside a two-worker exploration run): 2.71 s for a batch of 9 x 128 steps, of
which the policy's convolutions 0.63 s, its linear layers 0.39 s and its GRU 0.33 s (50%),
ALE 0.43 s (16%), and two layout changes of the frames 0.13 s (5%): ``DownsampleFrames``
writes channel-first frames because TorchRL's ``CatFrames`` stacks into a channel-first
buffer whatever it is given, and the policy turns the stack back to channels-last for
oneDNN's convolutions (0.34 ms a step of 9 envs in isolation; the bf16 convolutions on a
channel-first input cost the same 3.4 ms with the change folded in, the float32 ones 10.4
against 6.1 ms). Keeping the frames channels-last from the emulator to the network would
need a frame stack of our own in place of ``CatFrames``; at 2-5% of a batch, inside the
day's noise, it is not done.

Policy-based Go-Explore on Fetch, 2026-12-25
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~

Policy-based Go-Explore now runs on FetchPickAndPlace (:doc:`policy_explore`), so its
collection and optimisation have a ceiling there too. ``policy_explore_ceiling.py`` now
also times the gymnasium steps inside the measured collection (the simulator in the states
the run visits, ``*_in_situ``), joins the SIL actors' rows to the others as the update does
(they are packed to their own lengths on Fetch) and leaves out batches in which every step
explored (nothing to optimise). Three runs of the same command, beside two policy-based
PointMaze_Large runs on the two cores (so every rate is about half the machine's)::

    python benchmarks/policy_explore_ceiling.py --env FetchPickAndPlace-v4 --cells fetch --fill 6 --iterations 4

.. list-table::
   :header-rows: 1

   * - run
     - raw env
     - simulator in collection
     - forward alone
     - collection
     - fraction (raw / in situ)
     - optimisation / pure update
   * - 1 (torch cells)
     - 727 steps/s
     - 505
     - 3,335
     - 306
     - 0.51 / **0.70**
     - **0.94** (0.75-1.05)
   * - 2 (numpy cells)
     - 587
     - 600
     - 7,656
     - 381
     - 0.70 / **0.68**
     - **0.89** (0.74-0.99)
   * - 3 (numpy cells)
     - 816
     - 606
     - 3,567
     - 385
     - 0.58 / **0.74**
     - **0.97** (0.80-1.19)

Optimisation meets 0.9 of the bare update in two of the three runs (0.89 in the third);
collection does not meet 0.85: 0.68-0.74 of the ceiling that the simulator in the visited
states and the network set. The simulator steps the arm with the object knocked about at
505-606 steps/s against 587-816 for random actions from the reset state. A profile of one
collection (``cProfile``, 9 x 128 steps) puts the simulator at 51% of the batch
(``mj_step`` 32%), the policy at 14%, and the rest in the goal transforms (7%) and TorchRL's
per-step ``TensorDict`` work of the transform stack and the collector, spread over many
small calls; the Fetch cells, computed by 15 torch calls on a few numbers at every step, now
run on numpy (0.19 to 0.06 ms a batched step in isolation, the same keys:
``tests/tasks/test_domain_numpy.py``; Fetch exploration seed 0 still first succeeds at
4,775 steps), inside the runs' noise here. Three inverse transforms of the goal env (sticky actions,
random exploration, the SIL actors' replay) made a shallow copy of the step's tensordict
before writing the action, on top of the one TorchRL's ``Transform.inv`` makes for the
whole chain; without theirs, the chain's inverse takes 120-150 instead of 230-260
microseconds a batched step (nine envs, 30 entries, measured alone in one process:
``Compose.inv`` on the reset's tensordict, 2,000 calls, five rounds each), about 2% of a
PointMaze batch. What is left is the one the point maze shows (0.37 above): the numpy
fast path for the goal env that exploration has.

Side by side with TorchRL's own PPO
-----------------------------------

``benchmarks/torchrl_ppo_side_by_side.py`` runs TorchRL's sota-implementations PPO script
(``ppo_atari.py`` / ``ppo_mujoco.py`` from pytorch/rl at 0.14, a copy outside the package,
hydra-core beside it) and then ``goexplore robustify`` at the same settings, each as its
own command on the same machine in one run, and compares their per-batch collection and
optimisation rates (medians over the batches after the first; agent steps a second). TorchRL's
``Resize`` needs torchvision, whose PyPI wheel for torch 2.13 does not load on this CPU
machine; ``--torchvision-stub`` gives the script a ``resize`` calling
``torch.nn.functional.interpolate`` as torchvision does for tensors. 2026-12-22, the
exploration run paused::

    python benchmarks/torchrl_ppo_side_by_side.py --torchrl-ppo /tmp/trl_ppo --demos runs/mr-key --batches 6 --torchvision-stub
    python benchmarks/torchrl_ppo_side_by_side.py --torchrl-ppo /tmp/trl_ppo --demos runs/fetch0-demos10 --batches 6

(``/tmp/trl_ppo``: ``sota-implementations/ppo`` of pytorch/rl; hydra-core installed with
``pip install --target /tmp/trl_deps hydra-core omegaconf`` and given with
``--python-path /tmp/trl_deps``. The Fetch demonstrations of 2026-12-24 are those of the
preset section; the Montezuma demonstration ``runs/mr-key`` of that day is a 94-step
trajectory to the first key from ``goexplore explore --env ALE/MontezumaRevenge-v5 --cells
montezuma --frames 400000 --seed 2 --out runs/mr1`` and ``goexplore demos --archive
runs/mr1 --until-score 100 --snapshot-every 10 --out runs/mr-key``.)

.. list-table::
   :header-rows: 1

   * - settings
     - TorchRL collection
     - ours
     - TorchRL optimisation
     - ours
   * - Montezuma's Revenge: 8 envs, 1,024 steps a batch (4,096 frames), 3 epochs, 4
       minibatches; conv 32/64/64 + FC 512 both (TorchRL's Nature CNN on 84x84 grey
       frames; ours on 105x80 grey frames with a GRU 512 after the FC layer, no SIL)
     - 261 steps/s
     - **517 (1.98x)**
     - 84.7 steps/s
     - **156 (1.85x)**
   * - FetchPickAndPlace: 1 env (TorchRL's gymnasium backend runs one), 2,048 steps a
       batch, 10 epochs, one minibatch of the whole batch (ours are whole env rows);
       TorchRL's MLP 64 x 64 against our paper's GRU towers 256/128, ``--plain-ppo``
     - 256
     - 195 (0.76x)
     - 10,455
     - 452 (0.04x)

On Atari this library's loop is faster on both sides: TorchRL's collector steps 8
``ParallelEnv`` processes on two cores and its training recomputes GAE with the value
network once per epoch (three passes over the batch), where the robustification loop steps
its envs in one process and computes GAE once from the values recorded during collection.
On Fetch at one env the comparison is not of like networks: a GRU over one 2,048-step row
runs step after step, where TorchRL's MLP takes the 2,048 rows at once, so the 0.04x is
the recurrent network's (the paper's Fetch policy is recurrent); and at one env both
collectors are bound by per-step overhead (TorchRL 3.9 ms a step, ours 5.1 ms, for a
1.1 ms simulator step). At the library's default of 16 envs the same Fetch robustification
collects 537 steps/s (table above), 2.1x TorchRL's one-env script.

**Like networks, 2026-12-24** (another machine than 2026-12-22's: an AMD EPYC with
AVX-512 and bfloat16; nothing else running). Fetch now runs with TorchRL's MuJoCo network
(``--network mlp --hidden 64``: two tanh layers of 64 units, a state-independent scale, no
recurrent state), and both sides compute GAE with TorchRL's vectorized recursion
(``--vectorized-gae``; the scripts pass ``vectorized=True``, and the step-by-step loop that
TorchRL's GAE otherwise runs costs 14.7 ms on one row of 2,048 steps, more than a quarter
of Fetch's optimisation of a batch). On Atari this library's side runs float32
convolutions (``--conv-dtype float32``), as TorchRL's do; its preset would pick bfloat16 on
this CPU. Three runs of each command, one after the other (ratios: ours / TorchRL's):

.. list-table::
   :header-rows: 1

   * - settings
     - TorchRL collection
     - ours
     - TorchRL optimisation
     - ours
   * - FetchPickAndPlace, 1 env, 2,048 steps a batch, 10 epochs, one minibatch, MLP 64 x 64
       both
     - 360, 456, 413 steps/s
     - 486, 476, 446 (**1.35x, 1.05x, 1.08x**)
     - 16,401, 15,276, 14,847
     - 22,476, 19,998, 18,023 (**1.37x, 1.31x, 1.21x**)
   * - Montezuma's Revenge, the settings of the table above, float32 both (two runs)
     - 274, 269
     - 642, 702 (**2.34x, 2.61x**)
     - 120, 112
     - 236, 261 (**1.96x, 2.33x**)

Before the vectorized GAE was an option (the same day, the same Fetch command otherwise),
this library's optimisation was at 0.94x, 0.89x and 0.80x of TorchRL's: both ran the same
network and ``ClipPPOLoss``, and the difference was GAE's recursion. With bfloat16
convolutions (the preset on this CPU) the Atari ratios were 2.58x / 3.74x (collection) and
2.44x / 2.97x (optimisation).

