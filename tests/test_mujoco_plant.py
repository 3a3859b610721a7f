"""The plant on MuJoCo (an independent engine) against the Pinocchio plant: the same loop, the same
parts, the same runs to the stated tolerances; and the engine's own contracts (lanes, loop modes,
configuration, a missing MuJoCo)."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

from exosmc.control import registry
from exosmc.experiments.config import Config, ConfigError, build
from exosmc.plant import make_plant
from exosmc.plant.mujoco_plant import INSTALL_HINT, MujocoPlant, require_mujoco
from exosmc.sim import simulate, simulate_batch

from conftest import each_task_solved_once, one_line_error, run_cli
from tiers import slow_but

LAWS = registry.builtin_names()


@pytest.fixture(scope="module", autouse=True)
def _solve_each_task_once():
    with each_task_solved_once():
        yield


@pytest.fixture(scope="module")
def setups():
    """scenario -> (Pinocchio setup, MuJoCo setup)."""
    return {scenario: (build(Config().replace(scenario=scenario)),
                       build(Config().replace(scenario=scenario, engine="mujoco")))
            for scenario in ("nominal", "paper", "device")}


def _run(setup, name, **options):
    sim = dataclasses.replace(setup.sim, on_divergence="return", **options)
    return simulate(setup.plant, setup.controller(name), setup.task, options=sim, **setup.components())


def test_the_mujoco_setup_builds_a_mujoco_plant_with_the_same_parts(setups):
    pin, mj = setups["paper"]
    assert isinstance(mj.plant, MujocoPlant) and not isinstance(pin.plant, MujocoPlant)
    assert list(mj.plant.parts) == list(pin.plant.parts)
    assert mj.plant.describe()["engine"] == "mujoco"
    assert mj.merged["plant"]["engine"] == "mujoco" and pin.merged["plant"]["engine"] == "pinocchio"


def test_mujoco_computes_the_true_plants_acceleration(setups, rng):
    """Issue 21, item 1: MuJoCo's dynamics of the true bodies plus the parts (friction at the state,
    tau_p at the time) equal the Pinocchio plant's to rounding."""
    pin, mj = setups["device"]  # parameter error, wearer, friction, tau_p and the end stops
    lower, upper = pin.robot.joint_limits
    for _ in range(5):
        q = rng.uniform(lower - 0.1, upper + 0.1)  # beyond the range too: the end stops push
        dq, tau, t = rng.normal(0, 1.5, 7), rng.normal(0, 5, 7), float(rng.uniform(0, 8))
        np.testing.assert_allclose(mj.plant.acceleration(t, q, dq, tau), pin.plant.acceleration(t, q, dq, tau),
                                   rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", slow_but(LAWS, "ppf-ftsmc"))
def test_on_the_nominal_plant_every_law_runs_the_same_on_both_engines(setups, name):
    """Issue 21, item 1: on ``nominal`` every built-in controller's run on MuJoCo equals its run on
    the Pinocchio plant to 1e-6 rad over the task (measured: 2.3e-13 rad at most)."""
    pin, mj = setups["nominal"]
    a, b = _run(pin, name), _run(mj, name)
    assert a.status == b.status == "ok"
    assert b.info.loop == "compiled"
    assert np.max(np.abs(a.q - b.q)) <= 1e-6
    assert np.max(np.abs(a.dq - b.dq)) <= 1e-5


@pytest.mark.parametrize("name", LAWS)
def test_on_the_paper_plant_every_law_runs_the_same_to_the_stated_tolerance(setups, name):
    """On ``paper`` the two engines agree to 1e-4 rad over the task (measured: 2.8e-15 rad for seven
    laws; 1.8e-5 rad for FTSMC, whose sign() switching makes a last-bit difference of MuJoCo's
    arithmetic a different switching sample) and their workspace MSE to 1 %."""
    pin, mj = setups["paper"]
    a, b = _run(pin, name), _run(mj, name)
    assert a.status == b.status == "ok"
    assert np.max(np.abs(a.q - b.q)) <= 1e-4
    ma, mb = a.metrics(), b.metrics()
    for axis in ("mse_x", "mse_y", "mse_z"):
        assert mb[axis] == pytest.approx(ma[axis], rel=1e-2)


@pytest.mark.slow
@pytest.mark.parametrize("name", LAWS)
def test_on_the_device_every_law_ends_alike_on_both_engines(setups, name):
    """On ``device`` (encoders that quantise, drives, the safety monitor) a law stops at the same
    sample on both engines, and a law that finishes has the same workspace MSE to 25 %: quantised
    feedback turns a 1e-16 rad difference into another encoder count, so chattering laws (FTSMC:
    1.8e-2 rad apart) agree in their statistics, not sample by sample."""
    pin, mj = setups["device"]
    a, b = _run(pin, name), _run(mj, name)
    assert a.status == b.status
    assert a.stop_time == b.stop_time
    if a.status == "ok":
        for axis in ("mse_x", "mse_y", "mse_z"):
            assert b.metrics()[axis] == pytest.approx(a.metrics()[axis], rel=0.25)


@pytest.mark.slow
def test_mujoco_runs_give_the_same_bits_in_any_lane_and_in_both_loop_modes(setups):
    """A MuJoCo run is the same alone, in a batch (its own data per lane) and in the reference loop."""
    _, mj = setups["paper"]
    plants = [mj.plant_at(s) for s in (0.5, 1.5, 1.0)]
    sim = dataclasses.replace(mj.sim, on_divergence="return")
    batch = simulate_batch(plants, mj.controller("ppf-ftsmc"), mj.task, options=sim)
    for plant, run in zip(plants, batch):
        alone = simulate(plant, mj.controller("ppf-ftsmc"), mj.task, options=sim)
        np.testing.assert_array_equal(alone.q, run.q)
        np.testing.assert_array_equal(alone.tau, run.tau)
    reference = simulate(plants[0], mj.controller("ppf-ftsmc"), mj.task,
                         options=dataclasses.replace(sim, loop="reference"))
    assert reference.info.loop == "reference"
    np.testing.assert_array_equal(reference.q, batch[0].q)


def test_make_plant_takes_the_engine(robot):
    plant = make_plant(robot, "paper", engine="mujoco")
    assert isinstance(plant, MujocoPlant) and plant.scenario == "paper"
    with pytest.raises(ValueError, match="allowed: pinocchio, mujoco"):
        make_plant(robot, "paper", engine="bullet")


def test_an_unknown_engine_in_a_config_is_refused_naming_the_allowed_ones(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('[plant]\nengine = "bullet"\n')
    with pytest.raises(ConfigError, match="engine.*pinocchio.*mujoco"):
        Config.from_toml(path)


def test_the_cli_takes_plant_mujoco_and_refuses_another_engine(capsys, tmp_path):
    code, out, _ = run_cli(capsys, "simulate", "--controller", "computed-torque", "--plant", "mujoco",
                           "--scenario", "nominal", "--duration", "0.2", "--out", str(tmp_path / "o"), "--no-progress")
    assert code == 0
    assert 'engine = "mujoco"' in (tmp_path / "o" / "config.toml").read_text()
    code, _, err = run_cli(capsys, "simulate", "--controller", "computed-torque", "--plant", "bullet",
                           "--out", str(tmp_path / "p"))
    one_line_error(code, err, "--plant")


def test_without_mujoco_the_engine_says_how_to_install_it(monkeypatch, robot):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    with pytest.raises(ImportError, match="exosmc\\[mujoco\\]"):
        require_mujoco()
    with pytest.raises(ConfigError, match="plant.engine = 'mujoco'.*exosmc\\[mujoco\\]"):
        build(Config().replace(engine="mujoco"))
    assert "pip install" in INSTALL_HINT


def test_a_failing_part_on_mujoco_ends_the_run_with_its_error(robot, task):
    """A Python torque part that raises inside the MuJoCo step (called from the compiled loop in
    object mode): the run ends with status "error" naming the part and the time, its samples kept."""
    from exosmc.control import make_controller
    from exosmc.plant.plant import Plant

    class Bad:
        part_name = "bad"

        def joint_torque(self, t, q, dq):
            if t > 0.05:
                raise RuntimeError("boom")
            return np.zeros(7)

        def describe(self):
            return {}

    plant = MujocoPlant(Plant.from_parts(robot, {"bad": Bad()}, "nominal"))
    run = simulate(plant, make_controller("computed-torque", robot), task, duration=0.2, on_divergence="return")
    assert run.status == "error" and run.info.loop == "compiled"
    assert "plant part Bad joint_torque() failed at t = 0.05" in run.message and "boom" in run.message
    assert len(run.t) == 50
