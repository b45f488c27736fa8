"""``resadapt diagnose``: one run with its residual step's internals recorded every control step.

Any robot whose controller has a residual (``robot.residual``, a
:class:`~resadapt.learning.step.ResidualStep`) can be diagnosed; the recorder reads the step
through its public calls and members only, so it knows nothing of the robot. Per control step:

- ``learned``, ``refused``, ``skipped`` (the step's counters moved), ``fallback`` (the corrected
  gain failed the gain check this step);
- ``ydd`` (d,): the measured output acceleration handed to ``learn`` (NaN: none yet);
- ``label`` (r,), ``covariate`` (m,): the sample learned this step (NaN when none), in the
  learner's units, after the step's sample filter if it has one;
- ``prediction`` (r,): what the residual predicted for that label just before learning it
  (weight @ covariate + bias of the parameters it held), so ``label - prediction`` is its
  error on data it had not seen;
- ``a_bar`` (d, m), ``b_bar`` (d,): the nominal model given to ``correct``;
- ``a_res`` (d, m), ``b_res`` (d,) and their norms ``a_res_norm`` (Frobenius), ``b_res_norm``:
  the learned correction this step used, in the model's units;
- ``u_held`` (m,): the input the step applied (the next label's sample).

Without a sample filter or label averaging, the label learned at step t is
``ydd_t[:r] - (a_bar_{t-1} u_held_{t-1} + b_bar_{t-1})[:r]`` and its covariate
``u_held_{t-1} * input_scale``: everything needed to recompute it is in the file.

The run folder holds ``diagnostics.npz`` (the above, plus ``t``), the run's own ``series.npz``
and ``config.json``, ``diagnostics.png``/``.pdf`` (labels against the prediction per learned row,
parameter norms, fallbacks marked) and ``summary.json`` (the run's summary plus ``diagnosis``:
the counters and per-row label and prediction-error statistics over ``--window``).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from resadapt.errors import ConfigError, ResadaptError
from resadapt.experiments.artifacts import (
    RUN_FILES,
    check_out_dir,
    fresh_dir,
    staged_dir,
    write_series,
)
from resadapt.experiments.run import (
    RunOutcome,
    RunRequest,
    add_request_arguments,
    execute,
    request_from_arguments,
    resolve,
    save_run,
)

__all__ = ["NothingToDiagnoseError", "ResidualRecorder", "add_arguments", "diagnose",
           "diagnose_command", "parse_window"]


class NothingToDiagnoseError(ResadaptError, ValueError):
    """The requested controller has no residual step (e.g. the nominal controller)."""


class ResidualRecorder:
    """Records a :class:`~resadapt.learning.step.ResidualStep`'s internals, one row per control
    step (see module), for up to ``capacity`` steps.

    :meth:`attach` taps the step's per-step calls (instance attributes, as the profiler does:
    the calls and their results are unchanged); call :meth:`end_step` after every control
    step and :meth:`arrays` at the end.
    """

    def __init__(self, step, capacity: int):
        self.step = step
        self.capacity = int(capacity)
        m, d = step.n_inputs, step.n_outputs
        r = step.learned_rows if step.learned_rows is not None else d
        self.n_inputs, self.n_outputs, self.learned_rows = m, d, r
        n = self.capacity
        self._data = {
            "learned": np.zeros(n, bool), "refused": np.zeros(n, bool),
            "skipped": np.zeros(n, bool), "fallback": np.zeros(n, bool),
            "ydd": np.full((n, d), np.nan), "label": np.full((n, r), np.nan),
            "covariate": np.full((n, m), np.nan), "prediction": np.full((n, r), np.nan),
            "a_bar": np.full((n, d, m), np.nan), "b_bar": np.full((n, d), np.nan),
            "a_res": np.full((n, d, m), np.nan), "b_res": np.full((n, d), np.nan),
            "a_res_norm": np.full(n, np.nan), "b_res_norm": np.full(n, np.nan),
            "u_held": np.full((n, m), np.nan),
        }
        self._scale = np.asarray(step.input_scale, dtype=float)
        self.n = 0

    def attach(self) -> None:
        """Tap the step's per-step calls (``update``, ``learn``, ``correct``, whichever the
        controller uses) so this step's row sees their arguments; a tapped call made inside
        another (``update`` learning and correcting) is seen once, by the outer one."""
        step = self.step
        inside = [False]

        def tap(name: str, before, after) -> None:
            fn = getattr(step, name)

            def tapped(*args, **kwargs):
                if inside[0] or self.n >= self.capacity:
                    return fn(*args, **kwargs)
                state = before(*args, **kwargs)
                inside[0] = True
                try:
                    result = fn(*args, **kwargs)
                finally:
                    inside[0] = False
                after(state)
                return result

            setattr(step, name, tapped)

        def before_learn(ydd, *_args, **_kwargs):
            return self._before_learning(ydd)

        def before_correct(a_bar, b_bar, *_args, **_kwargs):
            self._see_model(a_bar, b_bar)

        def before_update(ydd, a_bar, b_bar, *_args, **_kwargs):
            self._see_model(a_bar, b_bar)
            return self._before_learning(ydd)

        tap("learn", before_learn, self._after_learning)
        tap("correct", before_correct, lambda _state: None)
        if callable(getattr(step, "update", None)):
            tap("update", before_update, self._after_learning)

    def _see_model(self, a_bar, b_bar) -> None:
        self._data["a_bar"][self.n] = a_bar
        self._data["b_bar"][self.n] = b_bar

    def _before_learning(self, ydd):
        """Note ``ydd``; the parameters and counters before the step learns (its prior)."""
        step = self.step
        if ydd is not None:
            values = np.asarray(ydd, dtype=float).ravel()[: self.n_outputs]
            self._data["ydd"][self.n, : values.size] = values
        return step.a_res(), step.b_res(), step.learned, step.refused, step.skipped

    def _after_learning(self, prior) -> None:
        step, data, i, r = self.step, self._data, self.n, self.learned_rows
        a_prior, b_prior, learned, refused, skipped = prior
        data["refused"][i] = step.refused > refused
        data["skipped"][i] = step.skipped > skipped
        if step.learned > learned:
            data["learned"][i] = True
            data["label"][i] = step.label
            data["covariate"][i] = step.covariate
            data["prediction"][i] = (a_prior[:r] @ (step.covariate / self._scale)
                                     + b_prior[:r])

    def end_step(self) -> None:
        """Close this control step's row: the correction it used, its fallback, its input."""
        i = self.n
        if i >= self.capacity:
            return
        step, data = self.step, self._data
        a_res, b_res = step.a_res(), step.b_res()
        data["a_res"][i] = a_res
        data["b_res"][i] = b_res
        data["a_res_norm"][i] = np.linalg.norm(a_res)
        data["b_res_norm"][i] = np.linalg.norm(b_res)
        data["fallback"][i] = bool(step.fallback)
        data["u_held"][i] = step.u_held
        self.n = i + 1

    def arrays(self) -> dict[str, np.ndarray]:
        """The recorded rows (copies), one per control step so far."""
        return {k: v[: self.n].copy() for k, v in self._data.items()}


