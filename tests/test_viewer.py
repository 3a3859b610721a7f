"""The runs in 3-D: the scene against the model's kinematics, the page (offline, within its budget,
in a real browser), the video (decoded, its frames counted, on each OpenGL back end) and
``exosmc animate``.

The browser tests need Debian's ``chromium``; the video tests MuJoCo, imageio and an OpenGL back end
(EGL or OSMesa): ``.ci/run`` installs what is missing, elsewhere they skip, saying what is missing.
"""

from __future__ import annotations

import base64
import contextlib
import dataclasses
import io
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from exosmc.cli import main
from exosmc.files import check_complete
from exosmc.model import load_robot
from exosmc.model.export import world_from_base_rotation
from exosmc.plant.parts.wearer import WearerArm, segment_table
from exosmc.sim import Result
from exosmc.viewer import page as page_module
from exosmc.viewer.scene import (ALUMINIUM, LIMBS, frame_times, housing_radius, limb_radius, sample_indices,
                                 scene_of)

from browser import Browser, find_chromium
from conftest import each_task_solved_once

ROBOT = load_robot()
R = world_from_base_rotation(ROBOT.params.gravity)
#: The device scenario's conventional SMC is stopped by the safety monitor at 0.518 s (a protective
#: stop, an event): a run that ends early, beside one that goes on.
NAMES = ("ppf-ftsmc", "conventional-smc")


def _run(argv) -> dict:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return {"code": code, "stdout": out.getvalue(), "stderr": err.getvalue()}


@pytest.fixture(scope="module", autouse=True)
def _each_task_solved_once():
    with each_task_solved_once():
        yield


@pytest.fixture(scope="module")
def device(tmp_path_factory):
    """`exosmc compare` of the two paper laws in the device scenario over 2 s."""
    out = tmp_path_factory.mktemp("viewer") / "compare"
    run = _run(["compare", "--controllers", ",".join(NAMES), "--scenario", "device", "--duration", "2",
                "--no-progress", "--out", out])
    assert run["code"] == 0, run["stderr"]
    results = {name: Result.load(out / "runs" / name) for name in NAMES}
    assert results["conventional-smc"].status == "protective-stop"
    return {"dir": out, "results": results}


@pytest.fixture(scope="module")
def scene(device):
    return scene_of(device["results"], ROBOT, WearerArm(), fps=30.0, title="device")


# -- the scene --------------------------------------------------------------------------------------

def test_frames_hold_the_sample_of_their_time():
    times = frame_times(2.0, 30.0)
    assert len(times) == 61 and times[-1] == pytest.approx(2.0)
    t = np.arange(0, 1.0, 1e-3)
    k = sample_indices(t, times, 1e-3)
    assert np.all(t[k] <= times + 1e-12) and np.all(times[:30] - t[k[:30]] < 1e-3)  # the last sample at or before
    assert np.all(k[30:] == len(t) - 1)  # past the run's end: its last sample


def test_each_links_pose_is_the_models_in_the_world_frame(device, scene):
    result = device["results"]["ppf-ftsmc"]
    track = scene.tracks[0]
    k = sample_indices(result.t, scene.times, result.info.dt)
    for f in (0, 17, 45, 60):
        poses = ROBOT.link_poses(result.q[k[f]])
        for j in range(ROBOT.n):
            np.testing.assert_allclose(track.poses[f, j, :3, :3], R @ poses[j + 1][:3, :3], atol=1e-12)
            np.testing.assert_allclose(track.poses[f, j, :3, 3], R @ poses[j + 1][:3, 3], atol=1e-12)


def test_the_handle_sits_on_the_recorded_end_effector(device, scene):
    """Forward kinematics two ways: the handle's sphere (on link 7, at the grip point) against the
    run's recorded x, rotated into the world."""
    for track, result in zip(scene.tracks, device["results"].values()):
        handle = next(s for s in scene.bodies[6].shapes if s.role == "handle")
        centres = track.poses[:, 6] @ handle.pose[:, 3]
        k = sample_indices(result.t, scene.times, result.info.dt)
        np.testing.assert_allclose(centres[:, :3], result.x[k] @ R.T, atol=1e-9)
        np.testing.assert_allclose(track.trace, result.x[k] @ R.T, atol=1e-15)


