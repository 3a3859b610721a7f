"""A dependency-free progress bar on standard error for the command line."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """Draws ``label [#####-----]  50%  3.2 s, ~3.1 s left`` on a terminal; on a pipe, a line after
    the first second, then every ``every`` seconds, and one when a label is done.

    Call the instance as ``bar(label, done, total)`` (or ``bar(label, done, total, note)``, a note
    such as failures and rate after the time); call :meth:`close` at the end.
    """

    def __init__(self, stream=None, width: int = 30, enabled: bool = True, every: float = 10.0):
        self.stream = sys.stderr if stream is None else stream
        self.width = width
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self._label = None
        self._last_draw = 0.0
        self._started = time.perf_counter()
        self._starts: dict[str, float] = {}  # a phase's start, while it is not done
        self.every = every
        self._next_line = 1.0

    def __call__(self, label: str, done: int, total: int, note: str = "") -> None:
        if not self.enabled:
            return
        if label != self._label:
            if self._label is not None and self.tty:
                self.stream.write("\n")
            self._label = label
            # Phases may interleave (the figures drawn while the 3-D page is written): each is timed
            # from its own first call.
            self._started = self._starts.setdefault(label, time.perf_counter())
            self._next_line = 1.0
        now = time.perf_counter()
        elapsed = now - self._started
        finished = done >= total
        if finished:
            self._starts.pop(label, None)
        left = f", ~{elapsed * (total - done) / done:.0f} s left" if 0 < done < total else ""
        left += f"  {note}" if note else ""
        if self.tty and (finished or now - self._last_draw > 0.1):
            filled = int(self.width * done / max(total, 1))
            self.stream.write(f"\r{label:<22} [{'#' * filled}{'-' * (self.width - filled)}] "
                              f"{100 * done / max(total, 1):3.0f}%  {elapsed:5.1f} s{left}   ")
            self.stream.flush()
            self._last_draw = now
        elif not self.tty and finished:
            self.stream.write(f"{label}: done in {elapsed:.1f} s" + (f"  {note}" if note else "") + "\n")
            self.stream.flush()
        elif not self.tty and elapsed >= self._next_line:
            self.stream.write(f"{label}: {100 * done / max(total, 1):.0f}% after {elapsed:.0f} s{left}\n")
            self.stream.flush()
            self._next_line = elapsed + self.every

    def close(self) -> None:
        if self.tty and self._label is not None:
            self.stream.write("\n")
            self.stream.flush()


def stopped(bar: "ProgressBar", stop: BaseException, kept: str, resume: str) -> int:
    """After a Ctrl-C or SIGTERM stopped a resumable command: the bar closed, one line saying what
    is kept and how to go on, and the exit status (130 or 143)."""
    bar.close()
    said = "interrupted" if isinstance(stop, KeyboardInterrupt) else "terminated"
    print(f"exosmc: {said}; {kept}; continue with {resume}", file=sys.stderr)
    return 130 if isinstance(stop, KeyboardInterrupt) else 143
