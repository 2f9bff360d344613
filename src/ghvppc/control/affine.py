"""The controllers' affine model of the attitude dynamics (paper eq. 18, Appendix A).

Everything is evaluated at the *measured* state with the *nominal* packed plant
parameters ``MP`` (the controller never sees the perturbed plant) and from the
same polynomial aero database as the plant (:mod:`ghvppc.vehicle.moments`).

Angle subsystem (ordering ``Theta = [alpha, beta, mu]``, ``omega = [q, r, p]``)::

    Theta_dot = g_s omega + f_s (+ Delta_s)

``g_s`` is eq. (A.3) (checked against the plant kinematics: it is correct for the
ordering ``[q, r, p]``).  ``f_s`` is the *known* nominal drift from the aerodynamic
forces and gravity (the paper lumps it into ``Delta_s``; using its nominal part is
better and consistent: ``Delta_s`` then only holds the true deviations)::

    q_w = (L - m g cos(gamma) cos(mu)) / (m V)
    r_w = (C_w + m g cos(gamma) sin(mu)) / (m V),   C_w = D sin(beta) + Y cos(beta)
    chi_dot_F = (L sin(mu) + C_w cos(mu)) / (m V cos(gamma))
    f_s = [-q_w / cos(beta),  r_w,  q_w tan(beta) + chi_dot_F sin(gamma)]

(the same expressions as :func:`ghvppc.vehicle.eom.derivative`).

Rate subsystem::

    omega_dot = g_f U + f_f (+ Delta_f),   U = [delta_e, delta_a, delta_r]

``g_f`` is the *exact* Jacobian of the nominal angular acceleration with respect to
the three deflections at the current state, i.e. the deflection Jacobian of the
moment coefficients about the c.g. (including the chord/span transfer terms
``x_cg/c (CD sin(alpha) + CL cos(alpha))`` and ``+x_cg/b CY``; the paper's
``-x_cg Y`` is a misprint) scaled by ``qbar S c / J_y``, ``qbar S b / J_z``,
``qbar S b / J_x`` and ordered ``[q, r, p]``.  The database is nonlinear in the
deflections (up to ``delta_r^7``), so ``f_f`` is defined as the remainder at the
current *actual* deflections ``delta_0``::

    f_f = omega_dot(x, delta_0) - g_f delta_0

which makes ``g_f U + f_f`` the exact first-order (local affine) expansion of the
nominal ``omega_dot`` about ``delta_0``; it contains the gyroscopic terms, the
alpha/beta/rate-dependent moments and the trim moment of the current deflections.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ghvppc._jit import njit
from ghvppc._layout import Layout, entry
from ghvppc.aero.kernels import N_PIECES
from ghvppc.vehicle.eom import (
    air_data,
    attitude_drift,
    attitude_gs,
    euler_rates,
    gravity_at,
    wind_axis_terms,
)
from ghvppc.vehicle.layout import (
    P_ALPHA_SCALE,
    P_B,
    P_C,
    P_GM,
    P_JX,
    P_JY,
    P_JZ,
    P_MASS,
    P_RE,
    P_S,
    P_XCG,
    S_ALPHA,
    S_BETA,
    S_DA,
    S_DE,
    S_DR,
    S_GAMMA,
    S_H,
    S_MU,
    S_P,
    S_Q,
    S_R,
    S_V,
)
from ghvppc.vehicle.moments import cg_moment_coefficients

__all__ = [
    "AFFINE_TRIG",
    "N_AFFINE_SCRATCH",
    "affine_model",
    "evaluate_affine",
    "gs_matrix",
    "gs_solve",
    "gs_solve_trig",
]

#: work space of :func:`affine_model` (no allocation per call); the trigonometric
#: entries are reused by :func:`gs_solve_trig`
AFFINE_SCRATCH = Layout(
    "affine-model scratch",
    [
        entry("AS_PIECES", "pieces", "1", "aero pieces", size=N_PIECES),
        entry(
            "AS_D_ALPHA",
            "d_pieces_d_alpha",
            "1",
            "d piece / d alpha_poly (per polynomial unit)",
            size=N_PIECES,
        ),
        entry(
            "AS_D_DELTA", "d_pieces_d_delta", "1/deg", "d piece / d its deflection", size=N_PIECES
        ),
        entry("AS_JAC", "jacobian", "1/rad", "d (Cl, Cm, Cn) / d delta (3x3 row-major)", size=9),
        entry("AS_SIN_ALPHA", "sin_alpha", "1", "sin(alpha)"),
        entry("AS_COS_ALPHA", "cos_alpha", "1", "cos(alpha)"),
        entry("AS_SIN_BETA", "sin_beta", "1", "sin(beta)"),
        entry("AS_COS_BETA", "cos_beta", "1", "cos(beta)"),
    ],
    size_const="N_AFFINE_SCRATCH",
)
# <layout AFFINE_SCRATCH>
AS_PIECES = 0  # 28 x pieces [1]
AS_D_ALPHA = 28  # 28 x d_pieces_d_alpha [1]
AS_D_DELTA = 56  # 28 x d_pieces_d_delta [1/deg]
AS_JAC = 84  # 9 x jacobian [1/rad]
AS_SIN_ALPHA = 93  # sin_alpha [1]
AS_COS_ALPHA = 94  # cos_alpha [1]
AS_SIN_BETA = 95  # sin_beta [1]
AS_COS_BETA = 96  # cos_beta [1]
N_AFFINE_SCRATCH = 97  # floats in affine-model scratch
# </layout>
AFFINE_SCRATCH.verify(globals())
#: offset of the stored ``sin(alpha)`` inside the scratch array (then cos alpha, sin beta, cos beta)
AFFINE_TRIG = AS_SIN_ALPHA


@njit(cache=True)
def gs_matrix(alpha, beta, gs):
    """Fill ``gs`` (3x3) with eq. (A.3) for ``omega = [q, r, p]``.

    Parameters
    ----------
    alpha, beta : float
        Angle of attack and sideslip, rad.
    gs : ndarray, shape (3, 3)
        Output.
    """
    g01, g02, g11, g12, g21, g22 = attitude_gs(
        math.sin(alpha), math.cos(alpha), math.sin(beta), 1.0 / math.cos(beta)
    )
    gs[0, 0] = 1.0
    gs[0, 1] = g01
    gs[0, 2] = g02
    gs[1, 0] = 0.0
    gs[1, 1] = g11
    gs[1, 2] = g12
    gs[2, 0] = 0.0
    gs[2, 1] = g21
    gs[2, 2] = g22


@njit(cache=True, inline="always")
def gs_solve_trig(sa, ca, sb, cb, y0, y1, y2):
    """:func:`gs_solve` from ``sin/cos`` of alpha and beta; returns ``(q, r, p)``."""
    r = -ca * y1 + sa * cb * y2
    p = sa * y1 + ca * cb * y2
    q = y0 + sb * y2
    return q, r, p


@njit(cache=True)
def gs_solve(alpha, beta, y0, y1, y2):
    """Solve ``g_s omega = y`` in closed form; returns ``(q, r, p)``.

    ``det g_s = -sec(beta)`` never vanishes for ``|beta| < 90 deg``; the inverse is
    ``r = -cos(alpha) y1 + sin(alpha) cos(beta) y2``,
    ``p = sin(alpha) y1 + cos(alpha) cos(beta) y2``, ``q = y0 + sin(beta) y2``.
    """
    return gs_solve_trig(
        math.sin(alpha), math.cos(alpha), math.sin(beta), math.cos(beta), y0, y1, y2
    )


@njit(cache=True)
def affine_model(x, MP, scratch, gs, fs, gf, ff):
    """Evaluate ``g_s, f_s, g_f, f_f`` of the affine model at the measured state.

    Parameters
    ----------
    x : ndarray, shape (18,)
        Measured state (its deflections x[12:15] are the expansion point).
    MP : ndarray
        Nominal packed plant parameters.
    scratch : ndarray, shape (>= N_AFFINE_SCRATCH,)
        Work space (no allocation per call).
    gs, gf : ndarray, shape (3, 3)
        Outputs, rows and columns in the orders ``[alpha, beta, mu] x [q, r, p]`` and
        ``[q, r, p] x [delta_e, delta_a, delta_r]``.
    fs, ff : ndarray, shape (3,)
        Outputs: angle drift (rad/s) and rate drift (rad/s^2).

    Returns
    -------
    tuple of float
        ``(mach, qbar)`` of the nominal atmosphere.
    """
    v = x[S_V]
    alpha = x[S_ALPHA]
    beta = x[S_BETA]
    mu = x[S_MU]
    gamma = x[S_GAMMA]
    p = x[S_P]
    q = x[S_Q]
    r = x[S_R]
    de = x[S_DE]
    da = x[S_DA]
    dr = x[S_DR]
    b = MP[P_B]
    c = MP[P_C]
    mach, qbar, _rho, _a = air_data(x)
    val = scratch[AS_PIECES : AS_PIECES + N_PIECES]
    dal = scratch[AS_D_ALPHA : AS_D_ALPHA + N_PIECES]
    ddl = scratch[AS_D_DELTA : AS_D_DELTA + N_PIECES]
    jac = scratch[AS_JAC : AS_JAC + 9].reshape((3, 3))
    v2 = 2.0 * v
    cll, cm_cg, cn_cg, cl_, cd, cy = cg_moment_coefficients(
        mach, alpha, beta, de, da, dr, p * b / v2, q * c / v2, r * b / v2,
        MP[P_ALPHA_SCALE], b, c, MP[P_XCG], val, dal, ddl, jac,
    )  # fmt: skip
    jx = MP[P_JX]
    jy = MP[P_JY]
    jz = MP[P_JZ]
    qs = qbar * MP[P_S]
    kq = qs * c / jy
    kr = qs * b / jz
    kp = qs * b / jx
    # nominal angular accelerations at the current deflections (the plant's equations)
    pdot, qdot, rdot = euler_rates(
        jx, jy, jz, p, q, r, qs * b * cll, qs * c * cm_cg, qs * b * cn_cg
    )
    for j in range(3):
        gf[0, j] = kq * jac[1, j]
        gf[1, j] = kr * jac[2, j]
        gf[2, j] = kp * jac[0, j]
    ff[0] = qdot - (gf[0, 0] * de + gf[0, 1] * da + gf[0, 2] * dr)
    ff[1] = rdot - (gf[1, 0] * de + gf[1, 1] * da + gf[1, 2] * dr)
    ff[2] = pdot - (gf[2, 0] * de + gf[2, 1] * da + gf[2, 2] * dr)

    sa = math.sin(alpha)
    ca = math.cos(alpha)
    sb = math.sin(beta)
    cb = math.cos(beta)
    inv_cb = 1.0 / cb
    g01, g02, g11, g12, g21, g22 = attitude_gs(sa, ca, sb, inv_cb)
    gs[0, 0] = 1.0
    gs[0, 1] = g01
    gs[0, 2] = g02
    gs[1, 0] = 0.0
    gs[1, 1] = g11
    gs[1, 2] = g12
    gs[2, 0] = 0.0
    gs[2, 1] = g21
    gs[2, 2] = g22
    scratch[AS_SIN_ALPHA] = sa
    scratch[AS_COS_ALPHA] = ca
    scratch[AS_SIN_BETA] = sb
    scratch[AS_COS_BETA] = cb
    # nominal force and gravity drift of the wind angles: the plant's own functions
    inv_v = 1.0 / v
    inv_mv = inv_v / MP[P_MASS]
    g, _rad = gravity_at(MP[P_GM], MP[P_RE], x[S_H])
    _dw, _cw, _lw, qw, rw, chi_force = wind_axis_terms(
        qs * cl_, qs * cd, qs * cy, 0.0, 0.0, 0.0, g, inv_v, inv_mv,
        math.cos(gamma), sb, cb, math.sin(mu), math.cos(mu),
    )  # fmt: skip
    fs[0], fs[1], fs[2] = attitude_drift(qw, rw, chi_force, sb, inv_cb, math.sin(gamma))
    return mach, qbar


def evaluate_affine(
    x: NDArray[np.float64], MP: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Python convenience wrapper of :func:`affine_model`.

    Parameters
    ----------
    x : ndarray, shape (18,)
        State.
    MP : ndarray
        Nominal packed plant parameters (``PlantParams.nominal().pack()``).

    Returns
    -------
    gs, fs, gf, ff : ndarray
        ``g_s`` (3, 3), ``f_s`` (3,), ``g_f`` (3, 3), ``f_f`` (3,).
    """
    scratch = np.empty(N_AFFINE_SCRATCH)
    gs = np.empty((3, 3))
    gf = np.empty((3, 3))
    fs = np.empty(3)
    ff = np.empty(3)
    affine_model(np.ascontiguousarray(x, dtype=np.float64), MP, scratch, gs, fs, gf, ff)
    return gs, fs, gf, ff
