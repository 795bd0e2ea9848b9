"""Many flights: seeded Monte Carlo campaigns (local processes or Dask) and fair controller comparisons.

=====================  ================================================================================
:mod:`.monte_carlo`    :func:`run_campaign`: random missions, one row each, resumable, summarised
:mod:`.threats`        the pop-ups and movers drawn for a campaign's missions
:mod:`.compare`        :func:`compare`: controllers on one mission, the same plan and disturbances
=====================  ================================================================================
"""

from radarfly.campaign.monte_carlo import (
    METRIC_KEYS,
    CampaignSpec,
    campaign_mission,
    consolidate,
    done_indices,
    flight_rng,
    random_scenario,
    run_batch,
    run_campaign,
    run_one,
    summarize,
    write_row,
)

__all__ = [
    "METRIC_KEYS",
    "CampaignSpec",
    "campaign_mission",
    "consolidate",
    "done_indices",
    "flight_rng",
    "random_scenario",
    "run_batch",
    "run_campaign",
    "run_one",
    "summarize",
    "write_row",
]
