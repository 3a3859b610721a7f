"""Regenerate the README's measured tables from the commands' own outputs.

    python scripts/readme_tables.py [--check | --print] [--tier single|campaign|tune|strapped|bench|all]
                                    [--only NAME ...] [--keep DIR]

Every measured table of the README sits between two markers::

    <!-- generated: NAME -->
    ...
    <!-- /generated -->

and each ``NAME`` has a generator here, which runs the command the README names (``exosmc paper``,
``exosmc compare``, ``exosmc campaign``, ``exosmc tune``, a benchmark script), reads what it wrote
(``table2.csv``, ``compare.csv``, ``summary.json``, the script's output) and formats the block. The
script rewrites the README's blocks in place (whole or not at all); ``--check`` writes nothing and
exits 1 naming every block that differs, so a test can hold the README to what the commands give.

Tiers, by cost on a 2-core machine: ``single`` (deterministic single runs: Table II, ``compare``,
``device``, the faults; about 2 min, checked by ``tests/test_readme.py``), ``campaign`` (the
``paper`` and ``device`` campaigns, about 6 min), ``strapped`` (the engines' agreement, the strapped
single runs and the strapped campaign, about 40 min), ``tune`` (about 20 min) and ``bench`` (the
benchmarks, about 15 min; their numbers are times on a shared machine, so regenerate them on a
quiet one) and ``tests`` (the test suite's two tiers, timed: about 20 min).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: ``exosmc`` run by this interpreter (whatever else is on PATH).
EXOSMC = (sys.executable, "-c", "import sys; from exosmc.cli import main; sys.exit(main())")
BLOCK = re.compile(r"(<!-- generated: (?P<name>[a-z0-9-]+) -->\n)(?P<body>.*?)(<!-- /generated -->)", re.S)


# ---------------------------------------------------------------------------------------- numbers

def sci(value: float, digits: int) -> str:
    """``4.4e-8``: ``digits`` significant digits, the exponent without padding or plus sign."""
    mantissa, exponent = f"{value:.{digits - 1}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def num(value, digits: int = 3) -> str:
    """A measured number as the README's tables show it: ``digits`` significant digits, fixed from
    0.01 to 1000, whole from 1000 to 10^4, scientific outside; ``–`` for none."""
    if value in (None, ""):
        return "–"
    value = float(value)
    if value != 0 and not 0.01 <= abs(value) < 1e4:
        return sci(value, digits)
    return f"{value:.0f}" if abs(value) >= 1000 else f"{value:.{digits}g}"


def short(value: float) -> str:
    """A number typed from a source (the paper's), as typed: ``8.03e-4``."""
    import numpy as np

    return np.format_float_scientific(float(value), trim="-", exp_digits=1)


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"


# ---------------------------------------------------------------------------------------- commands

class Workspace:
    """A scratch directory the commands write into, each command's output once. A command already
    run into it (``--keep DIR`` again) is read back, not run again: ``<out>.command.json`` says
    which command wrote ``<out>`` and in how long."""

    def __init__(self, path: Path):
        self.path = path
        self.done: dict[str, Path] = {}
        self.wall: dict[Path, float] = {}
        for record in sorted(path.glob("*.command.json")):
            found = json.loads(record.read_text())
            out = path / found["out"]
            self.done[found["key"]] = out
            self.wall[out] = found["wall_s"]

    def run(self, *args: str, config: str | None = None, name: str | None = None) -> Path:
        """``exosmc ARGS --out DIR``, by this interpreter (with ``config``, a TOML text, as ``--config``; ``name``: the
        directory's name, which some tables show): the output directory, run once."""
        key = json.dumps([args, config])
        if key in self.done:
            return self.done[key]
        out = self.path / (name or f"run{len(list(self.path.glob('*.command.json')))}")
        command = [*EXOSMC, *args, "--out", str(out), "--no-progress"]
        if config is not None:
            path = out.with_name(out.name + ".toml")
            path.write_text(config)
            command += ["--config", str(path)]
        started = time.perf_counter()
        _call(command)
        wall = time.perf_counter() - started
        print(f"  exosmc {' '.join(args[:2])} ... {wall:.1f} s", file=sys.stderr)
        out.with_name(out.name + ".command.json").write_text(json.dumps({"key": key, "out": out.name,
                                                                         "wall_s": wall}))
        self.done[key], self.wall[out] = out, wall
        return out


def _call(command: list[str]) -> str:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=ROOT)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} exited {done.returncode}:\n{done.stderr[-2000:]}")
    return done.stdout


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def by_controller(path: Path) -> dict[str, dict]:
    return {row["controller"]: row for row in read_csv(path)}


