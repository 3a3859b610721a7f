"""Experiment configuration in TOML: strict checking, defaults merged in, objects built from it.

A config file may hold any of these tables (every key optional; see README for all keys):

    [robot]                      file = "my_robot.toml"
    [sim]                        dt, substeps, torque_limit, initial_error, duration
    [task]                       width, height, centre, u, v, posture, duration, node_spacing, joint_margin
    [plant]                      scenario, seed, scale
    [plant.uncertainty]          enabled, mass_scale, inertia_scale, com_shift
    [plant.wearer]               enabled, body_mass, height, scale
    [plant.friction]             enabled, viscous, coulomb, smoothing_velocity
    [plant.perturbation]         enabled, sine_amplitude, sine_frequency, sine_phase, step_time,
                                 step_amplitude, noise_rms, noise_cutoff
    [controller.ppf-ftsmc]       k, lambda, phi_f, phi_0, delta, alpha, mu, gamma_u, gamma_l, nu_1, nu_2,
                                 beta_1, beta_2, beta_3, beta_4, funnel_margin
    [controller.conventional-smc] M, beta
    [controller.computed-torque] kp, kd

Unknown keys, wrong types and out-of-range values raise :class:`ConfigError`, whose message names the
key and what is allowed.
"""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exosmc.control import CONTROLLERS, DEFAULT_GAINS, GainError, make_controller
from exosmc.model import RobotFileError, load_robot
from exosmc.robots import DEFAULT_ROBOT_FILE
from exosmc.plant import DEFAULT_SEED, SCENARIOS, make_plant, scenario_defaults
from exosmc.task import RectangleTask


class ConfigError(ValueError):
    """A configuration value is unknown, of the wrong type, or out of range."""


# Kinds: "number", "int", "bool", "string", "numbers" (a number or a list of numbers),
# "vector3" (3 numbers), "table" (a list of numbers or of lists of numbers).
_SIM = {"dt": "number", "substeps": "int", "torque_limit": "limit", "initial_error": "numbers", "duration": "number"}
_TASK = {"width": "number", "height": "number", "centre": "vector3", "u": "vector3", "v": "vector3",
         "posture": "numbers", "duration": "number", "node_spacing": "number", "joint_margin": "number"}
_PLANT = {"scenario": "string", "seed": "int", "scale": "number"}
_PARTS = {
    "uncertainty": {"mass_scale": "numbers", "inertia_scale": "numbers", "com_shift": "table"},
    "wearer": {"body_mass": "number", "height": "number", "scale": "number"},
    "friction": {"viscous": "numbers", "coulomb": "numbers", "smoothing_velocity": "number"},
    "perturbation": {"sine_amplitude": "table", "sine_frequency": "numbers", "sine_phase": "table",
                     "step_time": "numbers", "step_amplitude": "table", "noise_rms": "numbers",
                     "noise_cutoff": "number"},
}
SIM_DEFAULTS = {"dt": 1e-3, "substeps": 1, "torque_limit": "none", "initial_error": 0.0}


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_kind(key: str, value, kind: str):
    ok = {
        "number": lambda v: _is_number(v),
        "int": lambda v: isinstance(v, int) and not isinstance(v, bool),
        "bool": lambda v: isinstance(v, bool),
        "string": lambda v: isinstance(v, str),
        "numbers": lambda v: _is_number(v) or (isinstance(v, list) and all(_is_number(x) for x in v)),
        "vector3": lambda v: isinstance(v, list) and len(v) == 3 and all(_is_number(x) for x in v),
        "table": lambda v: _is_number(v) or (isinstance(v, list) and all(
            _is_number(x) or (isinstance(x, list) and all(_is_number(y) for y in x)) for x in v)),
        "limit": lambda v: _is_number(v) or v in ("none", "robot") or (
            isinstance(v, list) and all(_is_number(x) for x in v)),
    }[kind]
    if not ok(value):
        wanted = {
            "number": "a number", "int": "an integer", "bool": "true or false", "string": "a string",
            "numbers": "a number or a list of numbers", "vector3": "a list of 3 numbers",
            "table": "a number, a list of numbers or a list of lists of numbers",
            "limit": '"none", "robot", a number or a list of numbers',
        }[kind]
        raise ConfigError(f"{key}: expected {wanted}, got {value!r}")


