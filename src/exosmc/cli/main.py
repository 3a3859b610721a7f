"""``exosmc``: simulate, paper, sweep, compare, campaign and export from the command line.

User errors (bad options, bad config or robot files, unwritable output) end with exit status 2 and
one line naming the problem; a run that diverges ends with status 1 after saving what it has.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
import warnings
from pathlib import Path

from exosmc import interrupts
from exosmc.cli.progress import ProgressBar, stopped
from exosmc.interrupts import Terminated

EXIT_USER_ERROR = 2
#: A run did not go to its end: it diverged, was stopped, or a component failed (status "error");
#: what it did is written and marked.
EXIT_DIVERGED = 1


class UserError(Exception):
    """A problem with what the user asked for; printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage block
        raise UserError(message)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def _float_list(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError(f"expected at least one number, got {text!r}")
    return values


def _name_list(text: str) -> list[str]:
    names = [v.strip() for v in text.split(",") if v.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated controller names, got {text!r}")
    return names


def _listed(values, scale: float = 1.0, unit: str = "") -> str:
    """Defaults as the help shows them: the code's own values, comma-separated."""
    return ",".join(f"{scale * v:g}" for v in values) + unit


def build_parser() -> argparse.ArgumentParser:
    from exosmc.control import registry
    from exosmc.experiments.sweep import DEFAULT_DTS, DEFAULT_SCALES
    from exosmc.plant import DEFAULT_SEED, SCENARIOS
    from exosmc.plant.engines import ENGINES
    from exosmc.sim import SimOptions

    known = ", ".join(registry.names())
    refs = "a registered name (" + known + "), path/to/file.py:ClassName or package.module:ClassName"

    parser = _Parser(prog="exosmc", description="Robust control of the ETS-MARSE exoskeleton: the PEDS 2023 "
                     "PPF-FTSMC, its comparison SMC, and the paper's experiment.",
                     epilog="Exit status: 0 done; 1 a run diverged or a component failed (written, and marked in every "
                            "table); 2 a user "
                            "error (one line); 130 / 143 interrupted (finished work kept in <out>.incomplete).")
    from exosmc import __version__

    parser.add_argument("--version", action="version", version=f"exosmc {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def common(p, out_default):
        p.add_argument("--scenario", choices=SCENARIOS, default=None,
                       help="scenario: nominal, paper (the paper's plant), or device (the paper's plant with end "
                            "stops, encoders, drives and a safety monitor); default: the config's, else 'paper'")
        p.add_argument("--config", type=Path, help="TOML config file (gains, plant, task, sim)")
        p.add_argument("--plant", choices=ENGINES, default=None, dest="engine",
                       help="what computes the plant's dynamics: pinocchio (exosmc's kernels) or mujoco (an "
                            "independent engine; the strapped wearer); default: the config's, else pinocchio")
        p.add_argument("--duration", type=_positive_float, help="length of the run, s (default: the task's)")
        p.add_argument("--seed", type=int, help="seed of the perturbation's noise and of any plant part drawn at "
                                                "random, and of the sensors' noise and the drives' jitter "
                                                f"(default: the config's, else {DEFAULT_SEED})")
        p.add_argument("--law", choices=("kernel", "c"), default=None,
                       help="run each law as its compiled kernel (default) or as its exported C, compiled with cc")
        p.add_argument("--out", type=Path, default=out_default, required=out_default is None,
                       help="output directory" + (f" (default: {out_default})" if out_default else ""))
        p.add_argument("--no-progress", action="store_true", help="no progress bar")

    p = sub.add_parser("simulate", help="one closed-loop run; writes timeseries.csv, metrics.json, config.toml")
    p.add_argument("--controller", required=True, metavar="CONTROLLER", help=refs)
    p.add_argument("--dt", type=_positive_float, help=f"controller sampling time, s (default {SimOptions().dt:g})")
    common(p, None)

    p = sub.add_parser("paper", help="the paper's experiment: Table II, Figures 2-5, summary.json, report.html")
    common(p, Path("results/paper"))
    p.add_argument("--controllers", type=_name_list, default=[], metavar="LIST",
                   help="more controllers beside the paper's two, comma-separated: each " + refs)

    p = sub.add_parser("sweep", help="MSE against uncertainty scale and sampling time, for each controller")
    common(p, Path("results/sweep"))
    p.add_argument("--scales", type=_float_list,
                   help=f"uncertainty scales, comma-separated (default {_listed(DEFAULT_SCALES)})")
    p.add_argument("--dts", type=_float_list,
                   help=f"sampling times in ms, comma-separated (default {_listed(DEFAULT_DTS, 1e3)})")
    p.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    p.add_argument("--controllers", type=_name_list, default=None, metavar="LIST",
                   help="controllers, comma-separated (default: the paper's two): each " + refs)

    p = sub.add_parser("compare", help="every registered controller on one plant: compare.csv/.md, figures, "
                                       "summary.json, report.html")
    common(p, Path("results/compare"))
    p.add_argument("--controllers", type=_name_list, default=None, metavar="all|LIST",
                   help="'all' (the default: every registered controller) or comma-separated, each 'all' or "
                        + refs)

    p = sub.add_parser("campaign", help="Monte Carlo robustness campaign over sampled plants: campaign.sqlite "
                                        "(resumable), runs.csv, figures, report.html")
    p.add_argument("--runs", type=int, help="number of sampled plants (runs): needed for a new campaign; with "
                                             "--resume, a larger number grows it")
    p.add_argument("--controllers", type=_name_list, default=None, metavar="all|LIST",
                   help="'all' (the default: every registered controller) or comma-separated, each " + refs)
    p.add_argument("--seed", type=int, help="campaign seed S: run r's plant, sensors and drives are seeded by "
                                             f"SeedSequence(S).spawn(N)[r] (default {DEFAULT_SEED})")
    p.add_argument("--scenario", choices=SCENARIOS, default=None,
                   help="scenario of the base plant (default: the config's, else 'paper')")
    p.add_argument("--config", type=Path, help="TOML config file: the base configuration and [campaign.distributions]")
    p.add_argument("--plant", choices=ENGINES, default=None, dest="engine",
                   help="what computes the plant's dynamics: pinocchio or mujoco (default: the config's, else pinocchio)")
    p.add_argument("--workers", type=int, default=None,
                   help="local processes, or the local Dask cluster's workers (default: one per core)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on the Dask scheduler at this address")
    where.add_argument("--cluster", choices=("local",), help="start a local Dask cluster for the campaign")
    p.add_argument("--host", default="127.0.0.1",
                   help="address the local Dask cluster binds to (default 127.0.0.1: this machine only)")
    p.add_argument("--batch", type=int, help="runs per task sent to a worker (default: from the campaign's size)")
    p.add_argument("--resume", action="store_true", help="continue the campaign stored in --out")
    p.add_argument("--accept-changes", action="store_true",
                   help="with --resume: go on although a file the campaign names (robot, controller, part) or "
                        "exosmc's source changed since it started (recorded in the store)")
    p.add_argument("--only", type=int, metavar="RUN",
                   help="run RUN alone, print its rows and check them against the stored ones")
    p.add_argument("--animate", action="store_true",
                   help="with --only: also the run in 3-D, every controller, in <out>/run-RUN/ (animation.html, "
                        "animation.mp4, the runs and their config.toml)")
    p.add_argument("--export", action="store_true", help="only write the export of the campaign in --out")
    p.add_argument("--out", type=Path, required=True, help="campaign directory")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    from exosmc.cli.tune import add_tune_parser

    add_tune_parser(sub, refs, SCENARIOS, UserError, _name_list)

    from exosmc.cli.animate import add_animate_parser

    add_animate_parser(sub, refs, SCENARIOS, ENGINES, _name_list, _positive_float)

    p = sub.add_parser("export", help="write the robot as URDF or MJCF, or a controller's law as C")
    p.add_argument("format", choices=("urdf", "mjcf", "c"))
    p.add_argument("--robot", type=Path, help="urdf, mjcf: robot TOML file (default: ETS-MARSE)")
    p.add_argument("--controller", metavar="NAME", help="c: the controller whose law to export: " + refs)
    p.add_argument("--config", type=Path, help="c: TOML config file (its robot and the controller's gains)")
    p.add_argument("--no-limits", action="store_true",
                   help="mjcf: joints not limited (the rigid body alone, as exosmc's dynamics; its end stops are "
                        "the plant part [plant.hard_stops]); by default MuJoCo enforces the ranges, as for the URDF")
    p.add_argument("--out", type=Path, help="output file (default: standard output); c: the output directory")
    return parser


def _setup(args, controllers=(), with_duration=True, progress=None, funnels=()):
    """The configuration and its setup; controllers named by reference are loaded first, so that
    their ``[controller.<name>]`` tables are known when the config is checked, and the initial
    error is checked against the funnel of each of ``funnels`` (the controllers that will run from
    it) before any work. ``--duration`` goes into the configuration unless ``with_duration`` is
    false (the sweep keeps it apart)."""
    from exosmc.control import registry
    from exosmc.experiments import Config, build

    for ref in controllers:
        registry.controller_class(ref)
    config = Config.from_toml(args.config).replace(scenario=args.scenario, seed=args.seed,
                                                   engine=getattr(args, "engine", None), dt=getattr(args, "dt", None),
                                                   law=getattr(args, "law", None),
                                                   duration=args.duration if with_duration else None)
    return config, build(config, controllers=controllers, progress=progress, funnels=funnels)


def _writable(out: Path) -> Path:
    """Check, before any work, that ``--out`` can be written: its nearest existing parent is a
    writable directory and ``out`` is empty or an exosmc result (it will be replaced)."""
    from exosmc.files import RESULT_MARKERS

    out = out.absolute()
    if out.exists():
        if not out.is_dir():
            raise UserError(f"--out {out}: exists and is not a directory")
        if any(out.iterdir()) and not any((out / m).exists() for m in RESULT_MARKERS):
            raise UserError(f"--out {out}: exists and is not an exosmc result directory (it would be "
                            "replaced); choose another")
    parent = out.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UserError(f"--out {out}: cannot create directory ({parent}: Not a directory)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"--out {out}: cannot create directory (no permission to write in {parent})")
    return out


def _metrics_line(m: dict) -> str:
    """MSE per axis, or where the run stopped (a partial MSE is not shown as if it were whole)."""
    from exosmc.experiments.paper_reference import stopped

    where = stopped(m)
    if where:
        said = {"protective-stop": "STOPPED", "error": "FAILED"}.get(m.get("status"), "DIVERGED")
        return f"{said}: {where} (no MSE)"
    return f"mse_x {m['mse_x']:.3e}  mse_y {m['mse_y']:.3e}  mse_z {m['mse_z']:.3e} m^2"


def _announce_compilation() -> None:
    """Say, once, when the kernels are compiled rather than loaded from the cache (the first run
    after an install or an update): otherwise that minute is silent."""
    import multiprocessing

    from exosmc import jit

    # Shared with the processes forked from this one (a campaign's workers, which compile side by
    # side): the first of them to compile says so, the others do not repeat it.
    said = multiprocessing.get_context("fork").Value("b", 0)

    def announce(name: str) -> None:
        with said.get_lock():
            first, said.value = not said.value, 1
        if first:
            print("compiling the closed loop and the laws, once after an install or an update "
                  "(about a minute on 2 cores; later runs load them)", file=sys.stderr, flush=True)

    jit.on_compile = announce


def cmd_simulate(args) -> int:
    from exosmc.experiments.runs import check_initial_error, run_controller
    from exosmc.experiments.toml_writer import dumps
    from exosmc.files import ResultDirectory, write_text

    out = _writable(args.out)
    bar = ProgressBar(enabled=not args.no_progress)
    _, setup = _setup(args, [args.controller], progress=bar, funnels=[args.controller])
    controller = check_initial_error(setup, args.controller)
    name = controller.name
    funneled = hasattr(controller, "funnel_bound")
    with ResultDirectory(out, kind="simulate") as staging:
        result = run_controller(setup, args.controller, progress=lambda d, t: bar(name, d, t))
        bar.close()
        result.save(staging)
        write_text(staging / "config.toml", dumps(setup.merged))
    if len(result.t):
        m = result.metrics()
        exits = f"  funnel exits {m['funnel_exits']}" if funneled else ""
        print(f"{name}: {_metrics_line(m)}{exits}  -> {out}")
    else:  # stopped at its first sample: nothing to measure
        print(f"{name}: {result.status.upper()} at t = 0 (no samples)  -> {out}")
    if not result.ok:
        print(f"exosmc: {result.message}", file=sys.stderr)
        return EXIT_DIVERGED
    return 0


def cmd_paper(args) -> int:
    from exosmc.experiments import run_paper
    from exosmc.experiments.compare import compare_hint
    from exosmc.experiments.paper import paper_controllers

    out = _writable(args.out)
    bar = ProgressBar(enabled=not args.no_progress)
    _, setup = _setup(args, args.controllers, progress=bar, funnels=paper_controllers(args.controllers))
    summary = run_paper(setup, out, progress=bar, controllers=args.controllers)
    bar.close()
    for name, entry in summary["controllers"].items():
        print(f"{name:<17} {_metrics_line(entry['metrics'])}")
    ratio = summary["ratio_conventional_over_proposed"]
    print("ratio conventional/proposed: " + "  ".join(f"{k} {v:.3g}" if v is not None else f"{k} -"
                                                      for k, v in ratio.items()))
    print(f"wrote {len(summary['files'])} files to {out} (open {out / 'report.html'})")
    print(compare_hint(_repeated_options(args), out=args.out.parent / "compare"))
    for name, entry in summary["controllers"].items():
        if entry.get("protective_stop"):
            print(f"{name}: {entry['protective_stop']} (the safety monitor held the arm from then on)")
    diverged = [name for name, entry in summary["controllers"].items() if entry["diverged"]]
    if diverged:
        print(f"exosmc: diverged: {', '.join(diverged)} (marked in every table)", file=sys.stderr)
    failed = _failed([entry["error"] for entry in summary["controllers"].values() if entry.get("error")])
    return EXIT_DIVERGED if diverged else failed


def cmd_sweep(args) -> int:
    from exosmc.experiments import run_sweep
    from exosmc.experiments.sweep import CONTROLLERS, DEFAULT_DTS, DEFAULT_SCALES

    scales = DEFAULT_SCALES if args.scales is None else args.scales
    dts = DEFAULT_DTS if args.dts is None else [d * 1e-3 for d in args.dts]
    for k in scales:
        if not 0.0 <= k <= 3.0:
            raise UserError(f"--scales: {k:g} is out of range; allowed: [0, 3]")
    for d in dts:
        if not 0.0 < d <= 0.05:
            raise UserError(f"--dts: {d * 1e3:g} ms is out of range; allowed: (0, 50] ms")
    if not 1 <= args.workers <= 64:
        raise UserError(f"--workers: {args.workers} is out of range; allowed: [1, 64]")
    out = _writable(args.out)
    controllers = list(CONTROLLERS) if args.controllers is None else args.controllers
    bar = ProgressBar(enabled=not args.no_progress)
    config, _ = _setup(args, controllers, with_duration=False, progress=bar)
    rows = run_sweep(config, out, scales=scales, dts=dts, duration=args.duration, workers=args.workers,
                     progress=bar, controllers=controllers)
    bar.close()
    for kind, batch in rows.items():
        for row in batch:
            head = f"{kind:<5} {row['controller']:<17} scale {row['scale']:<5g} dt {row['dt'] * 1e3:<5g} ms  "
            if row["diverged"]:
                print(head + f"DIVERGED at t = {row['diverged_at']:.3f} s (no MSE)")
            elif row.get("status") == "protective-stop":
                print(head + f"STOPPED by the safety monitor at t = {row['stop_time']:.3f} s (no MSE)")
            else:
                exits = f" exits {row['funnel_exits']}" if row["funnel_exits"] else ""
                print(head + f"mse {row['mse_x']:.2e} {row['mse_y']:.2e} {row['mse_z']:.2e}{exits}")
    # a sweep looks for where controllers fail: a diverged point is a finding, marked in its row
    print(f"wrote sweep results to {out}")
    return 0


def _repeated_options(args) -> str:
    """The plant and run options of this command line, to repeat in the pointer to ``exosmc compare``."""
    import shlex

    given = [("--scenario", args.scenario), ("--plant", args.engine), ("--config", args.config), ("--seed", args.seed),
             ("--duration", args.duration)]
    return "".join(f" {flag} {shlex.quote(str(value))}" for flag, value in given if value is not None)


def cmd_compare(args) -> int:
    from exosmc.experiments import run_compare
    from exosmc.experiments.compare import compare_controllers, text_table

    out = _writable(args.out)
    controllers = compare_controllers(args.controllers)  # "all": the registered ones, before any reference
    bar = ProgressBar(enabled=not args.no_progress)
    _, setup = _setup(args, controllers, progress=bar, funnels=controllers)
    summary = run_compare(setup, out, controllers=controllers, progress=bar)
    bar.close()
    print(text_table(summary["rows"]))
    for status, said in (("diverged", "diverged"), ("protective-stop", "stopped by the safety monitor")):
        stopped = [f"{name} at t = {entry['stop_time']:.3f} s" for name, entry in summary["controllers"].items()
                   if entry["status"] == status]
        if stopped:
            print(f"{said}: {', '.join(stopped)} (no MSE; marked in every table and figure)")
    # a comparison looks for where controllers fail: a diverged run is a finding, not an error;
    # a component that failed is an error (its run up to then is written and marked)
    print(f"wrote {len(summary['files'])} files to {out} (open {out / 'report.html'})")
    return _failed([entry["message"] for entry in summary["controllers"].values() if entry["status"] == "error"])


def _failed(messages: list) -> int:
    """One line on standard error per run whose component failed; exit status 1 if there is one."""
    for message in messages:
        print(f"exosmc: {message.splitlines()[0]}", file=sys.stderr)
    return EXIT_DIVERGED if messages else 0


def _campaign_args(args) -> bool:
    """Whether the command line defines a campaign (else it is the one stored in --out)."""
    return any(v is not None for v in (args.controllers, args.seed, args.scenario, args.engine, args.config))


def _campaign_from_args(args, stored=None):
    """The campaign the command line defines; with ``stored`` (the campaign being resumed), what
    the command line leaves out is the stored campaign's (so that repeating its own --seed or
    --controllers on --resume asks for the same campaign)."""
    from exosmc.control import registry
    from exosmc.experiments.campaign import Campaign
    from exosmc.experiments.campaign.sources import absolute_reference
    from exosmc.experiments.compare import compare_controllers
    from exosmc.plant import DEFAULT_SEED

    if stored is not None and args.controllers is None:
        controllers = list(stored.controllers)
    else:
        controllers = compare_controllers(args.controllers)
    for ref in controllers:
        registry.controller_class(ref)
    seed = (DEFAULT_SEED if stored is None else stored.seed) if args.seed is None else args.seed
    if seed < 0:
        raise UserError(f"--seed: {seed} is out of range; allowed: integers >= 0")
    if stored is not None and args.config is None and args.scenario is None and args.engine is None:
        record = stored.record()
        return Campaign.from_record({**record, "seed": seed, "controllers": [absolute_reference(r) for r in controllers],
                                     "batch": record["batch"] if args.batch is None else args.batch})
    return Campaign.create(seed=seed, controllers=controllers, config=args.config, scenario=args.scenario,
                           engine=args.engine, batch=args.batch)


def _row_line(row: dict) -> str:
    head = f"run {row['run']:<6} {row['controller']:<17}"
    if row["status"] != "ok":
        return f"{head} {row['status'].upper()}: {row['stop_reason']}"
    return f"{head} mse_x {row['mse_x']:.3e}  mse_y {row['mse_y']:.3e}  mse_z {row['mse_z']:.3e} m^2"


def _campaign_only(args) -> int:
    from exosmc.experiments.campaign import repeat_run, stored_campaign, stored_rows
    from exosmc.experiments.campaign.export import flat, parameter_columns
    from exosmc.files import write_text

    if args.resume or args.export:
        raise UserError("--only: runs one run alone; leave out --resume and --export")
    out = args.out.absolute()
    stored = stored_rows(out, args.only)
    held = (out / "campaign.sqlite").exists()
    if not held and not _campaign_args(args):  # not a default campaign run quietly in its place
        raise UserError(f"--only: --out {out} holds no campaign; point --out at one, or give the campaign's "
                        "options (--controllers, --seed, --scenario, --plant, --config) to run one of its runs")
    campaign = _campaign_from_args(args) if _campaign_args(args) else stored_campaign(out)[0]
    rows, results, setup = repeat_run(campaign, args.only, with_results=True)
    for row in rows:
        print(_row_line(row))
    config_text = campaign.run_config(args.only).to_toml(campaign.n)
    path = write_text(out / f"run-{args.only}.toml", config_text)
    print(f"the run's configuration: {path} (exosmc simulate --config {path} --controller NAME repeats it)")
    if args.animate:
        _animate_only(args, out / f"run-{args.only}", results, setup, config_text)
    if not stored:
        return 0
    params = parameter_columns(campaign, campaign.n)
    by_name = {r["controller"]: flat(r, params) for r in stored}
    differ = [r["controller"] for r in rows if r["controller"] in by_name and flat(r, params) != by_name[r["controller"]]]
    if differ:
        print(f"exosmc: run {args.only} differs from the row stored in {out}: {', '.join(differ)}", file=sys.stderr)
        return EXIT_DIVERGED
    print(f"the same as the {len(by_name)} rows stored in {out}")
    return 0


def _animate_only(args, where: Path, results: dict, setup, config_text: str) -> None:
    """``campaign --only RUN --animate``: the run's page and video in ``where``."""
    from exosmc.experiments.animate import animate_results

    if setup is None:
        raise UserError(f"--animate: run {args.only}'s plant cannot be built; nothing to draw")
    bar = ProgressBar(enabled=not args.no_progress)
    summary = animate_results(results, setup, where, config_text, progress=bar)
    bar.close()
    print("the run in 3-D: " + ", ".join(str(where / name) for name in summary["files"]))
    if summary["video_error"]:
        print(f"exosmc: no video: {summary['video_error']}; the page is written", file=sys.stderr)


def cmd_campaign(args) -> int:
    from exosmc.experiments.campaign import export_stored, run_campaign, stored_campaign
    from exosmc.experiments.campaign.definition import MAX_RUNS

    if args.workers is not None and not 1 <= args.workers <= 64:
        raise UserError(f"--workers: {args.workers} is out of range; allowed: [1, 64]")
    if args.runs is not None and not 1 <= args.runs <= MAX_RUNS:
        raise UserError(f"--runs: {args.runs} is out of range; allowed: [1, {MAX_RUNS}]")
    if args.animate and args.only is None:
        raise UserError("--animate: only with --only RUN (one run of the campaign, drawn in 3-D)")
    if args.only is not None:
        return _campaign_only(args)
    out = args.out.absolute()
    if args.export and not args.resume:
        if _campaign_args(args) or args.runs is not None:
            raise UserError("--export: writes the export of the campaign in --out; leave out the campaign's options")
        bar = ProgressBar(enabled=not args.no_progress)
        files = export_stored(out, progress=bar)
        bar.close()
        print(f"wrote {len(files)} files to {out} (open {out / 'report.html'})")
        return 0
    if not args.resume and args.runs is None:
        raise UserError("--runs: a new campaign needs the number of runs")
    if args.accept_changes and not args.resume:
        raise UserError("--accept-changes: only with --resume (a new campaign records what it is computed from)")
    if not args.resume:
        campaign = _campaign_from_args(args)
    elif _campaign_args(args):  # compared with the stored campaign: what is left out is the stored one's
        campaign = _campaign_from_args(args, stored_campaign(out)[0])
    else:
        campaign = None
    workers = args.workers or os.cpu_count() or 1
    bar = ProgressBar(enabled=not args.no_progress)
    try:
        # --resume on a finished campaign: said so, and exported again only with --export
        summary = run_campaign(campaign, out, runs=args.runs, resume=args.resume, workers=workers,
                               scheduler=args.scheduler, cluster=args.cluster, host=args.host, progress=bar,
                               accept_changes=args.accept_changes,
                               export=True if (args.export or not args.resume) else None)
    except (KeyboardInterrupt, Terminated) as stop:
        return stopped(bar, stop, f"every finished share is stored in {out / 'campaign.sqlite'}",
                       f"exosmc campaign --resume --out {args.out}")
    bar.close()
    if args.resume and summary["new"] == 0 and not summary["files"]:
        print(f"the campaign in {out} is finished: {summary['runs']} runs, {summary['rows']} rows "
              f"({summary['failed']} not ok); nothing to run (its export again: exosmc campaign --export "
              f"--out {args.out}; more runs: --resume --runs N)")
        return 0
    _print_campaign(out, summary)
    return 0


def _print_campaign(out: Path, summary: dict) -> None:
    import json

    from exosmc.report import format_number

    facts = json.loads((out / "summary.json").read_text())
    for entry in facts["controllers"]:
        lo, hi = entry["success_interval"]
        exits = "" if entry["exit_rate"] is None else f"  funnel exits {100 * entry['exit_rate']:.1f} %"
        mse = "  ".join(f"{a} {format_number(entry[f'mse_{a}']['q50'])}" if entry[f"mse_{a}"]["q50"] is not None
                        else f"{a} -" for a in "xyz")
        print(f"{entry['controller']:<17} ok {entry['ok']}/{entry['runs']} ({100 * lo:.1f}-{100 * hi:.1f} %)"
              f"{exits}  median MSE {mse} m^2")
    print(f"{summary['rows']} rows ({summary['failed']} not ok), {summary['new']} run now on {summary['executor']} "
          f"in {summary['wall_s']:.1f} s")
    print(f"wrote {len(summary['files'])} files to {out} (open {out / 'report.html'})")


def cmd_export(args) -> int:
    from exosmc.files import write_text
    from exosmc.model import load_robot

    if args.format == "c":
        return _export_c(args)
    for name in ("controller", "config"):
        if getattr(args, name) is not None:
            raise UserError(f"--{name}: only for c (the robot's URDF and MJCF take --robot)")
    robot = load_robot(args.robot)
    if args.no_limits and args.format == "urdf":
        raise UserError("--no-limits: only for mjcf (a URDF revolute joint always has its limits)")
    text = robot.to_urdf() if args.format == "urdf" else robot.to_mjcf(limited=not args.no_limits)
    if args.out is None:
        sys.stdout.write(text)
    else:
        try:
            write_text(args.out, text)
        except OSError as error:
            raise UserError(f"--out {args.out}: cannot write ({error.strerror})") from None
    return 0


def _export_c(args) -> int:
    from exosmc.experiments import Config
    from exosmc.experiments.export_c import write_c_export

    if args.controller is None or args.out is None:
        raise UserError("c: needs --controller NAME and --out DIR")
    if args.robot is not None or args.no_limits:
        raise UserError("--robot/--no-limits: not for c (the robot is the config's [robot] file)")
    out = _writable(args.out)
    files = write_c_export(Config.from_toml(args.config), args.controller, out)
    print(f"wrote {', '.join(files)} to {out} (build: make -C {args.out})")
    return 0


def cmd_animate(args) -> int:
    from exosmc.cli.animate import cmd_animate as run

    return run(args, UserError, _setup, _writable)


def cmd_tune(args) -> int:
    from exosmc.cli.tune import cmd_tune as run

    return run(args)


COMMANDS = {"simulate": cmd_simulate, "paper": cmd_paper, "sweep": cmd_sweep, "compare": cmd_compare,
            "campaign": cmd_campaign, "tune": cmd_tune, "export": cmd_export,
            "animate": cmd_animate}


def _flag_interrupts(hook):
    """A ``sys.unraisablehook`` that does not lose an interrupt: an interrupt raised inside a
    finaliser or a weakref callback (where Python prints and drops exceptions; only a second,
    forcing signal can raise there) is flagged again, for the next safe point to raise; anything
    else goes to ``hook``. It never raises itself: an exception inside the hook is a traceback."""
    def handle(unraisable):
        if isinstance(unraisable.exc_value, Terminated):
            interrupts.request(signal.SIGTERM)
        elif isinstance(unraisable.exc_value, KeyboardInterrupt):
            interrupts.request(signal.SIGINT)
        else:
            hook(unraisable)
    return handle


def _campaign_errors() -> tuple:
    """The campaign's user errors, once its modules are loaded (only then can they be raised; other
    commands need not load them)."""
    if "exosmc.experiments.campaign" not in sys.modules:
        return ()
    from exosmc.experiments.campaign import CampaignError, MissingExtra, StoreError

    found = (CampaignError, MissingExtra, StoreError)
    if "exosmc.experiments.tune" in sys.modules:
        from exosmc.experiments.tune import TuneError

        found += (TuneError,)
    return found


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning on the command line: one line, no source location (it is about the run, not the code)."""
    print(f"exosmc: warning: {message}", file=sys.stderr if file is None else file)


def main(argv=None) -> int:
    """Entry point of the ``exosmc`` console script; returns the exit status.

    0: done; 1: a run diverged or a component failed (its results, up to then, are written and
    marked; one line on standard error names it); 2: a user error (one line on standard error); 130 / 143: interrupted by Ctrl-C / SIGTERM (what was finished is kept in
    ``<out>.incomplete``).
    """
    from exosmc.control import ControllerError, GainError
    from exosmc.failures import ComponentError
    from exosmc.files import OutputBusy, OutputRefused
    from exosmc.model import RobotFileError
    from exosmc.schema import OptionError

    unraisable = sys.unraisablehook
    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread:
        sys.unraisablehook = _flag_interrupts(unraisable)
    try:
        args = build_parser().parse_args(argv)
        if not getattr(args, "no_progress", False):
            _announce_compilation()
        # Ctrl-C and SIGTERM set a flag; the package raises it at its next safe point
        with interrupts.deferred(), warnings.catch_warnings():
            warnings.showwarning = _one_line_warning
            return COMMANDS[args.command](args)
    except (UserError, OptionError, RobotFileError, GainError, ControllerError, OutputBusy,
            OutputRefused) as error:
        print(f"exosmc: error: {error}", file=sys.stderr)
        return EXIT_USER_ERROR
    except ComponentError as error:  # before any sample (reset(), funnel_bound()): nothing to keep
        print(f"exosmc: {error}", file=sys.stderr)
        return EXIT_DIVERGED
    except BrokenPipeError:
        # the reader of our output went away (exosmc paper | head -1): the results are on disk
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        print("exosmc: error: standard output was closed (broken pipe); results are on disk", file=sys.stderr)
        return EXIT_USER_ERROR
    except MemoryError:
        print("exosmc: error: out of memory; lengthen dt or shorten the run", file=sys.stderr)
        return EXIT_USER_ERROR
    except OSError as error:  # a full disk, a file or directory that cannot be written or read
        where = f"{error.filename}: " if error.filename else ""
        print(f"exosmc: error: {where}{error.strerror or error}", file=sys.stderr)
        return EXIT_USER_ERROR
    except Exception as error:
        if not isinstance(error, _campaign_errors()):
            raise
        print(f"exosmc: error: {error}", file=sys.stderr)
        return EXIT_USER_ERROR
    except SystemExit as done:  # --help and --version: argparse's own exit, status 0
        return done.code if isinstance(done.code, int) else 0
    except KeyboardInterrupt:
        print("exosmc: interrupted; what was finished is kept in <out>.incomplete", file=sys.stderr)
        return 130
    except Terminated:
        print("exosmc: terminated; what was finished is kept in <out>.incomplete", file=sys.stderr)
        return 143
    finally:
        if main_thread:
            sys.unraisablehook = unraisable


if __name__ == "__main__":
    sys.exit(main())
