"""Robustness campaigns: thousands of runs over the model, the sensors and the start.

A campaign is a scenario plus a ``[campaign]`` table that maps scenario keys, by their dotted
path, to distributions. Draw k is a pure function of (seed, k) and is built through the same
validated reader as a scenario file; each draw runs every controller and keeps its metrics
only, through a local process pool or any ``concurrent.futures.Executor`` (a Dask cluster's
``Client.get_executor()`` from the command line).

Modules: ``distributions`` (the distributions and their draws), ``spec`` (the campaign, its
checks, its draws), ``runs`` (running the draws), ``summary`` (the table, the quantiles, the
worst runs), ``figures``, ``worst`` (the worst runs as replayable scenario files), ``command``
(the ``ftsmc-pin campaign`` command, its journal and outputs).
"""

from __future__ import annotations

from .distributions import Distribution, parse_distribution
from .runs import CampaignInterrupted, CampaignRecord, DrawTask, run_campaign, run_draw
from .spec import (
    Campaign,
    campaign_from_data,
    check_campaign,
    draw_assignments,
    draw_values,
    read_campaign,
    scenario_of_draw,
)
from .summary import summarize

__all__ = [
    "Campaign",
    "CampaignInterrupted",
    "CampaignRecord",
    "Distribution",
    "DrawTask",
    "campaign_from_data",
    "check_campaign",
    "draw_assignments",
    "draw_values",
    "parse_distribution",
    "read_campaign",
    "run_campaign",
    "run_draw",
    "scenario_of_draw",
    "summarize",
]
