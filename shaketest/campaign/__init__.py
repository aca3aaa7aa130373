"""Batch campaigns: a TOML plan of many runs, run locally or on a Dask cluster, resumable.

``plan`` parses and validates the file (``keys`` defines the run keys, ``inputs`` resolves
records and plants), ``run`` executes one run, ``runner`` schedules them and keeps the
manifest, ``summary`` tabulates finished runs, ``estimate`` predicts wall time, ``bench``
measures the speed-up; ``threads`` and ``preload`` prepare pool workers.
"""

from .plan import load_campaign
from .runner import CampaignError, read_manifest, run_campaign

__all__ = ["CampaignError", "load_campaign", "read_manifest", "run_campaign"]
