"""``resadapt report DIR``: figures (PNG and PDF) and a Markdown ``report.md`` from saved results.

A run folder (``summary.json``, ``series.npz``, ``config.json``) gets its time-series figure and
a table of its summary. A sweep folder (``results.csv``, ``sweep.json``) gets, for every swept
numeric key, survived time and each metric against that key (one line per controller and per
value of the other swept keys; mean over seeds with a min/max band), grouped bars when nothing
numeric was swept, and tables of the aggregated results and of the failed cells. A sweep that
is still running, or has failed cells, reports what it has.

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
    if (path / "results.csv").exists() or (path / "sweep.json").exists():
        return report_sweep(path)
    if any((path / n).exists() for n in ("summary.json", "series.npz", "config.json")):
        return report_run(path)
    raise RunFolderError(f"{path} is neither a run folder (summary.json) "
                         "nor a sweep folder (results.csv)")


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


def report_sweep(sweep_dir: Path) -> Path:
    from resadapt.experiments.plots import (
        Curve,
        plot_sweep_bars,
        plot_sweep_curves,
        robot_spec,
        titles_of,
        units_of,
    )

    sweep_dir = Path(sweep_dir)
    sw = load_sweep(sweep_dir)
    rows, grid_keys, metrics = sw["rows"], sw["grid_keys"], sw["metrics"]
    robot = sw["manifest"].get("robot") or (rows[0]["robot"] if rows else "?")
    spec = robot_spec(robot)
    labels = {"units": units_of(spec), "titles": titles_of(spec)}
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] != "ok"]
    quantities = ["survived_s", *metrics]
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    values_of = {k: _sorted_values([r[k] for r in rows]) for k in grid_keys}
    figures: list[tuple[str, Path]] = []

    # Curves against each swept numeric key; lines = controller x scenario x other keys.
    for key in grid_keys:
        xs = values_of[key]
        if len(xs) < 2 or not _is_numeric(xs):
            continue
        others = [k for k in grid_keys if k != key]
        groups: dict[tuple, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
        for r in ok:
            label = (r["controller"], r["scenario"], *(r[k] for k in others))
            groups[label][r[key]].append(r)
        curves: dict[str, list[Curve]] = {q: [] for q in quantities}
        for label, by_x in groups.items():
            text = " ".join([label[0]] + ([label[1]] if len(scenarios) > 1 else [])
                            + [f"{k}={v}" for k, v in zip(others, label[2:], strict=False)
                               if len(values_of[k]) > 1])
            x_present = [x for x in xs if x in by_x]
            fell = np.array([np.mean([r.get("fell") == "true" for r in by_x[x]])
                             for x in x_present])
            for q in quantities:
                stats = [_stats([_number(r[q]) for r in by_x[x]]) for x in x_present]
                mean, low, high = (np.array(col) for col in zip(*stats, strict=True))
                curves[q].append(Curve(text, np.array([_number(x) for x in x_present]),
                                       mean, low, high, fell))
        png = plot_sweep_curves(sweep_dir, key, quantities, curves,
                                title=f"sweep {sw['name']}: vs {key} (mean over seeds, "
                                      "band min-max, x: fell)", stem=f"sweep_{_slug(key)}",
                                **labels)
        if png is not None:
            figures.append((f"vs {key}", png))

    # Bars when nothing numeric was swept (e.g. scenarios x controllers).
    if not figures and ok:
        group_keys = [k for k in grid_keys if len(values_of[k]) > 1]

        def group_of(r: dict) -> str:
            parts = ([r["scenario"]] if len(scenarios) > 1 or not group_keys else [])
            return " ".join(parts + [f"{k}={r[k]}" for k in group_keys]) or r["scenario"]

        group_names = list(dict.fromkeys(group_of(r) for r in rows))
        values: dict[str, dict[tuple[str, str], tuple[float, float, float]]] = {}
        for q in quantities:
            acc: dict[tuple[str, str], list[float]] = defaultdict(list)
            for r in ok:
                acc[(group_of(r), r["controller"])].append(_number(r[q]))
            values[q] = {k: _stats(v) for k, v in acc.items()}
        png = plot_sweep_bars(sweep_dir, group_names, controllers, quantities, values,
                              title=f"sweep {sw['name']} (mean over seeds, whiskers min-max)",
                              **labels)
        if png is not None:
            figures.append(("by group", png))

    md = [f"# Sweep {sw['name']}\n"]
    desc = sw["manifest"].get("description")
    if desc:
        md.append(f"{desc}\n")
    not_run = max(0, sw["total"] - len(rows))
    md.append(f"Robot `{robot}`; {sw['total']} cells: {len(ok)} ok, {len(failed)} failed"
              + (f", {not_run} not run yet" if not_run else "") + ".\n")
    md.append(_aggregate_table(ok, grid_keys, metrics, values_of))
    for title, png in figures:
        md += [f"## {title}\n", f"![{title}]({png.name}) ([PDF]({png.stem}.pdf))\n"]
    if failed:
        md.append("## Failed cells\n")
        md.append(_md_table(("cell_id", "controller", "scenario", *grid_keys, "seed", "error"),
                            [(r["cell_id"], r["controller"], r["scenario"],
                              *(r[k] for k in grid_keys), r["seed"], r["error"])
                             for r in failed]))
    out = sweep_dir / "report.md"
    _write_text(out, "\n".join(md))
    return out


def _aggregate_table(ok: Sequence[dict], grid_keys: Sequence[str], metrics: Sequence[str],
                     values_of: Mapping[str, Sequence[str]]) -> str:
    """Mean over seeds per (scenario, grid point, controller), min-max of survived time."""
    if not ok:
        return "No finished cells yet.\n"
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in ok:
        groups[(r["scenario"], *(r[k] for k in grid_keys), r["controller"])].append(r)

    first_seen = {key: i for i, key in reversed(list(enumerate(groups)))}
    scenario_rank = {s: i for i, s in enumerate(dict.fromkeys(r["scenario"] for r in ok))}
    controller_rank = {c: i for i, c in enumerate(dict.fromkeys(r["controller"] for r in ok))}

    def order(item):  # spec order: scenario, grid values (numeric order), controller
        key = item[0]
        ranks = [values_of[k].index(v) if v in values_of[k] else 0
                 for k, v in zip(grid_keys, key[1:-1], strict=False)]
        return (scenario_rank[key[0]], *ranks, controller_rank[key[-1]], first_seen[key])

    table_rows = []
    for key, members in sorted(groups.items(), key=order):
        surv = _stats([_number(r["survived_s"]) for r in members])
        fell = sum(r.get("fell") == "true" for r in members)
        table_rows.append((*key, len(members), f"{surv[0]:.3g} ({surv[1]:.3g}-{surv[2]:.3g})",
                           f"{fell}/{len(members)}",
                           *(_stats([_number(r[m]) for r in members])[0] for m in metrics)))
    header = ("scenario", *grid_keys, "controller", "seeds", "survived_s (min-max)", "fell",
              *metrics)
    return "## Results (mean over seeds)\n\n" + _md_table(header, table_rows)