def test_a_stopped_run_says_when_it_stopped_and_shows_what_was_recorded(device, scene):
    """After a protective stop the record goes on (the arm held by the monitor): the scene shows it,
    marked as stopped from the stop time on."""
    smc = scene.tracks[1]
    result = device["results"]["conventional-smc"]
    assert smc.status == "protective-stop" and smc.stop_time == pytest.approx(result.stop_time)
    stopped = scene.times > result.stop_time + 1e-9
    assert np.array_equal(smc.live, ~stopped) and stopped.any()
    f = int(np.flatnonzero(stopped)[-1])
    k = sample_indices(result.t, scene.times, result.info.dt)[f]
    np.testing.assert_allclose(smc.poses[f, 3, :3, 3], R @ ROBOT.link_poses(result.q[k])[4][:3, 3], atol=1e-12)
    assert smc.events and smc.events[-1]["t"] == pytest.approx(result.stop_time)


def test_a_record_that_ends_early_holds_its_last_sample(device):
    """A diverged run's arrays end where it was stopped: its last pose is held to the end."""
    result = device["results"]["ppf-ftsmc"]
    cut = {name: getattr(result, name)[:300] for name in ("t", "q", "dq", "q_d", "dq_d", "ddq_d", "tau", "x", "x_d")}
    ended = dataclasses.replace(result, **cut, status="diverged", stop_time=0.299, message="diverged")
    track = scene_of({"ppf-ftsmc": ended}, ROBOT, fps=30.0).tracks[0]
    after = frame_times(2.0, 30.0) >= 0.3
    np.testing.assert_array_equal(track.poses[after], np.broadcast_to(track.poses[after][0], track.poses[after].shape))
    np.testing.assert_allclose(track.trace[after][0], result.x[299] @ R.T)
    assert not track.live[after].any() and track.live[~after].all()


def test_samples_that_are_not_finite_hold_the_last_finite_pose(device, tmp_path):
    """A diverging run's last samples may be NaN or inf: the arm holds its last finite pose, and the
    page is still written (a detail that is not finite becomes null)."""
    result = device["results"]["ppf-ftsmc"]
    q, x = result.q.copy(), result.x.copy()
    q[400:], x[400:] = np.nan, np.inf
    events = [{"t": 0.4, "joint": 1, "kind": "diverged", "detail": float("nan")}]
    broken = dataclasses.replace(result, q=q, x=x, events=events, status="diverged", stop_time=0.4)
    scene = scene_of({"ppf-ftsmc": broken}, ROBOT, fps=30.0)
    track = scene.tracks[0]
    late = scene.times >= 0.4
    np.testing.assert_array_equal(track.poses[late], np.broadcast_to(track.poses[11], track.poses[late].shape))
    assert np.all(np.isfinite(track.trace))
    data = _page_data(page_module.write_page(scene, tmp_path / "a.html").read_text())
    assert data["tracks"][0]["events"][0]["detail"] is None


def test_housings_are_aluminium_cylinders_of_the_links_mass(scene):
    for body, link in zip(scene.bodies, ROBOT.params.links):
        housing = body.shapes[0]
        r, length = housing.size
        assert housing.kind == "cylinder" and length == pytest.approx(2 * r)
        assert ALUMINIUM * np.pi * r**2 * length == pytest.approx(link.mass, rel=1e-9)
        np.testing.assert_allclose(housing.pose[:3, 3], [0.0, 0.0, link.com[2]])
    assert housing_radius(1e-6) == 0.01  # a massless link is still drawn


def test_the_wearers_limbs_span_its_joint_centres_with_de_levas_radii(scene):
    """The upper arm from the shoulder to the elbow (frames 1 and 4: 0.26 m apart in ETS-MARSE), the
    forearm from the elbow to the wrist (0.25 m), the hand de Leva's hand length."""
    table = segment_table()
    height = WearerArm().height
    lengths = {"upper_arm": ROBOT.params.links[2].d, "forearm": ROBOT.params.links[4].d,
               "hand": table["hand"]["length"] * height / table["reference_stature"]}
    for name, (carrier, _, _) in LIMBS.items():
        limb = next(s for s in scene.bodies[carrier - 1].shapes if s.role == "wearer")
        r, length = limb.size
        assert length == pytest.approx(lengths[name], rel=1e-9), name
        expected_r = np.sqrt(2) * table[name]["radius_longitudinal"] * table[name]["length"] * height / 1.741
        assert r == pytest.approx(expected_r, rel=1e-9) and r == limb_radius(name, height)


