"""Extending exosmc without editing it: controllers from a file, a module or an installed plugin;
a new built-in controller or plant part as one file; Result read back bit for bit; status instead
of exceptions on request; the merged configuration read back to the same run."""

from __future__ import annotations

import json
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import each_task_solved_once

import exosmc
from exosmc.cli import main
from exosmc.control import contract, laws, registry
from exosmc.experiments import Config, ConfigError, build
from exosmc.plant import contract as plant_contract
from exosmc.plant import parts as plant_parts
from exosmc.plant import registry as plant_registry
from exosmc.plots import controller_color, display_name
from exosmc.sim import Result

#: A user's controller written as a README reader would: computed torque with PD feedback, the same
#: operations as the built-in one, so its runs must equal the built-in's bit for bit.
USER_CONTROLLER = '''
import numpy as np


class MyPD:
    """Computed torque with PD feedback, gains passed as keyword arguments."""

    name = "my-pd"

    def __init__(self, robot, kp=400.0, kd=40.0):
        self.robot = robot
        self.kp = np.broadcast_to(np.asarray(kp, dtype=float), (robot.n,))
        self.kd = np.broadcast_to(np.asarray(kd, dtype=float), (robot.n,))
        self.gains = {"kp": self.kp, "kd": self.kd}

    def reset(self):
        pass

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        a = ddq_d - self.kp * (q - q_d) - self.kd * (dq - dq_d)
        return self.robot.inverse_dynamics(q, dq, a)


class NoTorque:
    name = "no-torque"

    def __init__(self, robot):
        pass

    def reset(self):
        pass


class Raises:
    name = "raises"

    def __init__(self, robot, **gains):
        raise RuntimeError("cannot start without a calibration file")

    def reset(self):
        pass

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        return np.zeros(7)
'''


@pytest.fixture(scope="module", autouse=True)
def _each_task_solved_once():
    with each_task_solved_once():
        yield


@pytest.fixture(scope="module")
def user_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("user") / "my_controller.py"
    path.write_text(USER_CONTROLLER)
    return path


def cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# -- controllers from outside the package -----------------------------------------------------------
def test_a_controller_from_a_file_runs_through_the_api_like_the_builtin_it_restates(robot, task, user_file):
    plant = exosmc.make_plant(robot, "paper")
    mine = exosmc.make_controller(f"{user_file}:MyPD", robot, kp=300.0, kd=35.0)
    builtin = exosmc.make_controller("computed-torque", robot, kp=300.0, kd=35.0)
    a = exosmc.simulate(plant, mine, task, duration=0.5)
    b = exosmc.simulate(plant, builtin, task, duration=0.5)
    assert a.controller == "my-pd" and a.ok
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert a.info.gains == {"kp": [300.0] * 7, "kd": [35.0] * 7}
    assert "my-pd" in registry.names()


def test_a_controller_from_a_file_runs_from_the_cli_with_its_gains_from_the_toml(capsys, tmp_path, user_file, robot,
                                                                                 task):
    config = tmp_path / "gains.toml"
    config.write_text("[controller.my-pd]\nkp = 250.0\nkd = [30, 30, 30, 30, 30, 30, 30]\n")
    code, out, err = cli(capsys, "simulate", "--controller", f"{user_file}:MyPD", "--scenario", "nominal",
                         "--duration", "0.5", "--config", config, "--out", tmp_path / "run", "--no-progress")
    assert code == 0, err
    assert out.startswith("my-pd: mse_x")
    saved = Result.load(tmp_path / "run")
    expected = exosmc.simulate(exosmc.make_plant(robot, "nominal"), exosmc.ComputedTorquePD(robot, kp=250.0, kd=30.0),
                               task, duration=0.5)
    np.testing.assert_array_equal(saved.q, expected.q)
    merged = tomllib.loads((tmp_path / "run" / "config.toml").read_text())
    assert merged["controller"]["my-pd"] == {"kp": 250.0, "kd": [30] * 7}


