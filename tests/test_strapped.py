"""The strapped wearer (issue 21): the arm as its own chain on MuJoCo, held by compliant cuffs,
checked against hand calculations (statics of an arm held still), against the segments wearer
(cuffs 1000 times stiffer), and for what misalignment and the load cells do."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest

from exosmc import load_robot
from exosmc.experiments.config import Config, ConfigError, build
from exosmc.plant import make_plant
from exosmc.plant.integrators import rk4_step_staged
from exosmc.plant.mujoco_plant import Session
from exosmc.plant.parts.wearer import WearerArm
from exosmc.plant.strapped import CUFFS, LoadCells, UPPER_ARM_CUFF
from exosmc.sim import Result, simulate

from conftest import each_task_solved_once

G = 9.81


@pytest.fixture(scope="module", autouse=True)
def _solve_each_task_once():
    with each_task_solved_once():
        yield


def _setup(scenario="paper", **wearer):
    table = "\n".join(f"{k} = {v!r}".replace("'", '"').replace("(", "[").replace(")", "]") for k, v in wearer.items())
    text = f'[plant]\nengine = "mujoco"\nscenario = "{scenario}"\n[plant.wearer]\nmodel = "strapped"\n{table}\n'
    return build(Config.from_dict(tomllib.loads(text)))


def _held_still(plant, q0, seconds=1.5, h=1e-3):
    """The plant's session with the exoskeleton held at q0 (its joints put back after every step)
    while the arm settles in its cuffs; returns the session and the final (x, v)."""
    session = Session(plant, samples=1)
    session.start(q0, np.zeros(plant.n))
    x, v = session.x, session.v
    hold = np.zeros((3, plant.n))

    def held(t, x, v, tau):  # the exoskeleton's joints do not accelerate: it stays at q0, at rest
        acceleration = session.acceleration(t, x, v, tau)
        acceleration[:plant.n] = 0.0
        return acceleration

    for step in range(int(round(seconds / h))):
        x, v = rk4_step_staged(held, step * h, x, v, hold, h)
    return session, x, v


def _arm_frames(robot, arm_q, shoulder=np.zeros(3)):
    """The arm's frames 1..7 in the base frame from our own kinematics: the robot's MDH chain at the
    arm's angles, turned at the shoulder by SHOULDER_TURN and moved by its offset."""
    from exosmc.plant.strapped import SHOULDER_TURN

    turn = np.eye(4)
    turn[:3, :3], turn[:3, 3] = SHOULDER_TURN, shoulder
    return np.array([turn @ T for T in robot.link_poses(arm_q)[1:-1]])


def _skew_free_statics(robot, wearer, arm_q, cuffs):
    """The arm's weight (N, base frame) and its moment about the shoulder's centre, from our own
    kinematics of the arm's chain (the robot's frames at the arm's angles, aligned) and de Leva's
    segments: the independent side of the hand calculation."""
    poses = _arm_frames(robot, arm_q)
    g = np.asarray(robot.params.gravity)
    weight, moment = np.zeros(3), np.zeros(3)
    for seg in wearer.segments(robot.params):
        T = poses[seg.link]
        com = T[:3, :3] @ seg.com + T[:3, 3]
        weight += seg.mass * g
        moment += np.cross(com, seg.mass * g)  # the shoulder's centre is frame 0's origin
    return weight, moment


@pytest.mark.slow
def test_an_arm_held_still_is_carried_by_its_cuffs_and_its_shoulder():
    """Hand calculation: the exoskeleton held still, the arm's passive joints free, the arm settles
    in its cuffs. Then the cuffs' forces on the arm and the shoulder's reaction carry its weight
    (3.7 kg, 36 N), and their moments about the shoulder's centre balance the weight's, computed
    from our kinematics and de Leva's segments, not MuJoCo's; and the cuffs alone carry all the
    moment about the shoulder (its joints are free)."""
    robot = load_robot()
    plant = make_plant(robot, "nominal", engine="mujoco", wearer={"model": "strapped", "passive_scale": 0.0})
    wearer = plant.part("wearer")
    q0 = np.array([0.3, 0.5, 0.2, 1.2, 0.1, 0.2, 0.1])
    session, x, v = _held_still(plant, q0)
    session.wearer.record(0, x, v)
    records = session.interaction()
    arm_q = records["arm_q"][0]
    poses = _arm_frames(robot, arm_q)
    robot_poses = robot.link_poses(q0)[1:-1]
    total_force, total_moment = records["load_shoulder"][0, :3].copy(), records["load_shoulder"][0, 3:].copy()
    for cuff in session.wearer.arm.cuffs:
        wrench = records[f"cuff_{cuff.name}"][0]
        R = robot_poses[cuff.link][:3, :3]  # the cuff's frame: the link's axes
        T = poses[cuff.link]
        point = T[:3, :3] @ cuff.point + T[:3, 3]  # where it holds the arm
        force, moment = R @ wrench[:3], R @ wrench[3:]
        total_force += force
        total_moment += moment + np.cross(point, force)
    weight, weight_moment = _skew_free_statics(robot, wearer, arm_q, session.wearer.arm.cuffs)
    assert np.linalg.norm(weight) == pytest.approx(wearer.total_mass() * G)
    np.testing.assert_allclose(total_force, -weight, atol=1e-3 * np.linalg.norm(weight))
    np.testing.assert_allclose(total_moment, -weight_moment, atol=2e-3 * np.linalg.norm(weight_moment))
    # free shoulder joints pass no moment about their axes: the shoulder's moment is all off-axis
    axes = [_arm_frames(robot, arm_q)[j][:3, 2] for j in range(3)]
    for axis in axes:
        assert abs(records["load_shoulder"][0, 3:] @ axis) < 1e-3


