"""The safety monitor: each condition stops the run at its first violating sample and not before
(against the same run without the monitor), the protective stop's torque, both loops alike, and
the event in the Result, metrics.json and events.csv."""

import json

import numpy as np
import pytest

import exosmc
from exosmc.jit import AVAILABLE
from exosmc.schema import OptionError
from exosmc.sim.safety import PROTECTIVE_STOP, SafetyMonitor

LOOPS = ["compiled", "reference"] if AVAILABLE else ["reference"]


def _free_run(robot, task, controller="conventional-smc", **options):
    plant = exosmc.make_plant(robot, "paper", **options.pop("plant", {}))
    return plant, exosmc.simulate(plant, exosmc.make_controller(controller, robot), task, **options)


def _first(violated: np.ndarray) -> tuple[int, int]:
    """(sample, 0-based joint) of the first true entry of an (m, n) array, sample-major."""
    k = int(np.flatnonzero(violated.any(axis=1))[0])
    return k, int(np.flatnonzero(violated[k])[0])


def _conditions(robot, free):
    lower, upper = robot.joint_limits
    e = free.q_meas - free.q_d
    speed = 0.5 * np.abs(free.dq_meas).max()
    torque = 0.8 * np.abs(free.tau_cmd).max()
    jump = 0.9 * np.abs(np.diff(free.q_meas, axis=0)).max()
    moved = np.vstack([np.zeros((1, robot.n), dtype=bool), np.abs(np.diff(free.q_meas, axis=0)) > jump])
    return {
        "position": ({"position_margin": 0.05}, (free.q_meas < lower + 0.05) | (free.q_meas > upper - 0.05)),
        "speed": ({"max_speed": speed}, np.abs(free.dq_meas) > speed),
        "torque": ({"max_torque": torque}, np.abs(free.tau_cmd) > torque),
        "error": ({"max_error": 0.05}, np.abs(e) > 0.05),
        "jump": ({"max_jump": jump}, moved),
    }


@pytest.mark.parametrize("loop", LOOPS)
@pytest.mark.parametrize("kind", ["position", "speed", "torque", "error", "jump"])
def test_each_condition_stops_at_its_first_violating_sample_and_not_before(robot, task, kind, loop):
    plant, free = _free_run(robot, task)
    limits, violated = _conditions(robot, free)[kind]
    k, joint = _first(violated)
    stopped = exosmc.simulate(plant, exosmc.ConventionalSMC(robot), task, safety=SafetyMonitor(**limits), loop=loop)
    assert stopped.status == PROTECTIVE_STOP and len(stopped.t) == len(free.t)  # the run goes on, held
    assert stopped.events == [{"t": free.t[k], "joint": joint + 1, "kind": kind,
                               "detail": pytest.approx(float({"position": free.q_meas, "speed": free.dq_meas,
                                                             "torque": free.tau_cmd,
                                                             "error": free.q_meas - free.q_d,
                                                             "jump": np.diff(free.q_meas, axis=0, prepend=np.nan)
                                                             }[kind][k, joint]))}]
    assert stopped.stop_time == free.t[k] and f"joint {joint + 1} {kind}" in stopped.message
    np.testing.assert_array_equal(stopped.tau_cmd[:k], free.tau_cmd[:k])  # not before
    np.testing.assert_array_equal(stopped.q[:k + 1], free.q[:k + 1])
    assert not np.array_equal(stopped.tau_cmd[k], free.tau_cmd[k])  # at the first violating sample


def test_a_funnel_exit_stops_a_funnel_controller(robot, task):
    options = dict(plant={"rng": 7, "scale": 2.0}, dt=2e-3, duration=1.5, initial_error=0.099,
                   torque_limit=[20, 20, 10, 10, 2, 1, 1])
    plant, free = _free_run(robot, task, "ppf-ftsmc", **options)
    k, joint = _first(np.abs(free.q_meas - free.q_d) >= free.funnel_bound)
    assert free.counters["funnel_exits"] > 0 and free.t[k] == free.counters["first_exit_time"]
    options.pop("plant")
    stopped = exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, safety=SafetyMonitor(funnel_exit=True), **options)
    assert stopped.events[0]["kind"] == "funnel" and stopped.events[0]["t"] == free.t[k]
    assert stopped.events[0]["joint"] == joint + 1


@pytest.mark.parametrize("on_stop", ["hold", "torque-off"])
def test_the_protective_stop_holds_with_gravity_compensation_or_switches_the_torque_off(robot, task, on_stop):
    plant = exosmc.make_plant(robot, "paper")
    stopped = exosmc.simulate(plant, exosmc.ConventionalSMC(robot), task,
                              safety=SafetyMonitor(max_error=0.05, on_stop=on_stop, hold_damping=3.0))
    k = int(np.flatnonzero(stopped.t == stopped.stop_time)[0])
    after = slice(k, None, 500)
    if on_stop == "torque-off":
        assert not stopped.tau_cmd[k:].any()
        return
    for q_m, dq_m, tau in zip(stopped.q_meas[after], stopped.dq_meas[after], stopped.tau_cmd[after]):
        np.testing.assert_allclose(tau, robot.gravity(q_m) - 3.0 * dq_m, rtol=1e-10, atol=1e-10)
    # the hold compensates the *nominal* gravity: the wearer's 3.7 kg arm and the parameter error,
    # unknown to it, make the shoulder sink at about (unmodelled torque) / damping, 1.2 rad/s
    # measured on the paper plant, never faster (a hold needs the hard stops, or more damping)
    assert np.abs(stopped.dq[k + 500:]).max() < 2.0


def test_the_event_is_in_the_result_its_files_and_its_metrics(robot, task, tmp_path):
    plant = exosmc.make_plant(robot, "paper")
    result = exosmc.simulate(plant, exosmc.ConventionalSMC(robot), task, safety=SafetyMonitor(max_error=0.05),
                             duration=1.0)
    out = result.save(tmp_path / "run")
    lines = (out / "events.csv").read_text().splitlines()
    assert lines[0] == "t,joint,kind,detail" and len(lines) == 2 and ",2,error," in lines[1]
    assert json.loads((out / "metrics.json").read_text())["events"] == result.events
    assert json.loads((out / "run.json").read_text())["status"] == PROTECTIVE_STOP
    again = exosmc.Result.load(out)
    assert again.events == result.events
    quiet = exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, safety=SafetyMonitor(max_error=0.05), duration=1.0)
    assert quiet.status == "ok" and quiet.events == []  # within every limit: no event, no stop
    assert (exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, duration=1.0).save(tmp_path / "r2") / "events.csv"
            ).read_text() == "t,joint,kind,detail\n"


def test_the_safety_table_of_the_configuration():
    from exosmc.experiments import Config, build

    setup = build(Config.from_dict({"safety": {"max_error": 0.05, "on_stop": "torque-off"}}))
    assert setup.components()["safety"].max_error == 0.05 and "rng" not in setup.components()
    assert setup.merged["safety"] == {"max_error": 0.05, "funnel_exit": False, "on_stop": "torque-off",
                                      "hold_damping": 2.0}
    assert "safety" not in build(Config()).components()  # every condition off: no monitor
    with pytest.raises(OptionError, match="safety.max_force: unknown"):
        Config.from_dict({"safety": {"max_force": 1.0}})


def test_the_limits_are_checked():
    with pytest.raises(OptionError, match=r"safety.max_speed .*allowed: \(0, 100\]"):
        SafetyMonitor(max_speed=-1.0)
    with pytest.raises(OptionError, match="safety.on_stop"):
        SafetyMonitor(on_stop="brake")
