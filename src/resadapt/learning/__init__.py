"""The paper's core: online learners of the residual dynamics (numpy + numba only).

- :class:`SlidingWindowRidge`: exact ridge regression over the last k samples (the paper's).
- :class:`RecursiveLeastSquares`: RLS with exponential forgetting, for comparison.
- :class:`BatchedSlidingWindowRidge`: N independent window learners, for sweeps.
- :class:`ResidualModel`: nominal control-affine terms in, corrected terms out.
- :class:`FiniteDifferenceAccel`: output accelerations from measured velocities.
"""

from resadapt.learning.accel import FiniteDifferenceAccel
from resadapt.learning.residual import ResidualModel, make_learner
from resadapt.learning.settings import LearnerConfig
from resadapt.learning.window import SlidingWindowRidge

__all__ = [
    "FiniteDifferenceAccel",
    "LearnerConfig",
    "ResidualModel",
    "SlidingWindowRidge",
    "make_learner",
]

try:  # written alongside; optional until they land
    from resadapt.learning.batched import BatchedSlidingWindowRidge  # noqa: F401

    __all__.append("BatchedSlidingWindowRidge")
except ImportError:  # pragma: no cover
    pass
try:
    from resadapt.learning.rls import RecursiveLeastSquares  # noqa: F401

    __all__.append("RecursiveLeastSquares")
except ImportError:  # pragma: no cover
    pass
