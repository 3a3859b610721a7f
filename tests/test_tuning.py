"""The defaults of the cited controllers are what the documented tuning rule chooses (and the rule
does what it says: the least MSE among the runs within the chattering limit)."""

import numpy as np
import pytest

from exosmc.control import controller_class, default_gains
from exosmc.experiments import tuning


@pytest.fixture(scope="module")
def setup():
    return tuning.tuning_setup()


@pytest.mark.slow
@pytest.mark.parametrize("name", list(tuning.GRIDS))
def test_the_defaults_are_the_rules_choice(setup, name):
    tuned = tuning.tune(name, setup)
    defaults = default_gains(controller_class(name))
    for gain, value in tuned.gains.items():
        assert np.all(np.asarray(defaults[gain]) == pytest.approx(value, rel=1e-6)), (gain, defaults[gain], value)


def test_the_rule_takes_the_least_mse_within_the_chattering_limit(setup):
    grid = {"Lambda": (20.0,), "K": (0.3, 300.0)}  # a huge switching gain chatters past the limit
    tuned = tuning.tune("exponential-smc", setup, grid=grid)
    small, huge = tuned.rows
    assert small["admissible"] and small["chattering"] <= tuned.limit
    assert not huge["admissible"] and (huge["status"] != "ok" or huge["chattering"] > tuned.limit)
    assert tuned.point == {"Lambda": 20.0, "K": 0.3}


def test_levants_super_twisting_gains():
    assert tuning.sta_gains(100.0) == {"k1": 15.0, "k2": pytest.approx(110.0)}
