"""Fall campaigns: many falls per method, on a local process pool or a Ray cluster.

``spec`` (campaign files -> resolved runs), ``parameters`` (what a campaign axis changes in
a scenario), ``runner`` (the pure unit of work), ``engines`` (local and Ray), ``store``
(run folders and results.parquet), ``report`` (tables and plots from the Parquet file).
See docs/campaigns.md.
"""
