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

__all__ = [
    "det3",
    "det3_s",
    "rcond3",
    "rcond3_s",
    "solve3",
    "solve3_regularised",
    "solve3_regularised_s",
    "solve3_s",
]


@njit(cache=True, inline="always")
def det3_s(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    """Determinant of the 3x3 matrix given by its entries (row-major)."""
    return (
        a00 * (a11 * a22 - a12 * a21)
        - a01 * (a10 * a22 - a12 * a20)
        + a02 * (a10 * a21 - a11 * a20)
    )


@njit(cache=True, inline="always")
def det3(a):
    """Determinant of a 3x3 array."""
    return det3_s(a[0, 0], a[0, 1], a[0, 2], a[1, 0], a[1, 1], a[1, 2], a[2, 0], a[2, 1], a[2, 2])


@njit(cache=True, inline="always")
def rcond3_s(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    """:func:`rcond3` of the matrix given by its entries (row-major)."""
    n0 = math.sqrt(a00**2 + a01**2 + a02**2)
    n1 = math.sqrt(a10**2 + a11**2 + a12**2)
    n2 = math.sqrt(a20**2 + a21**2 + a22**2)
    den = n0 * n1 * n2
    if den == 0.0:
        return 0.0
    return abs(det3_s(a00, a01, a02, a10, a11, a12, a20, a21, a22)) / den


@njit(cache=True)
def rcond3(a):
    """Cheap reciprocal-condition estimate ``|det a| / prod_i ||row_i||`` (Hadamard ratio).

    It lies in [0, 1]; 1 for orthogonal rows, 0 for a singular matrix, and it is
    invariant to row scaling (the rows of ``g_f`` have different units per axis).
    """
    return rcond3_s(a[0, 0], a[0, 1], a[0, 2], a[1, 0], a[1, 1], a[1, 2], a[2, 0], a[2, 1], a[2, 2])


@njit(cache=True, inline="always")
def solve3_s(a00, a01, a02, a10, a11, a12, a20, a21, a22, v0, v1, v2):
    """:func:`solve3` of the matrix given by its entries (row-major)."""
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    c10 = a02 * a21 - a01 * a22
    c11 = a00 * a22 - a02 * a20
    c12 = a01 * a20 - a00 * a21
    c20 = a01 * a12 - a02 * a11
    c21 = a02 * a10 - a00 * a12
    c22 = a00 * a11 - a01 * a10
    det = a00 * c00 + a01 * c01 + a02 * c02
    inv = 1.0 / det
    x0 = (c00 * v0 + c10 * v1 + c20 * v2) * inv
    x1 = (c01 * v0 + c11 * v1 + c21 * v2) * inv
    x2 = (c02 * v0 + c12 * v1 + c22 * v2) * inv
    return x0, x1, x2


@njit(cache=True)
def solve3(a, v0, v1, v2):
    """Solve ``a x = v`` by cofactors (Cramer); returns ``(x0, x1, x2)``."""
    return solve3_s(
        a[0, 0], a[0, 1], a[0, 2], a[1, 0], a[1, 1], a[1, 2], a[2, 0], a[2, 1], a[2, 2],
        v0, v1, v2,
    )  # fmt: skip


@njit(cache=True, inline="always")
def solve3_regularised_s(
    a00, a01, a02, a10, a11, a12, a20, a21, a22, v0, v1, v2, rcond_min, damping
):  # fmt: skip
    """:func:`solve3_regularised` of the matrix given by its entries (row-major).

    The scalar form that the controllers' hot path inlines: no 3x3 array per sample.
    """
    if rcond3_s(a00, a01, a02, a10, a11, a12, a20, a21, a22) >= rcond_min:
        x0, x1, x2 = solve3_s(a00, a01, a02, a10, a11, a12, a20, a21, a22, v0, v1, v2)
        return x0, x1, x2, 0.0
    # ||a||_F^2, summed row by row
    fro2 = 0.0
    fro2 += a00 * a00
    fro2 += a01 * a01
    fro2 += a02 * a02
    fro2 += a10 * a10
    fro2 += a11 * a11
    fro2 += a12 * a12
    fro2 += a20 * a20
    fro2 += a21 * a21
    fro2 += a22 * a22
    lam2 = damping * damping * fro2
    if lam2 == 0.0:
        return 0.0, 0.0, 0.0, 1.0
    # m = a a^T + lam^2 I (symmetric positive definite), solved with cofactors
    m00 = a00**2 + a01**2 + a02**2 + lam2
    m11 = a10**2 + a11**2 + a12**2 + lam2
    m22 = a20**2 + a21**2 + a22**2 + lam2
    m01 = a00 * a10 + a01 * a11 + a02 * a12
    m02 = a00 * a20 + a01 * a21 + a02 * a22
    m12 = a10 * a20 + a11 * a21 + a12 * a22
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
    x0 = a00 * w0 + a10 * w1 + a20 * w2
    x1 = a01 * w0 + a11 * w1 + a21 * w2
    x2 = a02 * w0 + a12 * w1 + a22 * w2
    return x0, x1, x2, 1.0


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
    return solve3_regularised_s(
        a[0, 0], a[0, 1], a[0, 2], a[1, 0], a[1, 1], a[1, 2], a[2, 0], a[2, 1], a[2, 2],
        v0, v1, v2, rcond_min, damping,
    )  # fmt: skip
