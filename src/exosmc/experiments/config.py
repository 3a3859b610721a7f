"""Experiment configuration: one typed tree of frozen dataclasses, read from and written to TOML.

    [robot]                       RobotConfig: file
    [sim]                         exosmc.sim.SimOptions
    [task]                        exosmc.task.options.TaskOptions
    [plant]                       PlantConfig: scenario, seed, scale, engine
    [plant.<part>]                enabled, and the part's own fields (exosmc.plant.part_types())
    [controller.<name>]           the controller's declared gains (exosmc.control.registry)
    [sensors] [actuators]         exosmc.sim.EncoderSensor, exosmc.sim.DeviceActuator
    [safety]                      exosmc.sim.safety.SafetyMonitor
    [[faults]]                    exosmc.sim.Fault, one table per fault

Every table's keys, kinds and ranges come from the dataclasses, the plant parts and the
controllers' declared gains: the defaults live there, once. Unknown keys, wrong kinds and
out-of-range values raise :class:`ConfigError`, whose message names the key and what is allowed.
:meth:`Config.to_toml` writes the merged configuration (defaults included), which
:meth:`Config.from_toml` reads back to the same run.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exosmc.checks import read_small_text
from exosmc.control import registry
from exosmc.control.c_law import IMPLEMENTATIONS, CLaw
from exosmc.control.gains import GainError
from exosmc.control.kernel import HasKernel
from exosmc.experiments.toml_writer import dumps
from exosmc.model import RobotFileError, load_robot
from exosmc.plant import DEFAULT_SEED, SCENARIOS, Plant, make_plant, part_types, scenario_defaults
from exosmc.plant.engines import ENGINES, on_engine
from exosmc.plugins import PluginError, is_reference, load_reference
from exosmc.robots import DEFAULT_ROBOT_FILE
from exosmc.schema import OptionError, Spec, check_table, from_table, option, plain, specs, to_table
from exosmc.sim import SimOptions
from exosmc.sim.actuators import DeviceActuator
from exosmc.plant.device_scenario import DEVICE_TABLE_NAMES, scenario_tables
from exosmc.sim.faults import Fault, check_faults
from exosmc.sim.loop import funnel_violation
from exosmc.sim.safety import SafetyMonitor
from exosmc.sim.registry import component_class, default_kind
from exosmc.sim.sensors import EncoderSensor
from exosmc.task import RectangleTask
from exosmc.task.options import TaskOptions


#: Second word of the seed of the sensors' Generator (the first is the plant's seed).
SENSOR_STREAM = 1


class ConfigError(OptionError):
    """A configuration value is unknown, of the wrong type, or out of range."""


@dataclass(frozen=True)
class RobotConfig:
    """``[robot]``: the robot file (None: the packaged ETS-MARSE file)."""

    file: str | None = option(None, "string", doc="robot TOML file, relative to the config file")


@dataclass(frozen=True)
class PlantConfig:
    """``[plant]``: scenario, seed, scale, engine, and each part's table as given (``parts``)."""

    scenario: str = option("paper", "string", choices=SCENARIOS, doc="starting point of every part")
    seed: int = option(DEFAULT_SEED, "int", doc="seed of the plant's generator (perturbation noise), >= 0")
    scale: float = option(1.0, "number", low=0.0, high=3.0, doc="multiplies every part's size")
    engine: str = option("pinocchio", "string", choices=ENGINES,
                         doc="what computes the plant's dynamics: pinocchio (exosmc's kernels) or mujoco")
    parts: dict = field(default_factory=dict)

    def __post_init__(self):
        _check_seed("plant.seed", self.seed)

    def merged_parts(self, n: int) -> dict:
        """Each registered part as ``{"enabled": bool, **fields}``, the scenario's defaults merged in;
        then each part from outside the package as given (its ``kind`` and fields)."""
        defaults = scenario_defaults(self.scenario, n)
        out = {}
        for name in part_types():
            given = dict(self.parts.get(name, {}))
            enabled = given.pop("enabled", None)
            if enabled is False or (defaults[name] is None and enabled is not True and not given):
                out[name] = {"enabled": False}
            else:
                out[name] = {"enabled": True, **(defaults[name] or {}), **given}
        return out | _outside_parts(self.parts)


