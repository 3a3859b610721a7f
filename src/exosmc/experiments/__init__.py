"""Experiments built on the package: the paper's (``run_paper``) and the sensitivity sweep."""

from exosmc.experiments.config import ConfigError, Setup, build, read_config
from exosmc.experiments.paper import PAPER_TABLE_II, run_paper
from exosmc.experiments.sweep import run_sweep

__all__ = ["ConfigError", "PAPER_TABLE_II", "Setup", "build", "read_config", "run_paper", "run_sweep"]
