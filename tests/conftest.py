"""Shared fixtures: the robot, a seeded generator, helpers, and closed-loop runs made once per session."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import numpy as np
import pytest

import exosmc

# Make the helper module tests/mdh_oracle.py importable as ``mdh_oracle`` whatever the rootdir.
sys.path.insert(0, str(Path(__file__).resolve().parent))

SEED = 20230611


@pytest.fixture(scope="session")
def robot():
    """The default robot (ETS-MARSE, estimated parameters)."""
    return exosmc.load_robot()


@pytest.fixture(scope="module", autouse=True)
def _registry_as_it_was():
    """Each test module leaves the controller registry (the process's) as it found it: a controller
    a module loads from a file must not join another module's ``--controllers all``."""
    from exosmc.control import registry

    loaded, by_reference = dict(registry._loaded_refs), dict(registry._by_reference)
    yield
    registry._loaded_refs.clear()
    registry._loaded_refs.update(loaded)
    registry._by_reference.clear()
    registry._by_reference.update(by_reference)


@pytest.fixture
def rng():
    """A seeded generator, fresh for each test so tests do not depend on their order."""
    return np.random.default_rng(SEED)


def random_q(robot, rng, margin: float = 0.0) -> np.ndarray:
    """A joint vector drawn uniformly within the joint limits (shrunk by ``margin`` rad each side)."""
    lower, upper = robot.joint_limits
    return rng.uniform(lower + margin, upper - margin)


def random_dq(robot, rng, scale: float = 2.0) -> np.ndarray:
    """A joint velocity vector, uniform in [-scale, scale] rad/s."""
    return rng.uniform(-scale, scale, robot.n)


def random_states(robot, rng, count: int, scale: float = 2.0):
    """``count`` (q, dq) pairs."""
    return [(random_q(robot, rng), random_dq(robot, rng, scale)) for _ in range(count)]


def rk4(f, x0: np.ndarray, dt: float, steps: int) -> np.ndarray:
    """Classic fixed-step fourth-order Runge-Kutta for x' = f(x); returns the final state."""
    x = np.array(x0, dtype=float)
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def state_derivative(robot, tau=None):
    """x = [q, dq] -> [dq, ddq] with ddq = robot.forward_dynamics(q, dq, tau) (tau = 0 by default)."""
    n = robot.n
    torque = np.zeros(n) if tau is None else np.asarray(tau, dtype=float)

    def f(x):
        q, dq = x[:n], x[n:]
        return np.concatenate([dq, robot.forward_dynamics(q, dq, torque)])

    return f


# -- closed-loop fixtures (shared by test_task, test_closed_loop, test_stability) -------------------
# Each full 8 s run at dt = 1e-3 takes about 1 s: run each one once per session.

#: Initial error of the nominal PPF-FTSMC run, rad, on every joint (inside delta phi_0 = 0.1).
NOMINAL_INITIAL_ERROR = 0.05


@pytest.fixture(scope="session")
def task(robot):
    """The default rectangle task (8 s), built once."""
    return exosmc.RectangleTask(robot)


@pytest.fixture(scope="session")
def paper_plant(robot):
    """The "paper" scenario plant with the default seed."""
    return exosmc.make_plant(robot, "paper")


@pytest.fixture(scope="session")
def nominal_ppf_run(robot, task):
    """PPF-FTSMC (paper gains) on the nominal plant, 0.05 rad initial error on every joint."""
    plant = exosmc.make_plant(robot, "nominal")
    return exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, initial_error=NOMINAL_INITIAL_ERROR)


@pytest.fixture(scope="session")
def paper_ppf_run(robot, task, paper_plant):
    """PPF-FTSMC (paper gains) on the "paper" plant, starting on the reference."""
    return exosmc.simulate(paper_plant, exosmc.PPFTSMC(robot), task)


@pytest.fixture(scope="session")
def paper_smc_run(robot, task, paper_plant):
    """Conventional SMC (paper gains) on the "paper" plant, starting on the reference."""
    return exosmc.simulate(paper_plant, exosmc.ConventionalSMC(robot), task)


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    """``exosmc`` in this process: (exit status, standard output, standard error)."""
    from exosmc.cli import main

    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code, err, *fragments) -> None:
    """Assert a user error: exit status 2 and one line on standard error, naming each fragment."""
    assert code == 2, err
    assert "Traceback" not in err and err.count("\n") == 1 and err.startswith("exosmc: error: "), err
    for fragment in fragments:
        assert fragment in err, (fragment, err)


@contextlib.contextmanager
def each_task_solved_once(cache: dict | None = None):
    """Within the block, exosmc.experiments.config builds each distinct RectangleTask only once.

    ``build()`` spends ~0.5 s in the task's inverse kinematics. The task is deterministic and
    read-only once built; the key is the robot (as URDF) and the task's options, so a config that
    changes the task or the robot is still solved afresh. Yields the cache.
    """
    from exosmc.experiments import config as config_module

    real, cache = config_module.RectangleTask, ({} if cache is None else cache)

    def cached(robot, progress=None, **options):  # the progress callback does not change the task
        key = (robot.to_urdf(), repr(sorted(options.items())))
        if key not in cache:
            cache[key] = real(robot, progress=progress, **options)
        return cache[key]

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(config_module, "RectangleTask", cached)
        yield cache