def _check_seed(key: str, seed) -> None:
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ConfigError(f"{key} = {seed!r} is out of range; allowed: integers >= 0")


def _outside_parts(plant: dict) -> dict:
    """The ``[plant.<name>]`` tables of parts from outside the package (each names its class in
    ``kind``: path/to/file.py:ClassName or package.module:ClassName)."""
    return {name: table for name, table in plant.items()
            if name not in part_types() and isinstance(table, dict) and "kind" in table}


def outside_part_class(name: str, kind) -> type:
    """The class of the outside part ``[plant.<name>]`` (ConfigError naming the key)."""
    where = f"plant.{name}.kind"
    if not is_reference(kind):
        raise ConfigError(f"{where} = {kind!r}: a part from outside the package is named as path/to/file.py:ClassName "
                          "or package.module:ClassName (the built-in parts are the [plant.<part>] tables)")
    try:
        return load_reference(kind, where)
    except PluginError as error:
        raise ConfigError(str(error)) from None


def _check_parts(plant: dict) -> dict:
    types = part_types()
    parts = {}
    for name, cls in types.items():
        if name in plant:
            check_table(f"plant.{name}", plant[name], specs(cls) | {"enabled": Spec("bool")})
            parts[name] = dict(plant[name])
    for name, table in _outside_parts(plant).items():
        cls = outside_part_class(name, table["kind"])
        check_table(f"plant.{name}", {k: v for k, v in table.items() if k != "kind"}, component_options(cls))
        parts[name] = dict(table)
    return parts


#: The class of each component table (of the sensors and actuators: their default kind's).
TABLE_CLASSES = {"sim": SimOptions, "sensors": EncoderSensor, "actuators": DeviceActuator, "safety": SafetyMonitor}
#: The tables whose component is chosen by its ``kind`` (:mod:`exosmc.sim.registry`).
COMPONENT_TABLES = ("sensors", "actuators")


def component_options(cls) -> dict:
    """The options of a component class (none for a class that is not a dataclass)."""
    return specs(cls) if dataclasses.is_dataclass(cls) else {}


def _component(table_name: str, table: dict, defaults: dict, where: str | None = None):
    """(component, kind) of a ``[sensors]``, ``[actuators]`` or ``[[monitors]]`` table: its ``kind``
    (the default kind's scenario defaults lie under the table), its options checked."""
    where = where or table_name
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: expected a table")
    table = dict(table)
    kind = table.pop("kind", default_kind(table_name))
    if kind is None:
        raise ConfigError(f"{where}.kind: missing; name a kind, path/to/file.py:ClassName or package.module:ClassName")
    try:
        cls = component_class(table_name, kind)
    except ValueError as error:
        raise ConfigError(str(error).replace(f"{table_name}.kind", f"{where}.kind", 1)) from None
    options = component_options(cls)
    check_table(where, table, options)
    fields = {**(defaults if kind == default_kind(table_name) else {}), **table}
    try:
        return (from_table(cls, fields, where) if options else cls()), kind
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{where}: {kind} cannot be built ({error})") from None


def _device_tables(scenario: str, given: dict) -> dict:
    """The sim options and components of ``scenario``, each table given laid over the scenario's; the
    sensors' and actuators' kinds in ``kinds``."""
    defaults = scenario_tables(scenario)
    out, kinds = {}, {}
    for name in DEVICE_TABLE_NAMES:
        table = given.get(name, {})
        if name in COMPONENT_TABLES:
            out[name], kinds[name] = _component(name, table, defaults[name])
            continue
        check_table(name, table, specs(TABLE_CLASSES[name]))
        out[name] = from_table(TABLE_CLASSES[name], {**defaults[name], **table}, name)
    out["kinds"] = kinds
    return out


def _monitors(rows) -> tuple:
    """The ``[[monitors]]`` tables as (monitor, kind) pairs."""
    if not isinstance(rows, list):
        raise ConfigError("monitors: expected an array of tables ([[monitors]])")
    return tuple(_component("monitors", row, {}, where=f"monitors[{i}]") for i, row in enumerate(rows))


