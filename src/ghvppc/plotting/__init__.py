"""Figures equivalent to the paper's Figs 6-17 (PNG at 150 dpi and PDF).

matplotlib is imported inside the plotting functions only; importing this package
does not load it.  Every function accepts :class:`xarray.Dataset` objects as written
by :meth:`ghvppc.results.result.SimulationResult.to_xarray` (or the results
themselves), writes its files atomically and returns the list of written paths.

Public API
----------
plot_step_family
    Figs 6-9 (pitch step test: responses, errors with bounds, elevons, virtual error).
plot_shock_study
    Figs 10-11 (conventional PPC and NPPC errors under torque shocks).
plot_reentry
    Figs 12-17 (reentry commands and trajectory, errors, virtual errors, deflections).
save_figure
    Atomic multi-format save of a matplotlib figure.
"""

from __future__ import annotations

from ghvppc.plotting.figures import plot_shock_study, plot_step_family
from ghvppc.plotting.reentry import plot_reentry
from ghvppc.plotting.style import controller_style, save_figure

__all__ = [
    "controller_style",
    "plot_reentry",
    "plot_shock_study",
    "plot_step_family",
    "save_figure",
]
