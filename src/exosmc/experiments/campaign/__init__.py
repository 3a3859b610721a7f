"""``exosmc campaign``: Monte Carlo robustness campaigns over sampled plants, stored in SQLite,
resumable, on local processes or a Dask cluster.

- :mod:`.distributions`: ``[campaign.distributions]``, what each run draws;
- :mod:`.definition`: the campaign and what run ``r`` of it is (its seed, draws, configuration);
- :mod:`.worker`: a worker's share, run through :func:`exosmc.simulate_batch`, and its rows;
- :mod:`.store`: the rows in ``campaign.sqlite``;
- :mod:`.executors`: local processes or Dask behind one ``concurrent.futures.Executor``;
- :mod:`.run`: the driver (resume, progress, interrupts);
- :mod:`.export`: runs.csv, runs.parquet, figures, report.html.
"""

from exosmc.experiments.campaign.definition import Campaign, run_seed
from exosmc.experiments.campaign.distributions import DEFAULT_DISTRIBUTIONS, Distribution, DistributionError
from exosmc.experiments.campaign.executors import MissingExtra, open_executor
from exosmc.experiments.campaign.export import export_campaign
from exosmc.experiments.campaign.run import CampaignError, export_stored, repeat_run, run_campaign, stored_campaign, stored_rows
from exosmc.experiments.campaign.store import DATABASE, CampaignStore, StoreError
from exosmc.experiments.campaign.worker import ROW_COLUMNS

__all__ = ["Campaign", "CampaignError", "CampaignStore", "DATABASE", "DEFAULT_DISTRIBUTIONS", "Distribution",
           "DistributionError", "MissingExtra", "ROW_COLUMNS", "StoreError", "export_campaign", "export_stored", "open_executor",
           "repeat_run", "run_campaign", "run_seed", "stored_campaign", "stored_rows"]