def display_name(name: str) -> str:
    from exosmc.control import registry

    return registry.display_name(name)


# ---------------------------------------------------------------------------------------- single runs

TORQUE_SENSOR = "[sensors]\ntorque_sensor = true\n"


def table2(ws: Workspace) -> str:
    from exosmc.experiments.paper_reference import PAPER_TABLE_II

    rows = by_controller(ws.run("paper") / "table2.csv")
    lines = []
    for name, label in (("ppf-ftsmc", "PPF-FTSMC"), ("conventional-smc", "conventional SMC")):
        row = rows[name]
        ours = [sci(float(row[f"mse_{a}"]), 2) if row["mse_x"] else f"{row['status']} at {row['stop_time']} s"
                for a in "xyz"]
        lines.append([f"{label}, ours", *ours])
        lines.append([f"{label}, paper", *(short(v) for v in PAPER_TABLE_II[name])])
    return table(["workspace MSE (m²)", "X", "Y", "Z"], lines)


def compare(ws: Workspace) -> str:
    rows = read_csv(ws.run("compare") / "compare.csv")
    header = ["controller", "MSE X (m²)", "MSE Y (m²)", "MSE Z (m²)", "max joint error (rad)",
              "torque peak (N m)", "chattering (N m/s)"]
    cells = [[display_name(r["controller"]), *(num(r[c]) for c in ("mse_x", "mse_y", "mse_z", "joint_max",
                                                                    "torque_peak", "chattering"))] for r in rows]
    return table(header, cells)


def _monitor(row: dict) -> str:
    if row["status"] == "ok":
        return "no stop" + (", no funnel exit" if row["funnel_exits"] == "0" else
                            f", {row['funnel_exits']} funnel exits" if row["funnel_exits"] else "")
    return f"{row['status']} at {float(row['stop_time']):.2f} s: {row['stop_reason']}"


def _mse3(row: dict) -> str:
    return " / ".join(num(row[f"mse_{a}"]) for a in "xyz") if row["mse_x"] else "–"


def _sensed(ws: Workspace, *options: str, config: str = "") -> tuple[dict, dict]:
    """The device runs without and with an exact joint torque sensor. The sensor's reading goes only
    to a law that takes the previous torque (STA-TDE): every other law's row must be the same."""
    plain = by_controller(ws.run("compare", "--scenario", "device", *options, config=config or None) / "compare.csv")
    sensed = by_controller(ws.run("compare", "--scenario", "device", *options, config=TORQUE_SENSOR + config)
                           / "compare.csv")
    for name in plain:
        if name != "sta-tde" and plain[name] != sensed[name]:
            raise RuntimeError(f"the torque sensor changed {name}'s run: the tables would not compare like with like")
    return plain, sensed


def device(ws: Workspace) -> str:
    plain, sensed = _sensed(ws)
    cells = [[display_name(n), _mse3(r), num(r["chattering"]), _monitor(r)] for n, r in plain.items()]
    r = sensed["sta-tde"]
    cells.append([f"{display_name('sta-tde')}, joint torque sensor", _mse3(r), num(r["chattering"]), _monitor(r)])
    return table(["controller", "MSE X / Y / Z (m²)", "chattering (N m/s)", "safety monitor"], cells)


#: The fault table's rows: (what the README calls it, the ``[[faults]]`` table).
FAULTS = (
    ("encoder stuck, joint 2, 2.0-2.3 s", 'kind = "encoder-stuck"\njoint = 2\nstart = 2.0\nduration = 0.3\n'),
    ("encoder dropout, joint 4, 10 ms at 3 s", 'kind = "encoder-dropout"\njoint = 4\nstart = 3.0\nduration = 0.01\n'),
    ("encoder bias 0.01 rad, joint 2, from 2 s", 'kind = "encoder-bias"\njoint = 2\nstart = 2.0\nsize = 0.01\n'),
    ("drive at 50 %, joint 2, 2-4 s", 'kind = "actuator-loss"\njoint = 2\nstart = 2.0\nduration = 2.0\nsize = 0.5\n'),
    ("torque spike 10 N m, joint 4, 50 ms at 3 s",
     'kind = "actuator-spike"\njoint = 4\nstart = 3.0\nduration = 0.05\nsize = 10.0\n'),
    ("spasm 10 N m, joint 2, 4.0-4.3 s", 'kind = "sudden-load"\njoint = 2\nstart = 4.0\nduration = 0.3\nsize = 10.0\n'),
)
#: The laws that finish the device run without a fault (STA-TDE with its torque sensor).
FAULT_LAWS = ("ppf-ftsmc", "computed-torque", "nftsmc", "ftsmc")


