"""Ctrl-C and SIGTERM are taken at safe points (exosmc.interrupts): a signal inside a draw, a
finaliser or a wait only sets a flag; the next checkpoint raises it; forked workers do not defer.

Each test sends real signals to this process, inside ``interrupts.deferred()``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from types import SimpleNamespace

import pytest
from matplotlib.artist import Artist

from exosmc import interrupts
from exosmc.cli.main import _flag_interrupts
from exosmc.files import write_text
from exosmc.interrupts import Terminated, checkpoint, deferred
from exosmc.plots.style import new_figure, save


def _signal_self(signum: int) -> None:
    os.kill(os.getpid(), signum)
    time.sleep(0.05)  # the Python-level handler runs at the next bytecode of the main thread


@pytest.mark.parametrize("signum, raised", [(signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, Terminated)])
def test_a_signal_is_flagged_and_raised_by_the_next_checkpoint(signum, raised):
    before = signal.getsignal(signum)
    with deferred():
        _signal_self(signum)  # no exception here
        assert interrupts.pending() == signum
        with pytest.raises(raised):
            checkpoint()
        assert interrupts.pending() is None
        checkpoint()  # taken once
    assert signal.getsignal(signum) is before


def test_a_second_signal_before_a_checkpoint_stops_at_once():
    with deferred():
        _signal_self(signal.SIGTERM)
        with pytest.raises(Terminated):
            _signal_self(signal.SIGTERM)
        assert interrupts.pending() is None


def test_a_flag_never_taken_is_dropped_when_the_block_ends():
    with deferred():
        _signal_self(signal.SIGINT)
    assert interrupts.pending() is None
    checkpoint()


def test_outside_the_block_ctrl_c_raises_where_it_lands():
    # Python's own handler (a process started in the background of a shell has SIGINT ignored)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            _signal_self(signal.SIGINT)
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_worker_threads_checkpoint_does_not_raise():
    with deferred():
        interrupts.request(signal.SIGINT)
        with ThreadPoolExecutor(1) as pool:
            pool.submit(checkpoint).result()  # no exception in the thread
        assert interrupts.pending() == signal.SIGINT
        with pytest.raises(KeyboardInterrupt):
            checkpoint()


def test_a_wait_for_workers_is_a_safe_point():
    never = Future()
    with deferred():
        threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGTERM)).start()
        started = time.monotonic()
        with pytest.raises(Terminated):
            interrupts.wait_any([never])
        assert time.monotonic() - started < 0.3 + 3 * interrupts.POLL + 1.0
    done = Future()
    done.set_result(1)
    assert interrupts.wait_any([done, never])[0] == {done}
    assert interrupts.wait_any([never], timeout=0.05) == (set(), {never})


class _SignalsWhileDrawn(Artist):
    """An artist that sends a signal while the figure is being drawn (as a Ctrl-C at any moment of
    a savefig would), once (a constrained layout draws twice); drawing then goes on."""

    def __init__(self, signum):
        super().__init__()
        self.signum = signum

    def draw(self, renderer):
        if self.signum is not None:
            _signal_self(self.signum)
            self.signum = None


def test_ctrl_c_during_a_draw_finishes_the_figure_and_raises_before_the_next_file(tmp_path):
    fig = new_figure()
    ax = fig.add_subplot()
    ax.plot([0, 1], [0, 1])
    ax.add_artist(_SignalsWhileDrawn(signal.SIGINT))
    with deferred():
        save(fig, tmp_path / "a.png")  # the draw is never interrupted half-way
        assert (tmp_path / "a.png").stat().st_size > 1000
        with pytest.raises(KeyboardInterrupt):
            write_text(tmp_path / "b.txt", "next")  # the next file is the safe point
    assert not (tmp_path / "b.txt").exists()
    assert not list(tmp_path.glob(".*tmp-*"))


def test_an_interrupt_dropped_in_a_finaliser_is_flagged_not_raised_in_the_hook():
    """Python prints and drops an exception raised in a weakref callback or __del__ (only a second,
    forcing signal can raise there); the command line's hook flags it for the next safe point, and
    raises nothing itself (an exception inside the hook would be printed as a traceback)."""
    others = []
    hook = _flag_interrupts(others.append)
    with deferred():
        hook(SimpleNamespace(exc_value=Terminated()))
        assert interrupts.pending() == signal.SIGTERM
        with pytest.raises(Terminated):
            checkpoint()
        hook(SimpleNamespace(exc_value=KeyboardInterrupt()))
        assert interrupts.pending() == signal.SIGINT
        with pytest.raises(KeyboardInterrupt):
            checkpoint()
    hook(SimpleNamespace(exc_value=ValueError("x")))
    assert len(others) == 1


def test_a_forked_worker_starts_with_the_default_handlers():
    reader, writer = os.pipe()
    with deferred():
        interrupts.request(signal.SIGINT)
        pid = os.fork()
        if pid == 0:  # the child: report and leave at once, without running pytest's teardown
            ok = (signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
                  and signal.getsignal(signal.SIGINT) is signal.default_int_handler
                  and interrupts.pending() is None)
            os.write(writer, b"1" if ok else b"0")
            os._exit(0)
        os.close(writer)
        answer = os.read(reader, 1)
        os.waitpid(pid, 0)
        os.close(reader)
        assert interrupts.pending() == signal.SIGINT  # the parent's flag is its own
        with pytest.raises(KeyboardInterrupt):
            checkpoint()
    assert answer == b"1"


@pytest.mark.slow
@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_the_command_line_takes_a_signal_during_its_figures_without_a_traceback(tmp_path, signum, status):
    """The signal is sent while exosmc paper draws its figures (after its runs: the progress lines
    say so), where a raw KeyboardInterrupt used to surface as matplotlib's ValueError."""
    out = tmp_path / "paper"
    child = subprocess.Popen([sys.executable, "-c", "import sys; from exosmc.cli import main; sys.exit(main())",
                              "paper", "--duration", "0.3", "--out", str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(child.stderr), daemon=True)
    reader.start()
    deadline = time.time() + 180
    while sum(line.startswith(("ppf-ftsmc: done", "conventional-smc: done")) for line in list(lines)) < 2:
        assert child.poll() is None and time.time() < deadline, "".join(lines)
        time.sleep(0.01)
    child.send_signal(signum)
    child.wait(timeout=60)
    reader.join(timeout=10)
    err = "".join(lines)
    assert "Traceback" not in err and "ValueError" not in err, err
    assert child.returncode in (0, status), err  # 0: the figures were done before the next safe point
    if child.returncode == status:
        assert err.splitlines()[-1].startswith("exosmc: ")


def _blas_threads() -> tuple:
    from threadpoolctl import threadpool_info

    return [(pool["internal_api"], pool["num_threads"]) for pool in threadpool_info()], os.environ.get(
        "OPENBLAS_NUM_THREADS")


def test_a_pool_worker_keeps_blas_to_one_thread():
    """A worker is one process a core: BLAS threads of its own would spin on the other workers' cores."""
    from concurrent.futures import ProcessPoolExecutor

    from threadpoolctl import threadpool_info

    import numpy  # noqa: F401 - its BLAS loaded before the fork, as in a campaign's workers

    with ProcessPoolExecutor(max_workers=1, initializer=interrupts.worker_started) as pool:
        pools, variable = pool.submit(_blas_threads).result()
    assert pools and all(threads == 1 for _, threads in pools), pools
    assert variable == "1"  # and a BLAS loaded later starts with one
    if (os.cpu_count() or 1) > 1 and "OPENBLAS_NUM_THREADS" not in os.environ:
        assert max(p["num_threads"] for p in threadpool_info()) > 1  # the driver's own are left alone
