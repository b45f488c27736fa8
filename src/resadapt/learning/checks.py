"""The online-learner contract as one function: run it on your learner before you plug it in.

    from resadapt.learning.checks import check_learner
    check_learner(MyLearner(6, 6, window=50))     # None, or AssertionError naming the property

Like river's ``check_estimator``: every learner of this package passes it in the tests, and a
new learner that passes it can stand in for ``SlidingWindowRidge`` in a robot. The learner
given is never modified; the checks run on fresh instances built from its stored constructor
arguments (so the learner needs none of its own samples to be checked).

:func:`check_residual_step` does the same for the per-step object around a learner
(``ResidualStep``, ``SplitResidualStep`` or one of their kind): its calls' argument contract.
"""

from __future__ import annotations

import inspect
import pickle
from collections.abc import Callable, Iterator

import numpy as np

from resadapt.errors import ShapeError

__all__ = ["check_learner", "check_residual_step"]

# What a learner must have (besides learn_one / predict_one / reset, which must be callable).
ATTRIBUTES = ("weight", "bias", "n_samples", "ready", "n_inputs", "n_outputs")
METHODS = ("learn_one", "predict_one", "reset")


class _Failed(AssertionError):
    """One violated property; the message names the learner and the property."""


def check_learner(learner, n_samples: int = 400, seed: int = 0, tolerance: float = 1e-3) -> None:
    """Check that ``learner`` follows the online-learner protocol; None when it does.

    Raises AssertionError on the first violated property, in this order:

    1. ``learn_one``, ``predict_one``, ``reset``, ``weight`` (d x m), ``bias`` (d,),
       ``n_samples``, ``ready``, ``n_inputs`` (m), ``n_outputs`` (d) exist;
    2. every constructor argument is stored under its own name, as given: re-constructing
       from the stored values gives an equal learner (same ``repr``); a wrapped learner passed
       as an argument is re-constructed the same way;
    3. a fresh learner has zero weight and bias, ``n_samples == 0`` and is not ready;
    4. on the noiseless linear data ``label = W u + b`` with exciting inputs, every sample is
       accepted, every prediction (made before learning the sample, as a robot would) is finite,
       the learner is ready after ``n_samples`` samples, and it recovers W and b to
       ``tolerance`` relative to their size;
    5. a sample with a NaN or inf in ``u`` or in ``label`` is refused: ``learn_one`` returns
       False and weight, bias and ``n_samples`` do not change;
    6. wrong shapes of ``u`` or ``label`` raise ValueError (``ShapeError`` is one) and change
       nothing; so does ``predict_one`` with a wrong ``u``;
    7. two fresh learners fed the same samples have identical parameters (determinism);
    8. ``reset`` returns to the fresh state, and learns afterwards exactly as a fresh learner;
    9. a pickled and unpickled learner has the same parameters and goes on learning exactly as
       the original.

    ``tolerance`` is loose enough for exponential forgetting and label clipping; raise
    ``n_samples`` for a learner that needs more than 400 samples to be ready.
    """
    name = _describe(learner)
    for method in METHODS:
        if not callable(getattr(learner, method, None)):
            raise _Failed(f"{name}: protocol: no method {method}()")
    for attribute in ATTRIBUTES:
        if not hasattr(learner, attribute):
            raise _Failed(f"{name}: protocol: no attribute {attribute!r}")

    fresh = _clone(learner, name)
    m, d = _sizes(fresh, name)
    _check_fresh_state(fresh, m, d, f"{name}: fresh learner")

    data = _linear_data(m, d, n_samples, seed)
    _check_recovers_linear_map(fresh, data, tolerance, name)
    _check_refuses_non_finite(fresh, m, d, name)
    _check_wrong_shapes_raise(fresh, m, d, name)
    _check_deterministic(learner, data, name)
    _check_reset(fresh, learner, data, m, d, name)
    _check_pickle(fresh, data, name)


# ------------------------------------------------------------------------------- pieces
def _describe(learner) -> str:
    try:
        return repr(learner)
    except Exception as exc:  # a broken repr must not hide the property that failed
        return f"{type(learner).__name__} (repr failed: {exc!r})"


def _is_learner(value) -> bool:
    return callable(getattr(value, "learn_one", None)) and not isinstance(value, type)