def _fault_cell(row: dict, joint: int) -> str:
    if row["status"] == "ok":
        return "ok"
    if row["status"] != "protective-stop":
        return f"{row['status']} at {float(row['stop_time']):.2f} s"
    _, where, kind = row["stop_reason"].split(" ", 2)
    other = f" (joint {where})" if int(where) != joint else ""
    return f"stop {float(row['stop_time']):.2f} s, {kind}{other}"


def faults(ws: Workspace) -> str:
    """Each fault on the device, every law with the joint torque sensor (which only STA-TDE reads:
    :func:`device` checks that on the run without a fault)."""
    cells = []
    laws = ",".join((*FAULT_LAWS, "sta-tde"))
    for label, fault in FAULTS:
        joint = int(re.search(r"joint = (\d)", fault).group(1))
        rows = by_controller(ws.run("compare", "--scenario", "device", "--controllers", laws,
                                    config=f"{TORQUE_SENSOR}\n[[faults]]\n{fault}") / "compare.csv")
        cells.append([label, *(_fault_cell(rows[n], joint) for n in (*FAULT_LAWS, "sta-tde"))])
    header = ["fault", *(display_name(n) for n in FAULT_LAWS), f"{display_name('sta-tde')}, torque sensor"]
    return table(header, cells)


# ---------------------------------------------------------------------------------------- campaigns

def _interval(entry: dict) -> str:
    lo, hi = entry["success_interval"]
    return f"{100 * entry['success_rate']:.0f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def _stops(summary: dict, controller: str) -> str:
    """Why a controller's runs stopped, most frequent first: ``joint 1 funnel (34)`` (a protective stop's
    condition; another status is named)."""
    found = [f for f in summary["failures"] if f["controller"] == controller]
    return ", ".join(f"{f['reason'].removeprefix('protective-stop: ')} ({f['count']})" for f in found)


def _driver(summary: dict, controller: str) -> str:
    """The sampled parameter that rank-correlates most with each axis's MSE, where |rho| >= 0.5."""
    entry = next(e for e in summary["sensitivity"] if e["controller"] == controller)
    found: dict = {}
    for a in "xyz":
        best = entry[f"mse_{a}"]
        if best and abs(best["rho"]) >= 0.5:
            found.setdefault(best["parameter"], []).append(f"{a.upper()} {best['rho']:+.2f}")
    return "; ".join(f"{p} ({', '.join(v)})" for p, v in found.items()) or "none with \\|ρ\\| ≥ 0.5"


def _quantiles(entry: dict, axis: str) -> str:
    q = entry[f"mse_{axis}"]
    return "–" if q["q50"] is None else f"{num(q['q50'], 2)} / {num(q['q90'], 2)}"


def campaign_table(summaries: list[tuple[str, dict]]) -> str:
    """One row per (label suffix, controller) of campaign summaries."""
    header = ["controller", "finished (95 % Wilson)", "why runs stopped", "MSE X median / 90 % (m²)",
              "MSE Y median / 90 %", "MSE Z median / 90 %", "drives the MSE most (Spearman ρ)"]
    cells = []
    for suffix, summary in summaries:
        for e in summary["controllers"]:
            name = e["controller"]
            cells.append([display_name(name) + suffix, _interval(e), _stops(summary, name),
                          *(_quantiles(e, a) for a in "xyz"), _driver(summary, name) if e["ok"] else ""])
    return table(header, cells)


def _campaign(ws: Workspace, runs: int, *options: str, config: str | None = None) -> tuple[dict, float]:
    out = ws.run("campaign", "--runs", str(runs), "--seed", "2023", "--workers", "2", *options, config=config)
    return json.loads((out / "summary.json").read_text()), ws.wall[out]


