"""``resadapt report DIR``: figures (PNG and PDF) and a Markdown ``report.md`` from saved results.

A run folder (``summary.json``, ``series.npz``, ``config.json``) gets its time-series figure and
a table of its summary. A sweep folder (``results.csv``, ``sweep.json``) gets an outcome
matrix (conditions x controllers, coloured by the share of the run spent walking, the fall time
written in the cell), for every swept key that lies on a number line (a number, or a vector that
varies along one axis such as ``push.force`` = ``0,20,0`` ... ``0,200,0``) survived time and
the metrics the robot's spec declares against that key (one line per controller and other
condition; mean over seeds with a min/max band; units on both axes), grouped bars when no key
does, and tables with one row per condition and one column per controller. A sweep that is
still running, or has failed cells, reports what it has. A suite folder (``suite.json``) gets
its leaderboard and the report of each robot's sweep.

A missing, partial or corrupt folder is a RunFolderError naming the problem (exit status 2).
"""

from __future__ import annotations

import math
import re
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from resadapt.experiments.artifacts import (
    RunFolderError,
    atomic_write_bytes,
    read_json,
    read_series,
)
from resadapt.experiments.table import read_table

SUMMARY_KEYS = ("robot", "controller", "scenario", "seed", "duration_s", "survived_s", "fell",
                "metrics")


def report_command(path: Path) -> int:
    path = Path(path)
    report = make_report(path)
    print(f"report: {report}")
    return 0


def make_report(path: Path) -> Path:
    """Write the report of a run or sweep folder; returns the path of ``report.md``."""
    path = Path(path)
    if not path.exists():
        raise RunFolderError(f"no such folder: {path}")
    if not path.is_dir():
        raise RunFolderError(f"{path} is not a folder (expected a run or sweep folder)")
    if (path / "suite.json").exists():  # a suite folder: one sweep per robot
        return report_suite(path)
    if (path / "results.csv").exists() or (path / "sweep.json").exists():
        return report_sweep(path)
    if any((path / n).exists() for n in ("summary.json", "series.npz", "config.json")):
        return report_run(path)
    raise RunFolderError(f"{path} is neither a run folder (summary.json) "
                         "nor a sweep folder (results.csv)")


def report_suite(path: Path) -> Path:
    """The leaderboard of a ``resadapt suite`` folder and the report of each robot's sweep."""
    from resadapt.experiments.suite.leaderboard import write_leaderboard

    board = write_leaderboard(path)
    for sub in sorted(p for p in path.iterdir() if (p / "sweep.json").is_file()):
        report_sweep(sub)
    return board


def _write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def _fmt(value: Any) -> str:
    if value is None or value == "":
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isnan(value):
            return ""
        return f"{value:.4g}"
    return str(value)


def _md_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    def cell(v: Any) -> str:
        return _fmt(v).replace("|", "\\|")

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- run folders


def load_run(run_dir: Path) -> tuple[dict, dict[str, np.ndarray], dict]:
    """(summary, series, config) of a complete run folder, checked; RunFolderError otherwise."""
    run_dir = Path(run_dir)
    if not (run_dir / "summary.json").exists():
        raise RunFolderError(f"incomplete run folder {run_dir}: summary.json missing "
                             "(the run did not finish?)")
    summary = read_json(run_dir / "summary.json")
    if not isinstance(summary, dict):
        raise RunFolderError(f"corrupt {run_dir / 'summary.json'}: not a JSON object")
    missing = [k for k in SUMMARY_KEYS if k not in summary]
    if missing:
        raise RunFolderError(f"corrupt {run_dir / 'summary.json'}: missing {', '.join(missing)}")
    config = read_json(run_dir / "config.json")
    # files of two different runs (a folder written over by an older resadapt and killed)
    torn = [k for k in ("robot", "controller", "seed", "duration_s")
            if isinstance(config, dict) and k in config and config[k] != summary.get(k)]
    if torn:
        raise RunFolderError(f"torn run folder {run_dir}: config.json and summary.json "
                             f"disagree on {', '.join(torn)}")
    series = read_series(run_dir / "series.npz")
    if "t" not in series:
        raise RunFolderError(f"corrupt {run_dir / 'series.npz'}: no time channel 't'")
    n = len(series["t"])
    for name, values in series.items():
        if values.ndim == 0 or len(values) != n:
            raise RunFolderError(f"corrupt {run_dir / 'series.npz'}: channel {name!r} has "
                                 f"{len(values) if values.ndim else 0} samples, t has {n}")
    return summary, series, config