def _check_table(where: str, table, schema: dict, extra: tuple = ()):
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: expected a table")
    allowed = list(schema) + list(extra)
    for key, value in table.items():
        if key not in allowed:
            raise ConfigError(f"{where}.{key}: unknown key (allowed: {', '.join(allowed)})")
        if key in schema:
            _check_kind(f"{where}.{key}", value, schema[key])


def validate(document: dict) -> dict:
    """Check a parsed config's keys and types (values' ranges are checked when objects are built)."""
    allowed = ("robot", "sim", "task", "plant", "controller")
    for key in document:
        if key not in allowed:
            raise ConfigError(f"{key}: unknown table (allowed: {', '.join(allowed)})")
    if "robot" in document:
        _check_table("robot", document["robot"], {"file": "string"})
    if "sim" in document:
        _check_table("sim", document["sim"], _SIM)
    if "task" in document:
        _check_table("task", document["task"], _TASK)
    if "plant" in document:
        plant = document["plant"]
        _check_table("plant", plant, _PLANT, extra=tuple(_PARTS))
        if "scenario" in plant and plant["scenario"] not in SCENARIOS:
            raise ConfigError(f"plant.scenario: {plant['scenario']!r} is unknown (allowed: {', '.join(SCENARIOS)})")
        for part, schema in _PARTS.items():
            if part in plant:
                _check_table(f"plant.{part}", plant[part], {**schema, "enabled": "bool"})
    if "controller" in document:
        controllers = document["controller"]
        if not isinstance(controllers, dict):
            raise ConfigError("controller: expected tables [controller.<name>]")
        for name, gains in controllers.items():
            if name not in CONTROLLERS:
                raise ConfigError(f"controller.{name}: unknown controller (allowed: {', '.join(CONTROLLERS)})")
            _check_table(f"controller.{name}", gains, {k: "numbers" for k in DEFAULT_GAINS[name]})
    return document


def read_config(path: str | Path | None) -> dict:
    """Parse and check a TOML config file; None gives an empty config (all defaults).

    A relative ``[robot] file`` is taken relative to the config file's directory.
    """
    if path is None:
        return {}
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: config file not found") from None
    except OSError as error:
        raise ConfigError(f"{path}: cannot read config file ({error.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not valid TOML (not UTF-8 text)") from None
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML ({error})") from None
    document = validate(document)
    robot_file = document.get("robot", {}).get("file")
    if robot_file is not None and not Path(robot_file).is_absolute():
        # a robot file named in a config is found beside the config, wherever it is run from
        document["robot"]["file"] = str((path.parent / robot_file).resolve())
    return document


