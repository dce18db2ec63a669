Measured on 2026-12-16 (``python benchmarks/driver_scale.py --iterations 3``, 2-core
machine, beside a test-suite run, so the times are upper bounds), seconds per iteration:

.. list-table::
   :header-rows: 1
   :widths: 10 12 12 10 10 10 10 10 16

   * - workers
     - archive cells
     - cells an iteration
     - plan
     - send
     - receive
     - absorb
     - driver
     - driver frames/s
   * - 8
     - 10,035
     - 100
     - 0.002
     - 0.000
     - 0.001
     - 0.008
     - 0.011
     - 3,570,828
   * - 64
     - 10,036
     - 100
     - 0.003
     - 0.001
     - 0.003
     - 0.006
     - 0.013
     - 3,063,569
   * - 64
     - 10,293
     - 1,024
     - 0.003
     - 0.005
     - 0.004
     - 0.029
     - 0.040
     - 10,182,144
   * - 256
     - 11,263
     - 4,096
     - 0.005
     - 0.059
     - 0.012
     - 0.076
     - 0.151
     - 10,822,928
   * - 8
     - 100,035
     - 100
     - 0.018
     - 0.000
     - 0.000
     - 0.019
     - 0.037
     - 1,072,939
   * - 64
     - 100,033
     - 100
     - 0.018
     - 0.001
     - 0.006
     - 0.017
     - 0.042
     - 955,849
   * - 64
     - 100,304
     - 1,024
     - 0.022
     - 0.007
     - 0.012
     - 0.093
     - 0.133
     - 3,076,697
   * - 256
     - 101,204
     - 4,096
     - 0.033
     - 0.095
     - 0.037
     - 0.230
     - 0.395
     - 4,151,993

On a 100,000-cell archive the driver absorbs 3.1 million frames/s of worker results with
64 workers of 16 cells each and 4.2 million with 256: more than the 1 million frames/s of
about 90 workers at 11,000 frames/s, the target. With the default 100 cells an iteration it
is about 1 million (1.07 million with 8 workers, 0.96 million with 64): selection over the
whole archive (``plan``, 18 ms at 100,000 cells) is paid once an iteration, so at scale give
each worker 16 or more cells. Iterations are synchronous: the workers wait while the driver
absorbs, so with 96 workers of 16 cells (1,536 cells, about 0.2 s of driver time against
about 0.6 s of exploration an iteration) roughly three quarters of the workers' time
explores. Overlapping the driver's work with the next iteration's exploration would recover
the rest; it is not built.
