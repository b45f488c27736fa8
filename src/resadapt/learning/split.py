"""One residual whose rows are learned in groups: :class:`SplitResidualStep`.

A :class:`~resadapt.learning.step.ResidualStep` fits all its learned rows in one learner, with
one input scale (the ridge per covariate column is the same in every row) and one window
length. Some rows need other settings than the rest: the A1's roll row must learn a roll gain a
third of the nominal one at 12 kg, which the ridge in the shared roll-moment unit does not let
the window learn, while a smaller unit in every row loosens the other rows' weights on the roll
moment too (docs/results/roll.md). Here the d outputs are partitioned into groups of rows, each
learned by its own ResidualStep (its own learner and window length, input scale and trust
options), and the model used is the assembled one, gain-checked once as a whole::

    split = SplitResidualStep([five_rows, roll_row], groups=[(0, 1, 2, 4, 5), (3,)],
                              gain_check=SymmetricGainCheck(0.0))
    a, b = split.update(ydd, a_bar, b_bar, fresh)      # every group learns, then the check
    split.hold(u)

Group g's step has ``n_outputs = d`` and ``learned_rows = len(groups[g])``; it sees the rows in
the order ``groups[g]`` first, then the other rows ascending (its unlearned rows keep the
nominal model and are not used). It is built without a gain check of its own. How a sample is
formed (input lag, label averaging, sample filter) is a property of the measurement and must be
the same in every group; the held input is then one.

When every group's step is a compiled sliding window (``ResidualStep.compiled_update``), a
control step is one compiled call (:mod:`resadapt.learning._split_kernels`): the rows permuted
into each group's order, each group's update, the assembly, the optional per-group floors, the
gain check and its fallback; otherwise the numpy twin below does the same with the groups'
own ``update``. Both give the same numbers.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

from resadapt.errors import ConfigError, ShapeError
from resadapt.learning._common import load_kernels
from resadapt.learning._step_layout import (
    CHECK_HURWITZ,
    CHECK_NONE,
    CHECK_SYMMETRIC,
    GATE_REFUSED,
    GATE_SHRUNK,
    GATE_USED,
)
from resadapt.learning.step import ResidualStep, kernel_ready

__all__ = ["SplitResidualStep", "row_orders"]


def _begin(step: ResidualStep, ydd, fresh: bool, usable: bool):
    """A group's ``begin_update`` on the split's checked ``ydd``: the group's own hook when a
    tool or test has replaced ``begin_update`` on that step (it sees every step, as it would
    on a step used alone), else the step's unchecked part (the split checked ydd once)."""
    hook = step.__dict__.get("begin_update")
    if hook is not None:
        return hook(ydd, fresh, usable)
    return step._begin(ydd, fresh, usable)


# The head of the split's float workspace (counters and this step's outcome; the kernels in
# _split_kernels read and write it). The counters are the split's, over all groups: a sample is
# learned when every group learned it, refused when some group refused it (a non-finite value
# in its rows, or its learner refused it), skipped when its difference spans a held reading
# (the same in every group), gated when some group's innovation test kept it out.
(Q_CHECK,  # which built-in gain check acts on the assembled model (CHECK_*)
 Q_RATIO,  # its min ratio
 Q_FALLBACK_NOW, Q_FALLBACKS,  # the assembled model failed the gain check: now, count
 Q_LEARNED, Q_REFUSED, Q_SKIPPED, Q_GATED, Q_SHRUNK,  # the counters (see above)
 Q_LEARNED_NOW,  # this step's sample was learned by every group
 Q_SIZE) = range(11)


def split_layout(m: int, d: int, n_groups: int) -> dict:
    """Offsets of the blocks of a split's float workspace: the head; per group its floor ratio,
    whether its floor acted now, how often, and its counters as last seen (learned, refused,
    skipped, gated, shrunk); the assembled (a, b); the fallback's difference a - a_bar and
    offset; the gain check's work; the rows in each group's order (ydd, a_bar, b_bar)."""
    g = n_groups
    o = Q_SIZE
    lay = {}
    for name, size in (("floor", g), ("floor_now", g), ("floor_count", g), ("seen", 5 * g),
                       ("a", d * m), ("b", d), ("diff", d * m), ("offset", d),
                       ("check_work", 3 * max(d, m) ** 2), ("ydd_g", g * d),
                       ("a_bar_g", g * d * m), ("b_bar_g", g * d)):
        lay[name] = o
        o += size
    lay["size"] = o
    return lay


