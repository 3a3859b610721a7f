"""Ctrl-C and SIGTERM taken at safe points.

Python raises ``KeyboardInterrupt`` wherever the main thread happens to be when a signal comes:
inside a finaliser or a weakref callback (where the exception is printed and dropped), or inside
a C extension calling back into Python (matplotlib turns it into ``ValueError: Invalid affine
transformation matrix``). Within :func:`deferred` (the command line runs every command in it) a
signal only sets a flag, and the interrupt is raised by the next :func:`checkpoint`: between two
calls of the compiled loop, every few hundred samples of the reference loop, after an inverse-
kinematics node, before a file is written, and in every wait for workers. A second signal before
the first was taken is raised at once (an impatient user still stops the process).

Outside :func:`deferred` nothing changes: Ctrl-C raises where it lands, and :func:`checkpoint` costs
one comparison.

Forked children (the sweep's and the campaign's worker processes) start with the default
handlers and no pending interrupt: the driver stops them, they do not defer. Their pools start
them with :func:`worker_started` (Ctrl-C left to the driver; a worker whose driver is gone, even
killed with SIGKILL, exits; one BLAS thread, as the pool has a process a core) and end them
with :func:`stop_pool`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from concurrent.futures import FIRST_COMPLETED, wait

from exosmc.blas import one_thread

#: How long a wait for workers blocks before it looks at the flag again, s.
POLL = 0.2

_DEFERRED = (signal.SIGINT, signal.SIGTERM)
_pending: int | None = None  # the signal number to raise at the next checkpoint
_installed = False


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every ``with`` block cleans up as for Ctrl-C."""


def _exception(signum: int) -> BaseException:
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated()


def _handler(signum, frame) -> None:
    global _pending
    if _pending is not None:  # a second signal before a safe point: stop now
        _pending = None
        raise _exception(signum)
    _pending = signum


def request(signum: int) -> None:
    """Flag ``signum`` (SIGINT or SIGTERM) to be raised at the next checkpoint of the main thread."""
    global _pending
    _pending = signum


def pending() -> int | None:
    """The signal waiting for a checkpoint, or None."""
    return _pending


def checkpoint() -> None:
    """Raise the flagged interrupt (``KeyboardInterrupt`` for SIGINT, :class:`Terminated` for
    SIGTERM) if there is one; a safe point. Only the main thread raises: a worker thread's
    checkpoint does nothing (its run is stopped by the main thread, which waits for it)."""
    global _pending
    if _pending is None or threading.current_thread() is not threading.main_thread():
        return
    signum, _pending = _pending, None
    raise _exception(signum)


@contextlib.contextmanager
def deferred():
    """Within the block, SIGINT and SIGTERM set a flag that :func:`checkpoint` raises; on leaving
    it, the previous handlers are back and a flag never taken is dropped (the work it would have
    stopped was finished). Outside the main thread the block changes nothing."""
    global _installed, _pending
    if threading.current_thread() is not threading.main_thread() or _installed:
        yield
        return
    previous = {signum: signal.signal(signum, _handler) for signum in _DEFERRED}
    _installed, _pending = True, None
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _installed, _pending = False, None


def wait_any(futures, timeout: float | None = None):
    """:func:`concurrent.futures.wait` for the first of ``futures``, at a checkpoint every
    :data:`POLL` s (a blocked wait would otherwise hold a flagged interrupt back until a worker
    finishes). Returns ``(done, not_done)``; ``done`` is empty only after ``timeout``."""
    deadline = None if timeout is None else time.monotonic() + timeout
    futures = set(futures)
    while True:
        checkpoint()
        left = POLL if deadline is None else min(POLL, max(deadline - time.monotonic(), 0.0))
        done, not_done = wait(futures, timeout=left, return_when=FIRST_COMPLETED)
        if done or not futures or (deadline is not None and time.monotonic() >= deadline):
            return done, not_done


#: How often a worker looks whether its driver is still there, s.
PARENT_POLL = 0.5


def worker_started() -> None:
    """A pool worker's initializer: Ctrl-C is the driver's to handle (it stops the workers itself),
    and the worker dies with its driver. A driver killed by SIGKILL runs no handler, so a worker
    that outlived it would go on (a share's CPU and memory) and keep a campaign directory claimed:
    on Linux the kernel sends the worker SIGKILL when the driver dies (``PR_SET_PDEATHSIG``), and
    everywhere a thread sees the driver gone (the worker re-parented) within :data:`PARENT_POLL` s.
    Its BLAS runs on one thread (:func:`exosmc.blas.one_thread`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    one_thread()
    parent = os.getppid()
    _kill_with_parent()
    if os.getppid() != parent or parent == 1:  # the driver died before the kernel could be told
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL)
        os._exit(1)  # nothing to save: rows are stored by the driver only

    threading.Thread(target=watch, name="exosmc-parent-watch", daemon=True).start()


def _kill_with_parent() -> None:
    with contextlib.suppress(OSError, AttributeError, ImportError):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)


def stop_pool(pool) -> None:
    """Cancel what has not started and end a process pool's workers now (an interrupt must not
    leave them running)."""
    pool.shutdown(wait=False, cancel_futures=True)
    processes = list((getattr(pool, "_processes", None) or {}).values())  # no public terminate()
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(timeout=5)


def _after_fork_in_child() -> None:
    global _installed, _pending
    if not _installed:
        return
    _installed, _pending = False, None
    with contextlib.suppress(ValueError):  # not the main thread: nothing of ours to undo there
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)


os.register_at_fork(after_in_child=_after_fork_in_child)

__all__ = ["PARENT_POLL", "POLL", "Terminated", "checkpoint", "deferred", "pending", "request", "stop_pool", "wait_any",
           "worker_started"]
