"""Allocation-free 3x3 linear algebra for the per-step control allocation ``g_f U = v``.

``g_f`` maps the three deflections to the three angular accelerations.  It is
well conditioned at the paper's flight condition (condition number ~8), but near
singular configurations are possible far from it (e.g. an elevon pair whose
roll and pitch effectiveness become parallel).  :func:`solve3_regularised`
therefore solves directly (cofactors) when the reciprocal condition estimate is
acceptable and falls back to damped least squares otherwise.
"""

from __future__ import annotations

import math

from ghvppc._jit import njit

__all__ = ["det3", "rcond3", "solve3", "solve3_regularised"]


@njit(cache=True, inline="always")
def det3(a):
    """Determinant of a 3x3 array."""
    return (
        a[0, 0] * (a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1])
        - a[0, 1] * (a[1, 0] * a[2, 2] - a[1, 2] * a[2, 0])
        + a[0, 2] * (a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0])
    )


@njit(cache=True)
def rcond3(a):
    """Cheap reciprocal-condition estimate ``|det a| / prod_i ||row_i||`` (Hadamard ratio).

    It lies in [0, 1]; 1 for orthogonal rows, 0 for a singular matrix, and it is
    invariant to row scaling (the rows of ``g_f`` have different units per axis).
    """
    n0 = math.sqrt(a[0, 0] ** 2 + a[0, 1] ** 2 + a[0, 2] ** 2)
    n1 = math.sqrt(a[1, 0] ** 2 + a[1, 1] ** 2 + a[1, 2] ** 2)
    n2 = math.sqrt(a[2, 0] ** 2 + a[2, 1] ** 2 + a[2, 2] ** 2)
    den = n0 * n1 * n2
    if den == 0.0:
        return 0.0
    return abs(det3(a)) / den


@njit(cache=True)
def solve3(a, v0, v1, v2):
    """Solve ``a x = v`` by cofactors (Cramer); returns ``(x0, x1, x2)``."""
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    c10 = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    c12 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    c20 = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    c21 = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
    c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    inv = 1.0 / det
    x0 = (c00 * v0 + c10 * v1 + c20 * v2) * inv
    x1 = (c01 * v0 + c11 * v1 + c21 * v2) * inv
    x2 = (c02 * v0 + c12 * v1 + c22 * v2) * inv
    return x0, x1, x2


@njit(cache=True)
def solve3_regularised(a, v0, v1, v2, rcond_min, damping):
    """Solve ``a x = v``; damped least squares when ``rcond3(a) < rcond_min``.

    The fallback is ``x = a^T (a a^T + lam^2 I)^{-1} v`` with
    ``lam = damping * ||a||_F`` (minimises ``|a x - v|^2 + lam^2 |x|^2``).

    Returns
    -------
    tuple
        ``(x0, x1, x2, used_dls)`` with ``used_dls`` 1.0 if the fallback was used.
    """
    if rcond3(a) >= rcond_min:
        x0, x1, x2 = solve3(a, v0, v1, v2)
        return x0, x1, x2, 0.0
    fro2 = 0.0
    for i in range(3):
        for j in range(3):
            fro2 += a[i, j] * a[i, j]
    lam2 = damping * damping * fro2
    if lam2 == 0.0:
        return 0.0, 0.0, 0.0, 1.0
    # m = a a^T + lam^2 I (symmetric positive definite), solved with cofactors
    m00 = a[0, 0] ** 2 + a[0, 1] ** 2 + a[0, 2] ** 2 + lam2
    m11 = a[1, 0] ** 2 + a[1, 1] ** 2 + a[1, 2] ** 2 + lam2
    m22 = a[2, 0] ** 2 + a[2, 1] ** 2 + a[2, 2] ** 2 + lam2
    m01 = a[0, 0] * a[1, 0] + a[0, 1] * a[1, 1] + a[0, 2] * a[1, 2]
    m02 = a[0, 0] * a[2, 0] + a[0, 1] * a[2, 1] + a[0, 2] * a[2, 2]
    m12 = a[1, 0] * a[2, 0] + a[1, 1] * a[2, 1] + a[1, 2] * a[2, 2]
    c00 = m11 * m22 - m12 * m12
    c01 = m12 * m02 - m01 * m22
    c02 = m01 * m12 - m11 * m02
    c11 = m00 * m22 - m02 * m02
    c12 = m02 * m01 - m00 * m12
    c22 = m00 * m11 - m01 * m01
    det = m00 * c00 + m01 * c01 + m02 * c02
    inv = 1.0 / det
    w0 = (c00 * v0 + c01 * v1 + c02 * v2) * inv
    w1 = (c01 * v0 + c11 * v1 + c12 * v2) * inv
    w2 = (c02 * v0 + c12 * v1 + c22 * v2) * inv
    x0 = a[0, 0] * w0 + a[1, 0] * w1 + a[2, 0] * w2
    x1 = a[0, 1] * w0 + a[1, 1] * w1 + a[2, 1] * w2
    x2 = a[0, 2] * w0 + a[1, 2] * w1 + a[2, 2] * w2
    return x0, x1, x2, 1.0