def _read_faults(rows) -> tuple:
    """The ``[[faults]]`` tables as Faults (ConfigError naming ``faults[i].key``)."""
    if not isinstance(rows, list) or not all(isinstance(row, dict) for row in rows):
        raise ConfigError("faults: expected [[faults]] tables")
    faults = []
    for i, row in enumerate(rows):
        try:
            faults.append(from_table(Fault, row, "faults"))
        except OptionError as error:
            raise ConfigError(str(error).replace("faults.", f"faults[{i}].", 1)) from None
    return tuple(faults)


def _law_implementation(tables) -> tuple[str, dict]:
    """``[controller] implementation`` (default "kernel") and the [controller.<name>] tables."""
    if not isinstance(tables, dict) or "implementation" not in tables:
        return "kernel", tables
    tables = dict(tables)
    law = tables.pop("implementation")
    if law not in IMPLEMENTATIONS:
        raise ConfigError(f"controller.implementation: {law!r} is unknown (allowed: {', '.join(IMPLEMENTATIONS)})")
    return law, tables


def _check_controllers(tables) -> dict:
    if not isinstance(tables, dict):
        raise ConfigError("controller: expected tables [controller.<name>]")
    known = registry.names()
    out = {}
    for name, gains in tables.items():
        if name not in known:
            raise ConfigError(f"controller.{name}: unknown controller (allowed: {', '.join(known)})")
        declared = registry.declared_gains(registry.controller_class(name))
        if declared is not None:
            check_table(f"controller.{name}", gains, {g.name: g.spec for g in declared})
        elif not isinstance(gains, dict):
            raise ConfigError(f"controller.{name}: expected a table")
        out[name] = dict(gains)
    return out