@pytest.mark.slow
def test_a_module_controller_and_the_paper_with_extra_controllers(capsys, tmp_path, monkeypatch):
    (tmp_path / "my_module_ctl.py").write_text(USER_CONTROLLER.replace('name = "my-pd"', 'name = "module-pd"'))
    monkeypatch.syspath_prepend(str(tmp_path))
    code, out, err = cli(capsys, "paper", "--controllers", "my_module_ctl:MyPD", "--duration", "0.3",
                         "--out", tmp_path / "paper", "--no-progress")
    assert code == 0, err
    summary = json.loads((tmp_path / "paper" / "summary.json").read_text())
    assert list(summary["controllers"]) == ["ppf-ftsmc", "conventional-smc", "module-pd"]
    assert (tmp_path / "paper" / "runs" / "module-pd" / "arrays.npz").is_file()
    table2 = (tmp_path / "paper" / "table2.csv").read_text().splitlines()
    assert [row.split(",")[0] for row in table2[1:]] == ["ppf-ftsmc", "conventional-smc"]  # as the paper has it


@pytest.mark.parametrize("ref, words", [
    ("{dir}/missing.py:MyPD", ["missing.py", "not found"]),
    ("{file}:Absent", ["my_controller.py", "has no Absent"]),
    ("{file}:NoTorque", ["NoTorque", "no torque() method"]),
    ("{file}:Raises", ["Raises", "constructor raised RuntimeError", "calibration file"]),
    ("{dir}/broken.py:X", ["broken.py", "does not load", "SyntaxError"]),
    ("no_such_module_xyz:Cls", ["no_such_module_xyz", "does not load", "ModuleNotFoundError"]),
    ("nonsense", ["'nonsense' is unknown", "ppf-ftsmc", "file.py:ClassName"]),
])
def test_a_controller_that_does_not_load_is_one_line_and_status_2(capsys, tmp_path, user_file, ref, words):
    (user_file.parent / "broken.py").write_text("class X(:\n")
    ref = ref.format(dir=user_file.parent, file=user_file)
    code, out, err = cli(capsys, "simulate", "--controller", ref, "--scenario", "nominal", "--duration", "0.1",
                         "--out", tmp_path / "o", "--no-progress")
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("exosmc: error: ") and "Traceback" not in err
    for word in words:
        assert word in err
    with pytest.raises(exosmc.ControllerError):
        exosmc.make_controller(ref, exosmc.load_robot())


def test_an_installed_plugin_is_found_through_its_entry_point(tmp_path, monkeypatch, robot):
    (tmp_path / "exo_plugin_demo.py").write_text(USER_CONTROLLER.replace('name = "my-pd"', 'name = "plugin-pd"'))
    dist = tmp_path / "exo_plugin_demo-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: exo-plugin-demo\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[exosmc.controllers]\nplugin-pd = exo_plugin_demo:MyPD\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        registry.rescan()
        assert "plugin-pd" in registry.names()
        controller = exosmc.make_controller("plugin-pd", robot, kp=100.0)
        assert controller.gains["kp"].tolist() == [100.0] * 7
        assert Config.from_dict({"controller": {"plugin-pd": {"kp": 1.0}}}).controller == {"plugin-pd": {"kp": 1.0}}
    finally:
        monkeypatch.undo()
        registry.rescan()
    assert "plugin-pd" not in registry.names()


# -- a new controller or plant part is one file -----------------------------------------------------
NEW_LAW = '''
import numpy as np

from exosmc.control.contract import register
from exosmc.control.gains import gain, resolve_gains


@register
class Damper:
    """tau = D0 (ddq_d - c de) + F: a pure damper about the reference."""

    name = "test-damper"
    display_name = "Test damper"
    color = "#123456"
    declared_gains = (gain("c", 25.0, unit="1/s", doc="damping"),)

    def __init__(self, robot, **gains):
        self.robot = robot
        self.gains = resolve_gains(self.name, self.declared_gains, robot.n, gains)

    def reset(self):
        pass

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        return self.robot.inverse_dynamics(q, dq, ddq_d - self.gains["c"] * (dq - dq_d))
'''

NEW_PART = '''
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from exosmc.plant.contract import register_part
from exosmc.schema import check_length, option, validate_options


@register_part
@dataclass(frozen=True)
class ConstantLoad:
    """A constant joint torque (a spring-balanced tool, say)."""

    part_name: ClassVar[str] = "test_load"
    rank: ClassVar[int] = 9
    torque: object = option(0.0, "numbers", low=-5.0, high=5.0, unit="N m", doc="added joint torque")

    def __post_init__(self):
        object.__setattr__(self, "torque", np.array(self.torque, dtype=float))
        validate_options(self, "test_load")

    @classmethod
    def scenario_fields(cls, scenario, n):
        return None

    @classmethod
    def build(cls, fields, n, rng):
        part = cls(**fields)
        check_length("test_load.torque", part.torque, n)
        return part

    def joint_torque(self, t, q, dq):
        return np.broadcast_to(self.torque, q.shape).copy()

    def scaled(self, factor):
        return ConstantLoad(self.torque * factor)

    def describe(self):
        return {"torque": self.torque.tolist()}
'''


