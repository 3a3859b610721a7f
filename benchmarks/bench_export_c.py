"""Every law's exported C per call, against its kernel's call, on this machine.

Run: ``python benchmarks/bench_export_c.py [--calls 100000]``. For each built-in law, in one process:

1. ``exosmc export c`` of the law (default gains), its harness built with ``make`` (``-std=c99
   -O2``), run on one sample inside the joint ranges: the harness's own median and worst time per call of
   ``--calls`` calls (``clock_gettime`` around each call);
2. the law's kernel called ``--calls`` times from a compiled Numba loop on the same sample (what
   the closed loop does): the mean time per call, the loop's own cost (the same loop calling nothing)
   taken off;

and prints a table: C median, C worst, kernel mean (us) and the ratio C median / kernel mean.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

from exosmc.control import registry
from exosmc.control.export_c import export_files
from exosmc.model import load_robot

@njit(cache=False)
def _calls(law, model, t, q, dq, q_d, dq_d, ddq_d, applied, gains, state, signals, tau, work, count):
    total = 0
    for _ in range(count):
        total += law(model, t, q, dq, q_d, dq_d, ddq_d, applied, gains, state, signals, tau, work)
    return total


@njit(cache=False)
def _empty(tau, count):
    total = 0.0
    for k in range(count):
        total += tau[k % tau.shape[0]]
    return total


def sample(robot):
    """One sample inside the joint ranges, off the reference (every term of the laws is exercised)."""
    lo, hi = robot.joint_limits
    q = (lo + hi) / 2
    return 1.0, q, np.full(robot.n, 0.1), q + 0.01, np.full(robot.n, 0.12), np.full(robot.n, 0.5)


def time_kernel(controller, calls: int) -> float:
    """Mean seconds per call of the kernel from compiled code."""
    k = controller.law_kernel
    t, q, dq, q_d, dq_d, ddq_d = sample(controller.robot)
    state, signals, applied, work = k.run_arrays(controller.initial_state(controller.robot.n))
    tau = np.zeros(controller.robot.n)
    args = (k.function, k.model, t, q, dq, q_d, dq_d, ddq_d, applied, k.gains, state, signals, tau, work)
    _calls(*args, 10)
    _empty(tau, 10)
    start = time.perf_counter()
    _calls(*args, calls)
    spent = time.perf_counter() - start
    start = time.perf_counter()
    _empty(tau, calls)
    loop = time.perf_counter() - start
    return max(spent - loop, 0.0) / calls


def time_c(controller, calls: int, directory: Path) -> tuple[float, float]:
    """(median, worst) seconds per call, from the harness."""
    for name, text in export_files(controller).items():
        text = text.replace("#define CALLS 100000", f"#define CALLS {calls}")
        (directory / name).write_text(text)
    subprocess.run(["make", "-s", "-C", str(directory)], check=True)
    t, q, dq, q_d, dq_d, ddq_d = sample(controller.robot)
    row = np.concatenate([[t], q, dq, q_d, dq_d, ddq_d])
    (directory / "samples.csv").write_text(",".join(repr(float(v)) for v in row) + "\n")
    run = subprocess.run([str(directory / "harness"), str(directory / "samples.csv"), str(directory / "tau.csv")],
                         capture_output=True, text=True, check=True)
    found = re.search(r"median ([0-9.]+) us, worst ([0-9.]+) us", run.stderr)
    return float(found[1]) * 1e-6, float(found[2]) * 1e-6


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=100000)
    args = parser.parse_args(argv)
    robot = load_robot()
    print(f"{'law':<18} {'C median us':>11} {'C worst us':>10} {'kernel us':>9} {'C/kernel':>8}")
    with tempfile.TemporaryDirectory() as work:
        for name in registry.builtin_names():
            controller = registry.make_controller(name, robot)
            directory = Path(work) / name
            directory.mkdir()
            median, worst = time_c(controller, args.calls, directory)
            kernel = time_kernel(controller, args.calls)
            ratio = median / kernel if kernel > 0 else float("nan")
            print(f"{name:<18} {1e6 * median:>11.3f} {1e6 * worst:>10.1f} {1e6 * kernel:>9.3f} {ratio:>8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
