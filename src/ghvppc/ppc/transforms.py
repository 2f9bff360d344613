"""Error transformations T1 (eq. 9) and T2 (eq. 13) with exact partial derivatives.

Both transforms are evaluated by one clamped kernel, :func:`t2_eval`.  Writing
``a = e - rho_L`` and ``b = rho_U - e`` (``d = a + b = rho_U - rho_L``,
``kappa = a / d``):

* ``eps = ln(kappa / (1 - kappa)) = ln(a / b)``, evaluated with one logarithm as
  ``log1p((a - b) / b)`` when ``b/2 <= a <= 2b`` (``a - b`` is then exact) and as
  ``log(a / b)`` otherwise: a few ulp relative to ``eps`` everywhere, where
  ``ln a - ln b`` cancels for ``a ~ b`` (absolute error ``u |ln a|``),
* ``d eps / d e = 1/a + 1/b = 1 / (kappa (1 - kappa) d)`` (> 0),
* ``d eps / d t = -rho_L_dot / a - rho_U_dot / b``
  ``= [-rho_L_dot d - a (rho_U_dot - rho_L_dot)] / (d^2 kappa (1 - kappa))``.

T1 is the special case ``rho_L = -k_L rho``, ``rho_U = k_U rho``:
``T1(x) = 1/2 ln((k_L k_U + k_U x)/(k_L k_U - k_L x)) = 1/2 [ln(k_U/k_L) + T2]``,
with ``x = e/rho``.

Clamp rule (boundary safety)
----------------------------
``kappa`` is clipped to ``[kappa_min, 1 - kappa_min]``: if the error is closer than
``kappa_min * d`` to a bound, or outside, it is projected to
``e_c = rho_L + kappa_c d`` and *all three outputs are those of the smooth transform
at (e_c, t)*.  Hence eps is finite (``|eps| <= ln((1 - kappa_min)/kappa_min)``) and
``d eps/d e`` keeps the finite, positive boundary slope ``1/(kappa_min (1-kappa_min) d)``
instead of the zero slope of the clamped function, which the controller relies on
(``T_d > 0``, eq. 27).  The ``outside`` flag reports the *raw* error at or beyond a bound
(``e <= rho_L`` or ``e >= rho_U``).  No finite input produces NaN or inf, provided the
bounds are finite with ``rho_U > rho_L``; NaN inputs propagate.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ghvppc._jit import njit
from ghvppc.ppc.params import N_TO

__all__ = [
    "conventional_gains",
    "evaluate_t1",
    "evaluate_t1_inverse",
    "evaluate_t2",
    "evaluate_t2_inverse",
    "sigmoid",
    "t1_eval",
    "t1_inverse",
    "t2_eval",
    "t2_inverse",
]

FloatArray = NDArray[np.float64]


# =========================================================================== kernels
@njit(cache=True)
def sigmoid(z: float) -> float:
    """Overflow-free logistic function ``1 / (1 + exp(-z))`` (inverse of the logit).

    Parameters
    ----------
    z : float
        Argument.

    Returns
    -------
    float
        Value in [0, 1].
    """
    if z >= 0.0:
        return 1.0 / (1.0 + math.exp(-z))
    ez = math.exp(z)
    return ez / (1.0 + ez)


@njit(cache=True)
def conventional_gains(e0: float, m_overshoot: float) -> tuple[float, float]:
    """Gains ``(k_L, k_U)`` of eq. (4) from the sign of the initial error.

    ``e0 >= 0 -> (M, 1)``; ``e0 < 0 -> (1, M)``.  Eq. (4) lists ``e(0) = 0`` in both
    cases; it is resolved as ``e(0) >= 0`` (same convention as ``sign_pos(0) = +1``).

    Parameters
    ----------
    e0 : float
        Initial error e(0).
    m_overshoot : float
        Overshoot index M in (0, 1].

    Returns
    -------
    tuple of float
        ``(k_L, k_U)``.
    """
    if e0 >= 0.0:
        return m_overshoot, 1.0
    return 1.0, m_overshoot


@njit(cache=True, inline="always")
def t2_eval(
    e: float,
    rho_L: float,
    rho_L_dot: float,
    rho_U: float,
    rho_U_dot: float,
    kappa_min: float,
) -> tuple[float, float, float, float]:
    """Clamped T2 (eq. 13) with its exact partial derivatives (corrected eq. 14).

    Parameters
    ----------
    e : float
        Raw error.
    rho_L, rho_L_dot, rho_U, rho_U_dot : float
        Bounds and their time derivatives (``rho_U > rho_L``).
    kappa_min : float
        Clamp of kappa, in (0, 0.5).

    Returns
    -------
    tuple of float
        ``(eps, deps_de, deps_dt, outside)``; ``outside`` is 1.0 if ``e <= rho_L`` or
        ``e >= rho_U`` (before clamping) else 0.0.
    """
    d = rho_U - rho_L
    a = e - rho_L
    b = rho_U - e
    outside = 1.0 if (a <= 0.0 or b <= 0.0) else 0.0
    a_min = kappa_min * d
    if b < a_min:
        b = a_min
        a = d - a_min
    elif a < a_min:
        a = a_min
        b = d - a_min
    if 0.5 * b <= a <= 2.0 * b:
        # |eps| <= ln 2: a - b is exact (Sterbenz), so log1p keeps eps's relative accuracy
        eps = math.log1p((a - b) / b)
    else:
        # |eps| > ln 2: the ratio's rounding is an absolute error of u, below u |eps| / ln 2
        eps = math.log(a / b)
    ia = 1.0 / a
    ib = 1.0 / b
    deps_de = ia + ib
    deps_dt = -rho_L_dot * ia - rho_U_dot * ib
    return eps, deps_de, deps_dt, outside


@njit(cache=True)
def t1_eval(
    e: float,
    rho: float,
    rho_dot: float,
    k_L: float,
    k_U: float,
    kappa_min: float,
) -> tuple[float, float, float, float]:
    """Clamped T1 (eq. 9) of ``x = e/rho`` with partial derivatives w.r.t. e and t.

    ``eps = 1/2 ln((k_L k_U + k_U x)/(k_L k_U - k_L x))``,
    ``d eps/d e = (k_L + k_U) / (2 rho (k_L + x)(k_U - x))``,
    ``d eps/d t = -(d eps/d e) x rho_dot``.  Evaluated as
    ``1/2 [ln(k_U/k_L) + T2(e; -k_L rho, k_U rho)]``, with the kappa clamp of
    :func:`t2_eval` applied to ``kappa = (x + k_L)/(k_L + k_U)``.

    Parameters
    ----------
    e : float
        Raw error.
    rho, rho_dot : float
        Performance function (> 0) and its derivative.
    k_L, k_U : float
        Gains of eq. (4).
    kappa_min : float
        Clamp, in (0, 0.5).

    Returns
    -------
    tuple of float
        ``(eps, deps_de, deps_dt, outside)``.
    """
    eps2, de2, dt2, outside = t2_eval(
        e, -k_L * rho, -k_L * rho_dot, k_U * rho, k_U * rho_dot, kappa_min
    )
    return 0.5 * (math.log(k_U / k_L) + eps2), 0.5 * de2, 0.5 * dt2, outside


@njit(cache=True)
def t2_inverse(eps: float, rho_L: float, rho_U: float) -> float:
    """Inverse of T2: ``e = rho_L + sigmoid(eps) (rho_U - rho_L)`` (eq. 15).

    Evaluated from the nearer bound (``rho_U - d sigmoid(-eps)`` for eps >= 0) so that
    the distance to that bound keeps full relative precision.

    Parameters
    ----------
    eps : float
        Transformed error.
    rho_L, rho_U : float
        Bounds.

    Returns
    -------
    float
        The error e.
    """
    d = rho_U - rho_L
    if eps >= 0.0:
        return rho_U - d * sigmoid(-eps)
    return rho_L + d * sigmoid(eps)


@njit(cache=True)
def t1_inverse(eps: float, rho: float, k_L: float, k_U: float) -> float:
    """Inverse of T1: ``e = rho S(eps)``, ``S(eps) = k_L k_U (e^{2eps}-1)/(k_U + k_L e^{2eps})``.

    Evaluated as ``T2^{-1}(2 eps - ln(k_U/k_L); -k_L rho, k_U rho)``.

    Parameters
    ----------
    eps : float
        Transformed error.
    rho : float
        Performance function value.
    k_L, k_U : float
        Gains of eq. (4).

    Returns
    -------
    float
        The error e.
    """
    return t2_inverse(2.0 * eps - math.log(k_U / k_L), -k_L * rho, k_U * rho)


# =========================================================================== array loops
@njit(cache=True)
def _t2_loop(e, lo, lod, up, upd, kmin, out):  # pragma: no cover - trivial loop
    for i in range(e.size):
        r = t2_eval(e[i], lo[i], lod[i], up[i], upd[i], kmin)
        for j in range(N_TO):
            out[j, i] = r[j]


@njit(cache=True)
def _t1_loop(e, rho, rhod, kl, ku, kmin, out):  # pragma: no cover - trivial loop
    for i in range(e.size):
        r = t1_eval(e[i], rho[i], rhod[i], kl[i], ku[i], kmin)
        for j in range(N_TO):
            out[j, i] = r[j]


@njit(cache=True)
def _t2_inv_loop(eps, lo, up, out):  # pragma: no cover - trivial loop
    for i in range(eps.size):
        out[i] = t2_inverse(eps[i], lo[i], up[i])


@njit(cache=True)
def _t1_inv_loop(eps, rho, kl, ku, out):  # pragma: no cover - trivial loop
    for i in range(eps.size):
        out[i] = t1_inverse(eps[i], rho[i], kl[i], ku[i])


def _bcast(*xs: ArrayLike) -> tuple[tuple[int, ...], list[FloatArray]]:
    arrs = np.broadcast_arrays(*[np.asarray(x, dtype=np.float64) for x in xs])
    shape = arrs[0].shape
    return shape, [np.ascontiguousarray(a.ravel()) for a in arrs]


# =========================================================================== numpy API
def evaluate_t2(
    e: ArrayLike,
    rho_L: ArrayLike,
    rho_U: ArrayLike,
    rho_L_dot: ArrayLike = 0.0,
    rho_U_dot: ArrayLike = 0.0,
    kappa_min: float = 1e-9,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Vectorised :func:`t2_eval` (inputs broadcast together).

    Parameters
    ----------
    e, rho_L, rho_U : array_like
        Error and bounds.
    rho_L_dot, rho_U_dot : array_like, optional
        Bound derivatives (default 0).
    kappa_min : float, optional
        Clamp.

    Returns
    -------
    tuple of ndarray
        ``(eps, deps_de, deps_dt, outside)``.
    """
    shape, (ef, lo, up, lod, upd) = _bcast(e, rho_L, rho_U, rho_L_dot, rho_U_dot)
    out = np.empty((N_TO, ef.size))
    _t2_loop(ef, lo, lod, up, upd, float(kappa_min), out)
    eps, de, dt, outside = (out[j].reshape(shape) for j in range(N_TO))
    return eps, de, dt, outside


