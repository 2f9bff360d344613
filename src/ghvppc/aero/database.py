"""Load the winged-cone aerodynamic database shipped inside the package.

The JSON file ``ghvppc/data/winged_cone_aero.json`` is the only copy of the
coefficients.  This module turns its 28 polynomial pieces into flat arrays that
the compiled kernels in :mod:`ghvppc.aero.kernels` evaluate.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ghvppc.aero.layout import PIECES, TOTALS

#: Piece names in the fixed order used by every kernel (index = position).
#: the database's polynomials, in the order of the kernels' piece array
PIECE_NAMES: tuple[str, ...] = PIECES.names
PIECE_INDEX: dict[str, int] = {n: i for i, n in enumerate(PIECE_NAMES)}
N_PIECES = len(PIECE_NAMES)

#: Which deflection a piece depends on: -1 none, 0 delta_e, 1 delta_a, 2 delta_r.
_DELTA_VARS = {"delta_e": 0, "delta_a": 1, "delta_r": 2}
#: Highest power of any variable in the database (Cm_dr has delta_r^7).
MAX_POWER = 7

TOTAL_NAMES: tuple[str, ...] = TOTALS.names


@dataclass(frozen=True)
class AeroTable:
    """Flat, kernel-ready form of the polynomial database.

    Attributes
    ----------
    coef : ndarray, shape (n_terms,)
        Term coefficients, exactly as printed in the database.
    p_mach, p_alpha, p_delta : ndarray of int64, shape (n_terms,)
        Power of Mach, of alpha (degrees or the model's alpha scale) and of the
        piece's own deflection (degrees) in each term.
    offsets : ndarray of int64, shape (N_PIECES + 1,)
        Terms of piece ``i`` are ``offsets[i]:offsets[i+1]``.
    delta_sel : ndarray of int64, shape (N_PIECES,)
        Deflection used by each piece (-1 none, 0 delta_e, 1 delta_a, 2 delta_r).
    raw : dict
        The parsed JSON (for check values, vehicle data and provenance).
    """

    coef: NDArray[np.float64]
    p_mach: NDArray[np.int64]
    p_alpha: NDArray[np.int64]
    p_delta: NDArray[np.int64]
    offsets: NDArray[np.int64]
    delta_sel: NDArray[np.int64]
    raw: dict[str, Any]

    @property
    def n_terms(self) -> int:
        """Total number of polynomial terms."""
        return int(self.coef.shape[0])


def _parse(raw: dict[str, Any]) -> AeroTable:
    pieces = raw["coefficients"]
    missing = [n for n in PIECE_NAMES if n not in pieces]
    extra = [n for n in pieces if n not in PIECE_INDEX]
    if missing or extra:
        raise ValueError(f"aero database pieces mismatch: missing {missing}, unexpected {extra}")
    coef: list[float] = []
    pm: list[int] = []
    pa: list[int] = []
    pd: list[int] = []
    offsets = [0]
    dsel: list[int] = []
    for name in PIECE_NAMES:
        piece = pieces[name]
        deltas = [v for v in piece["variables"] if v in _DELTA_VARS]
        if len(deltas) > 1:
            raise ValueError(f"piece {name} depends on more than one deflection")
        dsel.append(_DELTA_VARS[deltas[0]] if deltas else -1)
        for term in piece["terms"]:
            powers = dict(term["powers"])
            unknown = set(powers) - {"Ma", "alpha", *deltas}
            if unknown:
                raise ValueError(f"piece {name}: unexpected variables {sorted(unknown)}")
            coef.append(float(term["c"]))
            pm.append(int(powers.get("Ma", 0)))
            pa.append(int(powers.get("alpha", 0)))
            pd.append(int(powers.get(deltas[0], 0)) if deltas else 0)
        offsets.append(len(coef))
    for arr in (pm, pa, pd):
        if max(arr) > MAX_POWER or min(arr) < 0:
            raise ValueError("aero database power outside 0..7")
    return AeroTable(
        coef=np.asarray(coef, dtype=np.float64),
        p_mach=np.asarray(pm, dtype=np.int64),
        p_alpha=np.asarray(pa, dtype=np.int64),
        p_delta=np.asarray(pd, dtype=np.int64),
        offsets=np.asarray(offsets, dtype=np.int64),
        delta_sel=np.asarray(dsel, dtype=np.int64),
        raw=raw,
    )


@lru_cache(maxsize=1)
def load_table() -> AeroTable:
    """Return the packaged database as an :class:`AeroTable` (parsed once)."""
    text = resources.files("ghvppc").joinpath("data/winged_cone_aero.json").read_text("utf-8")
    return _parse(json.loads(text))
