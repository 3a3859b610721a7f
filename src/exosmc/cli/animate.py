"""``exosmc animate``: the runs in 3-D (:mod:`exosmc.experiments.animate`)."""

from __future__ import annotations

import sys
from pathlib import Path

from exosmc.cli.progress import ProgressBar

#: Frame rates and sizes the command takes.
FPS_RANGE = (1.0, 120.0)


def add_animate_parser(sub, refs: str, scenarios, engines, name_list, positive_float) -> None:
    """The ``animate`` subcommand's options."""
    p = sub.add_parser("animate", help="the runs in 3-D: animation.html (an offline viewer) and animation.mp4 "
                                       "(MuJoCo's renderer), from saved results or run now")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--from", nargs="+", type=Path, dest="sources", metavar="RESULT_DIR",
                       help="saved runs: runs/<controller>/ of paper or compare, the directory of simulate")
    which.add_argument("--controllers", type=name_list, metavar="all|LIST",
                       help="run these now, comma-separated ('all': every registered one): each " + refs)
    p.add_argument("--scenario", choices=scenarios, default=None, help="with --controllers: the scenario")
    p.add_argument("--config", type=Path, help="with --controllers: TOML config file")
    p.add_argument("--plant", choices=engines, default=None, dest="engine",
                   help="with --controllers: what computes the plant's dynamics (pinocchio or mujoco)")
    p.add_argument("--seed", type=int, help="with --controllers: seed of the perturbation noise")
    p.add_argument("--duration", type=positive_float, help="with --controllers: length of the runs, s")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second of the page and the video (default 30)")
    p.add_argument("--width", type=int, default=1280, help="video width, pixels (even; default 1280)")
    p.add_argument("--height", type=int, default=720, help="video height, pixels (even; default 720)")
    p.add_argument("--layout", choices=("overlay", "side"), default="overlay",
                   help="the video's arms: overlaid (default) or side by side (the page switches either way)")
    p.add_argument("--gif", action="store_true", help="also animation.gif (at most 640 pixels wide)")
    p.add_argument("--still", type=float, metavar="T", help="also animation.png: the video's frame at T s")
    p.add_argument("--no-video", action="store_true", help="the page only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def cmd_animate(args, user_error, setup_of, writable) -> int:
    """Run ``exosmc animate``; ``setup_of(args, controllers, progress=, funnels=)`` builds the run's setup."""
    from exosmc.viewer.video import check_size

    lo, hi = FPS_RANGE
    if not lo <= args.fps <= hi:
        raise user_error(f"--fps: {args.fps:g} is out of range; allowed: [{lo:g}, {hi:g}]")
    try:
        check_size(args.width, args.height)
    except ValueError as error:
        raise user_error(f"--width/--height: {error}") from None
    if args.still is not None and not args.still >= 0:
        raise user_error(f"--still: {args.still:g} is out of range; allowed: a time >= 0 s")
    options = dict(fps=args.fps, width=args.width, height=args.height, video=not args.no_video, gif=args.gif,
                   layout=args.layout, still=args.still)
    bar = ProgressBar(enabled=not args.no_progress)
    out = writable(args.out)
    try:
        summary = _animate(args, out, options, bar, user_error, setup_of)
    except RuntimeError as error:  # the renderer failed for another reason than a missing GL
        bar.close()
        print(f"exosmc: error: {error}", file=sys.stderr)
        return 1
    bar.close()
    print(f"{summary['frames']} frames at {summary['fps']:g} per second: "
          + ", ".join(str(out / name) for name in summary["files"]))
    if summary["video_error"]:
        print(f"exosmc: no video: {summary['video_error']}; the page is written", file=sys.stderr)
    return 0


def _animate(args, out: Path, options: dict, bar, user_error, setup_of) -> dict:
    """The animation of the saved runs (``--from``) or of the controllers run now."""
    from exosmc.experiments.animate import animate_saved, animate_setup
    from exosmc.experiments.compare import compare_controllers

    if args.sources:
        given = [name for name in ("scenario", "config", "engine", "seed", "duration")
                 if getattr(args, name) is not None]
        if given:
            raise user_error(f"--{given[0].replace('engine', 'plant')}: only with --controllers (saved runs keep "
                             "their own configuration)")
        return animate_saved(args.sources, out, progress=bar, **options)
    refs = compare_controllers(args.controllers)  # "all" (alone or among others) as compare reads it
    _, setup = setup_of(args, refs, progress=bar, funnels=refs)
    return animate_setup(setup, refs, out, progress=bar, **options)
