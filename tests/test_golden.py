"""Every built-in controller on ``nominal``, ``paper`` and ``device`` equals the golden runs of
``tests/golden.py`` (written by the closed loop before its one-loop-body redesign), along the
pinned joint reference: the joint trajectory to 1e-10 rad (a library update may move the last
bits, nothing more), the status and stop time exactly, every metric to a relative 1e-8. The task's
own fit on this machine equals the pinned reference to its rounding (why it is pinned: golden.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import each_task_solved_once
from golden import ARRAYS, METRICS, REFERENCE, golden_runs, pinned, summarise, task_splines

#: Every law on three scenarios, whole runs: the slow tier.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def runs():
    with each_task_solved_once():
        return golden_runs()


@pytest.fixture(scope="module")
def golden():
    with np.load(ARRAYS) as arrays:
        return dict(arrays), json.loads(METRICS.read_text())


def test_the_task_fits_the_pinned_reference_to_its_rounding():
    from exosmc.experiments.config import Config, build

    task = build(Config().replace(seed=2023)).task
    with np.load(REFERENCE) as stored:
        reference = dict(stored)
    fitted = task_splines(task)
    assert sorted(fitted) == sorted(reference)
    for key, value in reference.items():
        if key.startswith("knots/"):  # node times from linspace: the same bits on any CPU
            np.testing.assert_array_equal(fitted[key], value, err_msg=key)
        else:  # seen: 7e-15 rad between AVX2 and AVX-512 kernels
            np.testing.assert_allclose(fitted[key], value, rtol=0, atol=1e-12, err_msg=key)
    t = np.linspace(0.0, task.duration, 8001)
    # per quantity, a thousand times what the two kernels' fits were seen to differ by
    for order, (here, there, atol) in enumerate(zip(task.reference(t), pinned(task, reference).reference(t),
                                                    (3e-12, 1e-9, 4e-7))):
        np.testing.assert_allclose(here, there, rtol=0, atol=atol, err_msg=f"derivative {order}")


def test_every_golden_run_is_there(runs, golden):
    _, facts = golden
    assert sorted(facts) == sorted(f"{scenario}/{name}" for scenario, name in runs)
    assert len(facts) == 24


@pytest.mark.parametrize("scenario", ["nominal", "paper", "device"])
def test_the_runs_equal_the_golden_file(runs, golden, scenario):
    arrays, facts = golden
    for (where, name), result in runs.items():
        if where != scenario:
            continue
        key = f"{scenario}/{name}"
        sampled, now = summarise(result)
        want = facts[key]
        assert (now["status"], now["stop_time"], now["samples"]) == (want["status"], want["stop_time"],
                                                                     want["samples"]), key
        np.testing.assert_allclose(sampled["q"], arrays[f"{key}/q"], rtol=0, atol=1e-10, err_msg=key)
        assert now["metrics"].keys() == want["metrics"].keys(), key
        for metric, value in want["metrics"].items():
            got = now["metrics"][metric]
            if isinstance(value, float) and isinstance(got, float) and math.isfinite(value):
                assert got == pytest.approx(value, rel=1e-8, abs=1e-300), (key, metric)
            else:
                assert got == value, (key, metric)
