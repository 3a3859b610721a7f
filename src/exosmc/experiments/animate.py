"""``exosmc animate``: the runs in 3-D, from saved results or run now: ``animation.html`` (the offline
viewer) and ``animation.mp4`` (MuJoCo's renderer), with ``animation.gif`` on request.

Saved results are any run directories that :meth:`exosmc.sim.Result.save` wrote (``runs/<name>/`` of
``paper`` and ``compare``, the directory of ``simulate``), each beside the ``config.toml`` it was run
with (in it, or two levels up), which gives the robot and the wearer to draw.
"""

from __future__ import annotations

import json
from pathlib import Path

from exosmc.experiments.config import Config, ConfigError, build_plant
from exosmc.experiments.runs import run_controller
from exosmc.experiments.toml_writer import dumps
from exosmc.files import COMPLETE, ResultDirectory, write_text
from exosmc.model import RobotFileError, load_robot
from exosmc.report import Heading, Link
from exosmc.sim import Result
from exosmc.viewer import FRAME_RATE, scene_of, write_page
from exosmc.viewer.video import HEIGHT, WIDTH, VideoUnavailable, check_size, render_video

PAGE, VIDEO, GIF, STILL = "animation.html", "animation.mp4", "animation.gif", "animation.png"


def config_of_run(directory: Path) -> Path:
    """The ``config.toml`` a saved run was made with: in its directory, or two levels up (``runs/<name>/``)."""
    for candidate in (directory / "config.toml", directory.parent.parent / "config.toml"):
        if candidate.is_file():
            return candidate
    raise ConfigError(f"{directory}: no config.toml beside the run (looked in it and two levels up)")


def wearer_in(plant):
    """The wearer part of ``plant``, or None (no wearer, or one of no mass)."""
    wearer = plant.parts.get("wearer")
    return wearer if wearer is not None and wearer.scale > 0 else None


def load_runs(directories) -> tuple[dict, object, object]:
    """The saved runs of ``directories``, their robot and their wearer.

    Returns
    -------
    (dict of str to Result, Robot, WearerArm or None)
        Keyed by controller name (a second run of one controller by ``name (directory)``).

    Raises
    ------
    ConfigError
        Naming the directory: not a saved run, no configuration beside it, or runs of different
        robots or wearers (one scene draws one arm).
    """
    results, robot, wearer, first, robot_file = {}, None, None, None, None
    for directory in map(Path, directories):
        if not directory.is_dir():
            raise ConfigError(f"--from {directory}: no such directory")
        try:
            result = Result.load(directory)
        except ValueError as error:
            raise ConfigError(f"--from {directory}: {error}") from None
        config = Config.from_toml(config_of_run(directory))
        try:
            this_robot = load_robot(config.robot.file)
        except RobotFileError as error:
            raise ConfigError(f"--from {directory}: robot.file: {error}") from None
        this_wearer = wearer_in(build_plant(config, this_robot))
        this_file = None if config.robot.file is None else Path(config.robot.file).resolve()
        if robot is None:
            robot, wearer, first, robot_file = this_robot, this_wearer, directory, this_file
        elif this_file != robot_file or this_wearer != wearer:
            what = "robot" if this_file != robot_file else "wearer"
            raise ConfigError(f"--from {directory}: its {what} is not that of {first}; one animation draws one arm")
        name = result.controller if result.controller not in results else f"{result.controller} ({directory.name})"
        results[name] = result
    if not results:
        raise ConfigError("--from: no run directories given")
    return results, robot, wearer


def write_animation(results: dict, robot, wearer, out: Path, *, fps: float = FRAME_RATE, width: int = WIDTH,
                    height: int = HEIGHT, video: bool = True, gif: bool = False, layout: str = "overlay",
                    still: float | None = None, title: str = "", progress=None) -> dict:
    """Write ``animation.html`` (and, if ``video``, ``animation.mp4``; if ``gif``, ``animation.gif``;
    if ``still`` (s), ``animation.png``, the video's frame at that time) of ``results`` into the
    directory ``out``.

    Returns
    -------
    dict
        ``files`` written (names), ``frames``, ``fps``, and ``video_error``: why there is no video
        (no working OpenGL), or None.
    """
    check_size(width, height)
    scene = scene_of(results, robot, wearer, fps=fps, title=title, progress=progress)
    write_page(scene, out / PAGE)
    files, video_error = [PAGE], None
    if video:
        try:
            render_video(scene, out / VIDEO, width=width, height=height, gif=out / GIF if gif else None,
                         layout=layout, still=None if still is None else out / STILL, still_time=still or 0.0,
                         progress=progress)
            files += [VIDEO] + ([GIF] if gif else []) + ([STILL] if still is not None else [])
        except VideoUnavailable as error:
            video_error = str(error)
    return {"files": files, "frames": len(scene.times), "fps": scene.fps, "video_error": video_error}