def _drop_in(tmp_path, monkeypatch, package, rescan, store, key, filename, text):
    """Put one module file into ``package`` (through its search path), rescan, and undo afterwards."""
    (tmp_path / filename).write_text(text)
    monkeypatch.setattr(package, "__path__", [*package.__path__, str(tmp_path)])
    rescan()
    yield key
    monkeypatch.undo()
    store.pop(key, None)
    sys.modules.pop(f"{package.__name__}.{Path(filename).stem}", None)
    rescan()


@pytest.fixture
def new_law(tmp_path, monkeypatch):
    yield from _drop_in(tmp_path, monkeypatch, laws, registry.rescan, contract.REGISTERED, "test-damper",
                        "test_damper_law.py", NEW_LAW)


@pytest.fixture
def new_part(tmp_path, monkeypatch):
    yield from _drop_in(tmp_path, monkeypatch, plant_parts, plant_registry.rescan, plant_contract.PART_TYPES,
                        "test_load", "test_load_part.py", NEW_PART)


def test_a_new_controller_is_one_file(new_law, robot, task, capsys):
    assert new_law in registry.names() and new_law in registry.builtin_names()
    # the TOML accepts its gains (and checks them), the merged config holds its defaults
    config = Config.from_dict({"controller": {new_law: {"c": 10.0}}})
    with pytest.raises(ConfigError, match=r"controller.test-damper.k: unknown key \(allowed: c\)"):
        Config.from_dict({"controller": {new_law: {"k": 10.0}}})
    assert config.merged(7)["controller"][new_law] == {"c": 10.0}
    assert Config().merged(7)["controller"][new_law] == {"c": 25.0}
    # the plots style it
    assert display_name(new_law) == "Test damper" and controller_color(new_law) == "#123456"
    # the command line offers it
    from exosmc.cli.main import build_parser

    assert new_law in build_parser()._subparsers._group_actions[0].choices["simulate"].format_help()
    # and it runs its own law: the first torque is rnea(q, dq, ddq_d - c (dq - dq_d)) with c = 10
    result = exosmc.simulate(exosmc.make_plant(robot, "nominal"), registry.make_controller(new_law, robot, c=10.0),
                             task, duration=0.2, initial_error=0.01)
    q0, dq0 = result.q[0], result.dq[0]
    np.testing.assert_array_equal(result.tau[0], robot.inverse_dynamics(
        q0, dq0, result.ddq_d[0] - 10.0 * (dq0 - result.dq_d[0])))
    # a damper has no position feedback: the 0.01 rad offset stays (up to integration drift)
    assert result.ok and np.abs(result.e[-1] - 0.01).max() < 1e-4


def test_a_new_plant_part_is_one_file(new_part, robot, rng):
    assert list(plant_registry.part_types())[-1] == new_part
    plant = exosmc.make_plant(robot, "nominal", test_load={"torque": 0.5})
    q, dq, tau = rng.uniform(-0.5, 0.5, 7), rng.normal(0, 0.3, 7), rng.normal(0, 2, 7)
    # the part's torque reaches the joints: ddq = D^-1 (tau + 0.5 - C dq - G)
    np.testing.assert_allclose(plant.acceleration(0.3, q, dq, tau), robot.forward_dynamics(q, dq, tau + 0.5),
                               rtol=1e-12, atol=1e-12)
    # the TOML schema comes from its fields, with the range in the message
    config = Config.from_dict({"plant": {"scenario": "nominal", "test_load": {"torque": 0.25}}})
    assert config.merged(7)["plant"][new_part] == {"enabled": True, "torque": 0.25}
    with pytest.raises(ConfigError, match=r"test_load.torque = 9 is out of range; allowed: \[-5, 5\] N m"):
        build(Config.from_dict({"plant": {"test_load": {"torque": 9.0}}}))
    with pytest.raises(ConfigError, match="plant.test_load.mass: unknown key"):
        Config.from_dict({"plant": {"test_load": {"mass": 1.0}}})
    # the report rows list it
    from exosmc.experiments.paper_report import _scenario_rows

    rows = dict(_scenario_rows(plant.describe()))
    assert rows[new_part] == "torque = 0.5"
    assert dict(_scenario_rows(exosmc.make_plant(robot, "nominal").describe()))[new_part] == "off"


