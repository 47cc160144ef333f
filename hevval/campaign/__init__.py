"""Test campaigns: many runs validated (or many variants simulated) as independent tasks.

A campaign is a set of tasks, each a pure function of (run path, settings) -> result rows
(:func:`hevval.campaign.job.validate_job`, :func:`hevval.campaign.sweep.simulate_job`).
The same tasks run on a local pool of worker processes or on a Dask distributed cluster
(:mod:`hevval.campaign.runner`), and their rows go into one Parquet dataset
(:mod:`hevval.campaign.results`), one partition per campaign, read back with
``pandas.read_parquet``.  Reporters (:mod:`hevval.campaign.report`) read only that table.
"""
