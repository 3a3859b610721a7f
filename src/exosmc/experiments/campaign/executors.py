"""Where a campaign's shares run, behind one :class:`concurrent.futures.Executor` interface.

- one worker: in this process, as each share is submitted (:class:`InlineExecutor`);
- ``workers`` local processes: :class:`concurrent.futures.ProcessPoolExecutor`;
- Dask distributed (the ``cluster`` extra): a running scheduler (``scheduler="tcp://host:port"``),
  or ``cluster="local"``, a :class:`distributed.LocalCluster` of ``workers`` processes bound to
  ``host`` (loopback unless another address is named), through ``Client.get_executor()``.

The rows do not depend on the executor: each run's numbers come from its seed alone.
"""

from __future__ import annotations

import contextlib
import logging
import signal
from concurrent.futures import Executor, Future, ProcessPoolExecutor

from exosmc.interrupts import stop_pool, worker_started

#: What to install for the Dask executors.
CLUSTER_EXTRA = "pip install 'exosmc[cluster]'"


class MissingExtra(ImportError):
    """A feature needs an optional dependency that is not installed; the message says what to install."""


class InlineExecutor(Executor):
    """Runs each call at ``submit``, in this process (one worker: no processes to start or feed)."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as error:  # noqa: BLE001 - handed to the caller through the future
            future.set_exception(error)
        return future


@contextlib.contextmanager
def _interrupts_ignored():
    """SIGINT ignored while the block starts processes, which inherit it (a Ctrl-C at the terminal
    reaches the whole process group; the workers must leave it to this process, which stops them)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _distributed():
    try:
        import distributed
    except ImportError:
        raise MissingExtra(f"--scheduler and --cluster need Dask distributed, which is not installed: "
                           f"{CLUSTER_EXTRA}") from None
    return distributed


@contextlib.contextmanager
def open_executor(workers: int = 1, *, scheduler: str | None = None, cluster: str | None = None,
                  host: str = "127.0.0.1"):
    """Yield ``(executor, description, slots)``, ``slots`` the calls it runs at once (a Dask
    cluster's threads, counted when it is reached); on leaving, the workers are stopped (at once
    after an exception, an interrupt included, with every share not yet started cancelled).

    Parameters
    ----------
    workers : int
        Local processes, or the LocalCluster's workers (one thread each); ignored with ``scheduler``.
    scheduler : str or None
        Address of a running Dask scheduler, e.g. ``"tcp://10.0.0.5:8786"``.
    cluster : {"local"} or None
        Start a Dask LocalCluster for the campaign.
    host : str
        Address the LocalCluster binds to (default loopback: nothing outside this machine can join).
    """
    if scheduler is not None and cluster is not None:
        raise ValueError("give either a scheduler address or a cluster, not both")
    if scheduler is None and cluster is None:
        if workers == 1:
            yield InlineExecutor(), "in this process", 1
            return
        pool = ProcessPoolExecutor(max_workers=workers, initializer=worker_started)
        try:
            yield pool, f"{workers} local processes", workers
        except BaseException:
            stop_pool(pool)
            raise
        else:
            pool.shutdown()
        return
    if cluster not in (None, "local"):
        raise ValueError(f"cluster {cluster!r} is unknown (allowed: local)")
    distributed = _distributed()
    with contextlib.ExitStack() as stack:
        if scheduler is not None:
            client = stack.enter_context(distributed.Client(scheduler, set_as_default=False))
            where = f"the Dask scheduler at {scheduler}"
        else:
            with _interrupts_ignored():  # the workers start ignoring Ctrl-C: it is this process's to handle
                local = stack.enter_context(distributed.LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True, host=host, dashboard_address=None,
                    # CRITICAL: on a Ctrl-C the scheduler may close before a worker's last heartbeat,
                    # which Dask logs at ERROR with a traceback; a share's real failure reaches the
                    # campaign through its future, and is said there in one line
                    silence_logs=logging.CRITICAL))
            client = stack.enter_context(distributed.Client(local, set_as_default=False))
            where = f"a local Dask cluster of {workers} workers on {host}"
        executor = client.get_executor(pure=False)
        slots = sum(w.get("nthreads", 1) for w in client.scheduler_info().get("workers", {}).values())
        try:
            yield executor, f"{where} ({slots} threads)", max(slots, 1)
        finally:
            executor.shutdown(wait=False)  # the client's exit cancels what is still queued
