"""The results table of a sweep: one CSV row per cell, appended and fsynced as cells finish.

A sweep can be killed at any moment, so the reader is forgiving in exactly one way: a last line
without its newline (a row cut short by the kill) is dropped, and :func:`repair` truncates it
away before more rows are appended. Anything else that does not parse (a wrong header, a row with
the wrong number of fields in the middle of the file) is corruption and raises
:class:`~resadapt.experiments.artifacts.RunFolderError`.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from resadapt.experiments.artifacts import RunFolderError, atomic_write_bytes

STATUSES = ("ok", "failed")


def _clean(value: Any) -> Any:
    """Cell text on one line: control characters (newlines in error messages) become spaces."""
    if value is None:
        return ""
    if isinstance(value, str):
        return "".join(" " if ch < " " or ch == "\x7f" else ch for ch in value)
    return value


def _line(values: Sequence[Any]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_clean(v) for v in values])
    return buf.getvalue()


def read_table(path: Path) -> tuple[list[str], list[dict[str, str]], int]:
    """(header, rows, n_dropped) of the CSV at ``path``; a cut-short last line is dropped."""
    path = Path(path)
    if not path.is_file():
        raise RunFolderError(f"missing {path.name} in {path.parent}")
    try:
        text = path.read_bytes().decode()
    except UnicodeDecodeError as exc:
        raise RunFolderError(f"corrupt {path}: {exc}") from None
    pieces = text.split("\n")  # rows never hold a newline (see _clean), so one row = one line
    lines = [p + "\n" for p in pieces[:-1]] + ([pieces[-1]] if pieces[-1] else [])
    if not lines or not lines[0].endswith("\n"):
        raise RunFolderError(f"corrupt {path}: no header line")
    header = next(csv.reader([lines[0]]))
    if "cell_id" not in header or "status" not in header:
        raise RunFolderError(f"corrupt {path}: header lacks cell_id/status: {lines[0].strip()!r}")
    rows, dropped = [], 0
    for number, line in enumerate(lines[1:], start=2):
        last = number == len(lines)
        fields = next(csv.reader([line]), [])
        complete = line.endswith("\n") and len(fields) == len(header)
        if complete:
            row = dict(zip(header, fields, strict=False))
            complete = row["status"] in STATUSES
        if not complete:
            if last:  # a row cut short by an interrupted write
                dropped += 1
                continue
            raise RunFolderError(f"corrupt {path}: line {number} does not match the header")
        rows.append(row)
    return header, rows, dropped


class ResultsTable:
    """Append-only CSV table with a fixed header; each row is flushed and fsynced."""

    def __init__(self, path: Path, header: Sequence[str]):
        self.path = Path(path)
        self.header = list(header)

    def open(self) -> dict[str, dict[str, str]]:
        """Create the file, or check and repair an existing one; returns rows by cell_id."""
        if not self.path.exists():
            atomic_write_bytes(self.path, _line(self.header).encode())
            return {}
        header, rows, dropped = read_table(self.path)
        if header != self.header:
            raise RunFolderError(
                f"{self.path} has different columns than this sweep writes; "
                "it belongs to another spec (use a new --out)"
            )
        if dropped:
            self.rewrite(rows)
        return {row["cell_id"]: row for row in rows}

    def append(self, row: Mapping[str, Any]) -> None:
        line = _line([row.get(col) for col in self.header])
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(line)
            fh.flush()
            os.fsync(fh.fileno())

    def rewrite(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Replace the table atomically by ``rows`` (in the given order)."""
        text = _line(self.header) + "".join(
            _line([row.get(col) for col in self.header]) for row in rows
        )
        atomic_write_bytes(self.path, text.encode())
