"""A dependency-free progress bar on standard error for the command line."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """Draws ``label [#####-----]  50%  3.2 s`` on a terminal; on a pipe, one line per finished label.

    Call the instance as ``bar(label, done, total)``; call :meth:`close` at the end.
    """

    def __init__(self, stream=None, width: int = 30, enabled: bool = True):
        self.stream = sys.stderr if stream is None else stream
        self.width = width
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self._label = None
        self._last_draw = 0.0
        self._started = time.perf_counter()

    def __call__(self, label: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        if label != self._label:
            if self._label is not None and self.tty:
                self.stream.write("\n")
            self._label = label
            self._started = time.perf_counter()
        now = time.perf_counter()
        finished = done >= total
        if self.tty and (finished or now - self._last_draw > 0.1):
            filled = int(self.width * done / max(total, 1))
            self.stream.write(f"\r{label:<22} [{'#' * filled}{'-' * (self.width - filled)}] "
                              f"{100 * done / max(total, 1):3.0f}%  {now - self._started:5.1f} s")
            self.stream.flush()
            self._last_draw = now
        elif not self.tty and finished:
            self.stream.write(f"{label}: done in {now - self._started:.1f} s\n")
            self.stream.flush()

    def close(self) -> None:
        if self.tty and self._label is not None:
            self.stream.write("\n")
            self.stream.flush()
