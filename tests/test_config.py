"""The TOML configuration: ``Config.from_dict``, ``read_config``, ``build`` and the TOML writer ``dumps``."""

from __future__ import annotations

import math
import struct
import tomllib

import numpy as np
import pytest
from conftest import each_task_solved_once
from hypothesis import given, settings
from hypothesis import strategies as st

from exosmc.control import builtin_names, controller_class, default_gains
from exosmc.experiments import Config, ConfigError, build, read_config
from exosmc.experiments.toml_writer import dumps
from exosmc.plant import scenario_defaults
from exosmc.sim import SimOptions

PARTS = ("uncertainty", "wearer", "friction", "perturbation")
CONTROLLERS = builtin_names()
DEFAULT_GAINS = {name: default_gains(controller_class(name)) for name in CONTROLLERS}
#: The merged [sim] table of an empty config: every SimOptions default (duration unset: the task's).
SIM_DEFAULTS = {"dt": 1e-3, "substeps": 1, "torque_limit": "none", "initial_error": 0.0, "max_speed": 100.0,
                "on_divergence": "raise", "loop": "auto"}


def validate(document: dict) -> Config:
    """The old ``validate(document)``: parse and check a document into a :class:`Config`."""
    return Config.from_dict(document)


def build_from(document: dict, *, scenario=None, seed=None, dt=None, duration=None, plant_scale=None):
    """The old ``build(document, scenario=, seed=, dt=, duration=, plant_scale=)``."""
    return build(Config.from_dict(document).replace(scenario=scenario, seed=seed, dt=dt, duration=duration,
                                                    scale=plant_scale))


@pytest.fixture(scope="module", autouse=True)
def _each_task_solved_once():
    with each_task_solved_once():
        yield


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


# -- dumps ------------------------------------------------------------------------------------------
def test_dumps_round_trips_nested_tables_lists_floats_booleans_and_strings():
    data = {
        "title": 'say "hi" \\ then C:\\path\\',
        "count": 3,
        "negative": -7,
        "big": 2**62,
        "flag": True,
        "off": False,
        "third": 1 / 3,
        "tiny": 5e-324,
        "huge": 1.7976931348623157e308,
        "exp": 1e-05,
        "pi": math.pi,
        "vector": [0.1, 0.2, 0.30000000000000004],
        "mixed_depth": [[1.0, 2.0], [3.0], []],
        "strings": ["a", 'b"c'],
        "sim": {"dt": 0.001, "torque_limit": "robot", "initial_error": [0.0] * 7},
        "controller": {
            "ppf-ftsmc": {"k": 150.0, "beta_4": [0.3, 0.3, 0.3, 0.3, 0.1, 0.1, 0.1]},
            "conventional-smc": {"M": 0.1, "beta": 20},
        },
        "plant": {
            "scenario": "paper",
            "wearer": {"enabled": True, "body_mass": 75.0},
            "perturbation": {"enabled": False, "deeper": {"still": {"x": 1.5}}},
        },
        "empty": {},
    }
    text = dumps(data)
    assert tomllib.loads(text) == data
    loaded = tomllib.loads(text)
    for key in ("third", "tiny", "huge", "exp", "pi"):
        assert _bits(loaded[key]) == _bits(data[key])
    assert isinstance(loaded["count"], int) and isinstance(loaded["flag"], bool)


def test_dumps_writes_scalars_before_subtables_whatever_the_dict_order():
    data = {"plant": {"wearer": {"body_mass": 60.0}, "seed": 7}, "top": 1}
    assert tomllib.loads(dumps(data)) == data


def test_dumps_escapes_control_characters_and_quotes_odd_keys():
    data = {"s": "line 1\nline 2\ttab\r\x01\x7f é \u20ac", "key with space": {"dotted.key": 1, "ok": "x"}}
    assert tomllib.loads(dumps(data)) == data


