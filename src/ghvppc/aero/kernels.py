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
from ghvppc._layout import Layout, entry
from ghvppc.aero._kernel_generated import (
    FOLD_TAG,
    N_AERO_WORK,
    N_FOLD_COLUMNS,
    N_MONO,
    fold_constants,
    fold_deflections,
)
from ghvppc.aero._kernel_generated import folded_columns as folded_columns
from ghvppc.aero._kernel_generated import pieces as eval_pieces
from ghvppc.aero._kernel_generated import pieces_grad as eval_pieces_grad  # noqa: F401  (re-export)
from ghvppc.aero.layout import CD_ALPHA as CD_ALPHA
from ghvppc.aero.layout import CD_DA as CD_DA
from ghvppc.aero.layout import CD_DE as CD_DE
from ghvppc.aero.layout import CD_DR as CD_DR

# piece and total indices: declared in ghvppc.aero.layout (re-exported here)
from ghvppc.aero.layout import CL_ALPHA as CL_ALPHA
from ghvppc.aero.layout import CL_DA as CL_DA
from ghvppc.aero.layout import CL_DE as CL_DE
from ghvppc.aero.layout import CLL_BETA as CLL_BETA
from ghvppc.aero.layout import CLL_DA as CLL_DA
from ghvppc.aero.layout import CLL_DE as CLL_DE
from ghvppc.aero.layout import CLL_DR as CLL_DR
from ghvppc.aero.layout import CLL_P as CLL_P
from ghvppc.aero.layout import CLL_R as CLL_R
from ghvppc.aero.layout import CM_ALPHA as CM_ALPHA
from ghvppc.aero.layout import CM_DA as CM_DA
from ghvppc.aero.layout import CM_DE as CM_DE
from ghvppc.aero.layout import CM_DR as CM_DR
from ghvppc.aero.layout import CM_Q as CM_Q
from ghvppc.aero.layout import CN_BETA as CN_BETA
from ghvppc.aero.layout import CN_DA as CN_DA
from ghvppc.aero.layout import CN_DE as CN_DE
from ghvppc.aero.layout import CN_DR as CN_DR
from ghvppc.aero.layout import CN_P as CN_P
from ghvppc.aero.layout import CN_R as CN_R
from ghvppc.aero.layout import CY_BETA as CY_BETA
from ghvppc.aero.layout import CY_DA as CY_DA
from ghvppc.aero.layout import CY_DE as CY_DE
from ghvppc.aero.layout import CY_DR as CY_DR
from ghvppc.aero.layout import N_PIECES as N_PIECES
from ghvppc.aero.layout import N_TOTALS as N_TOTALS
from ghvppc.aero.layout import T_CD as T_CD
from ghvppc.aero.layout import T_CL as T_CL
from ghvppc.aero.layout import T_CLL as T_CLL
from ghvppc.aero.layout import T_CM as T_CM
from ghvppc.aero.layout import T_CN as T_CN
from ghvppc.aero.layout import T_CY as T_CY

#: alpha enters the polynomials in degrees: alpha_poly = ALPHA_SCALE_DEG * alpha[rad].
ALPHA_SCALE_DEG = 180.0 / math.pi
#: The factor of the paper author's published MATLAB code (cal_F_M.m): 5 * alpha[rad].
ALPHA_SCALE_PAPER = 5.0
RAD2DEG = 180.0 / math.pi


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


