"""The video of a :class:`~exosmc.viewer.scene.Scene`: MuJoCo's offscreen renderer, encoded by imageio
with its bundled ffmpeg.

The scene becomes an MJCF of mocap bodies (one per body and run, the same solids as the page),
posed frame by frame; the desired path and each run's trace so far are drawn as thin capsules; a
caption gives the runs, their colours, the time and any stop. MuJoCo picks its OpenGL at import
(``MUJOCO_GL``), so the frames are rendered in a process of their own
(:mod:`exosmc.viewer.render_worker`): EGL first, then OSMesa, unless ``MUJOCO_GL`` is set, when
only that one is tried. Without a working one, :class:`GLUnavailable` says so in one line.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from exosmc.interrupts import checkpoint
from exosmc.viewer.render_worker import GL_UNAVAILABLE
from exosmc.viewer.scene import CAMERA_FOV, camera, floor_height

#: The video's frame size, pixels, unless asked otherwise.
WIDTH, HEIGHT = 1280, 720
#: The OpenGL back ends tried in turn when ``MUJOCO_GL`` is not set.
BACKENDS = ("egl", "osmesa")
#: Colours of the solids by role that do not take their run's colour (RGBA).
ROLE_RGBA = {"wearer": (0.886, 0.690, 0.549, 0.4), "cuff": (0.3, 0.3, 0.3, 0.6)}
#: A cuff's colour at the largest force of the runs (at none: ``ROLE_RGBA["cuff"]``), as on the page.
CUFF_LOADED_RGBA = (0.839, 0.153, 0.157, 0.6)
#: Colours of the events' markers: a fault, a stop (as on the page).
FAULT_RGBA, STOP_RGBA = (1.0, 0.6, 0.0, 1.0), (0.839, 0.153, 0.157, 1.0)
#: Radius of an event's marker, m.
EVENT_RADIUS = 0.012
#: Radius of the capsules that draw paths, m.
PATH_RADIUS = 0.003


class VideoUnavailable(RuntimeError):
    """The video cannot be made here: a package is missing, or no OpenGL works."""


class GLUnavailable(VideoUnavailable):
    """No OpenGL back end of MuJoCo's offscreen renderer works here."""


#: What the video needs, by module: the package that brings it.
NEEDS = {"mujoco": "mujoco", "imageio": "imageio", "imageio_ffmpeg": "imageio-ffmpeg"}


def check_packages() -> None:
    """Raise :class:`VideoUnavailable` naming the missing packages and the extra that brings them."""
    import importlib.util

    missing = [package for module, package in NEEDS.items() if importlib.util.find_spec(module) is None]
    if missing:
        raise VideoUnavailable(f"{', '.join(missing)} not installed (pip install 'exosmc[video]')")


def check_size(width: int, height: int) -> None:
    """Refuse a frame size the encoder cannot take (H.264 in 4:2:0: even sides), naming the range."""
    for name, value in (("width", width), ("height", height)):
        if not (isinstance(value, (int, np.integer)) and 64 <= value <= 3840 and value % 2 == 0):
            raise ValueError(f"video {name} = {value!r}: must be an even number of pixels in [64, 3840]")


def _fmt(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in np.ravel(values))


def _geom(shape, rgba, name: str = "") -> str:
    kind, size = shape.kind, shape.size
    if kind == "box":
        half = np.asarray(size) / 2
    elif kind in ("cylinder", "capsule"):
        half = (size[0], size[1] / 2)
    else:
        half = (size[0],)
    quat = Rotation.from_matrix(shape.pose[:3, :3]).as_quat(scalar_first=True)
    named = f'name="{name}" ' if name else ""
    return (f'<geom {named}type="{kind}" size="{_fmt(half)}" pos="{_fmt(shape.pose[:3, 3])}" quat="{_fmt(quat)}" '
            f'rgba="{_fmt(rgba)}" contype="0" conaffinity="0" group="1"/>')


def _rgba(color: str) -> tuple:
    from matplotlib.colors import to_rgba

    return to_rgba(color)


def cuff_geom(track: int, cuff: str) -> str:
    """The MJCF name of run ``track``'s ring of cuff ``cuff`` (its colour follows the cuff's force)."""
    return f"t{track}_cuff_{cuff}"


