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
 P_SIZE) = range(16)
CHECK_NONE, CHECK_SYMMETRIC, CHECK_HURWITZ = 0, 1, 2
EV_FRESH, EV_USABLE, EV_HAVE_YDD, EV_HELD = 1, 2, 4, 8
# the event code of update(ydd, ..., fresh, usable) after hold() or not,
# indexed [fresh][usable][have ydd][held since the last step]
_EVENTS = [[[[float(f * EV_FRESH + u * EV_USABLE + y * EV_HAVE_YDD + h * EV_HELD)
              for h in (0, 1)] for y in (0, 1)] for u in (0, 1)] for f in (0, 1)]


def workspace_layout(m: int, d: int, r: int) -> dict:
    """Offsets of the blocks of a ResidualStep's float workspace (m inputs, d rows, r learned):
    settings head, input scale, held input, two (a_bar, b_bar) sample slots, the corrected
    (a, b), the last covariate and label; ``size`` is the total length."""
    o = P_SIZE
    lay = {}
    for name, size in (("scale", m), ("u_held", m), ("slot0_a", d * m), ("slot0_b", d),
                       ("slot1_a", d * m), ("slot1_b", d), ("a", d * m), ("b", d),
                       ("covariate", m), ("label", r)):
        lay[name] = o
        o += size
    lay["slot_a"] = (lay["slot0_a"], lay["slot1_a"])
    lay["slot_b"] = (lay["slot0_b"], lay["slot1_b"])
    lay["size"] = o
    return lay
