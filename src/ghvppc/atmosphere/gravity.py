"""Inverse-square (point-mass, spherical Earth) gravity.

``g(h) = GM / (R_E + h)^2`` with the WGS 84 / IERS geocentric gravitational
constant ``GM = 3.986004418e14 m^3/s^2`` and the mean Earth radius
``R_E = 6 371 000 m`` (IUGG mean radius R1 = 6 371 008.8 m, rounded to the value
customary in flight-dynamics models). With these constants
``g(0) = 9.820250 m/s^2``, about 0.14 % above the standard gravity
``g0 = 9.80665 m/s^2`` used for geopotential altitude in the atmosphere model;
the two are independent on purpose (the atmosphere is a standard, the vehicle's
gravity is a physical model). No oblateness (J2) and no centrifugal term.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ghvppc._jit import njit

__all__ = ["GM_EARTH", "R_EARTH_M", "gravity", "gravity_array"]

#: Geocentric gravitational constant GM [m^3/s^2] (WGS 84, incl. atmosphere).
GM_EARTH: float = 3.986004418e14
#: Mean Earth radius R_E [m].
R_EARTH_M: float = 6371000.0


@njit(cache=True, fastmath=False)
def gravity(h: float) -> float:
    """Gravitational acceleration magnitude at geometric altitude ``h``.

    Parameters
    ----------
    h : float
        Geometric altitude above the mean-radius sphere [m].

    Returns
    -------
    float
        ``GM_EARTH / (R_EARTH_M + h)^2`` [m/s^2]; ``gravity(0.0) = 9.820250...``.
    """
    r = R_EARTH_M + h
    return GM_EARTH / (r * r)


@njit(cache=True, fastmath=False)
def _gravity_loop(h: npt.NDArray[np.float64], out: npt.NDArray[np.float64]) -> None:
    for k in range(h.size):
        out[k] = gravity(h[k])


def gravity_array(h: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """NumPy-facing :func:`gravity` (bit-for-bit the scalar kernel).

    Parameters
    ----------
    h : float or array_like
        Geometric altitude(s) [m].

    Returns
    -------
    ndarray
        Gravitational acceleration [m/s^2], float64 array of ``np.shape(h)``.
    """
    h_arr = np.asarray(h, dtype=np.float64)
    flat = np.ascontiguousarray(h_arr).reshape(-1)
    out = np.empty_like(flat)
    _gravity_loop(flat, out)
    return out.reshape(h_arr.shape)
