"""Online learning of a control-affine model's residual (the paper's core; numpy and numba).

    SlidingWindowRidge        exact ridge regression on the last k samples (the paper's learner)
    RecursiveLeastSquares     exponential-forgetting alternative under the same protocol
    BatchedSlidingWindowRidge N independent window learners with a leading robot axis
    ResidualStep              the per-step loop of any controller: learn the held sample,
                              correct a_bar, b_bar, check the corrected gain, hold the input
    SplitResidualStep         the d outputs in groups of rows, each its own ResidualStep (own
                              learner, units, trust), one gain check on the assembled model
    SymmetricGainCheck        gain check for symmetric positive definite nominal gains
    HurwitzGainCheck          gain check on the eigenvalues of a_bar^-1 a (any nominal gain)
    FiniteDifferenceAccel     acceleration from measured velocities
    MeasuredAccel             acceleration read from sensors, averaged over a short window
    make_learner              a learner from a LearnerConfig

Importing this package does not import numba; the compiled kernels load (from numba's disk
cache after the first time) when the first learner is built.
"""

from resadapt.learning.accel import FiniteDifferenceAccel, MeasuredAccel
from resadapt.learning.batched import BatchedSlidingWindowRidge
from resadapt.learning.factory import make_learner
from resadapt.learning.rls import RecursiveLeastSquares
from resadapt.learning.settings import LearnerConfig
from resadapt.learning.split import SplitResidualStep
from resadapt.learning.step import HurwitzGainCheck, ResidualStep, SymmetricGainCheck
from resadapt.learning.window import SlidingWindowRidge

__all__ = [
    "BatchedSlidingWindowRidge",
    "FiniteDifferenceAccel",
    "HurwitzGainCheck",
    "LearnerConfig",
    "MeasuredAccel",
    "RecursiveLeastSquares",
    "ResidualStep",
    "SlidingWindowRidge",
    "SplitResidualStep",
    "SymmetricGainCheck",
    "make_learner",
]
