"""Monte Carlo robustness campaigns and disturbance-tolerance searches.

* :mod:`~ghvppc.campaign.dispersions` -- dispersion sets (validated TOML data);
* :mod:`~ghvppc.campaign.draws` -- per-run ``SeedSequence`` draws;
* :mod:`~ghvppc.campaign.cases` -- what a run simulates (a dispersed scenario);
* :mod:`~ghvppc.campaign.worker` -- one batch of runs (rows, flags, series);
* :mod:`~ghvppc.campaign.executors`, :mod:`~ghvppc.campaign.threads`,
  :mod:`~ghvppc.campaign.prange` -- where batches run;
* :mod:`~ghvppc.campaign.storage` -- manifest, checkpoints, run table, series;
* :mod:`~ghvppc.campaign.runner` -- :func:`~ghvppc.campaign.runner.run_campaign`;
* :mod:`~ghvppc.campaign.summary` -- Wilson intervals, percentiles, plots;
* :mod:`~ghvppc.campaign.tolerance` -- largest survived disturbance (bisection);
* :mod:`~ghvppc.campaign.cli` -- ``ghvppc campaign`` and ``ghvppc tolerance``.

Importing this package is cheap; see ``docs/campaign.md``.
"""