def test_the_cuffs_are_the_measured_ones_and_scale_by_the_stated_rule(robot):
    wearer = WearerArm(model="strapped")
    plant = make_plant(robot, "paper", engine="mujoco", wearer={"model": "strapped"})
    cuffs = {c.name: c for c in plant.wearer_model.cuffs}
    upper = cuffs["upper_arm"].stiffness
    np.testing.assert_allclose(upper, [UPPER_ARM_CUFF["across"]] * 2 + [UPPER_ARM_CUFF["along"]]
                               + [UPPER_ARM_CUFF["about_across"]] * 2 + [UPPER_ARM_CUFF["about_long"]])
    # forearm: the ratio of longitudinal radii (de Leva: 0.121 x 0.2689 against 0.158 x 0.2817)
    c = (0.121 * 0.2689) / (0.158 * 0.2817)
    forearm = cuffs["forearm"].stiffness
    np.testing.assert_allclose(forearm[:2], upper[:2] * c)
    assert forearm[5] == pytest.approx(upper[5] * c ** 3)
    seg = {s.name: s for s in wearer.segments(robot.params)}["forearm"]
    assert cuffs["forearm"].damping[0] == pytest.approx(2 * 0.3 * np.sqrt(forearm[0] * seg.mass))


@pytest.mark.slow
def test_the_arms_joint_centres_are_displaced_by_the_offsets():
    robot = load_robot()
    shoulder, elbow = np.array([0.01, -0.02, 0.015]), np.array([0.0, 0.012, -0.01])
    plant = make_plant(robot, "nominal", engine="mujoco",
                       wearer={"model": "strapped", "shoulder_offset": shoulder.tolist(), "elbow_offset": elbow.tolist()})
    import mujoco

    q0 = np.array([0.3, 0.5, 0.2, 1.2, 0.1, 0.2, 0.1])
    session = Session(plant, samples=1)
    session.start(q0, np.zeros(7))
    data, model = session.data, session.model
    data.qpos[:] = session.x
    mujoco.mj_kinematics(model, data)
    R_wb = data.xmat[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base")].reshape(3, 3)

    def centre(body):
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        return R_wb.T @ data.xanchor[model.body_jntadr[b]]

    poses = robot.link_poses(q0)
    np.testing.assert_allclose(centre("human1"), shoulder, atol=1e-12)
    # the elbow: the robot's elbow moved by the shoulder's offset, then by elbow_offset in link 3's frame
    expected = poses[3][:3, 3] + shoulder + poses[3][:3, :3] @ elbow
    np.testing.assert_allclose(centre("human4"), expected, atol=1e-12)


@pytest.mark.slow
def test_with_stiff_cuffs_and_free_joints_the_strapped_arm_moves_as_the_segments():
    """Issue 21, item 5: aligned, cuffs 1000 times stiffer, the arm's passive joints free: the same
    joint trajectories as the segments wearer to 5e-5 rad (measured 1.4e-5 rad for computed torque,
    8.7e-6 for PPF-FTSMC), with the substeps the stiffest cuff needs (7 at 1 ms); what is left is the
    cuffs' compliance: 10 times softer cuffs leave 3.6 times as much (4.9e-5 rad; about the square
    root of 10, as the cuffs' damping, 2 zeta sqrt(k m), lags the arm behind the links)."""
    segments = build(Config.from_dict(tomllib.loads('[plant]\nengine = "mujoco"\nscenario = "paper"\n')))
    gaps = {}
    for scale in (1000.0, 100.0):
        strapped = _setup(cuff_stiffness_scale=scale, passive_scale=0.0)
        need = strapped.plant.wearer_model.substeps_needed(1e-3)
        sim = dataclasses.replace(strapped.sim, on_divergence="return", substeps=need)
        for name in ("computed-torque", "ppf-ftsmc"):
            a = simulate(strapped.plant, strapped.controller(name), strapped.task, options=sim)
            b = simulate(segments.plant, segments.controller(name), segments.task, options=sim)
            assert a.status == b.status == "ok"
            gaps[scale, name] = float(np.max(np.abs(a.q - b.q)))
    assert strapped.plant.wearer_model.substeps_needed(1e-3) >= 2
    for name in ("computed-torque", "ppf-ftsmc"):
        assert gaps[1000.0, name] <= 5e-5
        assert 2.0 <= gaps[100.0, name] / gaps[1000.0, name] <= 20.0


def test_too_few_substeps_for_the_stiffest_cuff_are_refused():
    setup = _setup(cuff_stiffness_scale=1000.0)
    need = setup.plant.wearer_model.substeps_needed(1e-3)
    sim = dataclasses.replace(setup.sim, duration=0.01)
    with pytest.raises(ValueError, match=f"sim.substeps = 1.*sim.substeps >= {need}"):
        simulate(setup.plant, setup.controller("computed-torque"), setup.task, options=sim)


def test_the_strapped_wearer_is_refused_on_pinocchio_and_its_options_on_the_segments_wearer():
    with pytest.raises(ConfigError, match="MuJoCo only.*engine = 'mujoco'"):
        build(Config.from_dict(tomllib.loads('[plant.wearer]\nmodel = "strapped"\n')))
    with pytest.raises(ConfigError, match="wearer.shoulder_offset: only the strapped wearer"):
        build(Config.from_dict(tomllib.loads('[plant.wearer]\nshoulder_offset = [0.01, 0, 0]\n')))
    with pytest.raises(ConfigError, match=r"elbow_offset.*\[-0.1, 0.1\]"):
        Config.from_dict(tomllib.loads('[plant.wearer]\nmodel = "strapped"\nelbow_offset = [0.5, 0, 0]\n'))


@pytest.fixture(scope="module")
def strapped_runs():
    """PPF-FTSMC on the paper plant with the strapped wearer, aligned and misaligned by 2 cm."""
    out = {}
    for label, offset in (("aligned", [0.0, 0.0, 0.0]), ("misaligned", [0.02, 0.0, 0.0])):
        setup = _setup(shoulder_offset=offset, elbow_offset=offset)
        sim = dataclasses.replace(setup.sim, on_divergence="return")
        out[label] = simulate(setup.plant, setup.controller("ppf-ftsmc"), setup.task, options=sim)
    return out


def test_a_strapped_run_records_the_cuffs_and_the_patients_joints(strapped_runs, tmp_path):
    run = strapped_runs["aligned"]
    assert run.status == "ok"
    m = len(run.t)
    for cuff in CUFFS:
        assert run.interaction[f"cuff_{cuff}"].shape == (m, 6)
        np.testing.assert_array_equal(run.interaction[f"cuff_{cuff}_measured"], run.interaction[f"cuff_{cuff}"])
    assert run.interaction["load_elbow"].shape == (m, 6) and run.interaction["arm_q"].shape == (m, 7)
    assert np.all(np.isfinite(run.interaction["cuff_upper_arm"]))
    metrics = run.metrics()
    peak = np.max(np.linalg.norm(run.interaction["cuff_upper_arm"][:, :3], axis=1))
    assert metrics["cuff_upper_arm_force_peak"] == pytest.approx(peak)
    assert metrics["cuff_force_peak"] == max(metrics[f"cuff_{c}_force_peak"] for c in CUFFS)
    # the upper arm (2.0 kg) hangs partly in its cuff: its peak is of the order of its weight
    assert 5.0 < metrics["cuff_upper_arm_force_peak"] < 60.0
    back = Result.load(run.save(tmp_path / "run"))
    for name, values in run.interaction.items():
        np.testing.assert_array_equal(back.interaction[name], values)
    header = (tmp_path / "run" / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert "cuff_hand_fz" in header and "load_shoulder_mx" in header and "arm_q7" in header


def test_misalignment_loads_the_cuffs_more(strapped_runs):
    """A shoulder and an elbow 2 cm off the robot's axes: the cuffs take the difference of the two
    chains' motions (measured: upper-arm cuff peak 17 N aligned, 47 N misaligned)."""
    aligned, misaligned = (strapped_runs[k].metrics() for k in ("aligned", "misaligned"))
    assert misaligned["cuff_upper_arm_force_peak"] > 1.5 * aligned["cuff_upper_arm_force_peak"]


def test_the_load_cells_filter_and_add_noise_as_stated():
    dt, bandwidth = 1e-3, 20.0
    cells = LoadCells(0.0, bandwidth, dt, (50, 1))
    wrench = np.ones((1, 6))
    readings = [cells.read(0, np.zeros((1, 6)))] + [cells.read(k, wrench).copy() for k in range(1, 50)]
    a = 1.0 - np.exp(-2 * np.pi * bandwidth * dt)
    np.testing.assert_allclose([r[0, 0] for r in readings[1:]], 1.0 - (1.0 - a) ** np.arange(1, 50), rtol=1e-12)
    noisy = LoadCells(2.0, 0.0, dt, (20000, 1), np.random.default_rng(5))
    samples = np.array([noisy.read(k, np.zeros((1, 6)))[0] for k in range(20000)])
    assert samples[:, 0].std() == pytest.approx(2.0, rel=0.03)
    assert samples[:, 3].std() == pytest.approx(2.0 * 0.05, rel=0.03)


def test_a_campaign_draws_patients_strapped_in_off_centre(tmp_path):
    """Issue 21, item 3: the offsets are campaign keys, drawn per component; each run's cuffs and
    joint loads are columns of its row."""
    import csv

    from exosmc.experiments.campaign import Campaign, Distribution, DistributionError
    from exosmc.experiments.campaign.run import run_campaign

    config = tmp_path / "c.toml"
    config.write_text('[sim]\nduration = 0.3\n[plant]\nengine = "mujoco"\n[plant.wearer]\nmodel = "strapped"\n'
                      '[campaign.distributions]\n'
                      '"plant.wearer.shoulder_offset" = { distribution = "uniform", low = -0.02, high = 0.02, '
                      'components = true }\n'
                      '"plant.wearer.elbow_offset" = { distribution = "uniform", low = -0.01, high = 0.01, '
                      'components = true }\n')
    campaign = Campaign.create(seed=3, controllers=["computed-torque"], config=config)
    run_campaign(campaign, tmp_path / "out", runs=2, workers=1)
    with open(tmp_path / "out" / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 and all(r["status"] == "ok" for r in rows)
    for r in rows:
        offsets = [float(r[f"plant.wearer.shoulder_offset[{i}]"]) for i in (1, 2, 3)]
        assert all(-0.02 <= v <= 0.02 for v in offsets) and len(set(offsets)) == 3
        assert float(r["cuff_upper_arm_force_peak"]) > 0 and float(r["elbow_moment_rms"]) > 0
    with pytest.raises(DistributionError, match="takes 3 numbers; draw each with components = true"):
        from exosmc.experiments.campaign.distributions import check_support
        from exosmc.experiments.campaign.definition import key_spec

        dist = Distribution.from_table("plant.wearer.shoulder_offset", {"distribution": "uniform", "low": 0, "high": 1})
        check_support(dist, key_spec("plant.wearer.shoulder_offset"), None, 7)


def test_the_safety_monitor_stops_on_a_cuff_force_its_load_cell_reads():
    """``[safety] max_cuff_force``: the protective stop at the first sample whose load-cell reading
    exceeds it, on the link carrying the cuff; nothing before it read that much."""
    text = ('[plant]\nengine = "mujoco"\n[plant.wearer]\nmodel = "strapped"\nshoulder_offset = [0.02, 0.0, 0.0]\n'
            '[safety]\nmax_cuff_force = 25.0\n[sim]\nduration = 3.0\n')
    setup = build(Config.from_dict(tomllib.loads(text)))
    sim = dataclasses.replace(setup.sim, on_divergence="return")
    run = simulate(setup.plant, setup.controller("ppf-ftsmc"), setup.task, options=sim, **setup.components())
    assert run.status == "protective-stop"
    event = [e for e in run.events if e["kind"] == "cuff_force"][0]
    k = int(round(event["t"] / 1e-3))
    readings = {c: np.linalg.norm(run.interaction[f"cuff_{c}_measured"][:, :3], axis=1) for c in CUFFS}
    worst = max(readings, key=lambda c: readings[c][k])
    assert event["joint"] == {"upper_arm": 3, "forearm": 5, "hand": 7}[worst]
    assert event["detail"] == pytest.approx(readings[worst][k]) and event["detail"] > 25.0
    assert all(np.all(r[:k] <= 25.0) for r in readings.values())


def test_cuff_limits_without_the_strapped_wearer_are_refused():
    text = '[safety]\nmax_cuff_force = 25.0\n'
    setup = build(Config.from_dict(tomllib.loads(text)))
    with pytest.raises(ValueError, match="max_cuff_force.*strapped wearer"):
        simulate(setup.plant, setup.controller("ppf-ftsmc"), setup.task,
                 options=dataclasses.replace(setup.sim, duration=0.01), **setup.components())


def test_the_interaction_tables_summarise_the_rows_they_are_given(tmp_path):
    """The README's tables from results: a hand-made compare.csv and runs.csv."""
    from exosmc.experiments.interaction_tables import campaign_table, compare_table, main
    from exosmc.metrics import INTERACTION_COLUMNS

    base = ["controller", "status", "mse_x", "mse_y", "mse_z", *INTERACTION_COLUMNS]

    def write(path, rows):
        path.write_text("\n".join([",".join(base)] + [",".join(str(r.get(c, "")) for c in base) for r in rows]) + "\n")

    cells = {c: 1.0 for c in INTERACTION_COLUMNS}
    (tmp_path / "cmp").mkdir()
    write(tmp_path / "cmp" / "compare.csv", [{"controller": "a", "status": "ok", "mse_x": 1e-6, "mse_y": 2e-6,
                                              "mse_z": 3e-6, **cells, "cuff_hand_force_peak": 7.0}])
    assert "| cmp | a | ok | 6e-06 | 1 / 1 / 7 | 1 / 1 / 1 |" in compare_table([tmp_path / "cmp"])
    (tmp_path / "camp").mkdir()
    rows = [{"controller": "a", "status": "ok", "mse_x": 1e-6, "mse_y": 0.0, "mse_z": 0.0, **cells,
             "cuff_upper_arm_force_peak": float(v)} for v in (10, 20, 30)]
    rows.append({"controller": "a", "status": "protective-stop", **cells})
    write(tmp_path / "camp" / "runs.csv", rows)
    table = campaign_table(tmp_path / "camp")
    assert "| a | 3/4 (75.0 %) [" in table and "| 1e-06 | 20 / 28 |" in table and "| 20 / 1 / 1 |" in table
    assert main(["nonsense"]) == 2


def test_a_trial_stores_the_cuff_force_its_finished_runs_put_on_the_patient():
    """exosmc tune's ``cuff_force90``: the 90th percentile over the finished runs of each run's
    largest cuff force peak; None without the strapped wearer."""
    from exosmc.experiments.tune.objectives import objectives

    def row(status, upper, hand):
        return {"status": status, "mse_x": 1e-6 if status == "ok" else None, "mse_y": 0.0, "mse_z": 0.0,
                "chattering": 1.0, "torque_peak": 5.0, "cuff_upper_arm_force_peak": upper,
                "cuff_forearm_force_peak": 1.0, "cuff_hand_force_peak": hand}

    rows = [row("ok", float(v), 2.0) for v in range(1, 11)] + [row("protective-stop", 500.0, 2.0)]
    rows[0]["cuff_hand_force_peak"] = 50.0  # a run's largest is whichever cuff's
    found = objectives(rows)
    largest = [50.0] + [float(v) for v in range(2, 11)]
    assert found["cuff_force90"] == pytest.approx(np.quantile(largest, 0.9))
    plain = [{k: v for k, v in r.items() if not k.startswith("cuff_")} for r in rows]
    assert objectives(plain)["cuff_force90"] is None


@pytest.mark.slow
def test_a_comparison_with_the_strapped_wearer_draws_each_cuffs_peak_force(tmp_path):
    from exosmc.experiments import run_compare
    from exosmc.experiments.compare import FIGURES, STRAPPED_FIGURES
    from exosmc.metrics import INTERACTION_COLUMNS

    setup = _setup(scenario="paper")
    setup = dataclasses.replace(setup, sim=dataclasses.replace(setup.sim, duration=0.3))
    summary = run_compare(setup, tmp_path / "out", controllers=["computed-torque", "ppf-ftsmc"])
    out = tmp_path / "out"
    for name in (*FIGURES, *STRAPPED_FIGURES):
        assert (out / name).is_file() and name in summary["files"]
    header = (out / "compare.csv").read_text().splitlines()[0].split(",")
    assert header[-len(INTERACTION_COLUMNS):] == list(INTERACTION_COLUMNS)
    assert "peak force on the patient" in (out / "report.html").read_text()
