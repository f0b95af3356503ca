"""Campaigns: many independent SITL runs from one file, in parallel, into a table, a summary and figures.

`spec` reads and expands a campaign file into runs (pure, fast), `results` turns run summaries into the
paper's table and the campaign summary, `runner` executes runs on local processes (`pool`) or a Dask
cluster. Fault sets (`expect:`): `expect` checks each run's ending, `logcheck` its flight log, `report`
writes the fault table. Matplotlib lives in `uamflight_sim.campaign.plots` only.
"""