def test_the_strapped_arms_shoulder_stays_at_its_centre_in_the_trunk():
    """Posed by MuJoCo at random angles, the upper arm's capsule keeps its proximal end at the
    shoulder's centre (frame 0 plus shoulder_offset, base frame) and its length."""
    pytest.importorskip("mujoco")
    from exosmc.viewer.scene import limb_shapes
    from exosmc.viewer.strapped_poses import StrappedPoses

    wearer = WearerArm(model="strapped", shoulder_offset=(0.02, -0.01, 0.015), elbow_offset=(0.01, 0.0, -0.01))
    chain = StrappedPoses(ROBOT, wearer)
    limbs = limb_shapes(chain.poses_at_rest(), ROBOT.params.ee_offset, wearer.height)
    upper = limbs[3][0]
    rng = np.random.default_rng(7)
    q, arm_q = rng.uniform(-1.0, 1.0, (5, 7)), rng.uniform(-1.0, 1.0, (5, 7))
    poses = chain.poses(q, arm_q, [3])[:, 0]
    near = upper.pose @ np.array([0.0, 0.0, -upper.size[1] / 2, 1.0])
    for T in poses:
        np.testing.assert_allclose((T @ near)[:3], R @ np.asarray(wearer.shoulder_offset), atol=1e-12)
    np.testing.assert_allclose(chain.poses(q, np.full((5, 7), np.nan), [3]), chain.poses(q, np.zeros((5, 7)), [3]))


def test_a_run_without_samples_or_without_its_arm_record_is_refused(device):
    result = device["results"]["ppf-ftsmc"]
    with pytest.raises(ValueError, match="no runs"):
        scene_of({}, ROBOT)
    empty = Result(**{name: getattr(result, name)[:0] for name in ("t", "q", "dq", "q_d", "dq_d", "ddq_d", "tau",
                                                                    "x", "x_d")}, info=result.info)
    with pytest.raises(ValueError, match="no samples"):
        scene_of({"empty": empty}, ROBOT)
    pytest.importorskip("mujoco")
    with pytest.raises(ValueError, match="arm_q"):
        scene_of({"ppf-ftsmc": result}, ROBOT, WearerArm(model="strapped"))


# -- the page ---------------------------------------------------------------------------------------

def _page_data(text: str) -> dict:
    data = re.search(r'<script type="application/json" id="exosmc-data">(.*?)</script>', text, re.S).group(1)
    return json.loads(data.replace("<\\/", "</"))


def _floats(b64: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(b64), dtype="<f4")


def test_the_page_holds_the_scenes_arrays(scene, tmp_path):
    path = page_module.write_page(scene, tmp_path / "animation.html")
    data = _page_data(path.read_text())
    assert data["fps"] == 30.0 and len(data["times"]) == len(scene.times)
    assert [t["label"] for t in data["tracks"]] == [t.label for t in scene.tracks]
    for sent, track in zip(data["tracks"], scene.tracks):
        poses = _floats(sent["poses"]).reshape(len(scene.times), len(scene.bodies), 3, 4)
        np.testing.assert_allclose(poses, track.poses[:, :, :3, :], atol=1e-6)
        np.testing.assert_allclose(_floats(sent["errors"]).reshape(track.errors.shape), track.errors, atol=1e-7,
                                   rtol=1e-6)
        assert sent["live"] == track.live.tolist() and sent["status"] == track.status
    np.testing.assert_allclose(_floats(data["desired"]).reshape(-1, 3), scene.desired, atol=1e-6)


