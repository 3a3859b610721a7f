"""Named scenarios and :func:`make_plant`, which builds the true plant from the nominal robot.

``"nominal"``: the plant equals the nominal model: no uncertainty, no wearer, no friction, no tau_p.

``"paper"``: our documented reading of the paper's "internal uncertainty and external perturbation"
(the paper gives no numbers), sized to be plausible for the real device in passive rehabilitation:

- parameter error: every link 15 % heavier and 15 % more inertia than the CAD-like nominal model,
  centres of mass 5 mm off on each axis (cables, fasteners, motor drivers that the nominal model
  leaves out);
- the wearer's relaxed arm, never in the nominal model: 75 kg, 1.75 m adult, de Leva (1996)
  segments (upper arm 2.0 kg, forearm 1.2 kg, hand 0.46 kg);
- joint friction of harmonic-drive actuators: viscous 0.5 .. 0.05 N m s/rad and Coulomb
  0.8 .. 0.08 N m from shoulder to wrist;
- tau_p: a slow 0.5 Hz effort of the wearer (1 .. 0.1 N m), a 5 Hz tremor (0.3 .. 0.03 N m), a
  step at t = 4 s (a push or a spasm: 1 N m at the shoulder) and 20 Hz band-limited noise
  (0.2 .. 0.02 N m RMS) drawn from the seeded generator.

Shoulder to wrist, every part tapers by joint as 1, 1, 0.6, 0.6, 0.25, 0.1, 0.1.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from exosmc.checks import check_range
from exosmc.model.robot import Robot
from exosmc.plant.friction import JointFriction
from exosmc.plant.perturbation import ExternalPerturbation
from exosmc.plant.plant import Plant
from exosmc.plant.uncertainty import ParameterUncertainty
from exosmc.plant.wearer import WearerArm

SCENARIOS = ("nominal", "paper")
DEFAULT_SEED = 2023


def _paper_parts(n: int) -> dict:
    joint_taper = np.array([1.0, 1.0, 0.6, 0.6, 0.25, 0.1, 0.1])[:n]

    def sized(peak):
        return np.round(peak * joint_taper, 6).tolist()

    return {
        "uncertainty": {"mass_scale": 1.15, "inertia_scale": 1.15, "com_shift": [0.005, 0.005, 0.005]},
        "wearer": {"body_mass": 75.0, "height": 1.75},
        "friction": {
            "viscous": sized(0.5),
            "coulomb": sized(0.8),
            "smoothing_velocity": 0.01,
        },
        "perturbation": {
            "sine_amplitude": [sized(1.0), sized(0.3)],
            "sine_frequency": [0.5, 5.0],
            "sine_phase": [np.round(np.arange(n) * np.pi / 4, 6).tolist(), np.round(np.arange(n) * np.pi / 3, 6).tolist()],
            "step_time": [4.0],
            "step_amplitude": [[1.0, -1.0, 0.5, 0.5, 0.0, 0.0, 0.0][:n]],
            "noise_rms": sized(0.2),
            "noise_cutoff": 20.0,
        },
    }


def scenario_defaults(scenario: str, n: int = 7) -> dict:
    """The parts of a named scenario as plain dictionaries (None: part switched off)."""
    if scenario == "nominal":
        return {"uncertainty": None, "wearer": None, "friction": None, "perturbation": None}
    if scenario == "paper":
        return _paper_parts(n)
    raise ValueError(f"scenario {scenario!r} is unknown; allowed: {', '.join(SCENARIOS)}")


_PART_TYPES = {
    "uncertainty": ParameterUncertainty,
    "wearer": WearerArm,
    "friction": JointFriction,
    "perturbation": ExternalPerturbation,
}


def _build_part(name: str, default, option, rng, n: int):
    """Resolve one part: False switches it off, a dict overrides the default's fields, an instance
    is used as given, None keeps the scenario's default."""
    kind = _PART_TYPES[name]
    if option is False:
        return None
    if isinstance(option, kind):
        return option
    if option is None or option is True:
        fields = default if default is not None else ({} if option is True else None)
        if fields is None:
            return None
    elif isinstance(option, dict):
        fields = {**(default or {}), **option}
    else:
        raise TypeError(f"{name}: expected a dict, a {kind.__name__}, None or False, got {type(option).__name__}")
    allowed = {f.name for f in dataclasses.fields(kind)} - {"n", "rng"}
    unknown = sorted(set(fields) - allowed)
    if unknown:
        raise ValueError(f"{name}.{unknown[0]}: unknown option (allowed: {', '.join(sorted(allowed))})")
    if kind is ExternalPerturbation:
        return kind(n=n, rng=rng, **fields)
    built = kind(**fields)
    for key in ("mass_scale", "inertia_scale", "viscous", "coulomb"):
        value = getattr(built, key, None)
        if value is not None and np.ndim(value) and np.shape(value) != (n,):
            raise ValueError(f"{name}.{key}: expected a number or {n} numbers, got {np.shape(value)[0]}")
    return built


def make_plant(
    robot: Robot,
    scenario: str = "paper",
    *,
    rng: np.random.Generator | int | None = None,
    uncertainty=None,
    wearer=None,
    friction=None,
    perturbation=None,
    scale: float = 1.0,
) -> Plant:
    """The true plant for a nominal robot under a named scenario.

    Parameters
    ----------
    robot : Robot
        The nominal model (unchanged; the plant gets its own, perturbed copy).
    scenario : {"paper", "nominal"}
        Starting point for every part; see the module docstring.
    rng : numpy.random.Generator or int or None
        Draws the perturbation noise; an int is a seed; None uses seed ``DEFAULT_SEED``.
    uncertainty, wearer, friction, perturbation : dict, part instance, None or False
        Override one part: a dict changes the scenario's fields (e.g. ``wearer={"body_mass": 90}``),
        an instance replaces it, False switches it off, None keeps the scenario's.
    scale : float
        Multiplies the size of every part (parameter error, wearer load, friction, tau_p), in
        [0, 3]; 0 gives the nominal model.

    Returns
    -------
    Plant
    """
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(DEFAULT_SEED if rng is None else rng)
    check_range("scale", scale, 0.0, 3.0)
    defaults = scenario_defaults(scenario, robot.n)
    options = {"uncertainty": uncertainty, "wearer": wearer, "friction": friction, "perturbation": perturbation}
    parts = {name: _build_part(name, defaults[name], options[name], rng, robot.n) for name in _PART_TYPES}
    if scale != 1.0:
        parts = {name: _scaled(part, scale) for name, part in parts.items()}
    params = robot.params
    if parts["uncertainty"] is not None:
        params = parts["uncertainty"].apply(params)
    if parts["wearer"] is not None:
        params = parts["wearer"].attach(params)
    return Plant(
        robot=robot.with_parameters(params),
        friction=parts["friction"],
        perturbation=parts["perturbation"],
        scenario=scenario,
        parts=parts,
    )


def _scaled(part, factor: float):
    if part is None:
        return None
    if isinstance(part, WearerArm):
        return dataclasses.replace(part, scale=part.scale * factor)
    return part.scaled(factor)
