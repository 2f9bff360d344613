"""Search spaces of tunable controller parameters, declared next to each parameter class.

A controller's parameter class (:mod:`ghvppc.control.params`) lists the
parameters a tuner may change as :class:`SearchDim` rows: the dotted field path,
the bounds in SI units and whether to search on a log scale.  A dimension of a
per-channel triple sets the three channels to one value (``tied=True``): the
lateral channels see the same normalised dynamics through ``g_s`` / ``g_f`` (see
``docs/controllers.md``), and a one-channel step test could not identify
separate lateral gains anyway.

Nothing here imports a tuning library; :mod:`ghvppc.tuning` turns the rows into
Optuna distributions.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["SearchDim", "overrides_from"]


@dataclass(frozen=True)
class SearchDim:
    """One tunable parameter.

    Attributes
    ----------
    path : str
        Dotted field path in the parameter class (``"outer.k2"``, ``"kp_rate"``).
    low, high : float
        Bounds (the parameter's SI unit), ``0 < low < high`` for a log scale.
    log : bool
        Search ``log(value)`` uniformly.
    tied : bool
        The field is a per-channel triple and all three channels get the value.
    unit : str
        Unit of the value, for tables.
    """

    path: str
    low: float
    high: float
    log: bool = True
    tied: bool = True
    unit: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"{self.path}: bounds must be finite with low < high")
        if self.log and self.low <= 0.0:
            raise ValueError(f"{self.path}: a log-scale dimension needs low > 0")

    @property
    def name(self) -> str:
        """Parameter name as a tuner sees it (the dotted path)."""
        return self.path


def overrides_from(space: Sequence[SearchDim], values: Mapping[str, float]) -> dict[str, Any]:
    """Nested parameter overrides (``{"outer": {"k2": (v, v, v)}}``) of a point of ``space``.

    Parameters
    ----------
    space : sequence of SearchDim
        The search space.
    values : mapping
        ``{dim.name: value}`` for every dimension.

    Returns
    -------
    dict
        Overrides in the form the parameter classes (and a scenario's
        ``controller_params``) take; triples as lists (TOML/JSON friendly).
    """
    out: dict[str, Any] = {}
    for dim in space:
        v = float(values[dim.name])
        node = out
        parts = dim.path.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = [v, v, v] if dim.tied else v
    return out
