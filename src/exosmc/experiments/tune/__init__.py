"""Robust design: ``exosmc tune`` searches each law's gains for the ones that hold over a population
of patients (a campaign's runs), on Optuna.

- :mod:`~exosmc.experiments.tune.space`: what is searched (declared ranges, joint groups, ``[tune.space]``);
- :mod:`~exosmc.experiments.tune.objectives`: what a trial is judged by;
- :mod:`~exosmc.experiments.tune.definition`: a search's definition and its seeds;
- :mod:`~exosmc.experiments.tune.storage`: the directory's names and Optuna's storage;
- :mod:`~exosmc.experiments.tune.run`: the studies, their trials, resumption;
- :mod:`~exosmc.experiments.tune.results`: trials.csv, pareto.csv, validation.csv, best.toml, summary.json;
- :mod:`~exosmc.experiments.tune.report`: the figures and report.html.
"""

from exosmc.experiments.tune.definition import Tune, validation_seed
from exosmc.experiments.tune.run import run_tune
from exosmc.experiments.tune.storage import TuneError
from exosmc.experiments.tune.space import Space

__all__ = ["Space", "Tune", "TuneError", "run_tune", "validation_seed"]
