"""Campaigns: many realizations of a scenario per law, flown on Dask (``sim-vehicle campaign``).

``run_campaign(CampaignSpec(...), client)`` returns one row per run (the metrics ``reproduce --json`` writes);
``build_report`` turns rows into the report (bootstrap CIs, paired differences).
"""

from sim_vehicle.campaign.report import build_report, write_parquet
from sim_vehicle.campaign.runner import CampaignResult, run_campaign, run_chunk
from sim_vehicle.campaign.spec import CampaignError, CampaignSpec, Run

__all__ = ["CampaignError", "CampaignResult", "CampaignSpec", "Run", "build_report", "run_campaign", "run_chunk",
           "write_parquet"]