# ----------------------------------------------------------------------------- the verb

def parse_window(text: str | None) -> tuple[float, float] | None:
    """``"T0,T1"`` [s] -> (T0, T1); None -> None. Raises ConfigError unless T0 < T1."""
    if text is None:
        return None
    parts = text.split(",")
    try:
        t0, t1 = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"bad --window {text!r}; expected T0,T1 in seconds, "
                          "e.g. 1.5,2.7") from None
    if not (t0 < t1) or math.isnan(t0) or math.isnan(t1):
        raise ConfigError(f"bad --window {text!r}; T0 must be below T1")
    return t0, t1


def diagnose(request: RunRequest, out_dir: Path | None = None,
             window: tuple[float, float] | None = None,
             plots: bool = True) -> tuple[RunOutcome, dict[str, np.ndarray], Path]:
    """Run ``request`` with its residual recorded; write the run folder (see module).

    Returns (outcome, diagnostics, folder). Raises NothingToDiagnoseError if the controller
    has no residual step, and the run's own errors for a bad robot, scenario, key or value.
    """
    _, scenario, _, duration = resolve(request)  # a bad name stops here, before any work
    if out_dir is None:
        out_dir = fresh_dir(Path("runs"), f"diagnose-{request.robot}-{request.controller}-"
                                          f"{scenario.name}-s{request.seed}")
    out_dir = check_out_dir(out_dir, reuse=RUN_FILES)
    recorders: list[ResidualRecorder] = []

    def on_build(robot) -> None:
        step = robot.residual
        if step is None:
            raise NothingToDiagnoseError(
                f"{request.robot} controller {request.controller!r} has no residual step: "
                "nothing to diagnose (try --controller residual)")
        rec = ResidualRecorder(step, int(round(duration / robot.control_period_s)))
        rec.attach()
        recorders.append(rec)

    outcome = execute(request, on_step=lambda _i: recorders[0].end_step(), on_build=on_build)
    rec = recorders[0]
    diagnostics = {"t": outcome.series["t"][: rec.n].copy(), **rec.arrays()}
    outcome.summary["diagnosis"] = summarize(diagnostics, rec.step, window)
    with staged_dir(out_dir) as stage:  # out_dir is replaced whole, never half-written
        write_series(stage / "diagnostics.npz", diagnostics)
        if plots:
            plot_diagnostics(stage, diagnostics, outcome.summary, window)
        save_run(outcome, request, stage)
    return outcome, diagnostics, out_dir


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x ** 2))) if x.size else math.nan


