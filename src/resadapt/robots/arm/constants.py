"""A 2-DoF planar arm in the vertical plane: the smallest end-to-end example."""

LINK_LENGTH_M = (0.5, 0.5)
LINK_MASS_KG = (2.0, 1.0)
JOINT_DAMPING_NMS = 0.05
PHYSICS_TIMESTEP_S = 0.001
CONTROL_PERIOD_S = 0.001