def evaluate_t1(
    e: ArrayLike,
    rho: ArrayLike,
    k_L: ArrayLike,
    k_U: ArrayLike,
    rho_dot: ArrayLike = 0.0,
    kappa_min: float = 1e-9,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Vectorised :func:`t1_eval` (inputs broadcast together).

    Parameters
    ----------
    e, rho : array_like
        Error and performance function.
    k_L, k_U : array_like
        Gains of eq. (4).
    rho_dot : array_like, optional
        Derivative of rho (default 0).
    kappa_min : float, optional
        Clamp.

    Returns
    -------
    tuple of ndarray
        ``(eps, deps_de, deps_dt, outside)``.
    """
    shape, (ef, rf, rdf, kl, ku) = _bcast(e, rho, rho_dot, k_L, k_U)
    out = np.empty((N_TO, ef.size))
    _t1_loop(ef, rf, rdf, kl, ku, float(kappa_min), out)
    eps, de, dt, outside = (out[j].reshape(shape) for j in range(N_TO))
    return eps, de, dt, outside


def evaluate_t2_inverse(eps: ArrayLike, rho_L: ArrayLike, rho_U: ArrayLike) -> FloatArray:
    """Vectorised :func:`t2_inverse`.

    Parameters
    ----------
    eps, rho_L, rho_U : array_like
        Transformed error and bounds.

    Returns
    -------
    ndarray
        Errors.
    """
    shape, (ef, lo, up) = _bcast(eps, rho_L, rho_U)
    out = np.empty_like(ef)
    _t2_inv_loop(ef, lo, up, out)
    return out.reshape(shape)


def evaluate_t1_inverse(
    eps: ArrayLike, rho: ArrayLike, k_L: ArrayLike, k_U: ArrayLike
) -> FloatArray:
    """Vectorised :func:`t1_inverse`.

    Parameters
    ----------
    eps, rho : array_like
        Transformed error and performance function.
    k_L, k_U : array_like
        Gains of eq. (4).

    Returns
    -------
    ndarray
        Errors.
    """
    shape, (ef, rf, kl, ku) = _bcast(eps, rho, k_L, k_U)
    out = np.empty_like(ef)
    _t1_inv_loop(ef, rf, kl, ku, out)
    return out.reshape(shape)