@dataclass(frozen=True)
class Config:
    """The whole configuration of an experiment (every field has its defaults)."""

    robot: RobotConfig = field(default_factory=RobotConfig)
    sim: SimOptions = field(default_factory=SimOptions)
    task: TaskOptions = field(default_factory=TaskOptions)
    plant: PlantConfig = field(default_factory=PlantConfig)
    controller: dict = field(default_factory=dict)
    sensors: EncoderSensor = field(default_factory=EncoderSensor)
    actuators: DeviceActuator = field(default_factory=DeviceActuator)
    safety: SafetyMonitor = field(default_factory=SafetyMonitor)
    faults: tuple = ()
    #: The kinds of the sensors and actuators (:mod:`exosmc.sim.registry`).
    kinds: dict = field(default_factory=lambda: {name: default_kind(name) for name in COMPONENT_TABLES})
    #: ``[[monitors]]``: (monitor, kind) pairs.
    monitors: tuple = ()
    #: The [sim], [sensors], [actuators] and [safety] tables as given in the document (None: built
    #: field by field); the scenario's component defaults (exosmc.plant.device_scenario) lie under them.
    tables: dict | None = field(default=None, compare=False, repr=False)
    #: ``[controller] implementation``: "kernel" (the compiled kernels) or "c" (the exported C,
    #: compiled with the machine's cc and called through ctypes, :class:`exosmc.control.c_law.CLaw`).
    law: str = "kernel"

    @classmethod
    def from_dict(cls, document: dict, base_dir: Path | None = None) -> "Config":
        """From parsed TOML; a relative ``[robot] file`` is taken relative to ``base_dir``.

        Controllers loaded by reference (``file.py:Class``) before this call are known here, so their
        ``[controller.<name>]`` tables are accepted.
        """
        tables = {"robot": RobotConfig, "sim": SimOptions, "task": TaskOptions, "plant": PlantConfig,
                  "controller": dict, "sensors": EncoderSensor, "actuators": DeviceActuator,
                  "safety": SafetyMonitor, "faults": list, "monitors": list}
        try:
            check_table("", document, {}, extra=tuple(tables))
        except OptionError as error:
            key = str(error).lstrip(".").split(":")[0]
            raise ConfigError(f"{key}: unknown table (allowed: {', '.join(tables)})") from None
        try:
            robot = from_table(RobotConfig, document.get("robot", {}), "robot")
            if robot.file is not None and base_dir is not None and not Path(robot.file).is_absolute():
                # a robot file named in a config is found beside the config, wherever it is run from
                robot = RobotConfig(str((Path(base_dir) / robot.file).resolve()))
            task = from_table(TaskOptions, document.get("task", {}), "task")
            plant_table = document.get("plant", {})
            check_table("plant", plant_table, specs(PlantConfig),
                        extra=tuple(part_types()) + tuple(_outside_parts(plant_table)))
            plant = PlantConfig(**{k: v for k, v in plant_table.items() if k in specs(PlantConfig)},
                                parts=_check_parts(plant_table))
            law, controller_tables = _law_implementation(document.get("controller", {}))
            controller = _check_controllers(controller_tables)
            given = {name: document.get(name, {}) for name in DEVICE_TABLE_NAMES}
            components = _device_tables(plant.scenario, given)
            faults = _read_faults(document.get("faults", []))
            monitors = _monitors(document.get("monitors", []))
        except ConfigError:
            raise
        except (OptionError, TypeError, ValueError) as error:
            raise ConfigError(str(error)) from None
        return cls(robot=robot, task=task, plant=plant, controller=controller, faults=faults, tables=given,
                   monitors=monitors, law=law, **components)

    @classmethod
    def from_toml(cls, path: str | Path | None) -> "Config":
        """Parse and check a TOML config file; None gives every default."""
        if path is None:
            return cls()
        path = Path(path)
        try:
            text = read_small_text(path)
        except FileNotFoundError:
            raise ConfigError(f"{path}: config file not found") from None
        except OSError as error:
            raise ConfigError(f"{path}: cannot read config file ({error.strerror})") from None
        except ValueError as error:
            raise ConfigError(f"{path}: not valid TOML ({error})") from None
        try:
            document = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            raise ConfigError(f"{path}: not valid TOML ({error})") from None
        return cls.from_dict(document, base_dir=path.parent)

    def replace(self, *, scenario: str | None = None, seed: int | None = None, dt: float | None = None,
                duration: float | None = None, scale: float | None = None, engine: str | None = None,
                law: str | None = None) -> "Config":
        """A copy with command-line overrides (None keeps the file's value)."""
        if law is not None and law not in IMPLEMENTATIONS:
            raise ConfigError(f"--law: {law!r} is unknown (allowed: {', '.join(IMPLEMENTATIONS)})")
        if scenario is not None and scenario not in SCENARIOS:
            raise ConfigError(f"--scenario: {scenario!r} is unknown (allowed: {', '.join(SCENARIOS)})")
        if engine is not None and engine not in ENGINES:
            raise ConfigError(f"--plant: {engine!r} is unknown (allowed: {', '.join(ENGINES)})")
        if seed is not None:
            _check_seed("--seed", seed)
        plant = dataclasses.replace(self.plant, **{k: v for k, v in
                                                   (("scenario", scenario), ("seed", seed), ("scale", scale),
                                                    ("engine", engine))
                                                   if v is not None})
        components = {}
        if plant.scenario != self.plant.scenario:  # the new scenario's components, under the tables given
            components = _device_tables(plant.scenario, self.given_tables())
        sim = components.get("sim", self.sim)
        try:
            if dt is not None or duration is not None:
                sim = dataclasses.replace(sim, **{k: v for k, v in (("dt", dt), ("duration", duration))
                                                  if v is not None})
        except OptionError as error:
            raise ConfigError(str(error)) from None
        return dataclasses.replace(self, plant=plant, **{**components, "sim": sim},
                                   **({} if law is None else {"law": law}))

    def given_tables(self) -> dict:
        """The [sim], [sensors], [actuators] and [safety] tables given (for a config built field
        by field: the options that differ from the defaults)."""
        if self.tables is not None:
            return self.tables
        objects = {"sim": self.sim, "sensors": self.sensors, "actuators": self.actuators, "safety": self.safety}
        tables = {name: {k: v for k, v in _options_of(obj).items() if plain(v) != plain(getattr(type(obj)(), k))}
                  for name, obj in objects.items()}
        for name in COMPONENT_TABLES:
            if self.kinds[name] != default_kind(name):
                tables[name] = {"kind": self.kinds[name], **tables[name]}
        return tables

    def controller_gains(self, name: str) -> dict:
        """The gains given for controller ``name`` ({} for its defaults)."""
        return dict(self.controller.get(name, {}))

    def merged(self, n: int, controllers=(), task=None) -> dict:
        """The full configuration in force, defaults included, as plain data. Given the built
        ``task``, the centre and posture it worked out are written too (the same run either way)."""
        names = list(dict.fromkeys([*registry.builtin_names(), *controllers, *self.controller]))
        worked_out = {} if task is None else {"centre": task.centre, "posture": task.posture}
        return plain({
            "robot": {"file": self.robot.file or str(DEFAULT_ROBOT_FILE)},
            "sim": {k: v for k, v in to_table(self.sim).items() if v is not None},
            "task": {k: worked_out.get(k, v) for k, v in to_table(self.task).items()
                     if v is not None or k in worked_out},
            "plant": {"scenario": self.plant.scenario, "seed": self.plant.seed, "scale": self.plant.scale,
                      "engine": self.plant.engine, **self.plant.merged_parts(n)},
            # implementation written only when it is not the kernels: a configuration reads as before
            "controller": {**({} if self.law == "kernel" else {"implementation": self.law}),
                           **{name: {**registry.default_gains(registry.controller_class(name)),
                                     **self.controller_gains(name)} for name in names}},
            **{name: {**({} if self.kinds[name] == default_kind(name) else {"kind": self.kinds[name]}),
                      **_options_of(getattr(self, name))} for name in COMPONENT_TABLES},
            "safety": {k: v for k, v in to_table(self.safety).items() if v is not None},
            "faults": [{k: v for k, v in to_table(f).items() if v is not None} for f in self.faults],
            # written only when there are some: a configuration without them reads as before
            **({"monitors": [{"kind": kind, **_options_of(m)} for m, kind in self.monitors]} if self.monitors else {}),
        })

    def to_toml(self, n: int = 7, controllers=()) -> str:
        """TOML text of :meth:`merged`."""
        return dumps(self.merged(n, controllers))