def test_dumps_leaves_out_none_and_writes_non_finite_floats():
    loaded = tomllib.loads(dumps({"a": None, "t": {"b": None, "c": math.inf, "d": -math.inf, "e": math.nan}}))
    assert "a" not in loaded and "b" not in loaded["t"]
    assert loaded["t"]["c"] == math.inf and loaded["t"]["d"] == -math.inf and math.isnan(loaded["t"]["e"])


def test_dumps_refuses_what_toml_cannot_hold():
    with pytest.raises(TypeError, match="object"):
        dumps({"x": object()})


@settings(max_examples=300, deadline=None)
@given(st.floats(allow_nan=False), st.lists(st.floats(allow_nan=False), max_size=5))
def test_dumps_floats_are_exact(value, values):
    loaded = tomllib.loads(dumps({"t": {"v": value, "vs": values}}))["t"]
    assert _bits(loaded["v"]) == _bits(value)
    assert [_bits(v) for v in loaded["vs"]] == [_bits(v) for v in values]


# -- validate / read_config -----------------------------------------------------------------------
def test_validate_accepts_every_documented_key_and_keeps_every_value():
    document = {
        "robot": {"file": "my_robot.toml"},
        "sim": {"dt": 0.002, "substeps": 2, "torque_limit": "robot", "initial_error": [0.0] * 7, "duration": 3.0},
        "task": {"width": 0.2, "height": 0.12, "centre": [0.4, 0.2, -0.1], "u": [0, 1, 0], "v": [0, 0, 1],
                 "posture": [0.0] * 7, "duration": 8.0, "node_spacing": 0.01, "joint_margin": 0.05},
        "plant": {"scenario": "paper", "seed": 7, "scale": 0.5,
                  "uncertainty": {"enabled": True, "mass_scale": 1.1, "inertia_scale": [1.1] * 7, "com_shift": [0, 0, 0]},
                  "wearer": {"enabled": True, "body_mass": 60.0, "height": 1.65, "scale": 1.0},
                  "friction": {"enabled": False, "viscous": 0.1, "coulomb": [0.1] * 7, "smoothing_velocity": 0.01},
                  "perturbation": {"enabled": True, "sine_amplitude": [[1.0] * 7], "sine_frequency": [0.5],
                                   "sine_phase": [[0.0] * 7], "step_time": [4.0], "step_amplitude": [[0.5] * 7],
                                   "noise_rms": 0.1, "noise_cutoff": 20.0}},
        "controller": {name: dict(gains) for name, gains in DEFAULT_GAINS.items()},
    }
    config = validate(document)
    assert isinstance(config, Config)
    assert config.robot.file == "my_robot.toml"
    for key, value in document["sim"].items():
        assert getattr(config.sim, key) == value, key
    for key, value in document["task"].items():
        assert getattr(config.task, key) == value, key
    assert (config.plant.scenario, config.plant.seed, config.plant.scale) == ("paper", 7, 0.5)
    assert config.plant.parts == {part: document["plant"][part] for part in PARTS}
    assert config.controller == document["controller"]


@pytest.mark.parametrize("document, fragments", [
    ({"foo": {}}, ["foo", "unknown table", "robot, sim, task, plant, controller"]),
    ({"sim": {"speed": 1}}, ["sim.speed", "unknown key", "dt", "substeps"]),
    ({"sim": {"dt": "fast"}}, ["sim.dt", "a number", "'fast'"]),
    ({"sim": {"dt": True}}, ["sim.dt", "a number"]),
    ({"sim": {"substeps": 2.5}}, ["sim.substeps", "an integer"]),
    ({"sim": {"torque_limit": "max"}}, ["sim.torque_limit", '"robot"']),
    ({"task": {"centre": [0.1, 0.2]}}, ["task.centre", "3 numbers"]),
    ({"plant": {"scenario": "worst"}}, ["plant.scenario", "'worst'", "nominal, paper"]),
    ({"plant": {"wearer": 5}}, ["plant.wearer", "expected a table"]),
    ({"plant": {"wearer": {"enabled": "yes"}}}, ["plant.wearer.enabled", "true or false"]),
    ({"plant": {"wearer": {"weight": 70}}}, ["plant.wearer.weight", "unknown key", "body_mass"]),
    ({"plant": {"perturbation": {"sine_amplitude": [["a"]]}}}, ["plant.perturbation.sine_amplitude", "lists of numbers"]),
    ({"controller": {"pid": {}}}, ["controller.pid", "unknown controller", "ppf-ftsmc"]),
    ({"controller": {"ppf-ftsmc": {"k": True}}}, ["controller.ppf-ftsmc.k", "a number or a list of numbers"]),
    ({"controller": {"ppf-ftsmc": {"kappa": 1}}}, ["controller.ppf-ftsmc.kappa", "unknown key"]),
    ({"controller": 3}, ["controller", "tables"]),
])
def test_validate_refuses_with_the_key_and_what_is_allowed(document, fragments):
    with pytest.raises(ConfigError) as info:
        validate(document)
    for fragment in fragments:
        assert fragment in str(info.value)