#: the work array of the folded aero kernels (:func:`ensure_fold`)
AERO_WORK = Layout(
    "aero work array",
    [
        entry("AW_TAG", "tag", "1", "FOLD_TAG once the matrix is filled (anything else: empty)"),
        entry("AW_DE", "delta_e", "deg", "left elevon the deflection entries were folded for"),
        entry("AW_DA", "delta_a", "deg", "right elevon the deflection entries were folded for"),
        entry("AW_DR", "delta_r", "deg", "rudder the deflection entries were folded for"),
        entry(
            "AW_MATRIX",
            "matrix",
            "1",
            "folded coefficients, N_MONO x 16 row-major",
            size=N_MONO * N_FOLD_COLUMNS,
        ),  # fmt: skip
    ],
    size_const="N_AERO_WORK_LAYOUT",
)
# <layout AERO_WORK>
AW_TAG = 0  # tag [1]
AW_DE = 1  # delta_e [deg]
AW_DA = 2  # delta_a [deg]
AW_DR = 3  # delta_r [deg]
AW_MATRIX = 4  # 352 x matrix [1]
N_AERO_WORK_LAYOUT = 356  # floats in aero work array
# </layout>
AERO_WORK.verify(globals())


@njit(cache=True, inline="always")
def reset_work(w):
    """Mark the work array empty (the next :func:`ensure_fold` refills it)."""
    w[AW_TAG] = np.nan


@njit(cache=True, inline="always")
def ensure_fold(w, de, da, dr):
    """Make the folded matrix in the work array ``w`` current for deflections (deg).

    The deflections are held over an RK step (ideal actuator), so the 17 deflection
    pieces are folded into the (Mach, alpha) polynomial coefficients once per new
    set of deflections, not once per stage.  ``w`` (length :data:`N_AERO_WORK`) is a
    cache, not state: the matrix is a pure function of the deflections, so results
    do not depend on what ``w`` held before (a fresh array is filled on first use).
    """
    if w.shape[0] < N_AERO_WORK:
        raise ValueError("aero work array too short (need N_AERO_WORK entries)")
    if w[AW_TAG] != FOLD_TAG:
        fold_constants(w)
        fold_deflections(de, da, dr, w)
    elif w[AW_DE] != de or w[AW_DA] != da or w[AW_DR] != dr:
        fold_deflections(de, da, dr, w)


@njit(cache=True, inline="always")
def folded_totals(w, mach, alpha_poly, beta, phat, qhat, rhat):
    """The six totals from the folded matrix (see :func:`ensure_fold`).

    Same units as :func:`assemble_totals`; returns ``(CL, CD, CY, Cl, Cm, Cn)``.
    """
    c = folded_columns(w, mach, alpha_poly)
    cy = c[2] + c[3] * beta
    cll = c[4] + c[5] * beta + c[6] * phat + c[7] * rhat
    cm = c[8] + c[9] * qhat
    cn = c[10] + c[11] * beta + c[12] * phat + c[13] * rhat
    return c[0], c[1], cy, cll, cm, cn


@njit(cache=True)
def totals_array(
    mach, alpha, beta, de, da, dr, p, q, r, velocity, b, c, alpha_scale, out
):  # fmt: skip
    """Vectorised totals for the public API: inputs are 1-D arrays (SI, rad).

    ``out`` has shape (n, N_TOTALS) in the order of ``TOTALS`` (CL, CD, CY, Cl, Cm, Cn).
    """
    pc = np.empty(N_PIECES)
    for j in range(mach.shape[0]):
        eval_pieces(
            mach[j], alpha[j] * alpha_scale, de[j] * RAD2DEG, da[j] * RAD2DEG, dr[j] * RAD2DEG, pc
        )  # fmt: skip
        v2 = 2.0 * velocity[j]
        t = assemble_totals(pc, beta[j], p[j] * b / v2, q[j] * c / v2, r[j] * b / v2)
        for k in range(N_TOTALS):
            out[j, k] = t[k]


@njit(cache=True)
def pieces_array(mach, alpha, de, da, dr, alpha_scale, out):
    """Vectorised piece values (inputs in SI/rad), ``out`` shape (n, N_PIECES)."""
    pc = np.empty(N_PIECES)
    for j in range(mach.shape[0]):
        eval_pieces(
            mach[j], alpha[j] * alpha_scale, de[j] * RAD2DEG, da[j] * RAD2DEG, dr[j] * RAD2DEG, pc
        )  # fmt: skip
        for k in range(N_PIECES):
            out[j, k] = pc[k]