@dataclass
class Setup:
    """Everything a run needs, built from a :class:`Config`: robot, plant, task, sim options, gains.

    Attributes
    ----------
    config : Config
    robot : exosmc.model.Robot
        Nominal model (what controllers see).
    plant : exosmc.plant.Plant
        True plant.
    task : exosmc.task.RectangleTask
    sim : SimOptions
    merged : dict
        The full configuration in force, defaults included, ready to save as TOML.
    """

    config: Config
    robot: object
    plant: object
    task: object
    sim: SimOptions
    merged: dict = field(default_factory=dict)

    @property
    def seed(self) -> int:
        """Seed of the plant's generator."""
        return self.config.plant.seed

    def components(self) -> dict:
        """The keywords of :func:`exosmc.simulate` for this setup's sensors, actuators, monitors,
        safety monitor and faults: none for ideal ones, a safety monitor with every condition off
        and no faults; the components come with a Generator of their own, seeded from the plant's
        seed (every run of the setup, whichever controller, sees the same noise and jitter)."""
        out = {}
        if not getattr(self.config.sensors, "ideal", False):  # an outside sensor is always handed over
            out["sensor"] = self.config.sensors
        if not getattr(self.config.actuators, "ideal", False):
            out["actuator"] = self.config.actuators
        if self.config.monitors:
            out["monitors"] = tuple(monitor for monitor, _ in self.config.monitors)
        if self.config.safety.active:
            out["safety"] = self.config.safety
        if self.config.faults:
            out["faults"] = self.config.faults
        if "sensor" in out or "actuator" in out:
            out["rng"] = np.random.default_rng([self.seed, SENSOR_STREAM])
        return out

    def plant_at(self, scale: float):
        """This setup's plant with every part ``scale`` times as large (the same seed)."""
        return build_plant(self.config.replace(scale=scale), self.robot)

    def controller(self, ref: str):
        """A fresh controller by name or ``file.py:Class`` with this config's gains.

        Raises
        ------
        ConfigError
            For a gain out of range or a controller that cannot be built.
        """
        cls = registry.controller_class(ref)
        try:
            controller = registry.make_controller(ref, self.robot, **self.config.controller_gains(cls.name))
        except GainError as error:
            raise ConfigError(f"controller.{error}") from None
        if self.config.law == "c":
            if not isinstance(controller, HasKernel):
                raise ConfigError(f"controller.implementation = 'c': {ref} has no compiled law kernel to export")
            try:
                return CLaw(controller)
            except RuntimeError as error:
                raise ConfigError(f"controller.implementation = 'c': {error}") from None
        return controller