def _verdict(summary: Mapping) -> str:
    if summary.get("fell"):
        return f"fell at {float(summary['survived_s']):.2f} s ({summary.get('fall_reason')})"
    if summary.get("stalled"):
        return (f"stalled at {float(summary['stalled_at_s']):.2f} s, upright "
                f"{float(summary['survived_s']):.2f} s")
    return f"completed {float(summary['survived_s']):.2f} s"


def report_run(run_dir: Path) -> Path:
    from resadapt.experiments.plots import plot_run

    run_dir = Path(run_dir)
    summary, series, _ = load_run(run_dir)
    png = plot_run(run_dir, series, summary)
    s = summary
    overrides = s.get("overrides") or {}
    md = [f"# {s['robot']} {s['controller']} {s['scenario']} (seed {s['seed']})\n",
          f"{_verdict(s)} of {float(s['duration_s']):.2f} s.\n"]
    if overrides:
        md.append("Overrides: " + ", ".join(f"`{k}={v}`" for k, v in overrides.items()) + "\n")
    rows = [(k, v) for k, v in (s.get("metrics") or {}).items()]
    rows += [("qp_failures", s.get("qp_failures")), ("rejected_samples", s.get("rejected_samples"))]
    rows += [(f"timing.{k}", v) for k, v in (s.get("timing") or {}).items()]
    md += ["## Summary\n", _md_table(("quantity", "value"), rows)]
    if png is not None:
        md += ["## Time series\n", f"![time series]({png.name}) ([PDF]({png.stem}.pdf))\n"]
    if (run_dir / "video.mp4").exists():
        md.append("Video: [video.mp4](video.mp4)\n")
    out = run_dir / "report.md"
    _write_text(out, "\n".join(md))
    return out


# ----------------------------------------------------------------------------- sweep folders


def _number(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def _is_numeric(values: Sequence[str]) -> bool:
    return all(math.isfinite(_number(v)) for v in values)


def _sorted_values(values: Sequence[str]) -> list[str]:
    unique = list(dict.fromkeys(values))
    return sorted(unique, key=_number) if _is_numeric(unique) else unique


def _columns_between(header: list[str], first: str, last: str) -> list[str]:
    try:
        return header[header.index(first) + 1:header.index(last)]
    except ValueError:
        raise RunFolderError(f"results.csv header lacks {first!r} or {last!r}") from None


def load_sweep(sweep_dir: Path) -> dict[str, Any]:
    """The sweep's manifest (if present), table header, rows and derived names, checked."""
    sweep_dir = Path(sweep_dir)
    table = sweep_dir / "results.csv"
    manifest = read_json(sweep_dir / "sweep.json") if (sweep_dir / "sweep.json").exists() else {}
    if not isinstance(manifest, dict):
        raise RunFolderError(f"corrupt {sweep_dir / 'sweep.json'}: not a JSON object")
    if not table.exists():
        raise RunFolderError(f"incomplete sweep folder {sweep_dir}: results.csv missing "
                             "(no cell has finished yet?)")
    header, rows, _ = read_table(table)
    grid_keys = manifest.get("grid_keys") or _columns_between(header, "scenario", "seed")
    metrics = manifest.get("metric_names") or _columns_between(header, "fall_reason",
                                                               "qp_failures")
    missing = [k for k in ("controller", "scenario", "seed", "survived_s", *grid_keys, *metrics)
               if k not in header]
    if missing:
        raise RunFolderError(f"corrupt {table}: columns {', '.join(missing)} missing")
    return {"manifest": manifest, "header": header, "rows": rows, "grid_keys": list(grid_keys),
            "metrics": list(metrics), "total": len(manifest.get("cells", [])) or len(rows),
            "name": manifest.get("name") or sweep_dir.name}


def _stats(values: Sequence[float]) -> tuple[float, float, float]:
    arr = np.array([v for v in values if math.isfinite(v)], float)
    if arr.size == 0:
        return (math.nan,) * 3
    return float(arr.mean()), float(arr.min()), float(arr.max())


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)


