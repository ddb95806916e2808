"""Evaluation campaigns: Monte Carlo diagnosis benchmarks with DXC'09 metrics.

A campaign file (``hybond-campaign/1``, :mod:`diagnosis.campaign.spec`) says
what to draw per run (fault class, magnitude, onset, noise, plant mismatch,
input profile); every run is simulated, diagnosed by every diagnoser of the
campaign, scored (:mod:`diagnosis.campaign.metrics`) and appended to a store
(:mod:`diagnosis.campaign.store`); :func:`run_campaign` schedules the runs
on a process pool or a Dask cluster, :func:`open_results` reads a store back
as pandas DataFrames and :func:`write_report` draws the report.

Modules: ``spec`` (the file), ``draws`` (what one run is), ``execute`` (one
run: simulate, diagnose, score), ``metrics`` (definitions), ``store``
(SQLite), ``runner`` (scheduling, resume, progress), ``report`` (Markdown
and PNG). Names are imported on first use, so ``import diagnosis`` stays
light.
"""
from __future__ import annotations

import importlib

__all__ = ["Campaign", "CampaignError", "load_campaign", "loads_campaign", "campaign_schema",
           "run_campaign", "open_results", "CampaignResults", "write_report", "draw_run",
           "score_run", "summarize", "confusion", "detection_curve", "smallest_detectable", "roc"]

_WHERE = {
    "Campaign": "spec", "CampaignError": "spec", "load_campaign": "spec",
    "loads_campaign": "spec", "campaign_schema": "spec",
    "run_campaign": "runner", "open_results": "store", "CampaignResults": "store",
    "write_report": "report", "draw_run": "draws",
    "score_run": "metrics", "summarize": "metrics", "confusion": "metrics",
    "detection_curve": "metrics", "smallest_detectable": "metrics", "roc": "metrics",
}


def __getattr__(name: str):
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module 'diagnosis.campaign' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{where}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