def _in_window(t: np.ndarray, window: tuple[float, float] | None) -> np.ndarray:
    if window is None:
        return np.ones(t.shape, bool)
    return (t >= window[0]) & (t <= window[1])


def summarize(diagnostics: dict[str, np.ndarray], step,
              window: tuple[float, float] | None = None) -> dict[str, Any]:
    """The step's counters, and over ``window`` [s] (default: the whole run) the fallback
    fraction and, per learned row, the rms label and the rms and median |label - prediction|."""
    d = diagnostics
    sel = _in_window(d["t"], window)
    learned = sel & d["learned"]
    labels, errors = d["label"][learned], d["label"][learned] - d["prediction"][learned]
    rows = [{"row": k, "label_rms": _rms(labels[:, k]),
             "prediction_error_rms": _rms(errors[:, k]),
             "prediction_error_median_abs": (float(np.median(np.abs(errors[:, k])))
                                             if errors.size else math.nan)}
            for k in range(labels.shape[1])]
    steps = int(sel.sum())
    return {
        "window_s": None if window is None else [float(window[0]), float(window[1])],
        "steps": steps,
        "learned": int(step.learned), "refused": int(step.refused),
        "skipped": int(step.skipped), "fallbacks": int(step.fallbacks),
        "learned_in_window": int(learned.sum()),
        "fallback_fraction": float(d["fallback"][sel].mean()) if steps else math.nan,
        "a_res_norm_max": float(np.nanmax(d["a_res_norm"][sel])) if steps else math.nan,
        "b_res_norm_max": float(np.nanmax(d["b_res_norm"][sel])) if steps else math.nan,
        "rows": rows,
    }