def scene_mjcf(scene, width: int, height: int, view: dict) -> str:
    """MJCF text of ``scene``: a mocap body ``t<k>b<j>`` per run k and body j with its solids, a floor
    below the runs (``view``: :func:`~exosmc.viewer.scene.camera`'s) and lights; the offscreen buffer
    ``width`` x ``height`` pixels."""
    centre = view["target"]
    floor = floor_height(scene)
    half = 1.0 + float(np.abs(view["shifts"]).max(initial=0.0))
    bodies = []
    for k, track in enumerate(scene.tracks):
        color = _rgba(track.color)
        for j, body in enumerate(scene.bodies):
            geoms = "".join(_geom(s, ROLE_RGBA.get(s.role, color), cuff_geom(k, s.name) if s.role == "cuff" else "")
                            for s in body.shapes)
            bodies.append(f'<body name="t{k}b{j}" mocap="true">{geoms}</body>')
    return "\n".join([
        '<mujoco model="exosmc scene">',
        f'<visual><global offwidth="{width}" offheight="{height}" fovy="{CAMERA_FOV}"/>'
        '<headlight ambient="0.5 0.5 0.5" diffuse="0.5 0.5 0.5"/></visual>',
        '<asset><texture name="sky" type="skybox" builtin="gradient" rgb1="0.96 0.97 0.99" rgb2="0.78 0.82 0.88" '
        'width="256" height="256"/>'
        '<texture name="grid" type="2d" builtin="checker" rgb1="1 1 1" rgb2="0.9 0.9 0.92" '
        'width="256" height="256"/><material name="floor" texture="grid" texrepeat="10 10" emission="0.6"/></asset>',
        "<worldbody>",
        f'<light pos="{_fmt(centre + np.array([0.5, -0.5, 1.5]))}" dir="0 0 -1" diffuse="0.5 0.5 0.5" castshadow="false"/>',
        f'<geom type="plane" size="{half:.6g} {half:.6g} 0.01" pos="{_fmt([centre[0], centre[1], floor])}" material="floor" '
        'contype="0" conaffinity="0"/>',
        *bodies,
        "</worldbody>",
        "</mujoco>",
    ])


def caption_lines(scene, frame: int) -> list[str]:
    """The caption at ``frame``: each run's label (and its stop, once passed), then the time."""
    lines = []
    for track in scene.tracks:
        text = track.label
        if not track.live[frame] and track.status != "ok":
            text += f": {track.status} at {track.stop_time:.2f} s"
        lines.append(text)
    lines.append(f"t = {scene.times[frame]:.2f} s")
    return lines


def video_spec(scene, width: int = WIDTH, height: int = HEIGHT, layout: str = "overlay") -> dict:
    """Everything the worker needs, as arrays: the MJCF, the mocap poses per frame, the paths, the
    camera, the colours and the captions."""
    check_size(width, height)
    view = camera(scene, layout)
    T, B, F = len(scene.tracks), len(scene.bodies), len(scene.times)
    shift = view["shifts"]
    poses = np.stack([track.poses for track in scene.tracks], axis=1)  # (F, T, B, 4, 4)
    pos = poses[..., :3, 3] + shift[None, :, None, :]
    quat = Rotation.from_matrix(poses[..., :3, :3].reshape(-1, 3, 3)).as_quat(scalar_first=True)
    eye = view["eye"] - view["target"]
    cuffs = sorted({s.name for b in scene.bodies for s in b.shapes if s.role == "cuff"})
    force = np.full((T, len(cuffs), F), np.nan)
    for k, track in enumerate(scene.tracks):
        for c, name in enumerate(cuffs):
            if name in track.cuff_force:
                force[k, c] = track.cuff_force[name]
    marks = []  # each event: its run, its frame, where the hand was, whether it stopped the run
    for k, track in enumerate(scene.tracks):
        for event in track.events:
            f = int(np.clip(round(float(event["t"]) * scene.fps), 0, F - 1))
            stop = not str(event["kind"]).startswith("fault")
            marks.append([k, f, *(track.trace[f] + shift[k]), float(stop)])
    return {
        "mjcf": np.array(scene_mjcf(scene, width, height, view)),
        "events": np.array(marks, dtype=float).reshape(-1, 6),
        "cuff_geoms": np.array([[cuff_geom(k, name) for name in cuffs] for k in range(T)]).reshape(T, len(cuffs)),
        "cuff_force": force,
        "cuff_scale": np.array(scene.largest_cuff_force()),
        "cuff_rgba": np.array([ROLE_RGBA["cuff"], CUFF_LOADED_RGBA]),
        "event_rgba": np.array([FAULT_RGBA, STOP_RGBA]),
        "event_radius": np.array(EVENT_RADIUS),
        "mocap_pos": pos.reshape(F, T * B, 3),
        "mocap_quat": quat.reshape(F, T * B, 4),
        "desired": np.stack([scene.desired + s for s in (shift if layout == "side" else shift[:1])]),
        "traces": np.stack([track.trace + shift[k] for k, track in enumerate(scene.tracks)]),
        "colors": np.array([_rgba(track.color) for track in scene.tracks]),
        "lookat": view["target"],
        "distance": np.array(np.linalg.norm(eye)),
        "azimuth": np.array(np.degrees(np.arctan2(-eye[1], -eye[0]))),
        "elevation": np.array(np.degrees(np.arcsin(-eye[2] / np.linalg.norm(eye)))),
        "captions": np.array(["\n".join(caption_lines(scene, f)) for f in range(F)]),
        "fps": np.array(scene.fps),
        "size": np.array([width, height]),
        "path_radius": np.array(PATH_RADIUS),
    }