# -- Result: status, read back ----------------------------------------------------------------------
def test_result_load_reads_back_what_save_wrote_bit_for_bit(robot, task, tmp_path):
    result = exosmc.simulate(exosmc.make_plant(robot, "paper"), exosmc.PPFTSMC(robot), task, duration=0.4,
                             torque_limit="robot")
    result.save(tmp_path)
    back = Result.load(tmp_path)
    for name in ("t", "q", "dq", "q_d", "dq_d", "ddq_d", "tau", "x", "x_d", "funnel_bound"):
        np.testing.assert_array_equal(getattr(back, name), getattr(result, name))
    assert back.signals.keys() == result.signals.keys() == {"eps", "s", "phi", "r"}
    for name in result.signals:
        np.testing.assert_array_equal(back.signals[name], result.signals[name])
    assert back.info == result.info and back.counters == result.counters
    assert (back.status, back.message, back.stop_time) == ("ok", "", None)
    assert back.metrics() == result.metrics()


class _Exploding:
    """A controller whose torque becomes non-finite at t >= 0.05 s."""

    name = "exploding"

    def __init__(self, robot):
        self.robot = robot

    def reset(self):
        pass

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        tau = self.robot.gravity(q)
        if t >= 0.05:
            tau[2] = np.inf
        return tau


def test_on_divergence_return_gives_the_partial_run_with_its_status(robot, task, tmp_path):
    plant = exosmc.make_plant(robot, "nominal")
    with pytest.raises(exosmc.SimulationDiverged) as raised:
        exosmc.simulate(plant, _Exploding(robot), task, duration=0.2)
    result = exosmc.simulate(plant, _Exploding(robot), task, duration=0.2, on_divergence="return")
    assert result.status == "diverged" and not result.ok
    assert result.stop_time == pytest.approx(0.05) and "joint(s) [3]" in result.message
    assert len(result.t) == 50 and result.t[-1] == pytest.approx(0.049)  # the samples before the bad torque
    np.testing.assert_array_equal(result.q, raised.value.partial.q)
    assert raised.value.partial.status == "diverged"
    result.save(tmp_path)
    assert Result.load(tmp_path).status == "diverged"
    with pytest.raises(ValueError, match="on_divergence"):
        exosmc.simulate(plant, _Exploding(robot), task, on_divergence="ignore")
    with pytest.raises(ValueError, match="either options= or the individual options"):
        exosmc.simulate(plant, _Exploding(robot), task, initial_error=np.full(7, 0.01),
                        options=exosmc.SimOptions(duration=0.01))


def test_the_merged_config_loads_back_to_the_same_run(tmp_path):
    given = Config.from_dict({"plant": {"seed": 9, "scale": 0.7, "wearer": {"body_mass": 61.0},
                                        "friction": {"enabled": False}},
                              "controller": {"ppf-ftsmc": {"beta_4": 0.5}}, "sim": {"substeps": 2}})
    setup = build(given)
    path = tmp_path / "config.toml"
    path.write_text(given.to_toml())
    again = Config.from_toml(path)
    assert again.merged(7) == given.merged(7)
    setup_again = build(again)
    from exosmc.experiments.runs import run_controller

    a = run_controller(setup, "ppf-ftsmc", duration=0.3)
    b = run_controller(setup_again, "ppf-ftsmc", duration=0.3)
    np.testing.assert_array_equal(a.q, b.q)
    assert a.info == b.info


