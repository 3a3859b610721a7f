"""Figures (and other files) written side by side: every other one in a forked process, where there
are two cores."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import time

from exosmc.interrupts import POLL, checkpoint


@contextlib.contextmanager
def phase(timings: dict | None, name: str):
    """Add the wall time of the ``with`` block to ``timings[name]`` (nothing if ``timings`` is None)."""
    start = time.perf_counter()
    try:
        yield
    finally:
        if timings is not None:
            timings[name] = timings.get(name, 0.0) + time.perf_counter() - start


#: Figures drawn in a second process when there are at least this many and two cores.
PARALLEL_FIGURES = 4


def draw_figures(jobs: list, timings: dict | None = None, alongside=None):
    """Draw each figure of ``jobs`` ((file name, draw) pairs, independent of one another; a job may
    write any files, a run's directory say, whole or not at all).

    A figure costs matplotlib about 0.3-1 s whatever the data (layout, ticks, text), most of a
    report's or a small campaign's export: on a machine of two cores or more, some figures are drawn
    by a forked process, the same code on the same data (the same pixels), while this one draws the
    rest (the second process takes every other one, from the second: order them so that the halves
    cost alike). ``alongside``, if given, is this process's own other work (the 3-D page, say), done
    here first while the second process draws; its return value is returned. Each file appears
    whole or not at all either way; if the second process fails, its figures are drawn here (so
    that the error, if any, is this process's)."""
    if len(jobs) < PARALLEL_FIGURES or (os.cpu_count() or 1) < 2:
        done = _alongside(alongside, timings)
        for name, draw in jobs:
            with phase(timings, name):
                draw()
        return done
    mine, theirs = jobs[0::2], jobs[1::2]
    helper = multiprocessing.get_context("fork").Process(target=_draw_and_exit, args=(theirs,), daemon=True)
    helper.start()
    try:
        done = _alongside(alongside, timings)
        for name, draw in mine:
            with phase(timings, name):
                draw()
        with phase(timings, "figures of the second process (waited for)"):
            while helper.is_alive():
                helper.join(timeout=POLL)
                checkpoint()  # a Ctrl-C is taken here too
    except BaseException:
        helper.terminate()
        helper.join()
        raise
    if helper.exitcode != 0:
        for name, draw in theirs:
            with phase(timings, name):
                draw()
    return done


def _alongside(work, timings):
    """``work()``, timed as "alongside" (None without work)."""
    if work is None:
        return None
    with phase(timings, "alongside"):
        return work()


def _draw_and_exit(jobs: list) -> None:
    try:
        for _, draw in jobs:
            draw()
    except BaseException:  # noqa: BLE001 - quietly: the driver draws these again and says what fails
        os._exit(1)