def _measured(command: str, summaries: list[dict], wall: float, also: str = "") -> str:
    """The line above a campaign's table: the command (and ``also``, what else was run), its rows and
    its wall time."""
    rows = sum(s["rows"] for s in summaries)
    return f"`{command}`{also}: {rows} rows in {wall:.0f} s on 2 processes.\n\n"


def campaign_paper(ws: Workspace) -> str:
    summary, wall = _campaign(ws, 200, "--controllers", "all")
    return _measured("exosmc campaign --runs 200 --controllers all --seed 2023", [summary], wall) + \
        campaign_table([("", summary)])


def campaign_device(ws: Workspace) -> str:
    summary, wall = _campaign(ws, 100, "--controllers", "all", "--scenario", "device")
    sensed, more = _campaign(ws, 100, "--controllers", "sta-tde", "--scenario", "device", config=TORQUE_SENSOR)
    return _measured("exosmc campaign --runs 100 --controllers all --scenario device --seed 2023", [summary, sensed],
                     wall + more, also=", and STA-TDE again with a torque sensor") + \
        campaign_table([("", summary), (", joint torque sensor", sensed)])


# ---------------------------------------------------------------------------------------- the velocity estimators

#: The velocity each observer campaign gives the controllers: (label, [sensors] lines over the device's).
OBSERVERS = (
    ("true velocity", 'velocity = "true"'),
    ("difference, 50 Hz (the device's)", ""),
    ("levant, order 2", 'velocity = "levant"'),
    ("levant, order 1", 'velocity = "levant"\nlevant_order = 1\nlevant_margin = 100.0'),
    ("kalman", 'velocity = "kalman"'),
    ("high-gain", 'velocity = "high-gain"'),
)


def _observer_campaign(ws: Workspace, controllers: str, sensors: str, extra: str = "") -> tuple[dict, Path]:
    config = f"[sensors]\n{sensors}\n{extra}" if sensors or extra else None
    out = ws.run("campaign", "--runs", "100", "--seed", "2023", "--workers", "2", "--controllers", controllers,
                 "--scenario", "device", config=config)
    return json.loads((out / "summary.json").read_text()), out


def _chattering(out: Path) -> dict:
    """Per controller: the chattering (N m/s) of its finished runs, from the campaign's runs.csv."""
    import csv

    import numpy as np

    found: dict = {}
    with open(out / "runs.csv", newline="") as handle:
        for row in csv.DictReader(handle):
            if row["status"] == "ok" and row["chattering"]:
                found.setdefault(row["controller"], []).append(float(row["chattering"]))
    return {name: (float(np.quantile(v, 0.5)), float(np.quantile(v, 0.9))) for name, v in found.items()}


def _observer_rows(label: str, summary: dict, out: Path, suffix: str = "") -> list[list[str]]:
    chattering = _chattering(out)
    rows = []
    for e in summary["controllers"]:
        name = e["controller"]
        chat = chattering.get(name)
        rows.append([display_name(name) + suffix, label, _interval(e), *(_quantiles(e, a) for a in "xyz"),
                     "–" if chat is None else f"{num(chat[0], 3)} / {num(chat[1], 3)}"])
    return rows


def observers(ws: Workspace) -> str:
    """Every built-in controller on the device population (100 runs, seed 2023) with each velocity
    estimate, and STA-TDE with a torque sensor differencing each estimate once (accel_from_dq = 1)
    or the position twice."""
    header = ["controller", "velocity", "finished (95 % Wilson)", "MSE X median / 90 % (m²)", "MSE Y median / 90 %",
              "MSE Z median / 90 %", "chattering median / 90 % (N m/s)"]
    by_law: dict = {}
    rows_total, wall = 0, 0.0
    for label, sensors in OBSERVERS:
        summary, out = _observer_campaign(ws, "all", sensors)
        rows_total, wall = rows_total + summary["rows"], wall + ws.wall[out]
        for row in _observer_rows(label, summary, out):
            by_law.setdefault(row[0], []).append(row)
    sensed = []
    for label, sensors in OBSERVERS[1:]:
        for weight in (0.0, 1.0):
            extra = "torque_sensor = true\n" + ("" if weight == 0.0 else "[controller.sta-tde]\naccel_from_dq = 1.0\n")
            summary, out = _observer_campaign(ws, "sta-tde", sensors, extra)
            rows_total, wall = rows_total + summary["rows"], wall + ws.wall[out]
            how = ", torque sensor, " + ("dq differenced once" if weight else "q differenced twice")
            sensed += _observer_rows(label, summary, out, suffix=how)
    cells = []
    for rows in by_law.values():  # a law that finishes no run with any velocity: one row
        if all(row[2].startswith("0 %") for row in rows):
            cells.append([rows[0][0], f"each of the {len(rows)}", rows[0][2], "–", "–", "–", "–"])
        else:
            cells += rows
    cells += sensed
    return (f"`exosmc campaign --runs 100 --controllers all --scenario device --seed 2023` with each `[sensors] "
            f"velocity`, and STA-TDE with a torque sensor: {rows_total} rows in {wall:.0f} s on 2 processes.\n\n"
            + table(header, cells))