def build(config: Config, controllers=(), progress=None, task=None, funnels=()) -> Setup:
    """Build a :class:`Setup`; every built-in controller and each of ``controllers`` (names or
    references) is built once, so that bad gains are refused before any run starts, and the
    funnel of each of ``funnels`` is checked against the initial error
    (:func:`check_initial_error`), before the task is solved: a refused option costs no work.
    ``progress(label, done, total)`` follows the task's inverse kinematics; ``task``: the task of
    this config's robot and ``[task]`` options, solved before by the caller (None: solved here).

    Raises
    ------
    ConfigError
        For any invalid value, naming its key and the allowed range.
    """
    try:
        robot = load_robot(config.robot.file)
    except RobotFileError as error:
        raise ConfigError(f"robot.file: {error}") from None
    try:
        config.sim.check_joints(robot.n)
        check_faults(config.faults, robot.n)
    except OptionError as error:
        raise ConfigError(str(error)) from None
    plant = build_plant(config, robot)
    setup = Setup(config=config, robot=robot, plant=plant, task=task, sim=config.sim)
    for name in dict.fromkeys([*registry.builtin_names(), *controllers]):
        setup.controller(name)
    for ref in funnels:
        check_initial_error(setup, ref)
    try:
        follow = None if progress is None else (lambda done, total: progress("inverse kinematics", done, total))
        if task is None:
            task = RectangleTask(robot, progress=follow,
                                 **{k: v for k, v in to_table(config.task).items() if v is not None})
    except ValueError as error:
        raise ConfigError(str(error)) from None
    try:  # the faults against the run's length, and the drives' timing against the sample period
        check_faults(config.faults, robot.n, duration=task.duration if config.sim.duration is None
                     else config.sim.duration)
        check_timing = getattr(config.actuators, "check_timing", None)
        if callable(check_timing):
            check_timing(config.sim.dt)
    except OptionError as error:
        raise ConfigError(str(error)) from None
    setup.task = task
    setup.merged = config.merged(robot.n, [registry.controller_class(c).name for c in controllers], task=task)
    return setup


def check_initial_error(setup, ref: str, initial_error=None):
    """A fresh controller ``ref`` of the setup, after checking that the initial error (default: the
    setup's) lies inside its funnel, if it has one.

    Raises
    ------
    ConfigError
        Naming ``sim.initial_error`` and the allowed bound.
    """
    controller = setup.controller(ref)
    e0 = setup.sim.initial_error if initial_error is None else initial_error
    outside = funnel_violation(controller, np.broadcast_to(np.asarray(e0, dtype=float), (setup.robot.n,)))
    if outside is not None:
        raise ConfigError(f"sim.initial_error = {e0!r} is outside the {controller.name} funnel: {outside}")
    return controller


def build_plant(config: Config, robot):
    """The true plant (:class:`exosmc.plant.Plant`) of ``config`` for the nominal ``robot``
    (ConfigError naming the key)."""
    merged = config.plant.merged_parts(robot.n)
    outside = _outside_parts(merged)
    parts = {name: (False if not fields.pop("enabled") else fields) for name, fields in merged.items()
             if name not in outside}
    try:
        plant = make_plant(robot, config.plant.scenario, rng=config.plant.seed, scale=config.plant.scale,
                           engine=config.plant.engine, **parts)
        if not outside:
            return plant
        extra = {}
        for name, table in outside.items():
            fields = {k: v for k, v in table.items() if k != "kind"}
            cls = outside_part_class(name, table["kind"])
            extra[name] = cls(**fields) if fields or dataclasses.is_dataclass(cls) else cls()
        plant = Plant.from_parts(robot, {**plant.parts, **extra}, scenario=plant.scenario)
        return on_engine(plant, config.plant.engine)
    except ImportError as error:
        raise ConfigError(f"plant.engine = {config.plant.engine!r}: {error}") from None
    except (TypeError, ValueError) as error:
        raise ConfigError(f"plant.{error}" if not str(error).startswith("plant.") else str(error)) from None


def _options_of(obj) -> dict:
    """A component's options as plain data ({} for one without declared options)."""
    return to_table(obj) if dataclasses.is_dataclass(obj) else {}


def read_config(path) -> Config:
    """:meth:`Config.from_toml` (kept for the command line and scripts)."""
    return Config.from_toml(path)
