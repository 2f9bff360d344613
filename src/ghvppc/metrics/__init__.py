"""Performance metrics computed from saved simulation series (see ``docs/metrics.md``).

Public API
----------
compute_metrics
    Flat, JSON-serialisable dict of metrics of one run.
metrics_table
    pandas table with one row per (scenario, controller, channel).
StepSpec
    Description of a step test (channel, time, amplitude in rad).
tracking_criterion
    The tolerance behind the ``tracked`` status, in words.
"""

from __future__ import annotations

from ghvppc.metrics.core import (
    AMPLITUDE_LIMIT_FRACTION,
    CHANNELS,
    DEFAULT_AMPLITUDE_LIMIT,
    DEFAULT_RATE_LIMIT,
    RATE_LIMIT_FRACTION,
    SS_FRACTION,
    SURFACES,
    TRACK_BAND,
    TRACK_MAX_OUTSIDE_FRACTION,
    StepSpec,
    as_dataset,
    compute_metrics,
    display_unit,
    metric_unit,
    tracking_criterion,
)
from ghvppc.metrics.step import (
    SETTLING_BAND,
    count_intervals,
    error_step_metrics,
    first_crossing,
    step_metrics,
    trapezoid,
    zoh_duration,
)
from ghvppc.metrics.table import metrics_table, with_units

__all__ = [
    "AMPLITUDE_LIMIT_FRACTION",
    "CHANNELS",
    "DEFAULT_AMPLITUDE_LIMIT",
    "DEFAULT_RATE_LIMIT",
    "RATE_LIMIT_FRACTION",
    "SETTLING_BAND",
    "SS_FRACTION",
    "SURFACES",
    "TRACK_BAND",
    "TRACK_MAX_OUTSIDE_FRACTION",
    "StepSpec",
    "as_dataset",
    "compute_metrics",
    "count_intervals",
    "display_unit",
    "error_step_metrics",
    "first_crossing",
    "metric_unit",
    "metrics_table",
    "step_metrics",
    "tracking_criterion",
    "trapezoid",
    "with_units",
    "zoh_duration",
]
