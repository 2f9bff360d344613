"""Performance functions with exact time derivatives (paper eqs. 8, 10, 11, 12).

Every per-step function here is a scalar ``@njit(cache=True)`` kernel (floats in,
floats or tuples of floats out, no allocation).  The ``evaluate_*`` functions are thin
NumPy wrappers that loop over arrays with the *same* kernels (for plotting and tests).

Conventions
-----------
* ``sign_pos(x)`` is the sign with ``sign_pos(0) = +1``; it is used wherever the paper
  distinguishes "e >= 0" from "e < 0" (eq. 4 and the corrected eq. 11).
* The AAC factor is the sign-symmetric rule
  ``s_c = sign_pos(e0) * tanh(max(|e0|, z0) / a)`` (corrects eq. 11, which gives a
  positive s_c, i.e. the wrong-side funnel, for e0 < -z0).
* With g1, g2 > 0 (guaranteed by the parameter validation) the min/max of eq. (12)
  selects the same branch for the whole period: for s_c > 0,
  ``rho_L = -s_c g1, rho_U = s_c g2``; for s_c < 0, ``rho_L = s_c g2, rho_U = -s_c g1``.
  The derivatives are those of the selected branch.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ghvppc._jit import njit
from ghvppc._libm import libm_exp
from ghvppc.ppc.params import (
    BOUND_CAP,
    N_BP,
    NP_A,
    NP_CONTAIN_MARGIN,
    NP_ETA,
    NP_G01,
    NP_G02,
    NP_LAMBDA,
    NP_XI,
    NP_Z0,
    NP_ZETA,
    NovelPPCParams,
)

__all__ = [
    "aac_factor",
    "aac_initial_bound",
    "evaluate_aac_factor",
    "evaluate_exp_performance",
    "evaluate_g_pair",
    "evaluate_novel_bounds",
    "exp_decay",
    "exp_performance",
    "g_pair",
    "g_pair_decays",
    "max_containable_error",
    "novel_bounds",
    "novel_bounds_decays",
    "novel_bounds_p",
    "sign_pos",
]

FloatArray = NDArray[np.float64]

#: exp_performance switches from expm1 to exp at rate t = ln 2 (E = 1/2)
_LN2 = math.log(2.0)


# =========================================================================== kernels
@njit(cache=True, inline="always")
def sign_pos(x: float) -> float:
    """Sign of ``x`` with the convention ``sign_pos(0) = +1``.

    Parameters
    ----------
    x : float
        Argument.

    Returns
    -------
    float
        ``+1.0`` if ``x >= 0`` else ``-1.0``.
    """
    return 1.0 if x >= 0.0 else -1.0


@njit(cache=True, inline="always")
def exp_decay(x: float) -> tuple[float, float]:
    """``(E, 1 - E)`` with ``E = exp(-x)``, one transcendental call, both to full accuracy.

    The core of :func:`exp_performance` (``x = rate t``; the accuracy argument is
    there).  Split out so a caller evaluating several funnels at the same ``x`` (the
    three channels of one controller sample, which share the rates and, until a
    reset, the period start) can compute it once: the same floats as calling
    :func:`exp_performance` for each.

    Parameters
    ----------
    x : float
        Decay exponent ``rate * t`` (>= 0 in use).

    Returns
    -------
    tuple of float
        ``(E, 1 - E)``.
    """
    if x >= _LN2:
        decay = libm_exp(-x)  # per sample: glibc's core (ghvppc._libm), same numbers
        return decay, 1.0 - decay
    em1 = math.expm1(-x)
    return 1.0 + em1, -em1


@njit(cache=True, inline="always")
def exp_performance(t: float, v0: float, v_inf: float, rate: float) -> tuple[float, float]:
    """Exponential performance function, eq. (8), and its exact time derivative.

    ``v(t) = (v0 - v_inf) exp(-rate t) + v_inf``,
    ``v'(t) = -rate (v0 - v_inf) exp(-rate t)``.
    Evaluated as ``v0 E + v_inf (1 - E)``, ``E = exp(-rate t)``, for full relative
    accuracy when v0 and v_inf are positive, with one transcendental call: for
    ``x = rate t >= ln 2`` (``E <= 1/2``) ``E = exp(-x)`` and ``1 - E`` by subtraction,
    whose relative error is at most ``u + u_exp E / (1 - E) <= u + u_exp`` (``u`` the
    unit roundoff, ``u_exp`` the error bound of ``exp``); for ``x < ln 2``
    ``1 - E = -expm1(-x)`` (error ``u_expm1``) and ``E = 1 + expm1(-x)``, whose error
    is at most ``u + u_expm1 |expm1| / E <= u + u_expm1`` since ``|expm1| < 1/2 < E``.
    Both quantities thus keep full relative accuracy (about two ulp); ``v(0) = v0``
    exactly.

    Parameters
    ----------
    t : float
        Time since the start of the (convergence) period.
    v0, v_inf : float
        Initial and final value (rho0, rho_inf in eq. 8).
    rate : float
        Decay rate (l in eq. 8).

    Returns
    -------
    tuple of float
        ``(v, v_dot)``.
    """
    decay, rest = exp_decay(rate * t)
    return exp_from_decay(v0, v_inf, rate, decay, rest)


@njit(cache=True, inline="always")
def exp_from_decay(
    v0: float, v_inf: float, rate: float, decay: float, rest: float
) -> tuple[float, float]:
    """:func:`exp_performance` from ``(decay, rest) = exp_decay(rate t)``: ``(v, v_dot)``."""
    return v0 * decay + v_inf * rest, -rate * (v0 - v_inf) * decay


@njit(cache=True, inline="always")
def g_pair(
    t: float, lam: float, eta: float, zeta: float, xi: float, g01: float, g02: float
) -> tuple[float, float, float, float]:
    """The basic performance functions g1, g2 of eq. (10) with their time derivatives.

    ``g1 = (g01 - zeta/lam) exp(-lam t) + zeta/lam``, ``g1' = -(lam g01 - zeta) exp(-lam t)``;
    ``g2 = (g02 - xi/eta) exp(-eta t) + xi/eta``, ``g2' = -(eta g02 - xi) exp(-eta t)``.

    Parameters
    ----------
    t : float
        Convergence-period time t_r.
    lam, eta, zeta, xi, g01, g02 : float
        Parameters of eq. (10) (``g02`` may be the period's enlarged ``g02_eff``).

    Returns
    -------
    tuple of float
        ``(g1, g1_dot, g2, g2_dot)``.
    """
    d1, r1 = exp_decay(lam * t)
    d2, r2 = exp_decay(eta * t)
    return g_pair_decays(lam, eta, zeta, xi, g01, g02, d1, r1, d2, r2)


@njit(cache=True, inline="always")
def g_pair_decays(
    lam: float,
    eta: float,
    zeta: float,
    xi: float,
    g01: float,
    g02: float,
    d1: float,
    r1: float,
    d2: float,
    r2: float,
) -> tuple[float, float, float, float]:
    """:func:`g_pair` from the decays ``(d1, r1)``, ``(d2, r2)`` of ``lam t``, ``eta t``.

    ``(d1, r1) = exp_decay(lam t)``, ``(d2, r2) = exp_decay(eta t)``.  The same
    operations as :func:`exp_performance` on the given decays, so the same floats as
    :func:`g_pair` at that ``t``.
    """
    g1, g1d = exp_from_decay(g01, zeta / lam, lam, d1, r1)
    g2, g2d = exp_from_decay(g02, xi / eta, eta, d2, r2)
    return g1, g1d, g2, g2d


@njit(cache=True)
def aac_factor(e0: float, z0: float, a: float) -> float:
    """Sign-symmetric adaptively-alterable-constraint factor (corrected eq. 11).

    ``s_c = sign_pos(e0) * tanh(max(|e0|, z0) / a)``, so ``s_c(-e0) = -s_c(e0)`` for
    ``e0 != 0`` and ``tanh(z0/a) <= |s_c| < 1``.

    Parameters
    ----------
    e0 : float
        Error at the start of the convergence period.
    z0 : float
        Threshold (> 0) fixing the minimum magnitude of s_c.
    a : float
        Sensitivity (> 0).

    Returns
    -------
    float
        The signed factor s_c.
    """
    return sign_pos(e0) * math.tanh(max(abs(e0), z0) / a)


@njit(cache=True)
def aac_initial_bound(e0: float, s_c: float, g02: float, margin: float) -> float:
    """Error-side initial bound of a convergence period that contains ``e0``.

    ``g02_eff = min(max(g02, (1 + margin) |e0| / |s_c|), BOUND_CAP)``.  Then
    ``|rho_side(0)| = |s_c| g02_eff >= (1 + margin) |e0|`` (unless capped), so e0 is
    strictly inside the new funnel with relative margin ``margin``.

    Parameters
    ----------
    e0 : float
        Error at the start of the period.
    s_c : float
        AAC factor of the period (non-zero).
    g02 : float
        Nominal g2(0).
    margin : float
        Relative containment margin m > 0.

    Returns
    -------
    float
        ``g02_eff``.
    """
    need = (1.0 + margin) * (abs(e0) / abs(s_c))
    return min(max(g02, need), BOUND_CAP)


@njit(cache=True, inline="always")
def novel_bounds(
    tr: float,
    s_c: float,
    lam: float,
    eta: float,
    zeta: float,
    xi: float,
    g01: float,
    g02: float,
) -> tuple[float, float, float, float]:
    """Bounds of eq. (12), rho_L = min(h1, h2), rho_U = max(h1, h2), with derivatives.

    ``h1 = -s_c g1``, ``h2 = s_c g2`` (eq. 11).  Since g1, g2 > 0 the selected branch only
    depends on the sign of ``s_c``.

    Parameters
    ----------
    tr : float
        Convergence-period time ``t - t0``.
    s_c : float
        Signed AAC factor.
    lam, eta, zeta, xi, g01, g02 : float
        Parameters of eq. (10); pass the period's ``g02_eff`` as ``g02``.

    Returns
    -------
    tuple of float
        ``(rho_L, rho_L_dot, rho_U, rho_U_dot)``.
    """
    d1, r1 = exp_decay(lam * tr)
    d2, r2 = exp_decay(eta * tr)
    return novel_bounds_decays(s_c, lam, eta, zeta, xi, g01, g02, d1, r1, d2, r2)


@njit(cache=True, inline="always")
def novel_bounds_decays(
    s_c: float,
    lam: float,
    eta: float,
    zeta: float,
    xi: float,
    g01: float,
    g02: float,
    d1: float,
    r1: float,
    d2: float,
    r2: float,
) -> tuple[float, float, float, float]:
    """:func:`novel_bounds` from the decays of :func:`g_pair_decays` (the same floats)."""
    g1, g1d, g2, g2d = g_pair_decays(lam, eta, zeta, xi, g01, g02, d1, r1, d2, r2)
    if s_c > 0.0:
        return -s_c * g1, -s_c * g1d, s_c * g2, s_c * g2d
    return s_c * g2, s_c * g2d, -s_c * g1, -s_c * g1d


@njit(cache=True, inline="always")
def novel_bounds_p(
    tr: float, s_c: float, g02_eff: float, params: FloatArray
) -> tuple[float, float, float, float]:
    """:func:`novel_bounds` taking the packed parameter array (layout ``NP_*``).

    Parameters
    ----------
    tr : float
        Convergence-period time.
    s_c : float
        Signed AAC factor.
    g02_eff : float
        Error-side initial bound of the period.
    params : ndarray
        Packed :class:`~ghvppc.ppc.params.NovelPPCParams`.

    Returns
    -------
    tuple of float
        ``(rho_L, rho_L_dot, rho_U, rho_U_dot)``.
    """
    return novel_bounds(
        tr,
        s_c,
        params[NP_LAMBDA],
        params[NP_ETA],
        params[NP_ZETA],
        params[NP_XI],
        params[NP_G01],
        g02_eff,
    )


# =========================================================================== array loops
@njit(cache=True)
def _exp_loop(t, v0, v_inf, rate, out_v, out_d):  # pragma: no cover - trivial loop
    for i in range(t.size):
        out_v[i], out_d[i] = exp_performance(t[i], v0, v_inf, rate)


@njit(cache=True)
def _g_loop(t, p, g02, out):  # pragma: no cover - trivial loop
    for i in range(t.size):
        r = g_pair(t[i], p[NP_LAMBDA], p[NP_ETA], p[NP_ZETA], p[NP_XI], p[NP_G01], g02)
        for j in range(N_BP):
            out[j, i] = r[j]


@njit(cache=True)
def _bounds_loop(t, s_c, g02_eff, p, out):  # pragma: no cover - trivial loop
    for i in range(t.size):
        r = novel_bounds_p(t[i], s_c, g02_eff, p)
        for j in range(N_BP):
            out[j, i] = r[j]


@njit(cache=True)
def _aac_loop(e0, z0, a, out):  # pragma: no cover - trivial loop
    for i in range(e0.size):
        out[i] = aac_factor(e0[i], z0, a)


def _flat(x: ArrayLike) -> tuple[FloatArray, tuple[int, ...]]:
    arr = np.asarray(x, dtype=np.float64)
    return np.ascontiguousarray(arr.ravel()), arr.shape


# =========================================================================== numpy API
def evaluate_exp_performance(
    t: ArrayLike, rho0: float, rho_inf: float, l: float
) -> tuple[FloatArray, FloatArray]:
    """Vectorised eq. (8): ``(rho(t), rho_dot(t))`` for an array of times.

    Parameters
    ----------
    t : array_like
        Times.
    rho0, rho_inf, l : float
        Parameters of eq. (8).

    Returns
    -------
    tuple of ndarray
        ``rho`` and ``rho_dot`` with the shape of ``t``.
    """
    tf, shape = _flat(t)
    v = np.empty_like(tf)
    d = np.empty_like(tf)
    _exp_loop(tf, float(rho0), float(rho_inf), float(l), v, d)
    return v.reshape(shape), d.reshape(shape)


def evaluate_g_pair(
    t: ArrayLike, params: NovelPPCParams, g02: float | None = None
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Vectorised eq. (10): ``(g1, g1_dot, g2, g2_dot)``.

    Parameters
    ----------
    t : array_like
        Convergence-period times.
    params : NovelPPCParams
        Scheme parameters.
    g02 : float, optional
        Override of g2(0) (e.g. a period's ``g02_eff``); default ``params.g02``.

    Returns
    -------
    tuple of ndarray
        Four arrays with the shape of ``t``.
    """
    tf, shape = _flat(t)
    out = np.empty((N_BP, tf.size))
    _g_loop(tf, params.to_array(), float(params.g02 if g02 is None else g02), out)
    g1, g1d, g2, g2d = (out[j].reshape(shape) for j in range(N_BP))
    return g1, g1d, g2, g2d


def evaluate_aac_factor(e0: ArrayLike, params: NovelPPCParams) -> FloatArray:
    """Vectorised AAC factor s_c(e0) (corrected eq. 11).

    Parameters
    ----------
    e0 : array_like
        Initial errors.
    params : NovelPPCParams
        Scheme parameters (``z0``, ``a``).

    Returns
    -------
    ndarray
        s_c with the shape of ``e0``.
    """
    ef, shape = _flat(e0)
    out = np.empty_like(ef)
    _aac_loop(ef, float(params.z0), float(params.a), out)
    return out.reshape(shape)


def evaluate_novel_bounds(
    t: ArrayLike, e0: float, params: NovelPPCParams
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Funnel of one convergence period started with error ``e0`` (eqs. 10-12).

    Applies the same containment rule as the PCR kernel
    (``g02_eff = max(g02, (1+m)|e0|/|s_c|)``).

    Parameters
    ----------
    t : array_like
        Convergence-period times ``t_r >= 0``.
    e0 : float
        Error at the start of the period.
    params : NovelPPCParams
        Scheme parameters.

    Returns
    -------
    tuple of ndarray
        ``(rho_L, rho_L_dot, rho_U, rho_U_dot)`` with the shape of ``t``.
    """
    p = params.to_array()
    s_c = aac_factor(float(e0), p[NP_Z0], p[NP_A])
    g02_eff = aac_initial_bound(float(e0), s_c, p[NP_G02], p[NP_CONTAIN_MARGIN])
    tf, shape = _flat(t)
    out = np.empty((N_BP, tf.size))
    _bounds_loop(tf, s_c, g02_eff, p, out)
    lo, lod, up, upd = (out[j].reshape(shape) for j in range(N_BP))
    return lo, lod, up, upd


def max_containable_error(g02: float, z0: float, a: float) -> float:
    """Largest |e0| that the *un-enlarged* funnel (g2(0) = g02) contains at t_r = 0.

    For e0 >= 0 the funnel at t_r = 0 is ``(-s_c g01, s_c g02)``; the lower side always
    contains e0, so containment is ``|e0| < g02 tanh(max(|e0|, z0)/a)`` (mirror for
    e0 < 0).  Writing ``x*`` for the positive fixed point of ``x = g02 tanh(x/a)``
    (it exists iff ``g02 > a``; otherwise ``x* = 0``), the condition is equivalent to

    ``|e0| < E_max = max(g02 tanh(z0/a), x*)``.

    Errors with ``|e0| >= E_max`` need the enlarged bound ``g02_eff`` of
    :func:`aac_initial_bound`.

    Parameters
    ----------
    g02, z0, a : float
        Parameters of eqs. (10)-(11), all > 0.

    Returns
    -------
    float
        ``E_max``.
    """
    if not (g02 > 0.0 and z0 > 0.0 and a > 0.0):
        raise ValueError("g02, z0 and a must all be > 0")
    base = g02 * math.tanh(z0 / a)
    if g02 <= a:
        return base
    # Newton on phi(y) = tanh(y) - c y, c = a/g02 < 1, in y = x/a.  phi is concave on
    # y > 0 with phi(0) = 0, phi'(0) > 0; started right of the root (phi(1/c) < 0) the
    # iteration decreases monotonically to the root.
    c = a / g02
    y = 1.0 / c
    for _ in range(200):
        th = math.tanh(y)
        phi = th - c * y
        dphi = (1.0 - th * th) - c
        step = phi / dphi
        y_new = y - step
        if not (y_new < y):  # monotone convergence stalled at machine precision
            break
        y = y_new
    return max(base, a * y)