def test_the_page_is_offline_and_within_its_budget_for_eight_controllers(device, tmp_path):
    """Eight runs over 8 s at 30 frames a second: the size depends on the frames, bodies and joints only."""
    result = device["results"]["ppf-ftsmc"]
    names = ["ppf-ftsmc", "conventional-smc", "computed-torque", "exponential-smc", "slotine-li-smc", "nftsmc",
             "ftsmc", "sta-tde"]
    short = scene_of({name: result for name in names}, ROBOT, WearerArm(), fps=30.0)
    times = frame_times(8.0, 30.0)
    F = len(times)
    tracks = tuple(dataclasses.replace(t, poses=np.resize(t.poses, (F,) + t.poses.shape[1:]),
                                       trace=np.resize(t.trace, (F, 3)), errors=np.resize(t.errors, (F, 7)),
                                       live=np.ones(F, bool)) for t in short.tracks)
    eight = dataclasses.replace(short, times=times, tracks=tracks, desired=np.resize(short.desired, (F, 3)))
    text = page_module.page_html(eight)
    assert len(text.encode()) <= page_module.PAGE_BUDGET
    urls = re.findall(r"https?://[^\s\"'<>)]*", text)
    assert all(url.startswith("http://www.w3.org/") for url in urls), set(urls)
    assert "<script src" not in text and "<link" not in text  # every script inlined


# -- in a real browser ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def browser():
    if find_chromium() is None:
        pytest.skip("no Chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)")
    with Browser(width=1280, height=720) as b:
        yield b


@pytest.fixture(scope="module")
def opened(device, browser):
    page = browser.open(device["dir"] / "animation.html")
    page.wait_for("window.exosmc && window.exosmc.ready")
    yield page
    page.close()


def _screen(page, t, path):
    page.evaluate(f"window.exosmc.seek({t})")
    return page.screenshot(path)


@pytest.mark.slow
def test_the_page_draws_webgl_and_moves_with_the_time_slider(opened, tmp_path):
    assert opened.evaluate("!!document.querySelector('#scene canvas').getContext('webgl2') || "
                           "!!document.querySelector('#scene canvas').getContext('webgl')")
    early, late = _screen(opened, 0.1, tmp_path / "early.png"), _screen(opened, 1.9, tmp_path / "late.png")
    assert early != late
    state = opened.evaluate("window.exosmc.state()")
    assert state["frame"] == 57 and state["frames"] == 61 and not state["playing"]
    from PIL import Image

    a = np.asarray(Image.open(tmp_path / "early.png").convert("RGB"), dtype=int)
    b = np.asarray(Image.open(tmp_path / "late.png").convert("RGB"), dtype=int)
    changed = np.any(a != b, axis=2)
    assert changed[200:, :].mean() > 0.002  # the scene moved, not only the panel's numbers
    assert opened.console_errors == []


def test_the_panel_shows_the_time_errors_and_the_stop_as_the_run_plays(opened, device):
    opened.evaluate("window.exosmc.seek(0.3)")
    text = opened.evaluate("document.getElementById('panel').innerText")
    assert "t = 0.30 s / 2.00 s" in text and "protective-stop" not in text
    assert opened.evaluate("document.querySelectorAll('#events li.passed').length") == 0
    opened.evaluate("window.exosmc.seek(1.0)")
    text = opened.evaluate("document.getElementById('panel').innerText")
    stop = device["results"]["conventional-smc"].stop_time
    assert f"protective-stop at {stop:.2f} s" in text
    assert opened.evaluate("document.querySelectorAll('#events li.passed').length") >= 1
    smc = device["results"]["conventional-smc"]
    e2 = smc.e[int(np.flatnonzero(smc.t <= 1.0 + 1e-9)[-1]), 1]  # joint 2's error at 1 s, in degrees
    shown = opened.evaluate("document.querySelectorAll('#rows tr')[1].children[5].textContent")
    assert float(shown) == pytest.approx(np.degrees(e2), abs=0.0051)
    assert opened.console_errors == []


def test_play_advances_the_time_and_side_by_side_moves_the_arms(opened, tmp_path):
    opened.evaluate("window.exosmc.seek(0)")
    opened.evaluate("window.exosmc.play()")
    opened.wait_for("window.exosmc.state().time > 0.2", timeout=20)
    opened.evaluate("window.exosmc.pause()")
    opened.evaluate("window.exosmc.seek(1.5)")
    overlay = opened.screenshot(tmp_path / "overlay.png")
    opened.evaluate("window.exosmc.setLayout('side')")
    side = opened.screenshot(tmp_path / "side.png")
    opened.evaluate("window.exosmc.setLayout('overlay')")
    assert overlay != side and opened.console_errors == []


