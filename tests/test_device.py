"""The "device" scenario: the paper's plant with end stops, the documented encoders, drives and
safety monitor from the configuration (the paper scenario untouched), and the experiments' reports
of it: protective stops kept apart from divergence, the device's assumptions and every event."""

import json

import numpy as np
import pytest

from exosmc.experiments import Config, build, run_compare, run_paper
from exosmc.experiments.runs import run_controller
from exosmc.sim import DeviceActuator, EncoderSensor, SimOptions
from exosmc.plant.device_scenario import DEVICE_TABLES
from exosmc.sim.safety import PROTECTIVE_STOP, SafetyMonitor


def test_the_paper_scenario_has_no_device():
    config = Config()
    assert config.plant.scenario == "paper"
    assert config.sim == SimOptions() and config.sensors.ideal and config.actuators.ideal
    assert not config.safety.active and config.faults == ()
    setup = build(config)
    assert setup.plant.part("hard_stops") is None and setup.components() == {}


def test_the_device_scenario_is_the_paper_plant_with_the_documented_stages(robot):
    device, paper = build(Config().replace(scenario="device")), build(Config())
    assert device.config.sim == SimOptions(**DEVICE_TABLES["sim"])
    assert device.config.sensors == EncoderSensor(**DEVICE_TABLES["sensors"])
    assert device.config.actuators == DeviceActuator(**DEVICE_TABLES["actuators"])
    assert device.config.safety == SafetyMonitor(**DEVICE_TABLES["safety"])
    stops = device.plant.part("hard_stops")
    lower, upper = robot.joint_limits
    np.testing.assert_array_equal(stops.lower, lower)
    np.testing.assert_array_equal(stops.upper, upper)
    for name in ("uncertainty", "wearer", "friction", "perturbation"):
        assert device.plant.describe()[name] == paper.plant.describe()[name]
    assert device.plant.robot.total_mass == paper.plant.robot.total_mass
    assert set(device.components()) == {"sensor", "actuator", "safety", "rng"}


def test_tables_given_lie_over_the_device_defaults_and_survive_a_change_of_scenario(tmp_path):
    path = tmp_path / "lab.toml"
    path.write_text('[plant]\nscenario = "device"\n\n[sim]\ndt = 0.002\n\n[sensors]\nencoder_counts = 4096\n\n'
                    '[safety]\nfunnel_exit = false\n')
    config = Config.from_toml(path)
    assert config.sim.dt == 0.002 and config.sim.substeps == DEVICE_TABLES["sim"]["substeps"]
    assert config.sensors.encoder_counts == 4096
    assert config.sensors.velocity_cutoff == DEVICE_TABLES["sensors"]["velocity_cutoff"]
    assert config.safety.funnel_exit is False and config.safety.max_speed == DEVICE_TABLES["safety"]["max_speed"]
    paper = config.replace(scenario="paper")  # the given tables stay, the device's defaults go
    assert paper.sim.dt == 0.002 and paper.sim.substeps == 1 and paper.sensors.encoder_counts == 4096
    assert paper.sensors.velocity == "true" and paper.safety.max_speed is None
    again = tmp_path / "merged.toml"
    again.write_text(config.to_toml())
    read = Config.from_toml(again)
    assert (read.sim, read.sensors, read.actuators, read.safety) == (config.sim, config.sensors, config.actuators,
                                                                   config.safety)


def test_a_config_built_field_by_field_keeps_its_stages_under_a_new_scenario():
    config = Config(sensors=EncoderSensor(encoder_counts=1000)).replace(scenario="device")
    assert config.sensors.encoder_counts == 1000 and config.sensors.velocity == "difference"


@pytest.mark.slow
def test_the_device_hold_is_stable_after_a_protective_stop():
    """The conventional SMC's joint 2 sinks past the 0.2 rad error limit; the hold (nominal gravity
    and the device's damping, through the encoders, the delay and the drives) then keeps every
    joint slow: no sampled-damping oscillation on the light wrist joints."""
    setup = build(Config().replace(scenario="device", duration=3.0))
    run = run_controller(setup, "conventional-smc")
    assert run.status == PROTECTIVE_STOP
    assert [(e["joint"], e["kind"]) for e in run.events] == [(2, "error")]
    after = run.t >= run.stop_time
    assert np.abs(run.dq[after]).max() < 1.0
    assert np.all(np.abs(run.tau[after]) <= np.asarray(setup.robot.effort_limits) + 1e-9)


