"""The flat workspace of :class:`resadapt.learning.step.ResidualStep`, shared by the step and its
compiled kernels (no numba here), as ``_layout`` is for the learners.
"""

from __future__ import annotations

# The head of the step's workspace: settings, flags and counters, read and written by the
# kernels (floats: one array crosses into compiled code, not a dozen Python scalars).
(P_ROWS,  # learned rows r (the first r of the model's d)
 P_ALPHA,  # sample low-pass gain per sample (1: none)
 P_HAVE_FILTER,  # 1 once the low-pass holds a sample (0: the next sample restarts it)
 P_RATIO,  # the built-in gain check's min ratio
 P_CHECK,  # which built-in gain check (CHECK_*)
 P_PARITY,  # which of the two sample slots holds the held sample
 P_HAVE_HELD,  # 1 once a sample is held
 P_PREV_FRESH,  # the last step's reading was fresh
 P_EVENT,  # this update's inputs: EV_FRESH | EV_USABLE | EV_HAVE_YDD
 P_LEARNED, P_REFUSED, P_SKIPPED, P_FALLBACKS,  # the counters
 P_LEARNED_NOW, P_FALLBACK_NOW,  # this step's outcome
 # -- trust: settings (see ResidualStep) ---------------------------------------------------
 P_GATE_K,  # innovation test: refuse a sample beyond this many robust sigmas (0: off)
 P_GATE_HOLD,  # ... at most this many samples in a row (a lasting change is learned)
 P_SCALE_ALPHA,  # gain of the robust innovation scale's running mean per sample
 P_SCALE_WARMUP,  # samples averaged into the scale before the test acts
 P_FLOOR,  # excitation floor tau^2 per sample [covariate units^2] (0: off)
 P_WARM,  # warm start: own fit from this many window samples (0: off)
 P_OWN_FIT,  # 1: the step fits its own model on the window (floor or warm start on)
 P_WINDOW_STATS,  # 1: the learner is a sliding window whose scatter the step can read
 # -- trust: state and this step's diagnostics ---------------------------------------------
 P_SCALE_N,  # samples in the innovation scale so far
 P_GATE_RUN,  # samples refused in a row by the innovation test
 P_HAVE_EIG,  # 1 once the eigenvectors hold a decomposition to start from
 P_MODEL_READY,  # 1 while the model in use is a fit (not the zero residual of warm-up)
 P_SHRUNK_NOW,  # the model in use had an unexcited direction floored
 P_GATED_NOW,  # this step's sample was kept out of the window by the innovation test
 P_EXCITATION,  # sigma_min of the window's centred covariates (NaN: no fit in use)
 P_INNOVATION,  # |label - prediction| of this step's sample (NaN: no sample)
 P_GATED, P_SHRUNK,  # counters: samples refused by the test, steps with a floored direction
 P_GATE_NOMINAL,  # 1: while the test refuses samples, the correction is refused too
 P_EIG_BEHIND,  # learned samples since the eigendecomposition was last brought up to date
 P_SIZE) = range(36)
CHECK_NONE, CHECK_SYMMETRIC, CHECK_HURWITZ = 0, 1, 2
# a window scatter C with 1 / trace(C^-1) (a lower bound of its least eigenvalue) above this
# times trace(C) is positive definite far beyond an eigenvalue solver's round-off (~m eps
# trace(C)): its least eigenvalue is positive however it is computed, so a floor of 0 cannot
# act on it
DEFINITE_RTOL = 1e-10
EV_FRESH, EV_USABLE, EV_HAVE_YDD, EV_HELD = 1, 2, 4, 8
# the event code of update(ydd, ..., fresh, usable) after hold() or not,
# indexed [fresh][usable][have ydd][held since the last step]
_EVENTS = [[[[float(f * EV_FRESH + u * EV_USABLE + y * EV_HAVE_YDD + h * EV_HELD)
              for h in (0, 1)] for y in (0, 1)] for u in (0, 1)] for f in (0, 1)]
# The address table of a bound update (``_step_kernels.bound_update_kernel``): where the
# caller's ydd, a_bar, b_bar and the step's and learner's arrays are, and their lengths.
T_YDD, T_A_BAR, T_B_BAR, T_WS, T_F, T_S, T_WS_LEN, T_F_LEN, T_S_LEN, T_SIZE = range(10)
# gate state of a control step, as recorded (``ResidualStep.gate_state``)
GATE_USED, GATE_SHRUNK, GATE_REFUSED = 0, 1, 2



def workspace_layout(m: int, d: int, r: int) -> dict:
    """Offsets of the blocks of a ResidualStep's float workspace (m inputs, d rows, r learned):
    settings head, input scale, held input, two (a_bar, b_bar) sample slots, the corrected
    (a, b), the last covariate and label; then the trust blocks: the step's own fit (weight
    r x m, bias r), the window scatter's eigenvectors (m x m, rows) and eigenvalues, the floored
    scatter and the solver's work blocks, the innovation (r) and its robust scale (r), and the
    gain check's work; ``size`` is the total length."""
    o = P_SIZE
    lay = {}
    for name, size in (("scale", m), ("u_held", m), ("slot0_a", d * m), ("slot0_b", d),
                       ("slot1_a", d * m), ("slot1_b", d), ("a", d * m), ("b", d),
                       ("covariate", m), ("label", r),
                       ("w_own", r * m), ("b_own", r), ("eig_v", m * m), ("eig_l", m),
                       ("c_eff", m * m), ("g", m * m), ("z", m * r), ("dinv", m),
                       ("innov", r), ("iscale", r), ("check_work", 3 * max(d, m) ** 2)):
        lay[name] = o
        o += size
    lay["slot_a"] = (lay["slot0_a"], lay["slot1_a"])
    lay["slot_b"] = (lay["slot0_b"], lay["slot1_b"])
    lay["size"] = o
    return lay