@pytest.fixture(scope="module")
def strapped(tmp_path_factory):
    """`exosmc animate --controllers ppf-ftsmc` with the strapped, misaligned wearer, 0.3 s, no video."""
    pytest.importorskip("mujoco")
    out = tmp_path_factory.mktemp("strapped") / "anim"
    run = _run(["animate", "--controllers", "ppf-ftsmc", "--config", Path("examples/strapped-device.toml").absolute(),
                "--duration", "0.3", "--no-video", "--no-progress", "--out", out])
    assert run["code"] == 0, run["stderr"]
    return {"dir": out, "result": Result.load(out / "runs" / "ppf-ftsmc")}


@pytest.mark.slow
def test_a_strapped_page_shows_the_cuff_forces_and_colours_the_cuffs(browser, strapped, tmp_path):
    page = browser.open(strapped["dir"] / "animation.html")
    page.wait_for("window.exosmc && window.exosmc.ready")
    force = np.linalg.norm(strapped["result"].interaction["cuff_upper_arm"][:, :3], axis=1)
    page.evaluate("window.exosmc.seek(0)")
    idle = page.evaluate("window.exosmc.cuffColor(0, 'upper_arm')")
    page.evaluate("window.exosmc.seek(0.3)")
    text = page.evaluate("document.getElementById('panel').innerText")
    shown = page.evaluate("document.querySelector('#rows tr').children[11].textContent")
    assert "cuff upper arm N" in text and float(shown) == pytest.approx(force[-1], abs=0.051)
    loaded = page.evaluate("window.exosmc.cuffColor(0, 'upper_arm')")
    red = lambda c: int(c[1:3], 16) - int(c[5:7], 16)  # noqa: E731
    assert force[0] < 0.05 * force[-1] and red(idle) <= 2  # strapped in (nearly) unloaded: grey
    assert red(loaded) > red(idle) + 10  # loaded: redder
    assert page.evaluate("window.exosmc.state().frames") == 10
    page.screenshot(tmp_path / "strapped.png")
    assert page.console_errors == []
    page.close()


def test_the_video_spec_colours_the_cuffs_by_force_and_spreads_the_arms_side_by_side(strapped):
    pytest.importorskip("mujoco")
    from exosmc.experiments.animate import load_runs
    from exosmc.viewer.scene import SIDE_STEP, camera, view_centre
    from exosmc.viewer.video import video_spec

    results, robot, wearer = load_runs([strapped["dir"] / "runs" / "ppf-ftsmc"] * 2)
    scene = scene_of(results, robot, wearer, fps=10.0)
    spec = video_spec(scene, 160, 90, layout="side")
    mjcf = str(spec["mjcf"])
    for k in range(2):
        for c, name in enumerate(("forearm", "hand", "upper_arm")):
            assert spec["cuff_geoms"][k, c] == f"t{k}_cuff_{name}" and f'name="t{k}_cuff_{name}"' in mjcf
            np.testing.assert_array_equal(spec["cuff_force"][k, c], scene.tracks[k].cuff_force[name])
    assert float(spec["cuff_scale"]) == pytest.approx(max(v.max() for v in scene.tracks[0].cuff_force.values()))
    side, overlay = camera(scene, "side"), camera(scene, "overlay")
    sight = side["eye"] - side["target"]
    step = side["shifts"][1] - side["shifts"][0]
    assert np.linalg.norm(step) == pytest.approx(SIDE_STEP) and step @ sight == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(side["target"], view_centre(scene) + side["shifts"].mean(axis=0))
    assert not overlay["shifts"].any() and np.allclose(overlay["target"], view_centre(scene))
    np.testing.assert_allclose(spec["traces"][1] - spec["traces"][0], np.broadcast_to(step, (len(scene.times), 3)))


# -- the video --------------------------------------------------------------------------------------

