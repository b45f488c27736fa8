"""``resadapt bench``: the performance figures, as ratios measured in one run.

Sections of the report (``--json``: the last line of standard output is one JSON object;
``benchmarks/README.md`` explains every figure):

- ``machine`` (:mod:`.machine`): CPU, cores, numba threads, load average before and after,
  library versions, main-memory copy bandwidth.
- ``learner`` (:mod:`.learner`): per-step update+solve of the sliding-window ridge vs a
  from-scratch numpy refit of the same window, k = 100 and k = 1000 (d = m = 6), the biped's
  d = m = 4 learner, the batched learner over N = 1000 robots and the memory traffic bound
  it runs against.
- one section per robot with a bench scenario (:mod:`.control_step`): control step median and
  p99 [us], realtime factor, and the phase breakdown of the step.
- ``qp`` (:mod:`.qp`): every QP solver we can call on the same few hundred QPs recorded from
  each robot's closed loop, and the in-loop solver call.
- ``targets`` (:mod:`.targets`): each target with its measured value and whether it is met.

The soak (:func:`soak_learner`, ``benchmarks/soak.py``) is not part of the report.
"""

from resadapt.experiments.bench.control_step import bench_robot, benched_robots
from resadapt.experiments.bench.learner import bench_learner, soak_learner
from resadapt.experiments.bench.machine import machine
from resadapt.experiments.bench.qp import bench_qp, bench_qp_family, record_qps, solvers
from resadapt.experiments.bench.run import bench_command, run_bench

__all__ = ["bench_command", "bench_learner", "bench_qp", "bench_qp_family", "bench_robot",
           "benched_robots", "machine", "record_qps", "run_bench", "soak_learner", "solvers"]
