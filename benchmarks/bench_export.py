"""Speed of a campaign's export (runs.csv, runs.parquet, the figures, summary.json, report.html)
on a synthetic store.

Run: ``python benchmarks/bench_export.py [--rows 100000] [--controllers 5] [--seed 1]``.

It builds, in a temporary directory, the database of a campaign of the ``paper`` scenario with its
default distributions through the package's own API (:meth:`Campaign.create`,
:meth:`CampaignStore.define` and :meth:`CampaignStore.add`): one row per (run, controller), the
parameters of each run its own :meth:`Campaign.draws`, and plausible cells drawn from a seeded
Generator (most runs ``ok`` with a lognormal MSE, some ``diverged`` or ``protective-stop`` with a
stop reason and no MSE, funnel exits for the controller with a funnel). Nothing is simulated.

Then it times :func:`export_campaign` end to end and per phase (its ``timings``), in a fresh
process as ``exosmc campaign --export`` would (``--in-process``: in this one), and prints them,
with a reference time of plain Python work: the speed of a shared machine varies. Target: a few
seconds for 100 000 rows.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from exosmc.experiments.campaign import Campaign, CampaignStore, run_seed
from exosmc.experiments.campaign.export import export_campaign
from exosmc.experiments.campaign.store import DATABASE
from exosmc.experiments.campaign.worker import ROW_COLUMNS

CONTROLLERS = ("ppf-ftsmc", "conventional-smc", "computed-torque", "nftsmc", "sta-tde", "ftsmc", "exponential-smc",
               "slotine-li-smc")
#: Of each controller in turn: (share of diverged runs, share of protective stops), median MSE (m^2).
BEHAVIOUR = ((0.002, 0.01, 2e-7), (0.03, 0.08, 4e-6), (0.0, 0.02, 1e-6), (0.005, 0.03, 5e-7), (0.01, 0.02, 3e-7))
CONDITIONS = ("position", "speed", "torque", "error", "funnel", "jump")


def synthetic_rows(campaign: Campaign, runs: range, rng: np.random.Generator) -> list[dict]:
    """Rows of ``runs`` for every controller of ``campaign``, with its draws as ``params``."""
    rows = []
    names = campaign.names
    for run in runs:
        draws = campaign.draws(run)
        seed = run_seed(campaign.seed, run)
        mass = draws["plant.wearer.body_mass"] / 75.0  # an MSE that grows with the wearer's mass
        for i, name in enumerate(names):
            diverge, stop, median = BEHAVIOUR[i % len(BEHAVIOUR)]
            u = rng.random()
            status = "diverged" if u < diverge else "protective-stop" if u < diverge + stop else "ok"
            finished = status == "ok"
            t_stop = float(rng.uniform(0.01, 8.0))
            row = {c: None for c in ROW_COLUMNS}
            row.update(run=run, controller=name, seed=seed, status=status,
                       joint_rms_max=float(rng.lognormal(np.log(3e-3), 0.5)),
                       joint_max=float(rng.lognormal(np.log(1e-2), 0.5)),
                       torque_rms=float(rng.lognormal(np.log(8.0), 0.3)),
                       torque_peak=float(rng.lognormal(np.log(40.0), 0.3)),
                       chattering=float(rng.lognormal(np.log(500.0), 1.0)),
                       funnel_exits=int(rng.poisson(0.05)) if name == "ppf-ftsmc" else None, params=draws)
            if finished:
                for a in "xyz":
                    row[f"mse_{a}"] = float(median * mass ** 2 * rng.lognormal(0.0, 0.8))
                row["time_in_band"] = float(rng.uniform(0.5, 8.0))
            else:
                row["stop_time"] = t_stop
                if status == "diverged":
                    row["stop_reason"] = (f"the state diverged at t = {t_stop:.4f} s: joint(s) [{rng.integers(1, 8)}] "
                                          f"non-finite or faster than 100 rad/s (controller {name})")
                else:
                    row["stop_reason"] = f"joint {rng.integers(1, 8)} {CONDITIONS[rng.integers(len(CONDITIONS))]}"
            rows.append(row)
    return rows


def build_store(out: Path, rows: int, controllers: int, seed: int) -> int:
    """A campaign directory ``out`` with a database of about ``rows`` rows; returns the rows stored."""
    campaign = Campaign.create(seed=seed, controllers=CONTROLLERS[:controllers], scenario="paper")
    runs = max(1, rows // controllers)
    rng = np.random.default_rng(seed)
    out.mkdir(parents=True)
    with CampaignStore(out / DATABASE) as store:
        store.define(campaign.record(), runs)
        share = 2000  # runs per share, as a campaign's workers would hand them in
        for start in range(0, runs, share):
            store.add(synthetic_rows(campaign, range(start, min(runs, start + share)), rng), "bench:0", 0.0)
    return runs * controllers


#: Run in a fresh process, as ``exosmc campaign --export`` runs: the export of DIR, its timings as JSON.
CHILD = """
import json, sys, time
start = time.perf_counter()
from exosmc.experiments.campaign.export import export_campaign
imported = time.perf_counter()
timings = {}
files = export_campaign(sys.argv[1], timings=timings)
done = time.perf_counter()
print(json.dumps({"timings": timings, "export": done - imported, "process": done - start, "files": files}))
"""


def reference_seconds() -> float:
    """A fixed amount of plain Python work (repr of 10^6 floats), s: how fast the machine is now."""
    values = np.random.default_rng(0).lognormal(size=1_000_000).tolist()
    start = time.perf_counter()
    for value in values:
        repr(value)
    return time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=100_000)
    parser.add_argument("--controllers", type=int, default=5, choices=range(1, len(CONTROLLERS) + 1))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--in-process", action="store_true",
                        help="export in this process (warm: robot, caches) rather than in a fresh one")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "campaign"
        start = time.perf_counter()
        stored = build_store(out, args.rows, args.controllers, args.seed)
        print(f"synthetic store: {stored} rows ({args.controllers} controllers) built in "
              f"{time.perf_counter() - start:.1f} s")
        print(f"machine reference: 10^6 float reprs in {reference_seconds():.2f} s")
        if args.in_process:
            timings: dict = {}
            start = time.perf_counter()
            files = export_campaign(out, timings=timings)
            total, process = time.perf_counter() - start, None
        else:
            child = subprocess.run([sys.executable, "-c", CHILD, str(out)], capture_output=True, text=True, check=True)
            report = json.loads(child.stdout.splitlines()[-1])
            timings, files, total, process = report["timings"], report["files"], report["export"], report["process"]
        width = max(map(len, timings))
        for name, seconds in timings.items():
            print(f"  {name:<{width}}  {seconds:8.3f} s")
        print(f"  {'export_campaign':<{width}}  {total:8.3f} s  ({len(files)} files, "
              f"{sum((out / f).stat().st_size for f in files) / 1e6:.1f} MB)")
        if process is not None:
            print(f"  {'with the imports':<{width}}  {process:8.3f} s  (a fresh process, as exosmc campaign --export)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