def render_video(scene, path, *, width: int = WIDTH, height: int = HEIGHT, gif=None, layout: str = "overlay",
                 still=None, still_time: float = 0.0, progress=None) -> Path:
    """Render ``scene`` to the MP4 ``path`` (whole or not at all), to the GIF ``gif`` if given, and its
    frame at ``still_time`` s to the PNG ``still`` if given.

    ``progress(label, done, total)`` follows the frames.

    Raises
    ------
    VideoUnavailable
        When a package it needs is missing (:func:`check_packages`); :class:`GLUnavailable` when no
        OpenGL back end works: one line naming each tried and why it failed.
    RuntimeError
        When the worker fails otherwise (its last line of error).
    """
    check_packages()
    spec = video_spec(scene, width, height, layout)
    spec["still_frame"] = np.array(int(np.clip(round(still_time * scene.fps), 0, len(scene.times) - 1)))
    chosen = os.environ.get("MUJOCO_GL")
    backends = (chosen,) if chosen else BACKENDS
    failures = []
    with tempfile.TemporaryDirectory(prefix="exosmc-video-") as work:
        spec_path = Path(work) / "spec.npz"
        np.savez(spec_path, **spec)
        for backend in backends:
            status, message = _run_worker(spec_path, Path(path), gif, still, backend, len(scene.times), progress)
            checkpoint()  # an interrupt (Ctrl-C reaches the worker too) is raised as one, not as its failure
            if status == 0:
                return Path(path)
            if status != GL_UNAVAILABLE:
                raise RuntimeError(f"the video's renderer failed (MUJOCO_GL={backend}): {message}")
            failures.append(f"MUJOCO_GL={backend}: {message}")
    raise GLUnavailable("no working OpenGL for MuJoCo's offscreen renderer (" + "; ".join(failures) + ")")


def _run_worker(spec_path: Path, path: Path, gif, still, backend: str, frames: int, progress) -> tuple[int, str]:
    command = [sys.executable, "-m", "exosmc.viewer.render_worker", str(spec_path), str(path)]
    for flag, value in (("--gif", gif), ("--still", still)):
        if value is not None:
            command += [flag, str(value)]
    env = {**os.environ, "MUJOCO_GL": backend}
    if backend == "osmesa":
        env.setdefault("PYOPENGL_PLATFORM", "osmesa")
    elif backend == "egl":
        env.setdefault("PYOPENGL_PLATFORM", "egl")
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) as child:
        for line in child.stdout:
            if line.startswith("frame ") and progress is not None:
                done = int(line.split()[1])
                progress(f"video ({backend})", done, frames)
        errors = child.stderr.read()
        child.wait()
    lines = [line for line in errors.strip().splitlines() if line.strip()]
    return child.returncode, (lines[-1] if lines else f"exit status {child.returncode}")
