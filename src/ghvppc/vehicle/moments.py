"""Body moments about the c.g. as coefficients, with their exact deflection Jacobian.

Used by the trim solver and by the controllers' affine model (``g_f`` of eq. 18).
"""

from __future__ import annotations

from ghvppc._jit import njit
from ghvppc._trig import sin_cos
from ghvppc.aero._kernel_generated import moments_jac_tuple, pieces_grad
from ghvppc.aero.kernels import (
    CD_DA,
    CD_DE,
    CD_DR,
    CL_DA,
    CL_DE,
    CLL_DA,
    CLL_DE,
    CLL_DR,
    CM_DA,
    CM_DE,
    CM_DR,
    CN_DA,
    CN_DE,
    CN_DR,
    CY_DA,
    CY_DE,
    CY_DR,
    RAD2DEG,
    assemble_totals,
)
from ghvppc.vehicle.eom import cg_transfer


@njit(cache=True, inline="always")
def _cg_jacobian(dd, o, sa, ca, kx_c, kx_b):
    """Rows (Cl_cg, Cm_cg, Cn_cg) x columns (e, a, r) of the deflection Jacobian, per rad.

    ``dd[o + i]`` is d(piece i)/d(its deflection, deg): the scratch array of
    :func:`cg_moment_coefficients` (``o = 0``).  The transfer to the c.g. is
    linear: :func:`cg_transfer` maps the derivatives (the rudder has no lift piece:
    its dCL/d delta_r is 0).  Returned row-major (9 floats).
    """
    jm0, jn0 = cg_transfer(dd[o + CM_DE], dd[o + CN_DE], dd[o + CL_DE], dd[o + CD_DE],
                           dd[o + CY_DE], sa, ca, kx_c, kx_b)  # fmt: skip
    jm1, jn1 = cg_transfer(dd[o + CM_DA], dd[o + CN_DA], dd[o + CL_DA], dd[o + CD_DA],
                           dd[o + CY_DA], sa, ca, kx_c, kx_b)  # fmt: skip
    jm2, jn2 = cg_transfer(dd[o + CM_DR], dd[o + CN_DR], 0.0, dd[o + CD_DR],
                           dd[o + CY_DR], sa, ca, kx_c, kx_b)  # fmt: skip
    return (
        dd[o + CLL_DE] * RAD2DEG, dd[o + CLL_DA] * RAD2DEG, dd[o + CLL_DR] * RAD2DEG,
        jm0 * RAD2DEG, jm1 * RAD2DEG, jm2 * RAD2DEG,
        jn0 * RAD2DEG, jn1 * RAD2DEG, jn2 * RAD2DEG,
    )  # fmt: skip


@njit(cache=True)
def cg_moment_coefficients(
    mach, alpha, beta, de, da, dr, phat, qhat, rhat, alpha_scale, b, c, xcg,
    val, d_alpha, d_delta, jac,
):  # fmt: skip
    """Moment coefficients about the c.g. and their Jacobian w.r.t. the deflections.

    Returns ``(Cl_cg, Cm_cg, Cn_cg, CL, CD, CY)`` where the body moments are
    ``L = qbar S b Cl_cg``, ``M = qbar S c Cm_cg``, ``N = qbar S b Cn_cg``:

    * ``Cl_cg = Cl``
    * ``Cm_cg = Cm + (x_cg / c) (CD sin(alpha) + CL cos(alpha))``
    * ``Cn_cg = Cn + (x_cg / b) CY``

    ``jac[i, j]`` = d(row i of Cl_cg, Cm_cg, Cn_cg)/d(delta_j), j = e, a, r, per
    rad.  Angles in rad; ``val, d_alpha, d_delta`` are scratch arrays of 28.
    """
    pieces_grad(mach, alpha * alpha_scale, de * RAD2DEG, da * RAD2DEG, dr * RAD2DEG,
                val, d_alpha, d_delta)  # fmt: skip
    cl_, cd, cy, cll, cm, cn = assemble_totals(val, beta, phat, qhat, rhat)
    sa, ca = sin_cos(alpha)
    kx_c = xcg / c
    kx_b = xcg / b
    jt = _cg_jacobian(d_delta, 0, sa, ca, kx_c, kx_b)
    for i in range(jac.shape[0]):
        for j in range(jac.shape[1]):
            jac[i, j] = jt[i * jac.shape[1] + j]
    cm_cg, cn_cg = cg_transfer(cm, cn, cl_, cd, cy, sa, ca, kx_c, kx_b)
    return cll, cm_cg, cn_cg, cl_, cd, cy


@njit(cache=True, inline="always")
def cg_moments_jacobian(
    mach, alpha, beta, de, da, dr, phat, qhat, rhat, alpha_scale, b, c, xcg, sa, ca
):  # fmt: skip
    """:func:`cg_moment_coefficients` from scalars only, for the controllers' hot path.

    No array crosses the call (an array argument costs reference counting and a
    slower call): the totals and their deflection Jacobian come from the generated
    ``moments_jac_tuple`` (the same polynomials as the 28 pieces, arranged for one
    evaluation: merged deflection-free terms, one polynomial per deflection power
    shared by value and Jacobian; equal to the piece sums to round-off), and
    ``sa, ca = sin(alpha), cos(alpha)`` are the caller's.  The same transfer as
    :func:`cg_moment_coefficients`, whose Jacobian it returns flattened.

    Returns
    -------
    tuple of float
        ``(Cl_cg, Cm_cg, Cn_cg, CL, CD, CY, j00, j01, j02, j10, j11, j12, j20, j21, j22)``
        with ``jIJ = jac[I, J]`` of :func:`cg_moment_coefficients`.
    """
    (cl_, cd, cy, cll, cm, cn,
     l_e, d_e, y_e, ll_e, m_e, n_e,
     l_a, d_a, y_a, ll_a, m_a, n_a,
     _l_r, d_r, y_r, ll_r, m_r, n_r) = moments_jac_tuple(
        mach, alpha * alpha_scale, de * RAD2DEG, da * RAD2DEG, dr * RAD2DEG,
        beta, phat, qhat, rhat,
    )  # fmt: skip
    kx_c = xcg / c
    kx_b = xcg / b
    # the transfer to the c.g. is linear: cg_transfer maps the derivatives too
    jm0, jn0 = cg_transfer(m_e, n_e, l_e, d_e, y_e, sa, ca, kx_c, kx_b)
    jm1, jn1 = cg_transfer(m_a, n_a, l_a, d_a, y_a, sa, ca, kx_c, kx_b)
    jm2, jn2 = cg_transfer(m_r, n_r, 0.0, d_r, y_r, sa, ca, kx_c, kx_b)
    cm_cg, cn_cg = cg_transfer(cm, cn, cl_, cd, cy, sa, ca, kx_c, kx_b)
    return (
        cll, cm_cg, cn_cg, cl_, cd, cy,
        ll_e * RAD2DEG, ll_a * RAD2DEG, ll_r * RAD2DEG,
        jm0 * RAD2DEG, jm1 * RAD2DEG, jm2 * RAD2DEG,
        jn0 * RAD2DEG, jn1 * RAD2DEG, jn2 * RAD2DEG,
    )  # fmt: skip