def _gl_backend_works(backend: str) -> str | None:
    """None if MuJoCo renders with ``backend`` here, else why not (in a process of its own)."""
    code = textwrap.dedent("""
        import mujoco
        m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="1"/></worldbody></mujoco>')
        mujoco.Renderer(m, 64, 64).close()
    """)
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    if run.returncode == 0:
        return None
    return (run.stderr.strip().splitlines() or ["exit status %d" % run.returncode])[-1]


def _video_ready():
    pytest.importorskip("mujoco")
    pytest.importorskip("imageio_ffmpeg", reason="imageio-ffmpeg is missing (pip install 'exosmc[video]')")


def _decoded_frames(path: Path) -> list:
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    return meta, [np.frombuffer(frame, dtype=np.uint8).reshape(meta["size"][1], meta["size"][0], 3)
                  for frame in reader]


@pytest.mark.parametrize("backend", ["egl", "osmesa"])
@pytest.mark.slow
def test_the_video_decodes_to_one_frame_per_scene_frame(device, tmp_path, monkeypatch, backend):
    _video_ready()
    why = _gl_backend_works(backend)
    if why is not None:
        pytest.skip(f"MuJoCo cannot render with MUJOCO_GL={backend} here: {why}")
    from exosmc.viewer.video import render_video

    monkeypatch.setenv("MUJOCO_GL", backend)
    scene = scene_of(device["results"], ROBOT, WearerArm(), fps=10.0)
    seen = []
    path = render_video(scene, tmp_path / "a.mp4", width=192, height=108, gif=tmp_path / "a.gif",
                        progress=lambda label, done, total: seen.append((label, done, total)))
    meta, frames = _decoded_frames(path)
    assert len(frames) == len(scene.times) == 21 and tuple(meta["size"]) == (192, 108)
    assert meta["fps"] == pytest.approx(10.0)
    assert frames[0].std() > 5 and np.any(frames[0] != frames[-1])  # a picture, and it moves
    assert seen[-1] == (f"video ({backend})", 21, 21)
    import imageio.v2 as imageio

    assert len(imageio.mimread(tmp_path / "a.gif")) == 21
    assert not list(tmp_path.glob(".*tmp*"))  # every file whole or not at all


@pytest.mark.slow
def test_without_a_working_backend_the_next_is_tried_in_a_new_process(device, tmp_path, monkeypatch):
    """glfw needs a display: without one its process fails, and OSMesa's (or EGL's) is tried next."""
    _video_ready()
    working = next((b for b in ("osmesa", "egl") if _gl_backend_works(b) is None), None)
    if working is None:
        pytest.skip("neither OSMesa nor EGL renders here")
    from exosmc.viewer import video

    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(video, "BACKENDS", ("glfw", working))
    scene = scene_of(device["results"], ROBOT, WearerArm(), fps=2.0)
    seen = []
    video.render_video(scene, tmp_path / "b.mp4", width=128, height=72,
                       progress=lambda label, done, total: seen.append(label))
    assert len(_decoded_frames(tmp_path / "b.mp4")[1]) == len(scene.times)
    assert set(seen) == {f"video ({working})"}
    monkeypatch.setattr(video, "BACKENDS", ("glfw",))
    with pytest.raises(video.GLUnavailable, match=r"MUJOCO_GL=glfw: ") as caught:
        video.render_video(scene, tmp_path / "c.mp4", width=128, height=72)
    assert "\n" not in str(caught.value) and not (tmp_path / "c.mp4").exists()


# -- exosmc animate ---------------------------------------------------------------------------------

@pytest.mark.slow
def test_animate_from_saved_runs_writes_the_page_and_the_video(device, tmp_path):
    _video_ready()
    if _gl_backend_works("egl") and _gl_backend_works("osmesa"):
        pytest.skip("no OpenGL back end renders here")
    out = tmp_path / "anim"
    runs = [device["dir"] / "runs" / name for name in NAMES]
    run = _run(["animate", "--from", *runs, "--out", out, "--fps", "5", "--width", "160", "--height", "90",
                "--still", "1.0", "--no-progress"])
    assert run["code"] == 0, run["stderr"]
    check_complete(out)
    summary = json.loads((out / "animation.json").read_text())
    assert summary["files"] == ["animation.html", "animation.mp4", "animation.png"] and summary["frames"] == 11
    frames = _decoded_frames(out / "animation.mp4")[1]
    assert summary["video_error"] is None and len(frames) == 11
    from PIL import Image

    still = np.asarray(Image.open(out / "animation.png").convert("RGB"), dtype=float)
    assert still.shape == (90, 160, 3) and np.abs(still - frames[5]).mean() < 8  # frame 5 (1 s), as encoded
    assert "11 frames at 5 per second" in run["stdout"]