#: The sweep the estimators' defaults were chosen from: each option's values, on a population (seed 7) that is
#: not the table's (seed 2023), so that the table does not measure the defaults on the runs they were fitted to.
OBSERVER_SWEEP = (
    ("difference, 50 Hz", "", None),
    ("true velocity", 'velocity = "true"', None),
    ("kalman", 'velocity = "kalman"', ("kalman_margin", (100.0, 300.0, 1000.0, 3000.0))),
    ("levant, order 2", 'velocity = "levant"', ("levant_margin", (1e3, 1e4, 3e4, 1e5))),
    ("levant, order 1", 'velocity = "levant"\nlevant_order = 1', ("levant_margin", (10.0, 30.0, 100.0, 300.0, 1000.0))),
    ("high-gain", 'velocity = "high-gain"', ("high_gain_epsilon", (0.001, 0.0015, 0.002, 0.003))),
)
SWEEP_RUNS, SWEEP_SEED = 20, 7


def observer_sweep(ws: Workspace) -> str:
    """The PPF-FTSMC on :data:`SWEEP_RUNS` device runs (seed :data:`SWEEP_SEED`) with each estimator at
    each value of its option."""
    rows, wall = [], 0.0
    for label, sensors, option in OBSERVER_SWEEP:
        found = []
        for value in (option[1] if option else (None,)):
            text = sensors + (f"\n{option[0]} = {value!r}" if option else "")
            out = ws.run("campaign", "--runs", str(SWEEP_RUNS), "--seed", str(SWEEP_SEED), "--workers", "2",
                         "--controllers", "ppf-ftsmc", "--scenario", "device",
                         config=f"[sensors]\n{text}\n" if text else None)
            wall += ws.wall[out]
            entry = json.loads((out / "summary.json").read_text())["controllers"][0]
            finished = round(entry["success_rate"] * SWEEP_RUNS)
            found.append(f"{value:g}: {finished}" if option else str(finished))
        rows.append([label, f"`{option[0]}`" if option else "–", ", ".join(found)])
    return (f"`exosmc campaign --runs {SWEEP_RUNS} --controllers ppf-ftsmc --scenario device --seed {SWEEP_SEED}` "
            f"with each estimator at each value of its option: {wall:.0f} s on 2 processes.\n\n"
            + table(["velocity", "option", f"runs finished of {SWEEP_RUNS}, by the option's value"], rows))


def observer_quality(ws: Workspace) -> str:
    return script(["-m", "exosmc.experiments.estimator_quality"])


# ---------------------------------------------------------------------------------------- the strapped wearer

def output_block(*runs: tuple[list[str], str]) -> str:
    """Commands' own printed output as one code block, each command on top of its output."""
    parts = ["$ " + " ".join(command) + "\n" + stdout.rstrip("\n") for command, stdout in runs]
    return "```\n" + "\n\n".join(parts) + "\n```\n"


def _python(argv: list[str]) -> tuple[list[str], str]:
    started = time.perf_counter()
    stdout = _call([sys.executable, *argv])
    print(f"  python {' '.join(argv)} ... {time.perf_counter() - started:.1f} s", file=sys.stderr)
    return ["python", *argv], stdout


def script(*argvs: list[str]) -> str:
    """``python ARGV`` for each (a module or a benchmark script), as a code block of what each printed."""
    return output_block(*(_python(argv) for argv in argvs))


def engine_agreement(ws: Workspace) -> str:
    return script(["-m", "exosmc.experiments.engine_agreement"])