def drawable(results: dict) -> dict:
    """The runs that have a sample to draw (a run stopped at t = 0 has none)."""
    return {name: r for name, r in results.items() if len(r.t)}


def write_report_page(setup, results: dict, out: Path, title: str = "") -> bool:
    """The page of a report's runs (``paper``, ``compare``) in ``out``: ``animation.html``, no video.
    Runs stopped before their first sample have nothing to draw and are left out; False if none is left."""
    if not drawable(results):
        return False
    write_animation(drawable(results), setup.robot, wearer_in(setup.plant), out, video=False, title=title)
    return True


def viewer_sections(out: Path) -> list:
    """The report's section on the page beside it, if it is there."""
    if not (Path(out) / PAGE).is_file():
        return []
    return [Heading("The runs in 3-D"),
            Link("Open the 3-D viewer (animation.html)", PAGE,
                 "beside this report: every run's arm, its hand's path and the desired rectangle, played back "
                 "with the time, the joint errors and the events; it opens offline. A video: exosmc animate "
                 "--from runs/* --out DIR.")]


def _check_out(out: Path, sources=()) -> None:
    """Refuse an ``--out`` that holds the runs to animate, or another command's complete result."""
    out = out.absolute()
    for source in map(lambda p: Path(p).absolute(), sources):
        if source == out or out in source.parents:
            raise ConfigError(f"--out {out}: holds the runs to animate ({source}); choose another --out")
    marker = out / COMPLETE
    if marker.is_file():
        try:
            kind = json.loads(marker.read_text()).get("kind")
        except (OSError, ValueError):
            kind = None
        if kind not in (None, "animate"):
            raise ConfigError(f"--out {out}: holds the result of 'exosmc {kind}' (it would be replaced); "
                              "choose another --out")


def animate_saved(directories, out, **options) -> dict:
    """:func:`write_animation` of the saved runs in ``directories`` (:func:`load_runs`) into ``out``,
    a result directory of its own (:class:`exosmc.files.ResultDirectory`)."""
    _check_out(Path(out), directories)
    results, robot, wearer = load_runs(directories)
    with ResultDirectory(out, kind="animate") as staging:
        summary = write_animation(results, robot, wearer, staging, **options)
        summary["sources"] = [str(Path(d).absolute()) for d in directories]
        write_text(staging / "animation.json", json.dumps(summary, indent=2) + "\n")
    return summary


def animate_setup(setup, controllers, out, progress=None, **options) -> dict:
    """Run ``controllers`` on ``setup``, then :func:`animate_results` of them into ``out``."""
    _check_out(Path(out))
    results = {}
    for ref in controllers:
        callback = None if progress is None else (lambda done, total, ref=ref: progress(ref, done, total))
        result = run_controller(setup, ref, progress=callback)
        results[result.controller] = result
    return animate_results(results, setup, out, dumps(setup.merged), progress=progress, **options)


def animate_results(results: dict, setup, out, config_text: str, progress=None, **options) -> dict:
    """``out`` as a result directory of its own: each run saved in ``runs/<name>/``, ``config_text``
    as ``config.toml`` and :func:`write_animation` of them (the runs of ``setup``)."""
    _check_out(Path(out))
    runs = drawable(results)
    if not runs:
        raise ConfigError("no run has a sample to draw (each stopped at t = 0)")
    with ResultDirectory(out, kind="animate") as staging:
        for name, result in results.items():
            result.save(staging / "runs" / name)
        write_text(staging / "config.toml", config_text)
        summary = write_animation(runs, setup.robot, wearer_in(setup.plant), staging, progress=progress, **options)
        write_text(staging / "animation.json", json.dumps(summary, indent=2) + "\n")
    return summary