def test_animate_without_gl_writes_the_page_and_says_why_in_one_line(device, tmp_path, monkeypatch):
    pytest.importorskip("mujoco")
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "anim"
    run = _run(["animate", "--from", device["dir"] / "runs" / "ppf-ftsmc", "--out", out, "--fps", "2",
                "--no-progress"])
    assert run["code"] == 0, run["stderr"]
    assert (out / "animation.html").is_file() and not (out / "animation.mp4").exists()
    lines = run["stderr"].strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("exosmc: no video: no working OpenGL") and "glfw" in lines[0]


def test_without_the_video_packages_the_page_is_written_and_the_extra_named(device, tmp_path, monkeypatch):
    from exosmc.experiments.animate import write_animation
    from exosmc.viewer import video

    monkeypatch.setitem(video.NEEDS, "exosmc_no_such_module", "no-such-package")
    summary = write_animation({"ppf-ftsmc": device["results"]["ppf-ftsmc"]}, ROBOT, WearerArm(), tmp_path, fps=2)
    assert summary["files"] == ["animation.html"] and (tmp_path / "animation.html").is_file()
    assert summary["video_error"] == "no-such-package not installed (pip install 'exosmc[video]')"


def test_animate_runs_controllers_and_saves_them_beside_the_page(tmp_path):
    out = tmp_path / "anim"
    run = _run(["animate", "--controllers", "ppf-ftsmc", "--duration", "0.2", "--no-video", "--no-progress",
                "--out", out])
    assert run["code"] == 0, run["stderr"]
    check_complete(out)
    assert (out / "config.toml").is_file() and (out / "runs" / "ppf-ftsmc" / "arrays.npz").is_file()
    data = _page_data((out / "animation.html").read_text())
    assert len(data["times"]) == 7 and [t["label"] for t in data["tracks"]] == ["PPF-FTSMC (proposed)"]


@pytest.mark.parametrize("argv, message", [
    (["--fps", "0"], "--fps: 0 is out of range; allowed: [1, 120]"),
    (["--width", "333"], "--width/--height: video width = 333: must be an even number"),
    (["--scenario", "device"], "--scenario: only with --controllers"),
])
def test_animate_refuses_bad_options_in_one_line(device, tmp_path, argv, message):
    run = _run(["animate", "--from", device["dir"] / "runs" / "ppf-ftsmc", "--out", tmp_path / "x", *argv])
    assert run["code"] == 2 and run["stderr"].count("\n") == 1 and message in run["stderr"], run["stderr"]
    assert not (tmp_path / "x").exists()


def test_animate_refuses_to_replace_the_runs_it_draws_or_another_result(device, tmp_path):
    run = _run(["animate", "--from", device["dir"] / "runs" / "ppf-ftsmc", "--out", device["dir"]])
    assert run["code"] == 2 and "holds the runs to animate" in run["stderr"]
    other = tmp_path / "other"
    shutil.copytree(device["dir"], other)
    run = _run(["animate", "--from", device["dir"] / "runs" / "ppf-ftsmc", "--out", other])
    assert run["code"] == 2 and "holds the result of 'exosmc compare'" in run["stderr"]
    run = _run(["animate", "--from", tmp_path / "nowhere", "--out", tmp_path / "y"])
    assert run["code"] == 2 and "nowhere" in run["stderr"] and run["stderr"].count("\n") == 1


def test_reports_link_the_page_beside_them(device):
    report = (device["dir"] / "report.html").read_text()
    assert 'href="animation.html"' in report and (device["dir"] / "animation.html").is_file()
    data = _page_data((device["dir"] / "animation.html").read_text())
    assert [t["status"] for t in data["tracks"]] == ["ok", "protective-stop"]