def plot_diagnostics(out_dir: Path, diagnostics: dict[str, np.ndarray], summary: dict,
                     window: tuple[float, float] | None = None) -> Path:
    """``diagnostics.png``/``.pdf``: per learned row, each label (dots) against the residual's
    prediction of it (line); then |a_res| and |b_res|; fallback steps shaded red."""
    from resadapt.experiments.plots import _pyplot, _save

    plt = _pyplot()
    d = diagnostics
    t = d["t"]
    sel = _in_window(t, window)
    learned = sel & d["learned"]
    n_rows = d["label"].shape[1]
    fig, axes = plt.subplots(n_rows + 1, 1, figsize=(11, 1.9 * (n_rows + 1) + 0.8),
                             sharex=True, squeeze=False)
    axes = axes[:, 0]
    for k in range(n_rows):
        ax = axes[k]
        ax.plot(t[learned], d["label"][learned, k], ".", ms=1.5, color="C0", label="label")
        # NaN where nothing was learned: the line breaks over the gaps (impacts, faults)
        ax.plot(t[sel], d["prediction"][sel, k], lw=0.7, color="C1",
                label="prediction (before learning it)")
        ax.set_ylabel(f"row {k}")
    ax = axes[-1]
    ax.plot(t[sel], d["a_res_norm"][sel], lw=0.8, color="C2", label="|a_res|")
    ax.set_ylabel("|a_res|")
    twin = ax.twinx()
    twin.plot(t[sel], d["b_res_norm"][sel], lw=0.8, color="C4", label="|b_res|")
    twin.set_ylabel("|b_res|")
    ax.set_xlabel("time [s]")
    fallback_spans = _spans(t[sel], d["fallback"][sel], float(np.median(np.diff(t)))
                            if t.size > 1 else 0.0)
    for ax in axes:
        for a, b in fallback_spans:
            ax.axvspan(a, b, color="red", alpha=0.15, lw=0)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=7, ncol=2)
    lines = axes[-1].get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
    axes[-1].legend(lines, [ln.get_label() for ln in lines], loc="upper left", fontsize=7)
    s, diag = summary, summary["diagnosis"]
    fig.suptitle(f"{s['robot']} {s['controller']} {s['scenario']}: {diag['learned']} samples "
                 f"learned, {diag['fallbacks']} gain-check fallbacks (red)", fontsize=10)
    fig.tight_layout()
    return _save(fig, Path(out_dir), "diagnostics")


def _spans(t: np.ndarray, flag: np.ndarray, dt: float) -> list[tuple[float, float]]:
    """(start, end) times of the runs of consecutive flagged steps."""
    if not flag.any():
        return []
    edges = np.diff(np.concatenate([[0], flag.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t[a]), float(t[b]) + dt) for a, b in zip(starts, ends, strict=True)]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The verb's options (the same names as ``resadapt run``'s)."""
    add_request_arguments(parser, controller_help="the robot's controller; it must have a "
                                                  "residual step", set_example="learner.window=10")
    parser.add_argument("--out", type=Path, default=None,
                        help="run folder (default runs/diagnose-<name>)")
    parser.add_argument("--window", default=None, metavar="T0,T1",
                        help="time window [s] of the figure and the summary's statistics; "
                             "default: the whole run")


def diagnose_command(args) -> int:
    """``resadapt diagnose``: run, record, write the folder, print one line."""
    window = parse_window(args.window)
    request = request_from_arguments(args)
    outcome, _, out_dir = diagnose(request, args.out, window)
    s, diag = outcome.summary, outcome.summary["diagnosis"]
    status = f"fell at {s['survived_s']:.2f} s" if s["fell"] else f"ran {s['survived_s']:.2f} s"
    errors = ", ".join(f"{r['prediction_error_rms']:.3g}" for r in diag["rows"])
    over = "" if window is None else f" over {window[0]:g}-{window[1]:g} s"
    print(f"{s['robot']} {s['controller']} {s['scenario']}: {status}; learned {diag['learned']}, "
          f"refused {diag['refused']}, skipped {diag['skipped']}, fallbacks {diag['fallbacks']}; "
          f"rms label - prediction per row{over} [{errors}]; -> {out_dir}")
    return 0
