"""Compiled evaluation of the polynomial aero database.

The piece kernels ``eval_pieces`` and ``eval_pieces_grad`` are generated from
the packaged JSON by :mod:`ghvppc.aero.codegen` (a test keeps them in sync).

Units inside the polynomials: Mach, alpha in degrees (or the model's alpha
scale, see :data:`ALPHA_SCALE_DEG`), deflections in degrees; beta in radians and
the non-dimensional rates p b/(2V), q c/(2V), r b/(2V) multiply whole pieces.
"""

from __future__ import annotations

import math

import numpy as np

from ghvppc._jit import njit
from ghvppc.aero._kernel_generated import pieces as eval_pieces
from ghvppc.aero._kernel_generated import pieces_grad as eval_pieces_grad  # noqa: F401  (re-export)

#: alpha enters the polynomials in degrees: alpha_poly = ALPHA_SCALE_DEG * alpha[rad].
ALPHA_SCALE_DEG = 180.0 / math.pi
#: The factor of the paper author's published MATLAB code (cal_F_M.m): 5 * alpha[rad].
ALPHA_SCALE_PAPER = 5.0
RAD2DEG = 180.0 / math.pi

# Piece indices (must match database.PIECE_NAMES; a unit test checks it).
CL_ALPHA, CL_DE, CL_DA = 0, 1, 2
CD_ALPHA, CD_DE, CD_DA, CD_DR = 3, 4, 5, 6
CY_BETA, CY_DE, CY_DA, CY_DR = 7, 8, 9, 10
CLL_BETA, CLL_DE, CLL_DA, CLL_DR, CLL_P, CLL_R = 11, 12, 13, 14, 15, 16
CM_ALPHA, CM_DE, CM_DA, CM_DR, CM_Q = 17, 18, 19, 20, 21
CN_BETA, CN_DE, CN_DA, CN_DR, CN_P, CN_R = 22, 23, 24, 25, 26, 27
N_PIECES = 28

# Totals order.
T_CL, T_CD, T_CY, T_CLL, T_CM, T_CN = 0, 1, 2, 3, 4, 5


@njit(cache=True, inline="always")
def assemble_totals(pc, beta, phat, qhat, rhat):
    """Assemble the six totals from the 28 piece values.

    ``phat = p b/(2V)``, ``qhat = q c/(2V)``, ``rhat = r b/(2V)``; beta in rad.
    Returns ``(CL, CD, CY, Cl, Cm, Cn)``.
    """
    # The elevon pairs are summed first: the antisymmetric left/right pieces then
    # cancel exactly for equal deflections, before the small beta/rate terms enter.
    cl_ = pc[CL_ALPHA] + (pc[CL_DE] + pc[CL_DA])
    cd = pc[CD_ALPHA] + (pc[CD_DE] + pc[CD_DA]) + pc[CD_DR]
    cy = pc[CY_BETA] * beta + (pc[CY_DE] + pc[CY_DA]) + pc[CY_DR]
    cll = (
        pc[CLL_BETA] * beta
        + (pc[CLL_DE] + pc[CLL_DA])
        + pc[CLL_DR]
        + pc[CLL_P] * phat
        + pc[CLL_R] * rhat
    )
    cm = pc[CM_ALPHA] + (pc[CM_DE] + pc[CM_DA]) + pc[CM_DR] + pc[CM_Q] * qhat
    cn = (
        pc[CN_BETA] * beta + (pc[CN_DE] + pc[CN_DA]) + pc[CN_DR] + pc[CN_P] * phat + pc[CN_R] * rhat
    )
    return cl_, cd, cy, cll, cm, cn


@njit(cache=True)
def totals_array(
    mach, alpha, beta, de, da, dr, p, q, r, velocity, b, c, alpha_scale, out
):  # fmt: skip
    """Vectorised totals for the public API: inputs are 1-D arrays (SI, rad).

    ``out`` has shape (n, 6) in the order CL, CD, CY, Cl, Cm, Cn.
    """
    pc = np.empty(N_PIECES)
    for j in range(mach.shape[0]):
        eval_pieces(
            mach[j], alpha[j] * alpha_scale, de[j] * RAD2DEG, da[j] * RAD2DEG, dr[j] * RAD2DEG, pc
        )  # fmt: skip
        v2 = 2.0 * velocity[j]
        t = assemble_totals(pc, beta[j], p[j] * b / v2, q[j] * c / v2, r[j] * b / v2)
        for k in range(6):
            out[j, k] = t[k]


@njit(cache=True)
def pieces_array(mach, alpha, de, da, dr, alpha_scale, out):
    """Vectorised piece values (inputs in SI/rad), ``out`` shape (n, 28)."""
    pc = np.empty(N_PIECES)
    for j in range(mach.shape[0]):
        eval_pieces(
            mach[j], alpha[j] * alpha_scale, de[j] * RAD2DEG, da[j] * RAD2DEG, dr[j] * RAD2DEG, pc
        )  # fmt: skip
        for k in range(N_PIECES):
            out[j, k] = pc[k]