STRAPPED = {"strapped-aligned": "examples/strapped-device-aligned.toml",
            "strapped-misaligned": "examples/strapped-device.toml"}


def strapped_single(ws: Workspace) -> str:
    dirs = [ws.run("compare", "--config", str(ROOT / path), name=name) for name, path in STRAPPED.items()]
    return _call([sys.executable, "-m", "exosmc.experiments.interaction_tables", "compare", *map(str, dirs)])


def strapped_campaign(ws: Workspace) -> str:
    out = ws.run("campaign", "--config", str(ROOT / "examples/strapped-campaign.toml"), "--runs", "200",
                 "--controllers", "ppf-ftsmc,computed-torque,nftsmc,ftsmc", "--workers", "2")
    wall = ws.wall[out]
    summary = json.loads((out / "summary.json").read_text())
    return (_measured("exosmc campaign --config examples/strapped-campaign.toml --runs 200 --controllers "
                      "ppf-ftsmc,computed-torque,nftsmc,ftsmc --workers 2", [summary], wall)
            + _call([sys.executable, "-m", "exosmc.experiments.interaction_tables", "campaign", str(out)]))


# ---------------------------------------------------------------------------------------- tune

FUNNEL_SPACE = """[tune.space]
"controller.ppf-ftsmc.k" = { fixed = 150.0 }
"controller.ppf-ftsmc.lambda" = { fixed = 100.0 }
"controller.ppf-ftsmc.beta_1" = { fixed = 1.0 }
"controller.ppf-ftsmc.beta_2" = { fixed = 1.0 }
"controller.ppf-ftsmc.beta_3" = { fixed = 1.0 }
"sensors.velocity_cutoff" = { low = 10.0, high = 400.0 }
"""
TUNE = ("tune", "--scenario", "device", "--runs", "24", "--validate", "48", "--workers", "2")


def _tune(ws: Workspace, *options: str, config: str | None = None) -> str:
    out = ws.run(*TUNE, *options, config=config)
    wall = ws.wall[out]
    return (f"`exosmc {' '.join(TUNE + options)}`{' with the TOML above' if config else ''}: "
            f"{wall / 60:.1f} min on 2 processes.\n\n"
            + _call([sys.executable, "-m", "exosmc.experiments.tune.table", str(out)]))


def tune_device(ws: Workspace) -> str:
    return _tune(ws, "--controllers", "all", "--trials", "30")


def tune_funnel(ws: Workspace) -> str:
    return _tune(ws, "--controllers", "ppf-ftsmc", "--trials", "40", config=FUNNEL_SPACE)


# ---------------------------------------------------------------------------------------- benchmarks

def bench(*argvs: list[str]):
    return lambda ws: script(*argvs)


# ---------------------------------------------------------------------------------------- the tests

def _pytest(*options: str) -> tuple[int, float]:
    """Tests passed and pytest's own wall time (s) of ``python -m pytest -q OPTIONS``."""
    stdout = _call([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *options])
    last = stdout.strip().splitlines()[-1]
    found = re.search(r"(\d+) passed.* in ([0-9.]+)s", last)
    if found is None or "failed" in last or "error" in last:
        raise RuntimeError(f"pytest {' '.join(options)}: {last}")
    return int(found[1]), float(found[2])


def tests(ws: Workspace) -> str:
    """The two tiers' wall times here, each run after the other (the second warm)."""
    quick, quick_s = _pytest("-m", "not slow")
    full, full_s = _pytest()
    return table(["command", "tests", "wall time here"],
                 [["`python -m pytest -m \"not slow\"` (while working)", str(quick), f"{quick_s / 60:.1f} min"],
                  ["`python -m pytest` (the README's second command; CI)", str(full), f"{full_s / 60:.1f} min"]])