AXIS_NAMES = "xyz"


def numeric_axis(values: Sequence[str]) -> tuple[int | None, dict[str, float]] | None:
    """How a swept key's values lie on a number line: ``(None, {text: number})`` for numbers,
    ``(i, {text: component i})`` for vectors (``0,20,0``) that differ in one component only,
    None otherwise."""
    if _is_numeric(values):
        return None, {v: _number(v) for v in values}
    vectors = {v: [_number(x) for x in v.split(",")] for v in values}
    sizes = {len(x) for x in vectors.values()}
    if len(sizes) != 1 or sizes == {1} or not all(math.isfinite(x) for vec in vectors.values()
                                                 for x in vec):
        return None
    varying = [i for i in range(sizes.pop()) if len({vec[i] for vec in vectors.values()}) > 1]
    if len(varying) != 1:
        return None
    i = varying[0]
    return i, {v: vec[i] for v, vec in vectors.items()}


def key_unit(robot: str | None, key: str) -> str:
    """The unit of a ``--set`` key: the first ``[...]`` of its help text ("" if none)."""
    from resadapt.config import leaf_keys
    from resadapt.experiments.plots import robot_spec

    spec = robot_spec(robot)
    if spec is None:
        return ""
    helps = {name: help_text for name, _, help_text in leaf_keys(spec.default_config())}
    # a group key (``push``) sets one field of its group (``push.force``)
    name = key if key in helps else next((n for n in helps if n.startswith(key + ".")), None)
    match = re.search(r"\[([^\]]+)\]", helps.get(name, "")) if name else None
    return match.group(1) if match else ""


def _axis_name(key: str, axis: int | None, n: int) -> str:
    if axis is None:
        return key
    return f"{key} {AXIS_NAMES[axis]}" if n <= 3 else f"{key}[{axis}]"


def _condition_label(r: Mapping[str, str], parts: Sequence[str],
                     axes: Mapping[str, tuple[int | None, dict[str, float]] | None],
                     key_units: Mapping[str, str] | None = None) -> str:
    """A condition's readable name: scenario and case as they are, a swept key as
    ``key=value unit`` (a vector swept along one axis as ``push.force y=20 N``)."""
    out = []
    for k in parts:
        if k in ("scenario", "case"):
            out.append(r[k])
            continue
        axis = axes.get(k)
        unit = (key_units or {}).get(k, "")
        unit = f" {unit}" if unit and axis is not None else ""
        if axis is not None and axis[0] is not None:
            n = len(r[k].split(","))
            out.append(f"{_axis_name(k, axis[0], n)}={axis[1][r[k]]:g}{unit}")
        else:
            out.append(f"{k}={r[k]}{unit}")
    return " ".join(out)