def _clone(learner, name: str):
    """A fresh learner from ``learner``'s stored constructor arguments (wrapped learners too)."""
    cls = type(learner)
    kwargs = {}
    for arg, param in list(inspect.signature(cls.__init__).parameters.items())[1:]:
        if param.kind in (param.VAR_POSITIONAL, param.VAR_KEYWORD):
            raise _Failed(f"{name}: constructor arguments: {cls.__name__}.__init__ takes "
                          f"*{arg}; every argument must be named (and stored under its name)")
        # the instance's own attributes or the class's (property, slot), not names a wrapper
        # forwards to what it wraps
        if arg not in getattr(learner, "__dict__", {}) and not hasattr(cls, arg):
            raise _Failed(f"{name}: constructor arguments: {arg!r} is not stored as "
                          f"attribute {arg!r}")
        value = getattr(learner, arg)
        kwargs[arg] = _clone(value, f"{name} -> {arg}") if _is_learner(value) else value
    try:
        clone = cls(**kwargs)
    except Exception as exc:
        raise _Failed(f"{name}: constructor arguments: {cls.__name__}(**stored arguments) "
                      f"failed: {exc!r}") from exc
    for arg, given in kwargs.items():
        stored = getattr(clone, arg, None)
        if stored is given:
            continue
        same = (np.array_equal(stored, given) if isinstance(given, np.ndarray)
                else _safe_equal(stored, given))
        if not same:
            raise _Failed(f"{name}: constructor arguments: {arg}={given!r} was given but "
                          f"{stored!r} is stored")
    if cls.__repr__ is not object.__repr__ and repr(clone) != repr(learner):
        raise _Failed(f"{name}: constructor arguments: re-constructed from the stored "
                      f"arguments it reads {clone!r}")
    return clone


def _safe_equal(a, b) -> bool:
    try:
        return bool(a == b)
    except Exception:
        return False