@dataclass
class Setup:
    """Everything a run needs, built from a config: robot, plant, task, controllers and sim options.

    Attributes
    ----------
    robot : exosmc.model.Robot
        Nominal model (what controllers see).
    plant : exosmc.plant.Plant
        True plant.
    task : exosmc.task.RectangleTask
    sim : dict
        Keyword arguments for :func:`exosmc.simulate` (dt, substeps, torque_limit, initial_error,
        duration).
    gains : dict of str to dict
        Gain overrides per controller name.
    merged : dict
        The full configuration in force, defaults included, ready to save as TOML.
    seed : int
    """

    robot: object
    plant: object
    task: object
    sim: dict
    gains: dict
    merged: dict = field(default_factory=dict)
    seed: int = DEFAULT_SEED

    def controller(self, name: str):
        """A fresh controller by name with this config's gains."""
        try:
            return make_controller(name, self.robot, **self.gains.get(name, {}))
        except GainError as error:
            raise ConfigError(f"controller.{error}") from None


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def build(document: dict, *, scenario: str | None = None, seed: int | None = None, dt: float | None = None,
          duration: float | None = None, plant_scale: float | None = None) -> Setup:
    """Build a :class:`Setup` from a checked config; keyword arguments (from the command line)
    override the file. ``duration`` is the length of the run (the task keeps its own duration and
    rests at its end posture after it).

    Raises
    ------
    ConfigError
        For any invalid value, naming its key and the allowed range.
    """
    document = copy.deepcopy(validate(document))
    robot_file = document.get("robot", {}).get("file")
    try:
        robot = load_robot(robot_file)
    except RobotFileError as error:
        raise ConfigError(f"robot.file: {error}") from None

    plant_cfg = document.get("plant", {})
    scenario = scenario or plant_cfg.get("scenario", "paper")
    if scenario not in SCENARIOS:
        raise ConfigError(f"--scenario: {scenario!r} is unknown (allowed: {', '.join(SCENARIOS)})")
    seed_key = "plant.seed" if seed is None else "--seed"
    seed = plant_cfg.get("seed", DEFAULT_SEED) if seed is None else seed
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ConfigError(f"{seed_key} = {seed!r} is out of range; allowed: integers >= 0")
    scale = plant_cfg.get("scale", 1.0) if plant_scale is None else plant_scale
    defaults = scenario_defaults(scenario, robot.n)
    parts, merged_parts = {}, {}
    for part in _PARTS:
        given = dict(plant_cfg.get(part, {}))
        enabled = given.pop("enabled", None)
        if enabled is False or (defaults[part] is None and enabled is not True and not given):
            parts[part] = False
            merged_parts[part] = {"enabled": False}
            continue
        fields = {**(defaults[part] or {}), **given}
        parts[part] = fields
        merged_parts[part] = {"enabled": True, **fields}
    try:
        plant = make_plant(robot, scenario, rng=seed, scale=scale, **parts)
    except (TypeError, ValueError) as error:
        raise ConfigError(f"plant.{error}") from None

    task_cfg = dict(document.get("task", {}))
    try:
        task = RectangleTask(robot, **task_cfg)
    except ValueError as error:
        raise ConfigError(str(error)) from None

    sim_cfg = {**SIM_DEFAULTS, **document.get("sim", {})}
    if dt is not None:
        sim_cfg["dt"] = dt
    if duration is not None:
        sim_cfg["duration"] = duration
    sim_kwargs = dict(sim_cfg)
    if sim_kwargs["torque_limit"] == "none":
        sim_kwargs["torque_limit"] = None
    if not (0.0 < sim_kwargs["dt"] <= 0.05):
        raise ConfigError(f"sim.dt = {sim_kwargs['dt']!r} is out of range; allowed: (0, 0.05] s")
    if not 1 <= sim_kwargs["substeps"] <= 100:
        raise ConfigError(f"sim.substeps = {sim_kwargs['substeps']!r} is out of range; allowed: integers in [1, 100]")
    if "duration" in sim_kwargs and not (0.0 < sim_kwargs["duration"] <= 600.0):
        raise ConfigError(f"sim.duration = {sim_kwargs['duration']!r} is out of range; allowed: (0, 600] s")
    for key in ("initial_error", "torque_limit"):
        value = sim_kwargs[key]
        if value is None or isinstance(value, str):
            continue
        if np.ndim(value) and np.shape(value) != (robot.n,):
            raise ConfigError(f"sim.{key}: expected a number or {robot.n} numbers, got {np.size(value)}")
    limit = sim_kwargs["torque_limit"]
    if limit is not None and not isinstance(limit, str) and not np.all(
            (np.asarray(limit, dtype=float) > 0.0) & (np.asarray(limit, dtype=float) <= 1e4)):
        raise ConfigError(f"sim.torque_limit = {limit!r} is out of range; allowed: (0, 10000] N m")

    gains = document.get("controller", {})
    # Build each controller once so that bad gains are refused before any run starts.
    setup = Setup(robot=robot, plant=plant, task=task, sim=sim_kwargs, gains=gains, seed=seed)
    for name in CONTROLLERS:
        setup.controller(name)

    setup.merged = _plain({
        "robot": {"file": str(robot_file) if robot_file else str(DEFAULT_ROBOT_FILE)},
        "sim": sim_cfg,
        "task": {"width": task.width, "height": task.height, "centre": task.centre, "u": task.u, "v": task.v,
                 "posture": task.posture, "duration": task.duration, **task_cfg},
        "plant": {"scenario": scenario, "seed": seed, "scale": scale, **merged_parts},
        "controller": {name: {**DEFAULT_GAINS[name], **gains.get(name, {})} for name in CONTROLLERS},
    })
    return setup
