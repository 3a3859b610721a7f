"""Experiments built on the package: the paper's (``run_paper``), the sensitivity sweep (``run_sweep``)
every controller on one plant (``run_compare``) and robustness campaigns over sampled plants
(``Campaign``, ``run_campaign``)."""

from exosmc.experiments.campaign import Campaign, run_campaign
from exosmc.experiments.compare import run_compare
from exosmc.experiments.config import Config, ConfigError, Setup, build, read_config
from exosmc.experiments.paper import run_paper
from exosmc.experiments.paper_reference import PAPER_CONTROLLERS, PAPER_TABLE_II
from exosmc.experiments.sweep import run_sweep

__all__ = ["Campaign", "Config", "ConfigError", "PAPER_CONTROLLERS", "PAPER_TABLE_II", "Setup", "build", "read_config",
           "run_campaign", "run_compare", "run_paper", "run_sweep"]