def test_stages_are_protocols_the_loop_checks(robot, task):
    from exosmc.sim import Actuator, IdealActuator, IdealSensor, Sensor

    # the built-in stages pack their slots; the Python contracts are what an outside stage implements
    assert callable(IdealSensor().slot) and callable(IdealActuator().slot)
    assert not isinstance(IdealSensor(), Sensor) and not isinstance(IdealActuator(), Actuator)
    assert isinstance(exosmc.PPFTSMC(robot), exosmc.control.HasFunnel)
    assert not isinstance(exosmc.ConventionalSMC(robot), exosmc.control.HasFunnel)
    assert isinstance(exosmc.PPFTSMC(robot), exosmc.control.Controller)

    class HalfSensor:
        """Sees half the true velocity: the controller's view, not the plant, changes."""

        def reset(self, n, rng):
            self.calls = 0

        def measure(self, t, q, dq):
            self.calls += 1
            return q, 0.5 * dq

    sensor = HalfSensor()
    plant = exosmc.make_plant(robot, "nominal")
    seen = exosmc.simulate(plant, exosmc.ComputedTorquePD(robot), task, duration=0.1, sensor=sensor,
                           initial_error=0.01)
    plain = exosmc.simulate(plant, exosmc.ComputedTorquePD(robot), task, duration=0.1, initial_error=0.01)
    assert sensor.calls == 101
    # an oracle for the first sample: tau = rnea(q, dq/2, ddq_d - kp e - kd (dq/2 - dq_d))
    q0, dq0 = seen.q[0], seen.dq[0]
    expected = robot.inverse_dynamics(q0, 0.5 * dq0, seen.ddq_d[0] - 400.0 * (q0 - seen.q_d[0])
                                      - 40.0 * (0.5 * dq0 - seen.dq_d[0]))
    np.testing.assert_array_equal(seen.tau[0], expected)
    assert not np.array_equal(seen.q[-1], plain.q[-1])


def test_a_controller_asking_for_the_previous_torque_gets_its_command_or_the_torque_sensors_reading(robot, task):
    class Recording:
        name = "recording"

        def __init__(self, robot):
            self.robot, self.seen = robot, []

        def reset(self):
            self.seen = []

        def applied_torque(self, tau):
            self.seen.append(np.array(tau))

        def torque(self, t, q, dq, q_d, dq_d, ddq_d):
            return self.robot.gravity(q) + 50.0  # beyond a 20 N m limit on every joint

    controller = Recording(robot)
    assert isinstance(controller, exosmc.control.NeedsAppliedTorque)
    result = exosmc.simulate(exosmc.make_plant(robot, "nominal"), controller, task, duration=0.01,
                             torque_limit=20.0)
    np.testing.assert_array_equal(controller.seen[0], np.zeros(7))
    # no torque sensor: what it sent, not the saturated torque the plant got
    np.testing.assert_array_equal(np.array(controller.seen[1:]), result.tau_cmd[:-1])
    assert np.all(np.abs(result.tau) <= 20.0) and result.counters["saturated_samples"] == [11] * 7
    assert np.all(np.abs(result.tau_cmd) > 20.0)
    # an exact torque sensor: the torque applied over the previous sample
    sensed = exosmc.simulate(exosmc.make_plant(robot, "nominal"), controller, task, duration=0.01,
                             torque_limit=20.0, sensor=exosmc.sim.EncoderSensor(torque_sensor=True))
    np.testing.assert_array_equal(np.array(controller.seen[1:]), sensed.tau[:-1])


def test_nothing_a_controller_does_to_its_arguments_reaches_the_plant_the_reference_or_another_run(robot, task):
    """A Python controller is handed copies: writing into q, dq or q_d inside torque changes its own
    view only (the true plant, the reference and the next run of a batch are untouched)."""

    class Meddling:
        name = "meddling"

        def __init__(self, robot):
            self.law = exosmc.ComputedTorquePD(robot)

        def reset(self):
            self.law.reset()

        def torque(self, t, q, dq, q_d, dq_d, ddq_d):
            tau = self.law.torque(t, q, dq, q_d, dq_d, ddq_d)
            for array in (q, dq, q_d, dq_d, ddq_d):
                array += 0.01
            return tau

    plant = exosmc.make_plant(robot, "nominal")
    clean = exosmc.simulate(plant, exosmc.ComputedTorquePD(robot), task, duration=0.2, loop="reference")
    reference = task.reference(clean.t)
    with pytest.warns(exosmc.sim.ReferenceLoopWarning):
        meddled = exosmc.simulate(plant, Meddling(robot), task, duration=0.2)
        batch = exosmc.simulate_batch([plant] * 3, Meddling(robot), task, duration=0.2)
    np.testing.assert_array_equal(meddled.q, clean.q)
    np.testing.assert_array_equal(meddled.q_d, clean.q_d)
    for run in batch:  # no shift builds up over the runs
        np.testing.assert_array_equal(run.q, clean.q)
    np.testing.assert_array_equal(task.reference(clean.t)[0], reference[0])