#: name -> (tier, generator)
BLOCKS = {
    "table2": ("single", table2),
    "compare": ("single", compare),
    "device": ("single", device),
    "faults": ("single", faults),
    "campaign-paper": ("campaign", campaign_paper),
    "campaign-device": ("campaign", campaign_device),
    "observers": ("campaign", observers),
    "observer-sweep": ("campaign", observer_sweep),
    "observer-quality": ("single", observer_quality),
    "engine-agreement": ("strapped", engine_agreement),
    "strapped-single": ("strapped", strapped_single),
    "strapped-campaign": ("strapped", strapped_campaign),
    "tune-device": ("tune", tune_device),
    "tune-funnel": ("tune", tune_funnel),
    "bench-commands": ("bench", bench(["benchmarks/bench_commands.py"])),
    "bench-mujoco": ("bench", bench(["benchmarks/bench_mujoco.py"])),
    "bench-control": ("bench", bench(["benchmarks/bench_control.py"])),
    "bench-lanes": ("bench", bench(["benchmarks/bench_lanes.py"],
                                   ["benchmarks/bench_lanes.py", "--scenario", "device", "--runs", "32",
                                    "--widths", "8,16,32"])),
    "bench-campaign": ("bench", bench(["benchmarks/bench_campaign.py", "--runs", "2000", "--repeats", "5"],
                                      ["benchmarks/bench_campaign.py", "--runs", "1000", "--scenario", "device",
                                       "--repeats", "5"],
                                      ["benchmarks/bench_campaign.py", "--runs", "250", "--controllers", "all",
                                       "--repeats", "5"])),
    "bench-export": ("bench", bench(["benchmarks/bench_export.py", "--rows", "100000"],
                                    ["benchmarks/bench_export.py", "--rows", "20"])),
    "bench-export-c": ("bench", bench(["benchmarks/bench_export_c.py"])),
    "bench-tune": ("bench", bench(["benchmarks/bench_tune.py"])),
    "tests": ("tests", tests),
}
TIERS = ("single", "campaign", "strapped", "tune", "bench", "tests")


# ---------------------------------------------------------------------------------------- the README

def blocks(text: str) -> dict[str, str]:
    """The README's generated blocks: ``{name: body}``."""
    found = {}
    for match in BLOCK.finditer(text):
        name = match["name"]
        if name in found:
            raise ValueError(f"README: block {name!r} twice")
        found[name] = match["body"]
    return found


def replace(text: str, bodies: dict[str, str]) -> str:
    return BLOCK.sub(lambda m: m[1] + bodies.get(m["name"], m["body"]) + m[4], text)


def generate(names, work: Path) -> dict[str, str]:
    ws = Workspace(work)
    out = {}
    for name in names:
        started = time.perf_counter()
        print(f"{name}:", file=sys.stderr)
        out[name] = BLOCKS[name][1](ws)
        print(f"{name}: {time.perf_counter() - started:.1f} s", file=sys.stderr)
    return out


def selected(tier: str, only) -> list[str]:
    if only:
        unknown = sorted(set(only) - set(BLOCKS))
        if unknown:
            raise SystemExit(f"readme_tables: no block {', '.join(unknown)} (there are {', '.join(BLOCKS)})")
        return list(only)
    return [n for n, (t, _) in BLOCKS.items() if tier == "all" or t == tier]


def differences(text: str, bodies: dict[str, str]) -> list[str]:
    """The blocks whose README text differs from what was generated (missing ones too)."""
    present = blocks(text)
    return [name for name, body in bodies.items() if present.get(name) != body]


def write_readme(text: str) -> None:
    tmp = README.with_name(README.name + ".tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, README)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a block differs")
    parser.add_argument("--tier", choices=(*TIERS, "all"), default="single")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="these blocks only")
    parser.add_argument("--keep", type=Path, help="keep the commands' outputs in this directory")
    parser.add_argument("--print", action="store_true", help="print the blocks; write nothing")
    args = parser.parse_args(argv)
    names = selected(args.tier, args.only)
    text = README.read_text()
    missing = [n for n in names if n not in blocks(text)]
    if missing and not args.print:
        print(f"readme_tables: the README has no block {', '.join(missing)}", file=sys.stderr)
        return 2
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=True)
        bodies = generate(names, args.keep)
    else:
        with tempfile.TemporaryDirectory() as work:
            bodies = generate(names, Path(work))
    if args.print:
        for name, body in bodies.items():
            print(f"<!-- generated: {name} -->\n{body}<!-- /generated -->\n")
        return 0
    stale = differences(text, bodies)
    if args.check:
        for name in stale:
            print(f"README block {name!r} differs from what the commands give", file=sys.stderr)
        return 1 if stale else 0
    write_readme(replace(text, bodies))
    print(f"README: {len(stale)} of {len(bodies)} blocks changed ({', '.join(stale) or 'none'})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