def test_validate_lists_every_allowed_gain_for_an_unknown_one():
    with pytest.raises(ConfigError) as info:
        validate({"controller": {"conventional-smc": {"K": 1}}})
    assert str(info.value) == "controller.conventional-smc.K: unknown key (allowed: M, beta)"


def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)


def test_read_config(tmp_path):
    assert read_config(None) == Config()
    path = tmp_path / "c.toml"
    path.write_text('[controller.conventional-smc]\nbeta = 5\n[plant]\nseed = 7\n')
    config = read_config(path)
    assert config == Config.from_dict({"controller": {"conventional-smc": {"beta": 5}}, "plant": {"seed": 7}})
    assert config.controller == {"conventional-smc": {"beta": 5}} and config.plant.seed == 7
    assert config != Config()
    assert read_config(str(path)) == read_config(path)
    with pytest.raises(ConfigError, match="config file not found"):
        read_config(tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match="cannot read config file"):
        read_config(tmp_path)
    path.write_text("[sim\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        read_config(path)
    path.write_bytes(b"\xff\xfe[sim]\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        read_config(path)
    path.write_text("[sim]\ndt = 'fast'\n")  # checked, not only parsed
    with pytest.raises(ConfigError, match="sim.dt"):
        read_config(path)


# -- build ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def default_setup():
    return build(Config())


def test_build_merged_holds_every_default_gain_of_each_controller(default_setup):
    merged = default_setup.merged
    assert set(merged["controller"]) == set(CONTROLLERS) == set(DEFAULT_GAINS)
    for name, gains in DEFAULT_GAINS.items():
        assert merged["controller"][name] == gains
        controller = default_setup.controller(name)
        for key, value in gains.items():
            assert np.array_equal(controller.gains[key], np.full(7, value)), (name, key)


def test_build_merged_holds_every_plant_part_of_the_scenario(default_setup):
    merged = default_setup.merged
    plant = merged["plant"]
    assert (plant["scenario"], plant["seed"], plant["scale"]) == ("paper", 2023, 1.0)
    defaults = scenario_defaults("paper")
    for part in PARTS:
        assert plant[part] == {"enabled": True, **defaults[part]}, part
        assert default_setup.plant.describe()[part] is not None
    assert merged["sim"] == {**SIM_DEFAULTS}
    assert default_setup.sim == SimOptions()
    assert default_setup.sim.torque_limits(default_setup.robot.effort_limits) is None
    task = merged["task"]
    assert (task["width"], task["height"], task["duration"]) == (0.15, 0.10, 8.0)
    assert len(task["centre"]) == len(task["u"]) == len(task["v"]) == 3 and len(task["posture"]) == 7
    assert merged["robot"]["file"].endswith("ets_marse.toml")


def test_build_true_plant_is_heavier_by_the_parameter_error_and_the_wearers_arm(default_setup):
    describe = default_setup.plant.describe()
    nominal_mass = default_setup.robot.total_mass
    arm = describe["wearer"]["arm_mass_kg"]
    assert arm == pytest.approx(2.0 + 1.2 + 0.46, abs=0.1)  # de Leva segments of a 75 kg adult
    assert describe["true_total_mass_kg"] == pytest.approx(1.15 * nominal_mass + arm, rel=1e-12)


def test_build_merged_round_trips_through_toml(default_setup):
    text = dumps(default_setup.merged)
    document = tomllib.loads(text)
    assert document == default_setup.merged
    again = build(validate(document))
    assert again.merged == default_setup.merged
    assert again.task.duration == default_setup.task.duration
    assert np.array_equal(again.task.reference(np.linspace(0, 8, 17))[0],
                          default_setup.task.reference(np.linspace(0, 8, 17))[0])


@pytest.mark.parametrize("part", PARTS)
def test_build_part_enabled_false_switches_it_off(part):
    setup = build_from({"plant": {part: {"enabled": False}}})
    describe = setup.plant.describe()
    assert describe[part] is None
    assert setup.merged["plant"][part] == {"enabled": False}
    for other in PARTS:
        if other != part:
            assert describe[other] is not None, other
    if part == "perturbation":
        assert setup.plant.part("perturbation") is None
        assert np.array_equal(setup.plant.external_torque(1.0), np.zeros(7))
        assert setup.plant.external_torques(np.linspace(0, 1, 5)) is None
    if part == "friction":
        assert setup.plant.part("friction") is None
    assert part not in setup.plant.parts
    assert set(setup.plant.parts) == set(PARTS) - {part}


def test_build_nominal_scenario_is_the_nominal_model():
    setup = build_from({}, scenario="nominal")
    describe = setup.plant.describe()
    assert all(describe[part] is None for part in PARTS)
    assert all(setup.merged["plant"][part] == {"enabled": False} for part in PARTS)
    assert describe["true_total_mass_kg"] == setup.robot.total_mass
    q = setup.task.reference(np.array([0.5]))[0][0]
    dq, tau = np.full(7, 0.3), np.linspace(-2, 2, 7)
    assert np.allclose(setup.plant.lumped_uncertainty(setup.robot, 0.5, q, dq, tau), 0.0, atol=1e-9)


def test_build_nominal_scenario_with_the_wearer_enabled_turns_it_on():
    setup = build_from({"plant": {"scenario": "nominal", "wearer": {"enabled": True, "body_mass": 90.0}}})
    describe = setup.plant.describe()
    assert describe["scenario"] == "nominal"
    assert describe["wearer"] is not None and describe["wearer"]["body_mass"] == 90.0
    assert all(describe[part] is None for part in ("uncertainty", "friction", "perturbation"))
    assert setup.merged["plant"]["wearer"] == {"enabled": True, "body_mass": 90.0}
    # Only the arm is added: the links keep their nominal masses.
    assert describe["true_total_mass_kg"] == pytest.approx(setup.robot.total_mass + describe["wearer"]["arm_mass_kg"])
    assert describe["wearer"]["arm_mass_kg"] > 3.705  # heavier than the 75 kg default wearer's arm


def test_build_keyword_arguments_override_the_file():
    document = {"sim": {"dt": 0.002, "duration": 3.0}, "plant": {"seed": 5, "scenario": "paper"}}
    setup = build_from(document, scenario="nominal", seed=9, dt=0.004, duration=1.5)
    assert setup.seed == 9 and setup.merged["plant"]["seed"] == 9
    assert setup.plant.scenario == "nominal" and setup.merged["plant"]["scenario"] == "nominal"
    assert setup.sim.dt == setup.merged["sim"]["dt"] == 0.004
    assert setup.sim.duration == setup.merged["sim"]["duration"] == 1.5
    file_only = build_from(document)
    assert (file_only.seed, file_only.sim.dt, file_only.sim.duration) == (5, 0.002, 3.0)
    assert document == {"sim": {"dt": 0.002, "duration": 3.0}, "plant": {"seed": 5, "scenario": "paper"}}


def test_build_gains_reach_the_controllers_and_the_merged_config():
    setup = build_from({"controller": {"ppf-ftsmc": {"k": 120, "beta_4": [0.5, 0.5, 0.5, 0.5, 0.1, 0.1, 0.1]},
                                  "conventional-smc": {"beta": 5}}}, scenario="nominal")
    ppf = setup.controller("ppf-ftsmc")
    assert np.array_equal(ppf.gains["k"], np.full(7, 120.0))
    assert np.array_equal(ppf.gains["beta_4"], [0.5, 0.5, 0.5, 0.5, 0.1, 0.1, 0.1])
    assert np.array_equal(ppf.gains["lambda"], np.full(7, DEFAULT_GAINS["ppf-ftsmc"]["lambda"]))
    assert np.array_equal(setup.controller("conventional-smc").gains["beta"], np.full(7, 5.0))
    assert setup.merged["controller"]["ppf-ftsmc"] == {**DEFAULT_GAINS["ppf-ftsmc"], "k": 120,
                                                       "beta_4": [0.5, 0.5, 0.5, 0.5, 0.1, 0.1, 0.1]}
    assert setup.merged["controller"]["conventional-smc"] == {"M": 0.1, "beta": 5}
    assert setup.controller("ppf-ftsmc") is not ppf  # a fresh controller each time


def test_build_plant_scale_zero_is_the_nominal_plant():
    setup = build_from({}, plant_scale=0.0)
    assert setup.merged["plant"]["scale"] == 0.0
    assert setup.plant.describe()["true_total_mass_kg"] == pytest.approx(setup.robot.total_mass, abs=1e-12)
    assert np.allclose(setup.plant.external_torque(4.5), 0.0)
    assert np.allclose(setup.plant.part("friction").torque(np.ones(7)), 0.0)


@pytest.mark.parametrize("document, kwargs, fragments", [
    ({"controller": {"ppf-ftsmc": {"delta": 2}}}, {}, ["controller.ppf-ftsmc.delta = 2", "(0, 1]"]),
    ({"controller": {"ppf-ftsmc": {"k": [1, 2]}}}, {}, ["controller.ppf-ftsmc.k", "7 numbers"]),
    ({"plant": {"wearer": {"body_mass": 500}}}, {}, ["plant.wearer.body_mass = 500", "[30, 150] kg"]),
    ({"plant": {"scale": 5}}, {}, ["plant.scale = 5", "[0, 3]"]),
    ({"plant": {"seed": -1}}, {}, ["plant.seed = -1", "integers >= 0"]),
    ({}, {"seed": -3}, ["--seed = -3"]),
    ({"sim": {"dt": 1.0}}, {}, ["sim.dt = 1 is out of range", "(0, 0.05] s"]),
    ({}, {"duration": 1000.0}, ["sim.duration = 1000", "(0, 600] s"]),
    ({"sim": {"substeps": 0}}, {}, ["sim.substeps = 0", "[1, 100]"]),
    ({"sim": {"torque_limit": -5}}, {}, ["sim.torque_limit = -5", "(0, 10000] N m"]),
    ({"sim": {"torque_limit": [10, 10]}}, {}, ["sim.torque_limit", "7 numbers"]),
    ({"sim": {"initial_error": [0.01, 0.01]}}, {}, ["sim.initial_error", "7 numbers"]),
    ({"task": {"width": 0.9}}, {}, ["task.width = 0.9", "(0, 0.5] m"]),
    ({"plant": {"friction": {"viscous": [0.1, 0.2]}}}, {}, ["plant.friction.viscous", "7 numbers"]),
    ({"robot": {"file": "/nonexistent/robot.toml"}}, {}, ["robot.file", "/nonexistent/robot.toml"]),
    ({}, {"scenario": "worst"}, ["--scenario", "'worst'", "nominal, paper"]),
])
def test_build_refuses_out_of_range_values_with_the_allowed_range(document, kwargs, fragments):
    with pytest.raises(ConfigError) as info:
        build_from(document, **kwargs)
    for fragment in fragments:
        assert fragment in str(info.value)
