"""Long-format table of metrics: one row per (scenario, controller, channel)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from ghvppc.metrics.core import CHANNELS, SURFACES, metric_unit

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["metrics_table", "with_units"]

_ROW_CHANNELS: tuple[str, ...] = CHANNELS + SURFACES


def _split(row: Mapping[str, Any] | Sequence[Any]) -> tuple[dict[str, Any], Mapping[str, Any]]:
    if isinstance(row, Mapping):
        ident = {k: v for k, v in row.items() if k != "metrics"}
        return ident, row["metrics"]
    scenario, controller, metrics = row
    return {"scenario": scenario, "controller": controller}, metrics


def metrics_table(rows: Iterable[Mapping[str, Any] | Sequence[Any]]) -> pd.DataFrame:
    """Flatten metric dicts into a table with one row per (scenario, controller, channel).

    Parameters
    ----------
    rows : iterable
        Each item is either a tuple ``(scenario, controller, metrics)`` or a mapping
        ``{"scenario": ..., "controller": ..., "metrics": {...}, **other_ids}``; extra
        keys (e.g. ``aero_variant``, ``shock_amplitude``, ``seed``) become identifier
        columns.  ``metrics`` is a dict from :func:`ghvppc.metrics.compute_metrics`.

    Returns
    -------
    pandas.DataFrame
        Identifier columns, then ``channel`` (``alpha``, ``beta``, ``mu``, ``delta_e``,
        ``delta_a``, ``delta_r``; a channel appears only if the metrics have keys for
        it), then one column per metric name (the part after ``"<channel>."``, e.g.
        ``iae``, ``effort``), then the run-level metrics (keys without a channel
        prefix, e.g. ``termination``, ``aero.time_mach_out``) repeated on every row.
        Undefined metrics (``None``) are NaN.
    """
    import pandas as pd

    records: list[dict[str, Any]] = []
    id_cols: list[str] = []
    metric_cols: list[str] = []
    run_cols: list[str] = []

    def _add(cols: list[str], name: str) -> None:
        if name not in cols:
            cols.append(name)

    for row in rows:
        ident, metrics = _split(row)
        for k in ident:
            _add(id_cols, k)
        per: dict[str, dict[str, Any]] = {}
        run_level: dict[str, Any] = {}
        for key, val in metrics.items():
            head, _, tail = key.partition(".")
            v = math.nan if val is None else val
            if tail and head in _ROW_CHANNELS:
                per.setdefault(head, {})[tail] = v
                _add(metric_cols, tail)
            else:
                run_level[key] = v
                _add(run_cols, key)
        for ch in _ROW_CHANNELS:
            if ch in per:
                records.append({**ident, "channel": ch, **per[ch], **run_level})
    columns = id_cols + ["channel"] + metric_cols + [c for c in run_cols if c not in metric_cols]
    return pd.DataFrame.from_records(records, columns=columns)


#: units of identifier columns that are numbers
_ID_UNITS = {"sweep_value": "N m"}


def with_units(table: pd.DataFrame) -> pd.DataFrame:
    """``table`` with every metric column renamed ``name [SI unit]`` (``iae [rad s]``).

    Columns without a unit (names, statuses) keep their name; see ``docs/metrics.md``.
    """
    names = {}
    for col in table.columns:
        unit = _ID_UNITS.get(str(col)) or metric_unit(str(col))
        if unit:
            names[col] = f"{col} [{unit}]"
    return table.rename(columns=names)
