"""resadapt: online learning of unknown dynamics for model-based legged-robot controllers.

Implements Sun et al., "Online Learning of Unknown Dynamics for Model-Based Controllers in
Legged Locomotion" (RA-L 2021): a time-varying, locally linear residual of a controller's
control-affine output dynamics, fitted online by sliding-window ridge regression.
"""

__version__ = "0.1.0"
