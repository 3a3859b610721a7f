"""How long a newcomer waits: the commands as a user runs them, process start to exit, warm.

Run: ``python benchmarks/bench_commands.py [--repeats 3]``. Each command runs once first (which
fills the compiled-code and task caches, as any first run does), then ``--repeats`` times; it
prints the median and the range of the repeats' wall times, beside the target of each:

- ``exosmc paper --out DIR``: at most 5 s;
- ``exosmc compare --out DIR`` (every controller): at most 7 s;
- ``exosmc campaign --export --out DIR`` of a finished 20-run campaign of every controller (160
  rows): at most 5 s.

Wall times on a shared machine move by tens of percent between runs; the median of a few repeats
is what to read (there is no bare baseline for a whole command: the imports, the task, the runs,
the figures and the files are all the user's wait).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: (what, the command's arguments after ``exosmc``, target s); ``{out}`` is a fresh directory,
#: ``{campaign}`` the finished campaign.
COMMANDS = (
    ("exosmc paper", ["paper", "--out", "{out}"], 5.0),
    ("exosmc compare", ["compare", "--out", "{out}"], 7.0),
    ("exosmc campaign --export (20 runs x 8 controllers)", ["campaign", "--export", "--out", "{campaign}"], 5.0),
)


def exosmc(args: list[str]) -> float:
    """Wall seconds of one ``exosmc ARGS`` process, start to exit (it must succeed)."""
    command = [sys.executable, "-c", "import sys; from exosmc.cli import main; sys.exit(main())", *args, "--no-progress"]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"})
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"exosmc {' '.join(args)} failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    return wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        campaign = str(Path(tmp) / "campaign")
        exosmc(["campaign", "--runs", "20", "--out", campaign])
        print(f"{'command':<52} {'median s':>8} {'range s':>13} {'target s':>8}")
        for what, argv, target in COMMANDS:
            times = []
            for repeat in range(args.repeats + 1):
                out = str(Path(tmp) / f"out-{len(times)}-{time.monotonic_ns()}")
                wall = exosmc([a.format(out=out, campaign=campaign) for a in argv])
                if repeat:  # the first fills the caches
                    times.append(wall)
            print(f"{what:<52} {statistics.median(times):8.2f} {min(times):6.2f}-{max(times):<6.2f} {target:8.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
