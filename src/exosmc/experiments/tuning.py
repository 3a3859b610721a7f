"""The rule that sets the default gains of the cited controllers (no source gives gains for
ETS-MARSE), as a search anyone can run again: ``python -m exosmc.experiments.tuning``.

The rule, the same for every law:

1. The tuning plant is the ``paper`` scenario at half its size (``scale = 0.5``) with another seed
   (``seed = 1``): a plant of the same kind as the one every report evaluates on (``paper``, seed
   2023, scale 1), but not that plant; the task is the paper's, at dt = 1 ms.
2. The torque-rate limit: a law's chattering index (total variation of the torques per second,
   summed over the joints, N m/s) may not exceed the PPF-FTSMC's with the paper's gains on the same
   tuning run.
3. Over a log-spaced grid of the law's two principal gains (:data:`GRIDS`; every other gain at
   the value its module states), the default is the point of least workspace MSE (mse_x + mse_y +
   mse_z) among the runs that stay within the limit and do not diverge. The rates (the surface
   slope Lambda, the linear reaching gain K1) end at 1/(10 Ts) = 100 1/s, the usual bound of a
   sampled-data design (a closed loop ten times slower than its sampling). On this plant the least
   MSE lies on that bound for every law: stiffer is better until the sampling limits it, and the
   rule does not push a default to the edge of the sampled-data stability margin.

The paper's own laws keep the paper's gains (PPF-FTSMC, conventional SMC, and the funnel-free
FTSMC, which is an ablation of the PPF-FTSMC and must share its gains); the computed-torque
baseline keeps its critically damped 20 rad/s. Nothing is retuned per scenario: every report runs
every controller on these defaults.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from exosmc.control import registry
from exosmc.model import load_robot
from exosmc.plant import make_plant
from exosmc.sim import simulate
from exosmc.task import RectangleTask

#: The tuning plant: scenario, scale, seed (rule 1).
TUNING_PLANT = {"scenario": "paper", "scale": 0.5, "seed": 1}
#: The law whose chattering is the limit (rule 2), with its paper gains.
REFERENCE_LAW = "ppf-ftsmc"
#: The grids of rule 3: law -> {gain: values}; two gains each, log-spaced, rates up to 1/(10 Ts).
GRIDS = {
    "exponential-smc": {"Lambda": (6.25, 12.5, 25.0, 50.0, 100.0), "K": (0.03, 0.1, 0.3, 1.0, 3.0, 10.0)},
    "slotine-li-smc": {"Lambda": (6.25, 12.5, 25.0, 50.0, 100.0), "K": (0.1, 0.3, 1.0, 3.0, 10.0, 30.0)},
    "nftsmc": {"K1": (1.0, 3.0, 10.0, 30.0, 100.0), "K2": (0.3, 1.0, 3.0, 10.0, 30.0, 100.0)},
    "sta-tde": {"Lambda": (6.25, 12.5, 25.0, 50.0, 100.0), "C": (1.0, 10.0, 100.0, 1e3, 1e4, 1e5)},
}


def sta_gains(C: float) -> dict:
    """Levant's super-twisting gains for a bound C (rad/s^3) on the estimation error's rate:
    k1 = 1.5 sqrt(C), k2 = 1.1 C."""
    return {"k1": 1.5 * float(np.sqrt(C)), "k2": 1.1 * C}


def _gains(name: str, point: dict) -> dict:
    if name == "sta-tde":
        point = dict(point)
        return {**{k: v for k, v in point.items() if k != "C"}, **sta_gains(point["C"])}
    return dict(point)


@dataclass(frozen=True)
class Tuned:
    """The outcome of the rule for one law.

    Attributes
    ----------
    controller : str
    gains : dict
        The chosen point, as the law's gains (for ``sta-tde``: Lambda, k1, k2 from C).
    point : dict
        The chosen grid point.
    limit : float
        The chattering limit, N m/s.
    rows : list of dict
        Every grid point: its values, mse (sum, m^2), chattering (N m/s), status, admissible.
    """

    controller: str
    gains: dict
    point: dict
    limit: float
    rows: list


def tuning_setup():
    """(nominal robot, tuning plant, task) of rule 1."""
    robot = load_robot()
    plant = make_plant(robot, TUNING_PLANT["scenario"], rng=TUNING_PLANT["seed"], scale=TUNING_PLANT["scale"])
    return robot, plant, RectangleTask(robot)


def _score(result) -> tuple[float, float, str]:
    if result.status != "ok":
        return np.inf, np.inf, result.status
    m = result.metrics()
    return m["mse_x"] + m["mse_y"] + m["mse_z"], m["chattering_total"], result.status


def tune(name: str, setup=None, grid: dict | None = None) -> Tuned:
    """Apply the rule to the law ``name`` (a key of :data:`GRIDS` unless ``grid`` is given)."""
    robot, plant, task = tuning_setup() if setup is None else setup
    reference = simulate(plant, registry.make_controller(REFERENCE_LAW, robot), task, on_divergence="return")
    _, limit, _ = _score(reference)
    grid = GRIDS[name] if grid is None else grid
    rows = []
    for values in itertools.product(*grid.values()):
        point = dict(zip(grid, values))
        result = simulate(plant, registry.make_controller(name, robot, **_gains(name, point)), task,
                          on_divergence="return")
        mse, chattering, status = _score(result)
        rows.append({**point, "mse": mse, "chattering": chattering, "status": status,
                     "admissible": status == "ok" and chattering <= limit})
    admissible = [row for row in rows if row["admissible"]]
    if not admissible:
        raise RuntimeError(f"{name}: no grid point stays within the chattering limit {limit:.4g} N m/s")
    best = min(admissible, key=lambda row: row["mse"])
    point = {k: best[k] for k in grid}
    return Tuned(controller=name, gains=_gains(name, point), point=point, limit=limit, rows=rows)


def main() -> int:
    """Print, for every law of :data:`GRIDS`, the grid and the chosen defaults."""
    setup = tuning_setup()
    for name in GRIDS:
        tuned = tune(name, setup)
        print(f"{name}: chattering limit {tuned.limit:.4g} N m/s")
        for row in tuned.rows:
            mark = "*" if all(row[k] == v for k, v in tuned.point.items()) else " "
            values = "  ".join(f"{k} {row[k]:<7g}" for k in tuned.point)
            print(f"  {mark} {values}  mse {row['mse']:.3e}  chattering {row['chattering']:.4g}  {row['status']}"
                  f"{'' if row['admissible'] else '  (over the limit)' if row['status'] == 'ok' else ''}")
        print(f"  defaults: {', '.join(f'{k} = {v:.6g}' for k, v in tuned.gains.items())}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