class SplitResidualStep:
    """The d outputs in groups of rows, each learned by its own :class:`ResidualStep`; one gain
    check on the assembled (a, b) with the step's usual fallback.

    ``steps`` (one per group, distinct) and ``groups`` (row indices partitioning range(d): every
    row in exactly one group) as described in the module. ``gain_check(a_bar, a) -> bool``
    (e.g. :class:`~resadapt.learning.step.SymmetricGainCheck`; None: none) acts on the
    assembled model; when it fails the nominal gain is used with the corrected model's value at
    the held input as offset, ``a = a_bar, b += (a - a_bar) u_held``. ``floors`` (one ratio per
    group, 0 = off; the group's rows must index inputs too, a[i, i]): before the check, a group
    whose learned diagonal gain a[i, i] is below ``floor x a_bar[i, i]`` in one of its rows
    falls back alone the same way (its rows: nominal gain, offset at the held input). A gain
    cannot physically drop below the lowest inverse-inertia ratio the robot ever carries; below
    that, the window has mistaken a push or a stale reading for dynamics.

    The interface is the residual step's as the robots and the run read it: ``update``,
    ``learn`` / ``correct``, ``hold``, ``a_res``, ``b_res``, ``parameter_norms``,
    ``diagnostics`` (the first group's window excitation, the innovation over every group's
    rows, the gate state refused / shrunk when some group's is), the counters ``learned``,
    ``refused``, ``skipped``, ``rejected_samples``, ``gated``, ``shrunk``, ``fallbacks``
    (see the workspace head), ``fallback``, ``ready`` (every group's model is a fit).
    ``backend="numpy"`` forces the numpy twin. The arguments are checked as ResidualStep's
    (:meth:`ResidualStep.update <resadapt.learning.step.ResidualStep.update>`): array-likes
    converted, any other shape ShapeError before any group changes.
    """

    def __init__(self, steps: Sequence[ResidualStep], groups: Sequence[Sequence[int]],
                 gain_check=None, floors: Sequence[float] | None = None,
                 backend: str = "auto"):
        self.steps = tuple(steps)
        self.groups = tuple(tuple(int(i) for i in _rows(g)) for g in groups)
        self.gain_check = gain_check
        self.floors = None if floors is None else tuple(floors)
        self.backend = backend
        steps, groups = self.steps, self.groups
        if not steps or len(steps) != len(groups):
            raise ConfigError(f"SplitResidualStep needs one ResidualStep per group, got "
                              f"{len(steps)} steps for {len(groups)} groups")
        for k, step in enumerate(steps):
            if not isinstance(step, ResidualStep):
                raise ConfigError(f"steps[{k}] must be a ResidualStep, got {type(step).__name__}")
        if len({id(s) for s in steps}) != len(steps):
            raise ConfigError("every group needs its own ResidualStep (a step is used twice)")
        m, d = steps[0]._m, steps[0]._d
        self._m, self._d = m, d
        _check_partition(groups, d)
        for k, (step, rows) in enumerate(zip(steps, groups, strict=True)):
            if (step._m, step._d) != (m, d):
                raise ConfigError(f"steps[{k}] has n_inputs={step._m}, n_outputs={step._d}; "
                                  f"steps[0] has {m}, {d}: every group models the same inputs "
                                  "and outputs")
            if step._r != len(rows):
                raise ConfigError(f"steps[{k}] learns {step._r} rows, its group {rows} has "
                                  f"{len(rows)}: build it with learned_rows={len(rows)}")
            if step.gain_check is not None:
                raise ConfigError(f"steps[{k}] has a gain check of its own; the split checks "
                                  "the assembled model (build the groups' steps without one)")
            for attr in ("input_lag", "label_average", "filter_alpha"):
                if float(getattr(step, attr)) != float(getattr(steps[0], attr)):
                    raise ConfigError(
                        f"steps[{k}] has {attr}={getattr(step, attr)!r}, steps[0] "
                        f"{getattr(steps[0], attr)!r}: how a sample is formed is the same in "
                        "every group (one measurement, one held input)")
        floor = np.zeros(len(groups))
        if floors is not None:
            if len(self.floors) != len(groups):
                raise ConfigError(f"floors needs one ratio per group ({len(groups)}), got "
                                  f"{len(self.floors)}")
            for k, q in enumerate(self.floors):
                try:
                    q = float(q)
                except (TypeError, ValueError):
                    raise ConfigError(f"floors[{k}] must be a number >= 0, got {q!r}") from None
                if not (0.0 <= q < math.inf):
                    raise ConfigError(f"floors[{k}] must be a finite number >= 0 (0 = off), "
                                      f"got {q!r}")
                if q > 0.0 and max(groups[k]) >= m:
                    raise ConfigError(f"floors[{k}]: group {groups[k]} has a row without a "
                                      f"diagonal gain (n_inputs={m})")
                floor[k] = q
        self._perm = np.array(row_orders(groups, d), dtype=np.int64).reshape(len(groups), d)
        self._kernels = load_kernels(backend)

        lay = split_layout(m, d, len(groups))
        sw = self._sw = np.zeros(lay["size"])
        self._q = sw[:Q_SIZE]
        self._lay = lay

        def block(name, shape):
            o = lay[name]
            return sw[o:o + int(np.prod(shape))].reshape(shape)

        block("floor", (len(groups),))[:] = floor
        self._floor = floor
        self._floor_now = block("floor_now", (len(groups),))
        self._floor_count = block("floor_count", (len(groups),))
        self.a = block("a", (d, m))  # the assembled model this step (returned by update)
        self.b = block("b", (d,))
        self._ydd_g = block("ydd_g", (len(groups), d))
        self._a_bar_g = block("a_bar_g", (len(groups), d, m))
        self._b_bar_g = block("b_bar_g", (len(groups), d))
        kind = getattr(gain_check, "kind", None) if gain_check is not None else CHECK_NONE
        self._check_fused = False
        if kind in (CHECK_SYMMETRIC, CHECK_HURWITZ):
            self._q[Q_CHECK] = kind
            self._q[Q_RATIO] = gain_check.min_ratio
            # fused only where the check itself runs compiled: the same arithmetic either way
            self._check_fused = load_kernels(getattr(gain_check, "backend", "auto")) is not None
        elif kind == CHECK_NONE:
            self._check_fused = True
        self._bind()

    # -- the compiled path ---------------------------------------------------------------------
    def _bind(self) -> None:
        """The one-call kernel, when every group's update is one compiled call."""
        self._fused = None
        self._learners = tuple(step.learner for step in self.steps)
        self._bound = tuple(zip(self.steps, self._learners, strict=True))
        self._first, self._others = self.steps[0], self.steps[1:]
        if self._kernels is None or not self._check_fused:
            return
        handles = [step.compiled_update() for step in self.steps]
        if any(h is None for h in handles):
            return
        from resadapt.learning import _split_kernels as k

        m, d = self._m, self._d
        if not all(k.group_kernel(h[0], m, d, len(g))
                   for h, g in zip(handles, self.groups, strict=True)):
            return  # a kernel this module does not know how to compile in: the twin
        self._fused = k.split_kernel(m, d, tuple(map(len, self.groups)),
                                     tuple(self._perm.reshape(-1).tolist()))
        self._wss = tuple(h[1] for h in handles)
        self._fs = tuple(h[2] for h in handles)
        self._ss = tuple(h[3] for h in handles)

    def compiled_update(self):
        """``(kernel, wss, fs, ss, sw)`` when this split's :meth:`update` is one compiled call,
        else None: ``kernel(ydd, a_bar, b_bar, wss, fs, ss, sw)`` (float64 arrays; the groups'
        workspaces, window states f and s as tuples, the split's workspace; returns < 0 on a
        shape error) is that call, so that a robot's own compiled step can make it inside its
        kernel. Before it, each group's event is recorded as :meth:`update` records it (every
        group's ``begin_update``, or the event written into each ``wss[g][P_EVENT]`` by the
        caller's kernel); the model is then :attr:`a`, :attr:`b`. The kernel is
        ``_split_kernels.split_kernel(m, d, sizes, row_orders(groups, d))`` (a caller compares
        it by identity with its own module-global one). Valid until a group's learner is
        swapped (``set_learner``): ask again then."""
        if not self.compiled:
            return None
        return self._fused, self._wss, self._fs, self._ss, self._sw

    @property
    def compiled(self) -> bool:
        """A control step is one compiled call (else the numpy twin with the groups' own
        updates)."""
        if self._learners != tuple(step.learner for step in self.steps):
            self._bind()
        return self._fused is not None

    # -- a control step ------------------------------------------------------------------------
    def update(self, ydd, a_bar: np.ndarray, b_bar: np.ndarray, fresh: bool = True,
               usable: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Every group learns its rows of the held sample and corrects them; the assembled,
        floored and gain-checked (a, b) of this step (arrays owned by the split, valid until
        the next call). ``fresh``, ``usable`` and ``ydd`` None as in ResidualStep.update."""
        for step, learner in self._bound:  # a group's learner swapped in: its arrays are others
            if step.learner is not learner:
                self._bind()
                break
        first = self._first
        if not kernel_ready(ydd, a_bar, b_bar, first._shape_y, first._shape_a):
            ydd, a_bar, b_bar = first._checked("update", ydd, a_bar, b_bar)
        fused = self._fused
        if fused is None:
            return self._update_numpy(ydd, a_bar, b_bar, fresh, usable)
        label = _begin(first, ydd, fresh, usable)
        for step in self._others:
            _begin(step, ydd, fresh, usable)
        ok = fused(label, a_bar, b_bar, self._wss, self._fs, self._ss, self._sw)
        if ok < 0:  # checked above: a group's window of other sizes than its step's
            raise self._shape_error(label, a_bar, b_bar)
        return self.a, self.b

    def _shape_error(self, ydd, a_bar, b_bar) -> ShapeError:
        d, m = self._d, self._m
        return ShapeError(f"update expects ydd of shape ({d},), a_bar ({d}, {m}), b_bar "
                          f"({d},); got {np.shape(ydd)}, {np.shape(a_bar)}, {np.shape(b_bar)}")

    def _update_numpy(self, ydd, a_bar, b_bar, fresh, usable):
        """The numpy twin of the compiled step: each group's own ``update`` on its rows."""
        m = self._m
        seen = self._counters()
        perm = self._perm
        for k, step in enumerate(self.steps):
            np.take(a_bar, perm[k], axis=0, out=self._a_bar_g[k])
            np.take(b_bar, perm[k], out=self._b_bar_g[k])
            acc = None if ydd is None else np.take(ydd, perm[k], out=self._ydd_g[k])
            step.update(acc, self._a_bar_g[k], self._b_bar_g[k], fresh, usable)
        self._count(seen)
        self._assemble(a_bar, m)
        return self.a, self.b

    def learn(self, ydd, fresh: bool = True, usable: bool = True) -> bool:
        """Every group labels its rows of the held sample and learns them; True if every group
        learned it (see the counters). ``ydd`` is checked as in :meth:`update`."""
        ydd = self._checked("learn", ydd)[0]
        seen = self._counters()
        for k, step in enumerate(self.steps):
            acc = None if ydd is None else np.take(ydd, self._perm[k], out=self._ydd_g[k])
            step.learn(acc, fresh, usable)
        self._count(seen)
        return bool(self._q[Q_LEARNED_NOW])

    def correct(self, a_bar: np.ndarray, b_bar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every group's corrected rows, assembled, floored and gain-checked (as ``update``
        after ``learn``)."""
        _, a_bar, b_bar = self._checked("correct", None, a_bar, b_bar)
        for k, step in enumerate(self.steps):
            np.take(a_bar, self._perm[k], axis=0, out=self._a_bar_g[k])
            np.take(b_bar, self._perm[k], out=self._b_bar_g[k])
            step.correct(self._a_bar_g[k], self._b_bar_g[k])
        self._assemble(a_bar, self._m)
        return self.a, self.b

    def _checked(self, method, ydd, a_bar=None, b_bar=None):
        """As :meth:`ResidualStep._checked` (every group's step has the split's shapes): the
        arguments as float64 C arrays, or ShapeError before any group changes."""
        return self.steps[0]._checked(method, ydd, a_bar, b_bar)

    def _counters(self) -> list[tuple[int, int, int, int, int]]:
        return [(s.learned, s.refused, s.skipped, s.gated, s.shrunk) for s in self.steps]

    def _count(self, seen) -> None:
        """The split's counters from the groups' (see the workspace head)."""
        q, steps = self._q, self.steps
        now = [tuple(b > a for a, b in zip(before, after, strict=True))
               for before, after in zip(seen, self._counters(), strict=True)]
        learned = all(s.learned_now for s in steps)
        q[Q_LEARNED_NOW] = float(learned)
        q[Q_LEARNED] += learned
        q[Q_REFUSED] += any(n[1] for n in now)
        q[Q_SKIPPED] += any(n[2] for n in now)
        q[Q_GATED] += any(n[3] for n in now)
        q[Q_SHRUNK] += any(n[4] for n in now)

    def _assemble(self, a_bar, m) -> None:
        """The groups' rows into (a, b); the floors; the gain check and its fallback."""
        a, b = self.a, self.b
        for step, rows in zip(self.steps, self.groups, strict=True):
            r = len(rows)
            a[list(rows)] = step.a[:r]
            b[list(rows)] = step.b[:r]
        for k, rows in enumerate(self.groups):
            q = self._floor[k]
            low = q > 0.0 and any(a[i, i] < q * a_bar[i, i] for i in rows)
            self._floor_now[k] = float(low)
            if low:
                self._floor_count[k] += 1
                u = self.steps[k].u_held
                for i in rows:
                    b[i] += (a[i] - a_bar[i]) @ u
                    a[i] = a_bar[i]
        check = self.gain_check
        fell_back = check is not None and not check(a_bar, a)
        self._q[Q_FALLBACK_NOW] = float(fell_back)
        if fell_back:
            self._q[Q_FALLBACKS] += 1
            b += (a - a_bar) @ self.steps[0].u_held
            a[:] = a_bar

    def hold(self, u) -> None:
        """The input u (m,) this step applied, held by every group (checked as in
        ResidualStep.hold by the first group, before any group holds it)."""
        for step in self.steps:
            step.hold(u)

    # -- events --------------------------------------------------------------------------------
    def permute_held_input(self, order) -> None:
        """Re-order every group's held input (see ResidualStep.permute_held_input)."""
        for step in self.steps:
            step.permute_held_input(order)

    def restart_filter(self) -> None:
        for step in self.steps:
            step.restart_filter()

    def reset(self) -> None:
        """Forget everything: every group's step, the split's counters and floors."""
        for step in self.steps:
            step.reset()
        self._q[Q_FALLBACK_NOW:] = 0.0
        self._floor_now[:] = 0.0
        self._floor_count[:] = 0.0

    # -- counters and inspection ---------------------------------------------------------------
    @property
    def n_inputs(self) -> int:
        return self._m

    @property
    def n_outputs(self) -> int:
        return self._d

    @property
    def learned_rows(self) -> int:
        """Every row is learned, by its group."""
        return self._d

    @property
    def input_lag(self) -> float:
        return self.steps[0].input_lag

    @property
    def label_average(self) -> int:
        return self.steps[0].label_average

    @property
    def filter_alpha(self) -> float:
        return self.steps[0].filter_alpha

    @property
    def input_scale(self) -> np.ndarray:
        """The first group's learner units of u (``covariate`` is in them)."""
        return self.steps[0].input_scale

    @property
    def u_held(self) -> np.ndarray:
        """The held input (the same in every group)."""
        return self.steps[0].u_held

    @property
    def covariate(self) -> np.ndarray:
        """The first group's last covariate (u in :attr:`input_scale`)."""
        return self.steps[0].covariate

    @property
    def label(self) -> np.ndarray:
        """The last labels of every row (d,), each from its group's last learned sample."""
        out = np.zeros(self._d)
        for step, rows in zip(self.steps, self.groups, strict=True):
            out[list(rows)] = step.label
        return out

    @property
    def learned(self) -> int:
        """Samples every group learned."""
        return int(self._q[Q_LEARNED])

    @property
    def refused(self) -> int:
        """Samples some group refused (non-finite in its rows, or its learner refused them)."""
        return int(self._q[Q_REFUSED])

    @property
    def skipped(self) -> int:
        """Samples not labelled because the difference would span a held sensor reading."""
        return int(self._q[Q_SKIPPED])

    @property
    def gated(self) -> int:
        """Samples some group's innovation test kept out of its window."""
        return int(self._q[Q_GATED])

    @property
    def shrunk(self) -> int:
        """Control steps in which some group's model had a floored direction."""
        return int(self._q[Q_SHRUNK])

    @property
    def rejected_samples(self) -> int:
        """Samples not learned: refused plus skipped."""
        return self.refused + self.skipped

    @property
    def learned_now(self) -> bool:
        return bool(self._q[Q_LEARNED_NOW])

    @property
    def fallbacks(self) -> int:
        """Steps whose assembled gain failed the gain check."""
        return int(self._q[Q_FALLBACKS])

    @property
    def fallback(self) -> bool:
        """This step's assembled gain failed the gain check (the nominal gain was used)."""
        return bool(self._q[Q_FALLBACK_NOW])

    @property
    def floor_fallbacks(self) -> tuple[int, ...]:
        """Per group: steps whose learned diagonal gain fell below its floor."""
        return tuple(int(x) for x in self._floor_count)

    @property
    def floor_fallback(self) -> tuple[bool, ...]:
        """Per group: this step's floor acted."""
        return tuple(bool(x) for x in self._floor_now)

    @property
    def ready(self) -> bool:
        """Every group's correction is a fit."""
        return all(step.ready for step in self.steps)

    def a_res(self) -> np.ndarray:
        """The learned correction of a (d x m), model units: each row from its group."""
        out = np.zeros((self._d, self._m))
        for step, rows in zip(self.steps, self.groups, strict=True):
            out[list(rows)] = step.a_res()[:len(rows)]
        return out

    def b_res(self) -> np.ndarray:
        """The learned correction of b (d,)."""
        out = np.zeros(self._d)
        for step, rows in zip(self.steps, self.groups, strict=True):
            out[list(rows)] = step.b_res()[:len(rows)]
        return out

    def parameter_norms(self) -> tuple[float, float]:
        """(|weight|, |bias|) over every group, each in its own learner's units."""
        norms = [step.parameter_norms() for step in self.steps]
        return (float(functools.reduce(np.hypot, [w for w, _ in norms])),
                float(functools.reduce(np.hypot, [b for _, b in norms])))

    def diagnostics(self) -> dict[str, float]:
        """The first group's window excitation (its learner's units); the innovation over every
        group's rows; refused when some group refused its sample, else shrunk when some
        group's model was, else used."""
        steps = self.steps
        states = [step.gate_state for step in steps]
        gate = (GATE_REFUSED if GATE_REFUSED in states
                else GATE_SHRUNK if GATE_SHRUNK in states else GATE_USED)
        innovation = functools.reduce(np.hypot, [step.innovation for step in steps])
        return {"residual_excitation": steps[0].excitation,
                "residual_innovation": float(innovation),
                "residual_gate": float(gate)}

    def __repr__(self) -> str:
        return (f"SplitResidualStep({list(self.steps)!r}, groups={list(self.groups)!r}, "
                f"gain_check={self.gain_check!r}, floors={self.floors!r}, "
                f"backend={self.backend!r})")


def row_orders(groups: Sequence[Sequence[int]], d: int) -> tuple[int, ...]:
    """The row order of each group's step, flat (d per group): its rows, then the other rows
    ascending (what :func:`~resadapt.learning._split_kernels.split_kernel` takes)."""
    return tuple(i for g in groups for i in (*g, *(j for j in range(d) if j not in g)))


def _rows(group) -> tuple:
    try:
        rows = tuple(group)
    except TypeError:
        raise ConfigError(f"a group is a sequence of row indices, got {group!r}") from None
    for i in rows:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise ConfigError(f"row indices must be integers, got {i!r} in group {group!r}")
    return rows


def _check_partition(groups, d: int) -> None:
    """Every row of range(d) in exactly one group."""
    owner: dict[int, int] = {}
    for k, rows in enumerate(groups):
        if not rows:
            raise ConfigError(f"group {k} is empty")
        for i in rows:
            if not 0 <= i < d:
                raise ConfigError(f"group {k} has row {i}, outside 0..{d - 1}")
            if i in owner:
                raise ConfigError(f"row {i} is in groups {owner[i]} and {k}; the groups must "
                                  "partition the rows")
            owner[i] = k
    missing = [i for i in range(d) if i not in owner]
    if missing:
        raise ConfigError(f"rows {missing} are in no group; the groups must cover all {d} rows")