def _sizes(learner, name: str) -> tuple[int, int]:
    m, d = learner.n_inputs, learner.n_outputs
    for label, value in (("n_inputs", m), ("n_outputs", d)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise _Failed(f"{name}: protocol: {label} must be a positive integer, got {value!r}")
    return int(m), int(d)


def _check_fresh_state(learner, m: int, d: int, what: str) -> None:
    w, b = np.asarray(learner.weight), np.asarray(learner.bias)
    if w.shape != (d, m) or b.shape != (d,):
        raise _Failed(f"{what}: weight must have shape ({d}, {m}) and bias ({d},), got "
                      f"{w.shape} and {b.shape}")
    if np.any(w != 0) or np.any(b != 0):
        raise _Failed(f"{what}: weight and bias must be zero before any sample")
    if learner.n_samples != 0 or learner.ready:
        raise _Failed(f"{what}: must have n_samples == 0 and not be ready, got n_samples="
                      f"{learner.n_samples!r}, ready={learner.ready!r}")


def _linear_data(m: int, d: int, n: int, seed: int) -> dict:
    """Noiseless samples of label = W u + b; u with an offset and unit spread (exciting)."""
    rng = np.random.default_rng(seed)
    w = rng.normal(0.0, 1.0, (d, m))
    b = rng.normal(0.0, 1.0, d)
    u = rng.normal(0.5, 1.0, (n, m))
    return {"weight": w, "bias": b, "u": u, "label": u @ w.T + b}


def _feed(learner, data: dict, stop: int | None = None) -> Iterator[tuple[int, object, object]]:
    """Learn the samples of ``data`` (up to ``stop``); yields (index, prediction, accepted)."""
    for i, (u, label) in enumerate(zip(data["u"][:stop], data["label"][:stop], strict=True)):
        prediction = learner.predict_one(u)
        yield i, prediction, learner.learn_one(u, label)


def _learn_all(learner, data: dict, stop: int | None = None):
    for _ in _feed(learner, data, stop):
        pass
    return learner


def _params(learner) -> tuple[np.ndarray, np.ndarray, int]:
    return np.array(learner.weight), np.array(learner.bias), int(learner.n_samples)


def _same_params(a, b) -> bool:
    (wa, ba, na), (wb, bb, nb) = _params(a), _params(b)
    return na == nb and np.array_equal(wa, wb) and np.array_equal(ba, bb)


def _check_recovers_linear_map(learner, data: dict, tolerance: float, name: str) -> None:
    d = data["bias"].size
    for i, prediction, accepted in _feed(learner, data):
        prediction = np.asarray(prediction)
        if prediction.shape != (d,) or not np.isfinite(prediction).all():
            raise _Failed(f"{name}: predictions: predict_one before sample {i} gave "
                          f"{prediction!r}; expected {d} finite numbers")
        if accepted is not True and not (isinstance(accepted, np.bool_) and accepted):
            raise _Failed(f"{name}: linear data: learn_one refused finite sample {i} "
                          f"(returned {accepted!r}; expected True)")
    if not learner.ready:
        raise _Failed(f"{name}: linear data: not ready after {len(data['u'])} samples "
                      "(check_learner's n_samples may be too small for this learner)")
    scale = max(np.abs(data["weight"]).max(), np.abs(data["bias"]).max())
    w_err = np.abs(np.asarray(learner.weight) - data["weight"]).max() / scale
    b_err = np.abs(np.asarray(learner.bias) - data["bias"]).max() / scale
    if not (w_err <= tolerance and b_err <= tolerance):
        raise _Failed(f"{name}: linear data: does not recover label = W u + b from "
                      f"{len(data['u'])} noiseless samples: relative error {w_err:.3g} (weight),"
                      f" {b_err:.3g} (bias) > tolerance {tolerance:g}")


def _check_unchanged(learner, before, what: str, name: str) -> None:
    w, b, n = before
    if not (learner.n_samples == n and np.array_equal(learner.weight, w)
            and np.array_equal(learner.bias, b)):
        raise _Failed(f"{name}: {what} changed the learner (weight, bias or n_samples)")


def _check_refuses_non_finite(learner, m: int, d: int, name: str) -> None:
    before = _params(learner)
    u, label = np.full(m, 0.5), np.zeros(d)
    for bad in (np.nan, np.inf, -np.inf):
        for which in ("u", "label"):
            u_bad, label_bad = u.copy(), label.copy()
            (u_bad if which == "u" else label_bad)[-1] = bad
            what = f"learn_one with {which}[-1] = {bad}"
            result = learner.learn_one(u_bad, label_bad)
            if result is not False and not (isinstance(result, np.bool_) and not result):
                raise _Failed(f"{name}: non-finite samples: {what} returned {result!r}; "
                              "expected False (refused)")
            _check_unchanged(learner, before, what, name)


def _wrong_shapes(m: int, d: int) -> Iterator[tuple[str, Callable[[object], object]]]:
    u, label = np.full(m, 0.5), np.ones(d)
    bad_u = [np.ones(m + 1), np.ones((1, m)), np.float64(0.5)] + ([np.ones(m - 1)] if m > 1 else [])
    bad_label = [np.ones(d + 1), np.ones((1, d))] + ([np.ones(1)] if d > 1 else [])
    for x in bad_u:
        yield f"learn_one with u of shape {np.shape(x)}", lambda lr, x=x: lr.learn_one(x, label)
        yield f"predict_one with u of shape {np.shape(x)}", lambda lr, x=x: lr.predict_one(x)
    for y in bad_label:
        yield (f"learn_one with label of shape {np.shape(y)}",
               lambda lr, y=y: lr.learn_one(u, y))


def _check_wrong_shapes_raise(learner, m: int, d: int, name: str) -> None:
    before = _params(learner)
    for what, call in _wrong_shapes(m, d):
        try:
            result = call(learner)
        except ValueError:
            _check_unchanged(learner, before, what, name)
            continue
        except Exception as exc:
            raise _Failed(f"{name}: wrong shapes: {what} raised {exc!r}; expected ValueError "
                          "(resadapt.errors.ShapeError)") from exc
        raise _Failed(f"{name}: wrong shapes: {what} returned {result!r}; expected "
                      "ValueError (resadapt.errors.ShapeError)")


def _check_reset(learner, original, data: dict, m: int, d: int, name: str) -> None:
    learner.reset()
    _check_fresh_state(learner, m, d, f"{name}: after reset()")
    stop = len(data["u"]) // 2
    again = _learn_all(learner, data, stop)
    fresh = _learn_all(_clone(original, name), data, stop)
    if not _same_params(again, fresh):
        raise _Failed(f"{name}: reset: after reset() it learns differently from a fresh "
                      "learner (some state survived reset)")


def _check_deterministic(original, data: dict, name: str) -> None:
    a = _learn_all(_clone(original, name), data)
    b = _learn_all(_clone(original, name), data)
    if not _same_params(a, b):
        raise _Failed(f"{name}: determinism: two fresh learners fed the same samples have "
                      "different parameters")


def _check_pickle(learner, data: dict, name: str) -> None:
    try:
        copy = pickle.loads(pickle.dumps(learner))
    except Exception as exc:
        raise _Failed(f"{name}: pickle: round trip failed: {exc!r}") from exc
    if not _same_params(copy, learner) or copy.ready != learner.ready:
        raise _Failed(f"{name}: pickle: the unpickled learner has other parameters")
    more = {"u": data["u"][:5] * 0.5 + 0.1, "label": data["label"][:5] * 0.5}
    _learn_all(copy, more)
    _learn_all(learner, more)
    if not _same_params(copy, learner):
        raise _Failed(f"{name}: pickle: the unpickled learner learns differently from the "
                      "original (state lost in the round trip)")


# ------------------------------------------------------------------------ the residual step
STEP_COUNTERS = ("learned", "refused", "skipped", "fallbacks", "gated", "shrunk")


def check_residual_step(make: Callable[[], object], n_steps: int = 40, seed: int = 0) -> None:
    """Check the argument contract of a residual step built by ``make()``; None when it holds.

    Three steps from ``make`` run the same ``2 n_steps`` control steps (``update`` and
    ``learn`` + ``correct`` in turn, each followed by ``hold``; some with ``ydd`` None, one with
    a NaN label). Raises AssertionError on the first violated property:

    1. misuse after ``n_steps`` steps (``update`` / ``learn`` / ``begin_update`` with a ydd of
       another length, 2-D or not numbers; ``update`` / ``correct`` with a_bar or b_bar of
       another shape; ``hold`` with u of another length, a scalar or a column) raises
       ``ShapeError`` whose message names the expected and the given shape, and changes
       nothing: the step that met it goes on exactly as the one that did not (the same
       (a, b) bit for bit, the same counters, ``u_held``, ``a_res()``, ``b_res()``);
    2. array-likes (lists, tuples, float32, Fortran-order and strided arrays of the same
       numbers) give exactly what float64 arrays give.
    """
    steps = [make() for _ in range(3)]
    ref, misused, alike = steps
    name = _describe(ref)
    m, d = int(ref.n_inputs), int(ref.n_outputs)
    data = _step_data(m, d, 2 * n_steps, seed)
    for t in range(n_steps):
        _control_step(ref, data, t, _as_given)
        _control_step(misused, data, t, _as_given)
        _alike_step(alike, data, t, name)
        _same_steps(ref, misused, f"{name}: control step {t}")
        _same_steps(ref, alike, f"{name}: array-likes: control step {t}")
    for what, call, shapes in _step_misuses(misused, data, n_steps, m, d):
        try:
            result = call()
        except ShapeError as exc:
            if not all(str(shape) in str(exc) for shape in shapes):
                raise _Failed(f"{name}: wrong shapes: {what} raised {exc!r}, which does not "
                              f"name the shapes {' and '.join(map(str, shapes))}") from exc
        except Exception as exc:
            raise _Failed(f"{name}: wrong shapes: {what} raised {exc!r}; expected "
                          "resadapt.errors.ShapeError") from exc
        else:
            raise _Failed(f"{name}: wrong shapes: {what} returned {result!r}; expected "
                          "resadapt.errors.ShapeError")
        _same_steps(ref, misused, f"{name}: after {what}")
    for t in range(n_steps, 2 * n_steps):
        outs = [_control_step(ref, data, t, _as_given), _control_step(misused, data, t, _as_given),
                _alike_step(alike, data, t, name)]
        for other, out, what in ((misused, outs[1], "after the misuse calls"),
                                 (alike, outs[2], "array-likes")):
            if not all(np.array_equal(x, y, equal_nan=True)
                       for x, y in zip(outs[0], out, strict=True)):
                raise _Failed(f"{name}: {what}: control step {t} gives another (a, b)")
            _same_steps(ref, other, f"{name}: {what}: control step {t}")


def _step_data(m: int, d: int, n: int, seed: int) -> dict:
    """Control steps of a plant ydd = a u + b off the nominal model by a fixed residual; float32
    numbers (so a float32 copy is the same numbers)."""
    rng = np.random.default_rng(seed)
    a_bar = np.eye(d, m) + 0.2 * rng.normal(size=(n, d, m))
    b_bar = rng.normal(size=(n, d))
    a_res, b_res = 0.3 * rng.normal(size=(d, m)), 0.5 * rng.normal(size=d)
    u = rng.normal(size=(n, m))
    ydd = np.einsum("tij,tj->ti", a_bar + a_res, u) + b_bar + b_res
    ydd[n // 4] = np.nan  # a non-finite label is data: refused, not an error
    return {k: v.astype(np.float32).astype(np.float64) for k, v in
            {"a_bar": a_bar, "b_bar": b_bar, "u": u, "ydd": ydd}.items()}


def _as_given(x):
    return x


def _array_like(t: int) -> Callable[[np.ndarray], object]:
    """The same numbers in another form, by step: list, tuple, float32, Fortran order,
    strided view."""
    forms = (lambda x: x.tolist(), lambda x: tuple(x.tolist()),
             lambda x: x.astype(np.float32), lambda x: np.asfortranarray(x),
             lambda x: np.repeat(x, 2, axis=-1)[..., ::2])
    return forms[t % len(forms)]


def _control_step(step, data: dict, t: int, form) -> tuple:
    """One control step (the label of step t - 1's sample is ydd[t - 1]); the (a, b) used."""
    ydd = None if t == 0 or t % 7 == 3 else form(data["ydd"][t - 1])
    a_bar, b_bar = form(data["a_bar"][t]), form(data["b_bar"][t])
    if t % 2 == 0:
        a, b = step.update(ydd, a_bar, b_bar)
    else:
        step.learn(ydd)
        a, b = step.correct(a_bar, b_bar)
    out = (np.array(a), np.array(b))
    step.hold(form(data["u"][t]))
    return out


def _alike_step(step, data: dict, t: int, name: str) -> tuple:
    try:
        return _control_step(step, data, t, _array_like(t))
    except Exception as exc:
        form = ("list", "tuple", "float32", "Fortran order", "strided view")[t % 5]
        raise _Failed(f"{name}: array-likes: control step {t} with the arguments as {form} "
                      f"raised {exc!r}; expected what float64 arrays give") from exc


def _step_state(step) -> tuple:
    return (tuple(int(getattr(step, c)) for c in STEP_COUNTERS), np.array(step.u_held),
            np.array(step.a_res()), np.array(step.b_res()))


def _same_steps(a, b, what: str) -> None:
    (ca, ua, wa, ba), (cb, ub, wb, bb) = _step_state(a), _step_state(b)
    if ca != cb:
        raise _Failed(f"{what}: counters {dict(zip(STEP_COUNTERS, cb, strict=True))}, "
                      f"expected {dict(zip(STEP_COUNTERS, ca, strict=True))}")
    for label, x, y in (("u_held", ua, ub), ("a_res()", wa, wb), ("b_res()", ba, bb)):
        if not np.array_equal(x, y, equal_nan=True):
            raise _Failed(f"{what}: {label} differs")


def _step_misuses(step, data: dict, t: int, m: int, d: int):
    """(description, call, shapes its error must name) of each misuse at control step t."""
    ydd, a_bar, b_bar = data["ydd"][t - 1], data["a_bar"][t], data["b_bar"][t]
    u = data["u"][t]
    bad_ydd = [np.ones(d + 1), np.ones((1, d))] + ([np.ones(d - 1)] if d > 1 else [])
    bad_a = [np.ones((d, m + 1)), np.ones(d * m)] + ([np.ones((m, d))] if m != d else [])
    bad_b = [np.ones(d + 1), np.ones((d, 1))]
    bad_u = [np.ones(m + 1), np.float64(0.5), np.ones((m, 1))] + ([np.ones(1)] if m > 1 else [])
    for y in bad_ydd:
        shapes = ((d,), y.shape)
        yield (f"update with ydd of shape {y.shape}",
               lambda y=y: step.update(y, a_bar, b_bar), shapes)
        yield f"learn with ydd of shape {y.shape}", lambda y=y: step.learn(y), shapes
        if callable(getattr(step, "begin_update", None)):
            yield (f"begin_update with ydd of shape {y.shape}",
                   lambda y=y: step.begin_update(y), shapes)
        yield (f"update with ydd {y.tolist()!r} (a list)",
               lambda y=y: step.update(y.tolist(), a_bar, b_bar), shapes)
    yield "update with ydd 'abc'", lambda: step.update("abc", a_bar, b_bar), ((d,),)
    for x in bad_a:
        shapes = ((d, m), x.shape)
        yield (f"update with a_bar of shape {x.shape}",
               lambda x=x: step.update(ydd, x, b_bar), shapes)
        yield f"correct with a_bar of shape {x.shape}", lambda x=x: step.correct(x, b_bar), shapes
    for x in bad_b:
        shapes = ((d,), x.shape)
        yield (f"update with b_bar of shape {x.shape}",
               lambda x=x: step.update(ydd, a_bar, x), shapes)
        yield f"correct with b_bar of shape {x.shape}", lambda x=x: step.correct(a_bar, x), shapes
    for x in bad_u:
        shape = np.shape(x)
        yield f"hold with u of shape {shape}", lambda x=x: step.hold(x), ((m,), shape)
        yield (f"hold with u {np.asarray(x).tolist()!r} (a list)",
               lambda x=x: step.hold(np.asarray(x).tolist()), ((m,), shape))
    yield "hold with u None", lambda: step.hold(None), ((m,),)
    del u
