"""The video's frames, rendered in a process of its own: MuJoCo reads ``MUJOCO_GL`` once, at import.

``python -m exosmc.viewer.render_worker SPEC.npz OUT.mp4 [--gif OUT.gif] [--still OUT.png]`` renders the spec of
:func:`exosmc.viewer.video.video_spec`, printing ``frame k`` after each frame. It exits with
:data:`exosmc.viewer.video.GL_UNAVAILABLE` (one line on standard error saying why) when its OpenGL
cannot be had, so that the caller may try another back end in a new process.
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import numpy as np

from exosmc.files import atomic_path

#: The exit status when this process's OpenGL cannot be had.
GL_UNAVAILABLE = 3
#: Largest width of the GIF, pixels (a GIF of every frame at 1280 x 720 would weigh hundreds of MB).
GIF_WIDTH = 640
_DESIRED_RGBA = np.array([0.15, 0.15, 0.15, 1.0], dtype=np.float32)


def _font(size: int):
    from matplotlib import font_manager
    from PIL import ImageFont

    return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size)


def _caption(frame: np.ndarray, text: str, colors: np.ndarray, font) -> np.ndarray:
    """``frame`` with ``text`` (a line a run, the last the time) on a pale box, each run's line led by
    a square of its colour."""
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image, "RGBA")
    lines = text.split("\n")
    size = font.size
    pad, step = size // 2, int(size * 1.35)
    width = max(draw.textlength(line, font=font) for line in lines) + 2 * pad + size * 1.4
    draw.rectangle([pad, pad, pad + width, pad + step * len(lines) + pad], fill=(255, 255, 255, 215))
    for i, line in enumerate(lines):
        y = 2 * pad + i * step
        x = 2 * pad
        if i < len(colors):
            rgb = tuple(int(255 * c) for c in colors[i][:3])
            draw.rectangle([x, y + size * 0.15, x + size * 0.8, y + size * 0.95], fill=rgb)
        draw.text((x + size * 1.2, y), line, fill=(20, 20, 20), font=font)
    return np.asarray(image)


def _add_path(mujoco, scene, points: np.ndarray, rgba, radius: float) -> None:
    """Capsules along ``points`` (P, 3) m into the scene's user geoms, as many as it has room for."""
    for a, b in zip(points[:-1], points[1:]):
        if scene.ngeom >= scene.maxgeom:
            return
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))) or np.allclose(a, b):
            continue
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.zeros(9), rgba)
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, radius, a, b)
        scene.ngeom += 1


def _add_events(mujoco, scene, spec: dict, f: int) -> None:
    """A sphere where the hand was at each event that has happened by frame ``f``."""
    size = np.array([float(spec["event_radius"]), 0.0, 0.0])
    for _, frame, x, y, z, stop in spec["events"]:
        if frame > f or scene.ngeom >= scene.maxgeom:
            continue
        rgba = spec["event_rgba"][int(stop)].astype(np.float32)
        mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, size, np.array([x, y, z]),
                            np.eye(3).ravel(), rgba)
        scene.ngeom += 1


def _colour_cuffs(model, ids: np.ndarray, spec: dict, f: int) -> None:
    """Each run's cuff rings from their idle to their loaded colour as their force at frame ``f``
    nears the largest of the runs."""
    scale = float(spec["cuff_scale"])
    idle, loaded = spec["cuff_rgba"]
    for (k, c), geom in np.ndenumerate(ids):
        if geom < 0:
            continue
        v = spec["cuff_force"][k, c, f]
        share = min(1.0, v / scale) if np.isfinite(v) and scale > 0 else 0.0
        model.geom_rgba[geom] = idle + share * (loaded - idle)


def render(spec: dict, out: Path, gif: Path | None = None, still: Path | None = None, report=print) -> int:
    """Render every frame of ``spec`` into ``out`` (and ``gif``; and frame ``spec["still_frame"]`` as
    the PNG ``still``); returns the number of frames."""
    try:
        import mujoco

        model = mujoco.MjModel.from_xml_string(str(spec["mjcf"]))
        width, height = (int(v) for v in spec["size"])
        renderer = mujoco.Renderer(model, height=height, width=width, max_geom=20000)
    except Exception as error:  # noqa: BLE001 - any failure to get a GL context means: try another
        print(f"{type(error).__name__}: {error}".replace("\n", " "), file=sys.stderr)
        raise SystemExit(GL_UNAVAILABLE) from None
    import imageio.v2 as imageio

    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = spec["lookat"]
    camera.distance = float(spec["distance"])
    camera.azimuth = float(spec["azimuth"])
    camera.elevation = float(spec["elevation"])
    fps = float(spec["fps"])
    colors = spec["colors"].astype(np.float32)
    font = _font(max(12, height // 36))
    frames = len(spec["mocap_pos"])
    cuff_ids = np.array([[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, str(name)) for name in row]
                         for row in spec["cuff_geoms"]], dtype=int).reshape(spec["cuff_geoms"].shape)
    radius = float(spec["path_radius"])
    with contextlib.ExitStack() as files:
        writer = imageio.get_writer(files.enter_context(atomic_path(out)), format="FFMPEG", mode="I", fps=fps,
                                    codec="libx264", pixelformat="yuv420p", macro_block_size=2, quality=8,
                                    ffmpeg_log_level="error")
        files.callback(writer.close)  # closed before the file is renamed into place
        gif_writer = None
        if gif is not None:
            gif_writer = imageio.get_writer(files.enter_context(atomic_path(gif)), format="GIF", mode="I",
                                            duration=1000.0 / fps, loop=0)
            files.callback(gif_writer.close)
        for f in range(frames):
            data.mocap_pos[:] = spec["mocap_pos"][f]
            data.mocap_quat[:] = spec["mocap_quat"][f]
            _colour_cuffs(model, cuff_ids, spec, f)
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, camera)
            for path in spec["desired"]:
                _add_path(mujoco, renderer.scene, path, _DESIRED_RGBA, radius)
            for trace, rgba in zip(spec["traces"], colors):
                _add_path(mujoco, renderer.scene, trace[:f + 1], rgba, 1.4 * radius)
            _add_events(mujoco, renderer.scene, spec, f)
            image = _caption(renderer.render(), str(spec["captions"][f]), colors, font)
            writer.append_data(image)
            if gif_writer is not None:
                gif_writer.append_data(_shrunk(image))
            if still is not None and f == int(spec["still_frame"]):
                from PIL import Image

                with atomic_path(still) as tmp:
                    Image.fromarray(image).save(tmp, format="PNG")
            report(f"frame {f + 1}", flush=True)
    renderer.close()
    return frames


def _shrunk(image: np.ndarray) -> np.ndarray:
    from PIL import Image

    height, width = image.shape[:2]
    if width <= GIF_WIDTH:
        return image
    small = Image.fromarray(image).resize((GIF_WIDTH, round(height * GIF_WIDTH / width)), Image.LANCZOS)
    return np.asarray(small)


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m exosmc.viewer.render_worker")
    parser.add_argument("spec", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--gif", type=Path)
    parser.add_argument("--still", type=Path)
    args = parser.parse_args(argv)
    with np.load(args.spec, allow_pickle=False) as data:
        spec = {name: data[name] for name in data.files}
    render(spec, args.out, args.gif, args.still)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
