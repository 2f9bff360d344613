"""Body moments about the c.g. as coefficients, with their exact deflection Jacobian.

Used by the trim solver and by the controllers' affine model (``g_f`` of eq. 18).
"""

from __future__ import annotations

import math

from ghvppc._jit import njit
from ghvppc.aero._kernel_generated import pieces_grad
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
    sa = math.sin(alpha)
    ca = math.cos(alpha)
    kx_c = xcg / c
    kx_b = xcg / b
    # pieces grouped by deflection: (lift, drag, side, roll, pitch, yaw)
    for j in range(3):
        if j == 0:
            il, idr, iy, ir, ip, iw = CL_DE, CD_DE, CY_DE, CLL_DE, CM_DE, CN_DE
        elif j == 1:
            il, idr, iy, ir, ip, iw = CL_DA, CD_DA, CY_DA, CLL_DA, CM_DA, CN_DA
        else:
            il, idr, iy, ir, ip, iw = -1, CD_DR, CY_DR, CLL_DR, CM_DR, CN_DR
        dcl = d_delta[il] if il >= 0 else 0.0
        jac[0, j] = d_delta[ir] * RAD2DEG
        # the transfer to the c.g. is linear: the same function maps the derivatives
        jm, jn = cg_transfer(d_delta[ip], d_delta[iw], dcl, d_delta[idr], d_delta[iy],
                             sa, ca, kx_c, kx_b)  # fmt: skip
        jac[1, j] = jm * RAD2DEG
        jac[2, j] = jn * RAD2DEG
    cm_cg, cn_cg = cg_transfer(cm, cn, cl_, cd, cy, sa, ca, kx_c, kx_b)
    return cll, cm_cg, cn_cg, cl_, cd, cy
