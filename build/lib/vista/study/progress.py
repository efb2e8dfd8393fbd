"""Progress of long runs on a terminal: a bar that redraws in place, and one line per finished trial.

    progress = Progress(total=4000, label="nbv sim_default_0 seed 0")
    progress.advance(50)                       # a redrawn bar on a terminal, nothing in a log file
    progress.note("vista finished: PSNR 24.3")  # always one line (stderr), also in sweep logs
    progress.close()

The bar shows done / total, the elapsed time and a linear ETA; it draws only when the stream is a
terminal (so sweep logs and CI output get the per-trial lines alone) and at most every 0.5 s.
"""

from __future__ import annotations

import sys
import time


def _clock(seconds: float) -> str:
    seconds = int(max(seconds, 0))
    return f"{seconds // 3600:d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class Progress:
    def __init__(self, total: int, label: str, stream=None, *, bar: bool | None = None, width: int = 24):
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.bar = bool(getattr(self.stream, "isatty", lambda: False)()) if bar is None else bar
        self.width = width
        self.done = 0
        self.start = time.perf_counter()
        self._drawn = 0.0

    def line(self) -> str:
        """The bar's text: label, bar, done/total, elapsed and ETA."""
        fraction = min(self.done / self.total, 1.0)
        filled = int(round(fraction * self.width))
        elapsed = time.perf_counter() - self.start
        eta = elapsed * (1 - fraction) / fraction if fraction > 0 else float("nan")
        eta_text = _clock(eta) if fraction > 0 else "?"
        return (f"{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {self.done}/{self.total} "
                f"{_clock(elapsed)} elapsed, ETA {eta_text}")

    def advance(self, count: int = 1) -> None:
        self.done += int(count)
        now = time.perf_counter()
        if self.bar and (now - self._drawn >= 0.5 or self.done >= self.total):
            self._drawn = now
            self.stream.write("\r" + self.line() + "\x1b[K")
            self.stream.flush()

    def note(self, text: str) -> None:
        """One line, above the bar on a terminal."""
        if self.bar:
            self.stream.write("\r\x1b[K")
        self.stream.write(f"{self.label}: {text}\n")
        if self.bar:
            self.stream.write(self.line())
        self.stream.flush()

    def close(self) -> None:
        if self.bar:
            self.stream.write("\n")
            self.stream.flush()
