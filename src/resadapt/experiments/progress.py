"""A dependency-free progress bar for sweeps, on stderr.

Interactive: one line redrawn with ``\\r`` (cells done/total, failures, elapsed, ETA).
Quiet: one log line per finished cell instead, which reads well in CI logs and files.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


def format_duration(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):  # nan / inf
        return "?"
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}h{m:02d}m{s:02d}s" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


class Progress:
    """Track ``total`` cells of which ``already_done`` were finished by an earlier attempt."""

    BAR_WIDTH = 24

    def __init__(
        self,
        total: int,
        already_done: int = 0,
        already_failed: int = 0,
        quiet: bool = False,
        stream: TextIO | None = None,
        label: str = "sweep",
    ):
        self.total = total
        self.done = already_done
        self.failed = already_failed
        self.skipped = already_done
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stderr
        self.label = label
        self.start = time.monotonic()
        self._drawn = False

    @property
    def eta_s(self) -> float:
        new = self.done - self.skipped
        if new <= 0:
            return float("nan")
        elapsed = time.monotonic() - self.start
        return elapsed / new * (self.total - self.done)

    def line(self) -> str:
        frac = self.done / self.total if self.total else 1.0
        filled = int(round(frac * self.BAR_WIDTH))
        bar = "#" * filled + "." * (self.BAR_WIDTH - filled)
        elapsed = format_duration(time.monotonic() - self.start)
        eta = format_duration(self.eta_s) if self.done < self.total else "0s"
        return (f"{self.label} [{bar}] {self.done}/{self.total} cells, {self.failed} failed, "
                f"elapsed {elapsed}, ETA {eta}")

    def begin(self) -> None:
        if self.quiet:
            print(f"{self.label}: {self.total} cells, {self.skipped} already done",
                  file=self.stream, flush=True)
        else:
            self._draw()

    def update(self, cell_id: str, status: str, detail: str = "") -> None:
        self.done += 1
        self.failed += status != "ok"
        if self.quiet:
            print(f"{self.label}: {self.done}/{self.total} {cell_id} {status}"
                  + (f" {detail}" if detail else ""), file=self.stream, flush=True)
        else:
            self._draw()

    def end(self) -> None:
        if not self.quiet and self._drawn:
            self.stream.write("\n")
            self.stream.flush()

    def _draw(self) -> None:
        self.stream.write("\r" + self.line() + "\x1b[K" if self._isatty() else "\r" + self.line())
        self.stream.flush()
        self._drawn = True

    def _isatty(self) -> bool:
        try:
            return self.stream.isatty()
        except (AttributeError, ValueError):
            return False
