"""Public, NumPy-facing access to the aero database (angles in radians)."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ghvppc._args import finite_array
from ghvppc.aero.database import PIECE_NAMES, TOTAL_NAMES, load_table
from ghvppc.aero.kernels import ALPHA_SCALE_DEG, ALPHA_SCALE_PAPER, pieces_array, totals_array

AeroVariant = Literal["faithful", "paper"]

#: Reference geometry of the database (m): span b and mean aerodynamic chord c.
B_SPAN_M = 18.288
C_MAC_M = 24.384


def alpha_scale_for(variant: AeroVariant | float) -> float:
    """Return the factor that maps alpha [rad] to the polynomials' alpha variable.

    ``"faithful"`` gives degrees (180/pi, the database as published); ``"paper"``
    gives 5.0, the factor in the paper author's ``cal_F_M.m``.  A float is
    returned unchanged (must be positive).
    """
    if isinstance(variant, str):
        if variant == "faithful":
            return ALPHA_SCALE_DEG
        if variant == "paper":
            return ALPHA_SCALE_PAPER
        raise ValueError(f"aero variant must be 'faithful' or 'paper', got {variant!r}")
    if isinstance(variant, bool):
        raise TypeError("variant must be 'faithful', 'paper' or a number > 0, got a bool")
    scale = float(variant)
    if not (math.isfinite(scale) and scale > 0.0):
        raise ValueError(f"alpha_scale must be > 0, got {scale}")
    return scale


def _broadcast(*xs: ArrayLike) -> tuple[tuple[int, ...], list[NDArray[np.float64]]]:
    arrs = np.broadcast_arrays(*[np.asarray(x, dtype=np.float64) for x in xs])
    shape = arrs[0].shape
    return shape, [np.ascontiguousarray(a).reshape(-1) for a in arrs]


def coefficients(
    mach: ArrayLike,
    alpha: ArrayLike,
    beta: ArrayLike,
    delta_e: ArrayLike,
    delta_a: ArrayLike,
    delta_r: ArrayLike,
    p: ArrayLike,
    q: ArrayLike,
    r: ArrayLike,
    velocity: ArrayLike,
    *,
    variant: AeroVariant | float = "faithful",
) -> dict[str, NDArray[np.float64]]:
    """Total aerodynamic coefficients of the winged-cone GHV.

    Parameters
    ----------
    mach : array_like
        Mach number (fit valid 4-24).
    alpha, beta : array_like
        Angle of attack and sideslip, rad.
    delta_e, delta_a, delta_r : array_like
        Left elevon, right elevon and rudder deflections, rad (trailing edge up
        positive for the elevons, trailing edge left for the rudder).
    p, q, r : array_like
        Body rates, rad/s.
    velocity : array_like
        Airspeed, m/s (for the non-dimensional rates).
    variant : {"faithful", "paper"} or float, optional
        How alpha enters the polynomials (see :func:`alpha_scale_for`).

    Returns
    -------
    dict
        Keys ``CL, CD, CY, Cl, Cm, Cn``; arrays (0-d for scalar input) of the
        broadcast input shape.  CL and CD are stability-axis coefficients, CY a
        body-axis side force; moments are about the moment reference centre.
    """
    args = {"mach": mach, "alpha": alpha, "beta": beta, "delta_e": delta_e, "delta_a": delta_a,
            "delta_r": delta_r, "p": p, "q": q, "r": r}  # fmt: skip
    checked = [finite_array(k, v) for k, v in args.items()]
    checked.append(finite_array("velocity (m/s)", velocity, 0.0, low_open=True))
    shape, a = _broadcast(*checked)
    out = np.empty((a[0].shape[0], len(TOTAL_NAMES)))
    totals_array(*a, B_SPAN_M, C_MAC_M, alpha_scale_for(variant), out)  # type: ignore[call-arg]
    return {name: out[:, k].reshape(shape) for k, name in enumerate(TOTAL_NAMES)}


def pieces(
    mach: ArrayLike,
    alpha: ArrayLike,
    delta_e: ArrayLike,
    delta_a: ArrayLike,
    delta_r: ArrayLike,
    *,
    variant: AeroVariant | float = "faithful",
) -> dict[str, NDArray[np.float64]]:
    """The 28 individual polynomial pieces (angles in rad), keyed by piece name.

    Pieces that multiply beta or a non-dimensional rate are returned as the
    bare derivative (per rad), as in the database.
    """
    args = {"mach": mach, "alpha": alpha, "delta_e": delta_e, "delta_a": delta_a,
            "delta_r": delta_r}  # fmt: skip
    shape, a = _broadcast(*[finite_array(k, v) for k, v in args.items()])
    out = np.empty((a[0].shape[0], len(PIECE_NAMES)))
    pieces_array(*a, alpha_scale_for(variant), out)  # type: ignore[call-arg]
    return {name: out[:, k].reshape(shape) for k, name in enumerate(PIECE_NAMES)}


def check_values() -> dict[str, object]:
    """The database's own check values (inputs and expected pieces/totals)."""
    return dict(load_table().raw["check_values"])