@pytest.fixture(scope="module")
def device_compare(tmp_path_factory):
    out = tmp_path_factory.mktemp("device") / "compare"
    setup = build(Config().replace(scenario="device", duration=1.0))
    return out, run_compare(setup, out, controllers=["ppf-ftsmc", "conventional-smc"])


@pytest.mark.slow
def test_compare_keeps_a_protective_stop_apart_from_a_divergence(device_compare):
    out, summary = device_compare
    rows = {row["controller"]: row for row in summary["rows"]}
    smc, ppf = rows["conventional-smc"], rows["ppf-ftsmc"]
    assert smc["status"] == PROTECTIVE_STOP and smc["stop_reason"] == "joint 2 error"
    assert smc["mse_x"] is None and 0.0 < smc["stop_time"] < 1.0
    assert ppf["status"] == "ok" and ppf["stop_reason"] is None and ppf["mse_x"] > 0
    text = " ".join(summary["findings"])
    assert "Stopped by the safety monitor" in text and "joint 2 error" in text and "Did not go" not in text
    csv_header = (out / "compare.csv").read_text().splitlines()[0].split(",")
    assert csv_header[-2:] == ["stop_time", "stop_reason"]


@pytest.mark.slow
def test_the_reports_list_the_device_and_every_event(device_compare, tmp_path):
    out, summary = device_compare
    assert summary["device"]["sensor"]["encoder_counts"] == DEVICE_TABLES["sensors"]["encoder_counts"]
    assert summary["events"]["conventional-smc"][0]["kind"] == "error"
    assert summary["events"]["ppf-ftsmc"] == []
    written = json.loads((out / "summary.json").read_text())
    assert written["events"] == summary["events"]
    page = (out / "report.html").read_text()
    for text in ("The device", "encoder_counts = 200000", "delay_samples = 1", "max_error = 0.200", "Events",
                 "exosmc.plant.device_scenario", "none: a law asking for the previous torque gets its own command"):
        assert text in page, text

    setup = build(Config().replace(scenario="device", duration=1.0))
    paper = run_paper(setup, tmp_path / "paper")
    entry = paper["controllers"]["conventional-smc"]
    assert entry["status"] == PROTECTIVE_STOP and entry["diverged"] is None
    assert "joint 2 error" in entry["protective_stop"]
    page = (tmp_path / "paper" / "report.html").read_text()
    assert "Stopped by the safety monitor" in page and "The device" in page


@pytest.mark.slow
def test_faults_from_the_configuration_are_listed_with_their_events(tmp_path):
    path = tmp_path / "faulty.toml"
    path.write_text('[plant]\nscenario = "device"\n\n[[faults]]\nkind = "sudden-load"\njoint = 1\nstart = 0.3\n'
                    'duration = 0.1\nsize = 3.0\n')
    setup = build(Config.from_toml(path).replace(duration=0.5))
    summary = run_compare(setup, tmp_path / "out", controllers=["ppf-ftsmc"])
    assert summary["device"]["faults"] == [{"kind": "sudden-load", "joint": 1, "start": 0.3, "duration": 0.1,
                                            "size": 3.0}]
    assert summary["events"]["ppf-ftsmc"][0] == {"t": 0.3, "joint": 1, "kind": "fault sudden-load", "detail": 3.0}
    page = (tmp_path / "out" / "report.html").read_text()
    assert "Faults injected" in page and "fault sudden-load" in page


@pytest.mark.slow
def test_a_sweep_marks_a_protective_stop_apart_from_a_divergence(tmp_path):
    from exosmc.experiments import run_sweep
    from exosmc.plots.sweep import plot_sweep

    rows = run_sweep(Config().replace(scenario="device"), tmp_path / "sweep", scales=[1.0], dts=[1e-3], duration=1.0,
                     workers=1, controllers=["conventional-smc"])
    row = rows["scale"][0]
    assert row["status"] == PROTECTIVE_STOP and row["diverged"] is False and row["diverged_at"] is None
    assert 0.0 < row["stop_time"] < 1.0 and np.isnan(row["mse_x"])
    written = (tmp_path / "sweep" / "sweep_scale.csv").read_text().splitlines()
    assert written[0].endswith("status,stop_time") and ",protective-stop," in written[1]
    figure = plot_sweep([{**row, "value": 1.0}])
    gids = {artist.get_gid() for ax in figure.axes for artist in ax.get_lines()}
    assert "protective-stop" in gids and "diverged" not in gids
