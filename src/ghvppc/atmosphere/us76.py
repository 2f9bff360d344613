"""U.S. Standard Atmosphere 1976, lower seven layers (0 to 86 km geometric).

The model is the geopotential-altitude layered model of the standard
(NOAA-S/T 76-1562, Part 1, Sections 1.2-1.3, Table 4): the molecular-scale
temperature is piecewise linear in geopotential altitude ``H``, pressure follows
from the hydrostatic equation integrated in closed form per layer, density from
the perfect-gas law and the speed of sound from ``a = sqrt(gamma R T)``.

Geometric altitude ``h`` is converted with ``H = r0 h / (r0 + h)``,
``r0 = 6 356 766 m``.

Out-of-range behaviour (see ``docs/atmosphere.md``):

* ``h < -5 km``: the first layer (lapse rate -6.5 K/km) is extrapolated;
  :func:`in_range` is ``False``.
* ``h > 86 km`` (``H > 84 852 m``): the atmosphere is continued as an
  isothermal layer at the 86 km temperature ``T = 186.946 K``. Pressure and
  density then decay exponentially in ``H`` (which is bounded by ``r0``), so the
  results stay finite (possibly 0.0 after underflow) for every finite
  ``h >= -5 km``; they never become NaN. :func:`in_range` is ``False``.

The compiled kernel :func:`atmosphere_scalar` is the only implementation of the
physics; :func:`atmosphere` loops it over arrays in compiled code.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ghvppc._jit import njit
from ghvppc._libm import libm_exp, libm_pow

__all__ = [
    "A0_MPS",
    "AtmosphereState",
    "G0_MPS2",
    "GAMMA_AIR",
    "H_MAX_M",
    "H_MIN_M",
    "LAYER_BASE_GEOPOTENTIAL_M",
    "LAYER_BASE_PRESSURE_PA",
    "LAYER_BASE_TEMPERATURE_K",
    "LAYER_LAPSE_RATE_K_PER_M",
    "M0_KG_PER_MOL",
    "P0_PA",
    "R0_M",
    "RHO0_KGPM3",
    "R_AIR",
    "R_STAR",
    "T0_K",
    "atmosphere",
    "atmosphere_gradient_scalar",
    "atmosphere_scalar",
    "density_and_sound_speed",
    "density_and_sound_speed_inline",
    "sound_speed_inline",
    "geometric_to_geopotential",
    "geopotential_to_geometric",
    "in_range",
]

# --------------------------------------------------------------------------------------
# Constants of the standard (US76 Part 1, Table 2 and Table 4).
# --------------------------------------------------------------------------------------
#: Universal gas constant R* [J/(mol K)] (US76 value, not the 2019 SI value).
R_STAR: float = 8.31432
#: Sea-level mean molar mass of air M0 [kg/mol].
M0_KG_PER_MOL: float = 0.0289644
#: Standard gravity g0 [m/s^2]; also the geopotential unit factor g0'.
G0_MPS2: float = 9.80665
#: Effective Earth radius r0 for the geometric/geopotential conversion [m].
R0_M: float = 6356766.0
#: Ratio of specific heats of air [-].
GAMMA_AIR: float = 1.4
#: Specific gas constant of air R*/M0 [J/(kg K)] (= 287.0530720...).
R_AIR: float = R_STAR / M0_KG_PER_MOL
#: Sea-level temperature [K].
T0_K: float = 288.15
#: Sea-level pressure [Pa].
P0_PA: float = 101325.0

#: Upper limit of the standard's seven-layer model, geometric altitude [m].
H_MAX_M: float = 86000.0
#: Lower limit of the standard's tables, geometric altitude [m].
H_MIN_M: float = -5000.0

#: Geopotential altitude of the layer bases H_b [m'] (US76 Table 4).
LAYER_BASE_GEOPOTENTIAL_M: tuple[float, ...] = (
    0.0,
    11000.0,
    20000.0,
    32000.0,
    47000.0,
    51000.0,
    71000.0,
)
#: Molecular-scale temperature gradient L_b [K/m'] (US76 Table 4).
LAYER_LAPSE_RATE_K_PER_M: tuple[float, ...] = (
    -0.0065,
    0.0,
    0.0010,
    0.0028,
    0.0,
    -0.0028,
    -0.0020,
)
#: Geopotential altitude of the top of the seven-layer model, r0*86 km/(r0+86 km) [m'].
_H_TOP_GEOPOTENTIAL_M: float = R0_M * H_MAX_M / (R0_M + H_MAX_M)

# Hydrostatic constant g0 M0 / R* = g0 / R_AIR [K/m'].
_G0_OVER_R: float = G0_MPS2 / R_AIR
# gamma * R_AIR [J/(kg K)] for the speed of sound.
_GAMMA_R: float = GAMMA_AIR * R_AIR


def _build_layer_tables() -> tuple[
    tuple[float, ...], tuple[float, ...], tuple[float, ...], tuple[float, ...]
]:
    """Base temperatures, base pressures and pressure exponents of the 7 + 1 layers.

    Layer 8 (index 7) is the isothermal continuation above 86 km. Base
    temperatures follow from ``T_b+1 = T_b + L_b (H_b+1 - H_b)``; base pressures
    from the layer recursion, evaluated with the same function that the kernel
    uses (its pure-Python body, so nothing is compiled at import time).
    """
    hb = (*LAYER_BASE_GEOPOTENTIAL_M, _H_TOP_GEOPOTENTIAL_M)
    lb = (*LAYER_LAPSE_RATE_K_PER_M, 0.0)
    tb = [T0_K]
    pb = [P0_PA]
    for i in range(len(hb) - 1):
        dh = hb[i + 1] - hb[i]
        t_top = tb[i] + lb[i] * dh
        tb.append(t_top)
        pb.append(
            pb[i]
            * getattr(_pressure_ratio, "py_func", _pressure_ratio)(
                tb[i], t_top, lb[i], dh, _exponent(tb[i], lb[i])
            )
        )
    expo = tuple(_exponent(tb[i], lb[i]) for i in range(len(hb)))
    return tuple(tb), tuple(pb), expo, tuple(lb)


def _exponent(t_base: float, lapse: float) -> float:
    """Pressure exponent of a layer: ``g0/(R L)`` if ``L != 0`` else ``g0/(R T_b)``."""
    if lapse != 0.0:
        return _G0_OVER_R / lapse
    return _G0_OVER_R / t_base


@njit(cache=True, fastmath=False, inline="always")
def _pressure_ratio(t_base: float, t: float, lapse: float, dh: float, expo: float) -> float:
    """Closed-form hydrostatic pressure ratio ``p/p_b`` inside one layer.

    ``(T_b/T)^(g0/(R L))`` for a gradient layer, ``exp(-g0 dH/(R T_b))`` for an
    isothermal one; ``expo`` is the precomputed exponent of :func:`_exponent`.  Called
    at every RK stage: glibc's cores without their errno wrappers (:mod:`ghvppc._libm`,
    the same numbers as ``**`` and ``math.exp``).
    """
    if lapse == 0.0:
        return libm_exp(-expo * dh)
    return libm_pow(t_base / t, expo)


_TB, _PB, _EXPO, _LB = _build_layer_tables()
_HB: tuple[float, ...] = (*LAYER_BASE_GEOPOTENTIAL_M, _H_TOP_GEOPOTENTIAL_M)
_N_LAYERS: int = len(_HB)
# The same tables as read-only arrays for the kernels: numba freezes a global array into
# the compiled code as a constant array (one indexed load), while a tuple indexed at run
# time becomes a chain of selects (measured: 5-8 ns per call of the plant derivative).
_HB_A = np.array(_HB)
_LB_A = np.array(_LB)
_TB_A = np.array(_TB)
_PB_A = np.array(_PB)
_EXPO_A = np.array(_EXPO)

#: Layer base temperatures T_b [K], including the isothermal layer above 86 km.
LAYER_BASE_TEMPERATURE_K: tuple[float, ...] = _TB
#: Layer base pressures P_b [Pa] from the recursion, including the 86 km value.
LAYER_BASE_PRESSURE_PA: tuple[float, ...] = _PB
#: Sea-level density [kg/m^3] (= 1.2250 to the standard's digits).
RHO0_KGPM3: float = P0_PA / (R_AIR * T0_K)
#: Sea-level speed of sound [m/s] (= 340.294).
A0_MPS: float = math.sqrt(_GAMMA_R * T0_K)


# --------------------------------------------------------------------------------------
# Compiled kernels.
# --------------------------------------------------------------------------------------
@njit(cache=True, fastmath=False)
def geometric_to_geopotential(h: float) -> float:
    """Geopotential altitude ``H = r0 h / (r0 + h)``.

    Parameters
    ----------
    h : float
        Geometric altitude [m].

    Returns
    -------
    float
        Geopotential altitude [m'].
    """
    return R0_M * (h / (R0_M + h))


@njit(cache=True, fastmath=False)
def geopotential_to_geometric(hp: float) -> float:
    """Geometric altitude ``h = r0 H / (r0 - H)``.

    Parameters
    ----------
    hp : float
        Geopotential altitude [m'].

    Returns
    -------
    float
        Geometric altitude [m].
    """
    return R0_M * hp / (R0_M - hp)


@njit(cache=True, fastmath=False, inline="always")
def _layer_index(hp: float) -> int:
    """Index of the layer containing geopotential altitude ``hp`` (bases belong above)."""
    i = _N_LAYERS - 1
    while i > 0 and hp < _HB_A[i]:
        i -= 1
    return i


@njit(cache=True, fastmath=False, inline="always")
def _layer_temperature(h: float) -> tuple[int, float, float, float, float]:
    """Layer index, lapse rate, base temperature, height above the base and ``T_M`` at ``h``.

    The first part of :func:`_atmosphere_core` (and all :func:`sound_speed_inline` needs).
    """
    hp = R0_M * (h / (R0_M + h))
    i = _layer_index(hp)
    lapse = _LB_A[i]
    t_base = _TB_A[i]
    dh = hp - _HB_A[i]
    t = t_base + lapse * dh
    return i, lapse, t_base, dh, t


@njit(cache=True, fastmath=False, inline="always")
def _sound_speed_of(t: float) -> float:
    """``sqrt(gamma R T_M)`` [m/s]."""
    return math.sqrt(_GAMMA_R * t)


@njit(cache=True, fastmath=False, inline="always")
def _atmosphere_core(h: float) -> tuple[float, float, float, float]:
    """The body of :func:`atmosphere_scalar`, inlined into :func:`density_and_sound_speed`."""
    i, lapse, t_base, dh, t = _layer_temperature(h)
    p = _PB_A[i] * _pressure_ratio(t_base, t, lapse, dh, _EXPO_A[i])
    rho = p / (R_AIR * t)
    a = _sound_speed_of(t)
    return t, p, rho, a


@njit(cache=True, fastmath=False)
def atmosphere_scalar(h: float) -> tuple[float, float, float, float]:
    """US76 temperature, pressure, density and speed of sound at one altitude.

    Parameters
    ----------
    h : float
        Geometric altitude [m]. Intended range ``[H_MIN_M, H_MAX_M]``; outside it
        the behaviour described in the module docstring applies.

    Returns
    -------
    temperature : float
        Molecular-scale temperature ``T_M`` [K]. Equals the kinetic temperature
        below 80 km; between 80 and 86 km the standard's kinetic temperature is
        ``T_M M/M0`` with ``M/M0 >= 0.999579`` (at most 0.08 K lower).
    pressure : float
        Static pressure [Pa].
    density : float
        Density ``p / (R T_M)`` [kg/m^3].
    speed_of_sound : float
        ``sqrt(gamma R T_M)`` [m/s].

    Notes
    -----
    Allocation-free; the layer tables are module-level arrays that numba
    freezes into the compiled code as constants.
    """
    return _atmosphere_core(h)


@njit(cache=True, fastmath=False, inline="always")
def density_and_sound_speed(h: float) -> tuple[float, float]:
    """Density and speed of sound only (for dynamic pressure and Mach number).

    Parameters
    ----------
    h : float
        Geometric altitude [m].

    Returns
    -------
    density : float
        [kg/m^3], identical to ``atmosphere_scalar(h)[2]``.
    speed_of_sound : float
        [m/s], identical to ``atmosphere_scalar(h)[3]``.

    Notes
    -----
    A convenience wrapper; it costs the same as :func:`atmosphere_scalar`
    (temperature and pressure are needed for density anyway).
    """
    _, _, rho, a = atmosphere_scalar(h)
    return rho, a


@njit(cache=True, fastmath=False, inline="always")
def density_and_sound_speed_inline(h: float) -> tuple[float, float]:
    """:func:`density_and_sound_speed` with the atmosphere's body inlined into the caller.

    Bit-identical to it (the same operations); for the plant derivative, which calls
    it at every RK stage (saves the call: 3-8 ns per derivative).  Other callers keep
    the call (inlining into the NPPC controller's model measured slower).
    """
    _, _, rho, a = _atmosphere_core(h)
    return rho, a


@njit(cache=True, fastmath=False, inline="always")
def sound_speed_inline(h: float) -> float:
    """The speed of sound alone, inlined into the caller [m/s].

    Identical to ``atmosphere_scalar(h)[3]`` (the same operations), without the
    pressure's ``pow``/``exp``: the temperature of the layer is all it needs.
    """
    return _sound_speed_of(_layer_temperature(h)[4])


@njit(cache=True, fastmath=False)
def atmosphere_gradient_scalar(h: float) -> tuple[float, float, float, float]:
    """Analytic derivatives of the atmosphere with respect to geometric altitude.

    Parameters
    ----------
    h : float
        Geometric altitude [m].

    Returns
    -------
    dT_dh : float
        [K/m], ``L_b dH/dh``.
    dp_dh : float
        [Pa/m], ``-p g0/(R T) dH/dh`` (hydrostatic equation).
    drho_dh : float
        [kg/m^4], ``rho (-g0/(R T) - L_b/T) dH/dh``.
    da_dh : float
        [1/s], ``a/(2 T) dT/dh``.

    Notes
    -----
    ``dH/dh = (r0/(r0 + h))^2``. At a layer base (where ``dT/dh`` jumps) the
    derivative of the layer above is returned.
    """
    t, p, rho, a = atmosphere_scalar(h)
    lapse = _LB_A[_layer_index(R0_M * (h / (R0_M + h)))]
    s = R0_M / (R0_M + h)
    dhp_dh = s * s
    dt_dh = lapse * dhp_dh
    dp_dh = -p * _G0_OVER_R / t * dhp_dh
    drho_dh = rho * (-_G0_OVER_R - lapse) / t * dhp_dh
    da_dh = 0.5 * a / t * dt_dh
    return dt_dh, dp_dh, drho_dh, da_dh


@njit(cache=True, fastmath=False)
def in_range(h: float | npt.NDArray[np.float64]) -> bool | npt.NDArray[np.bool_]:
    """Whether ``h`` lies in the standard's range ``[H_MIN_M, H_MAX_M]``.

    Parameters
    ----------
    h : float or ndarray
        Geometric altitude [m]. Callable from Python and from compiled code.

    Returns
    -------
    bool or ndarray of bool
        ``True`` inside ``[-5 km, 86 km]``; ``False`` outside or for NaN.
    """
    return (h >= H_MIN_M) & (h <= H_MAX_M)


@njit(cache=True, fastmath=False)
def _atmosphere_loop(
    h: npt.NDArray[np.float64],
    t: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64],
    rho: npt.NDArray[np.float64],
    a: npt.NDArray[np.float64],
) -> None:
    for k in range(h.size):
        t[k], p[k], rho[k], a[k] = atmosphere_scalar(h[k])


# --------------------------------------------------------------------------------------
# NumPy-facing API.
# --------------------------------------------------------------------------------------
class AtmosphereState(NamedTuple):
    """Atmospheric state, arrays shaped like the altitude input (0-d for a scalar).

    Attributes
    ----------
    temperature : ndarray
        Molecular-scale temperature [K].
    pressure : ndarray
        Static pressure [Pa].
    density : ndarray
        Density [kg/m^3].
    speed_of_sound : ndarray
        Speed of sound [m/s].
    """

    temperature: npt.NDArray[np.float64]
    pressure: npt.NDArray[np.float64]
    density: npt.NDArray[np.float64]
    speed_of_sound: npt.NDArray[np.float64]


def atmosphere(h: npt.ArrayLike) -> AtmosphereState:
    """US76 atmosphere at one or many geometric altitudes.

    Parameters
    ----------
    h : float or array_like
        Geometric altitude(s) [m].

    Returns
    -------
    AtmosphereState
        Temperature [K], pressure [Pa], density [kg/m^3] and speed of sound
        [m/s], each a float64 array of ``np.shape(h)``. The values are
        bit-for-bit those of :func:`atmosphere_scalar`, which this function
        loops over in compiled code.
    """
    h_arr = np.asarray(h, dtype=np.float64)
    flat = np.ascontiguousarray(h_arr).reshape(-1)
    t = np.empty_like(flat)
    p = np.empty_like(flat)
    rho = np.empty_like(flat)
    a = np.empty_like(flat)
    _atmosphere_loop(flat, t, p, rho, a)
    shape = h_arr.shape
    return AtmosphereState(t.reshape(shape), p.reshape(shape), rho.reshape(shape), a.reshape(shape))