def report_sweep(sweep_dir: Path) -> Path:
    from resadapt.experiments.outcomes import Outcome, run_end
    from resadapt.experiments.plots import (
        Curve,
        axis_label,
        plot_outcome_matrix,
        plot_sweep_bars,
        plot_sweep_curves,
        robot_spec,
        units_of,
    )

    sweep_dir = Path(sweep_dir)
    sw = load_sweep(sweep_dir)
    rows, grid_keys = sw["rows"], sw["grid_keys"]
    robot = sw["manifest"].get("robot") or (rows[0]["robot"] if rows else "?")
    spec = robot_spec(robot)
    units = units_of(spec)
    declared = [c for c in (spec.key_metrics if spec is not None else ())
                if c.key in sw["metrics"]]
    # the metrics that matter for this robot (its spec's), else every metric of the table
    metrics = [c.key for c in declared] or list(sw["metrics"])
    titles = {"survived_s": "survived time", **{c.key: c.title for c in declared}}
    units.update({c.key: c.unit for c in declared})
    labels = {"units": units, "titles": titles}
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] != "ok"]
    quantities = ["survived_s", *metrics]
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    controllers = list(dict.fromkeys(sw["manifest"].get("controllers") or [])) or list(
        dict.fromkeys(r["controller"] for r in rows))
    values_of = {k: _sorted_values([r[k] for r in rows]) for k in grid_keys}
    axes = {k: numeric_axis(values_of[k]) if k != "case" else None for k in grid_keys}
    for k, axis in axes.items():  # numeric order along the swept axis
        if axis is not None:
            values_of[k] = sorted(values_of[k], key=lambda v, a=axis: a[1][v])
    varying = [k for k in grid_keys if len(values_of[k]) > 1]
    key_units = {k: key_unit(robot, k) for k in varying if k != "case"}
    parts = (["scenario"] if len(scenarios) > 1 else []) + varying
    figures: list[tuple[str, Path]] = []

    # The outcome matrix: every condition (in spec order, numbers ascending) x controller.
    scenario_rank = {s: i for i, s in enumerate(scenarios)}

    def condition_key(r):
        return (scenario_rank[r["scenario"]] if "scenario" in parts else 0,
                *(values_of[k].index(r[k]) for k in varying))

    conditions: dict[tuple, str] = {}
    for r in sorted(rows, key=condition_key):
        conditions.setdefault(condition_key(r), _condition_label(r, parts, axes, key_units)
                              or r["scenario"])
    ends: dict[tuple, list] = defaultdict(list)
    for r in rows:
        ends[(condition_key(r), r["controller"])].append(run_end(r, sweep_dir))
    outcome = {key: Outcome.of(v) for key, v in ends.items()}
    cond_keys = list(conditions)
    if rows:
        texts = [[outcome.get((c, ctrl), Outcome(())).text() for ctrl in controllers]
                 for c in cond_keys]
        walking = [[outcome.get((c, ctrl), Outcome(())).walking_fraction
                    for ctrl in controllers] for c in cond_keys]
        png = plot_outcome_matrix(sweep_dir, [conditions[c] for c in cond_keys], controllers,
                                  walking, texts, title=f"sweep {sw['name']}: outcome "
                                  "(fell / stalled: median time over seeds)", stem="outcomes")
        if png is not None:
            figures.append(("Outcome per condition", png))

    # Curves against each swept key on a number line; lines = controller x other conditions.
    for key in grid_keys:
        xs, axis = values_of[key], axes[key]
        if len(xs) < 2 or axis is None:
            continue
        to_x = axis[1]
        others = [k for k in parts if k != key]
        groups: dict[tuple, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
        for r in ok:
            label = (r["controller"], *(r[k] for k in others))
            groups[label][r[key]].append(r)
        curves: dict[str, list[Curve]] = {q: [] for q in quantities}
        for label, by_x in sorted(groups.items(), key=lambda item: (
                controllers.index(item[0][0]) if item[0][0] in controllers else 0,
                *(values_of[k].index(v) if k in values_of else scenario_rank.get(v, 0)
                  for k, v in zip(others, item[0][1:], strict=True)))):
            text = " ".join([label[0]] + [_condition_label(dict(zip(others, label[1:],
                                                                    strict=True)), [k], axes,
                                                           key_units) for k in others])
            x_present = [x for x in xs if x in by_x]
            fell = np.array([np.mean([r.get("fell") == "true" for r in by_x[x]])
                             for x in x_present])
            for q in quantities:
                stats = [_stats([_number(r[q]) for r in by_x[x]]) for x in x_present]
                mean, low, high = (np.array(col) for col in zip(*stats, strict=True))
                curves[q].append(Curve(text, np.array([to_x[x] for x in x_present]),
                                       mean, low, high, fell))
        n = len(xs[0].split(",")) if axis[0] is not None else 1
        xname = _axis_name(key, axis[0], n)
        png = plot_sweep_curves(sweep_dir, axis_label(xname, key_unit(robot, key)), quantities,
                                curves, title=f"sweep {sw['name']}: vs {xname} (mean over "
                                "seeds, band min-max, x: a seed fell)",
                                stem=f"sweep_{_slug(key)}", **labels)
        if png is not None:
            figures.append((f"vs {xname}", png))

    # Bars when no swept key lies on a number line (cases, scenarios x controllers).
    if not any(axes[k] is not None and len(values_of[k]) > 1 for k in grid_keys) and ok:
        values: dict[str, dict[tuple[str, str], tuple[float, float, float]]] = {}
        for q in quantities:
            acc: dict[tuple[str, str], list[float]] = defaultdict(list)
            for r in ok:
                acc[(conditions[condition_key(r)], r["controller"])].append(_number(r[q]))
            values[q] = {k: _stats(v) for k, v in acc.items()}
        png = plot_sweep_bars(sweep_dir, [conditions[c] for c in cond_keys], controllers,
                              quantities, values,
                              title=f"sweep {sw['name']} (mean over seeds, whiskers min-max)",
                              **labels)
        if png is not None:
            figures.append(("by condition", png))

    md = [f"# Sweep {sw['name']}\n"]
    desc = sw["manifest"].get("description")
    if desc:
        md.append(f"{desc}\n")
    not_run = max(0, sw["total"] - len(rows))
    md.append(f"Robot `{robot}`; {sw['total']} cells: {len(ok)} ok, {len(failed)} failed"
              + (f", {not_run} not run yet" if not_run else "") + ".\n")
    if rows:
        md.append("## Outcome (conditions x controllers)\n")
        md.append(_md_table(("condition", *controllers),
                            [(conditions[c], *(outcome.get((c, ctrl), Outcome(())).text()
                                               .replace("\n", "; ") for ctrl in controllers))
                             for c in cond_keys]))
    for title, png in figures:
        md += [f"## {title}\n", f"![{title}]({png.name}) ([PDF]({png.stem}.pdf))\n"]
    md.append(_metric_tables(ok, conditions, cond_keys, condition_key, controllers, metrics,
                             titles, units, axis_label))
    if failed:
        md.append("## Failed cells\n")
        md.append(_md_table(("cell_id", "controller", "scenario", *grid_keys, "seed", "error"),
                            [(r["cell_id"], r["controller"], r["scenario"],
                              *(r[k] for k in grid_keys), r["seed"], r["error"])
                             for r in failed]))
    out = sweep_dir / "report.md"
    _write_text(out, "\n".join(md))
    return out


def _metric_tables(ok, conditions, cond_keys, condition_key, controllers, metrics, titles,
                   units, axis_label) -> str:
    """Per metric, conditions (rows, in sweep order) x controllers (columns): the mean over
    seeds, so that a row reads as the comparison at one condition."""
    if not ok:
        return "No finished cells yet.\n"
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in ok:
        groups[(condition_key(r), r["controller"])].append(r)
    seeds = sorted({len(v) for v in groups.values()})
    out = [f"## Metrics (mean over {'/'.join(map(str, seeds))} seeds)\n"]
    for m in ["survived_s", *metrics]:
        out.append(f"### {axis_label(titles.get(m, m), units.get(m))}\n")
        out.append(_md_table(("condition", *controllers), [
            (conditions[c], *(_stats([_number(r[m]) for r in groups.get((c, ctrl), [])])[0]
                              for ctrl in controllers)) for c in cond_keys]))
    return "\n".join(out)
