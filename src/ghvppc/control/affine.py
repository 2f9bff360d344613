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

import numpy as np
from numpy.typing import NDArray

from ghvppc._jit import njit
from ghvppc._layout import Layout, entry
from ghvppc._trig import sin_cos
from ghvppc.atmosphere.us76 import density_and_sound_speed
from ghvppc.vehicle.eom import (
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
    PT_A,
    PT_COS_ALPHA,
    PT_COS_BETA,
    PT_COS_GAMMA,
    PT_COS_MU,
    PT_RHO,
    PT_SIN_ALPHA,
    PT_SIN_BETA,
    PT_SIN_GAMMA,
    PT_SIN_MU,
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
from ghvppc.vehicle.moments import cg_moments_jacobian

__all__ = [
    "AFFINE_TRIG",
    "N_AFFINE_SCRATCH",
    "affine_model",
    "affine_terms",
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
        entry("AS_SIN_ALPHA", "sin_alpha", "1", "sin(alpha)"),
        entry("AS_COS_ALPHA", "cos_alpha", "1", "cos(alpha)"),
        entry("AS_SIN_BETA", "sin_beta", "1", "sin(beta)"),
        entry("AS_COS_BETA", "cos_beta", "1", "cos(beta)"),
    ],
    size_const="N_AFFINE_SCRATCH",
)
# <layout AFFINE_SCRATCH>
AS_SIN_ALPHA = 0  # sin_alpha [1]
AS_COS_ALPHA = 1  # cos_alpha [1]
AS_SIN_BETA = 2  # sin_beta [1]
AS_COS_BETA = 3  # cos_beta [1]
N_AFFINE_SCRATCH = 4  # floats in affine-model scratch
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
    sa, ca = sin_cos(alpha)
    sb, cb = sin_cos(beta)
    g01, g02, g11, g12, g21, g22 = attitude_gs(sa, ca, sb, 1.0 / cb)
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
    sa, ca = sin_cos(alpha)
    sb, cb = sin_cos(beta)
    return gs_solve_trig(sa, ca, sb, cb, y0, y1, y2)


@njit(cache=True, inline="always")
def affine_terms(x, MP, pt=None):
    """The affine model at the measured state as scalars (the controllers' hot path).

    Inlined into the caller and passing no array on, so nothing is reference-counted
    or reshaped per sample.  :func:`affine_model` writes the same values to arrays.

    Parameters
    ----------
    x : ndarray, shape (18,)
        Measured state (its deflections are the expansion point).
    MP : ndarray
        Nominal packed plant parameters.
    pt : ndarray or None
        The sample point of ``x`` (layout :data:`ghvppc.vehicle.layout.SAMPLE_POINT`:
        ``sin``/``cos`` of alpha, beta, gamma, mu and the nominal US76 density and
        speed of sound), as the simulation loop hands it to a point-taking controller
        step; ``None`` (a literal: numba prunes the other branch) evaluates it here.
        The same floats either way.

    Returns
    -------
    tuple of float
        ``(gf00, gf01, gf02, gf10, gf11, gf12, gf20, gf21, gf22, ff0, ff1, ff2,
        fs0, fs1, fs2, sin_alpha, cos_alpha, sin_beta, cos_beta, mach, qbar)``:
        ``g_f`` row-major, ``f_f``, ``f_s`` (see :func:`affine_model`; ``g_s`` follows
        from the four trigonometric values, :func:`gs_solve_trig`).
    """
    if pt is None:
        rho, a_snd = density_and_sound_speed(x[S_H])
        sa, ca = sin_cos(x[S_ALPHA])
    else:
        rho = pt[PT_RHO]
        a_snd = pt[PT_A]
        sa = pt[PT_SIN_ALPHA]
        ca = pt[PT_COS_ALPHA]
    v = x[S_V]
    alpha = x[S_ALPHA]
    beta = x[S_BETA]
    h = x[S_H]
    p = x[S_P]
    q = x[S_Q]
    r = x[S_R]
    de = x[S_DE]
    da = x[S_DA]
    dr = x[S_DR]
    b = MP[P_B]
    c = MP[P_C]
    mach = v / a_snd
    qbar = 0.5 * rho * v * v
    v2 = 2.0 * v
    cll, cm_cg, cn_cg, cl_, cd, cy, j00, j01, j02, j10, j11, j12, j20, j21, j22 = (
        cg_moments_jacobian(
            mach, alpha, beta, de, da, dr, p * b / v2, q * c / v2, r * b / v2,
            MP[P_ALPHA_SCALE], b, c, MP[P_XCG], sa, ca,
        )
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
    # rows [q, r, p] <- Jacobian rows (Cm, Cn, Cl)
    g00 = kq * j10
    g01 = kq * j11
    g02 = kq * j12
    g10 = kr * j20
    g11 = kr * j21
    g12 = kr * j22
    g20 = kp * j00
    g21 = kp * j01
    g22 = kp * j02
    ff0 = qdot - (g00 * de + g01 * da + g02 * dr)
    ff1 = rdot - (g10 * de + g11 * da + g12 * dr)
    ff2 = pdot - (g20 * de + g21 * da + g22 * dr)
    # sin and cos of each angle as the sample point has them (ghvppc._trig.sin_cos)
    if pt is None:
        sb, cb = sin_cos(beta)
        sg, cg = sin_cos(x[S_GAMMA])
        smu, cmu = sin_cos(x[S_MU])
    else:
        sb = pt[PT_SIN_BETA]
        cb = pt[PT_COS_BETA]
        sg = pt[PT_SIN_GAMMA]
        cg = pt[PT_COS_GAMMA]
        smu = pt[PT_SIN_MU]
        cmu = pt[PT_COS_MU]
    inv_cb = 1.0 / cb
    # nominal force and gravity drift of the wind angles: the plant's own functions
    inv_v = 1.0 / v
    inv_mv = inv_v / MP[P_MASS]
    g, _rad = gravity_at(MP[P_GM], MP[P_RE], h)
    _dw, _cw, _lw, qw, rw, chi_force = wind_axis_terms(
        qs * cl_, qs * cd, qs * cy, 0.0, 0.0, 0.0, g, inv_v, inv_mv,
        cg, sb, cb, smu, cmu,
    )  # fmt: skip
    fs0, fs1, fs2 = attitude_drift(qw, rw, chi_force, sb, inv_cb, sg)
    return (
        g00, g01, g02, g10, g11, g12, g20, g21, g22, ff0, ff1, ff2, fs0, fs1, fs2,
        sa, ca, sb, cb, mach, qbar,
    )  # fmt: skip


@njit(cache=True)
def affine_model(x, MP, scratch, gs, fs, gf, ff):
    """Evaluate ``g_s, f_s, g_f, f_f`` of the affine model at the measured state.

    The array form of :func:`affine_terms` (same values).

    Parameters
    ----------
    x : ndarray, shape (18,)
        Measured state (its deflections x[12:15] are the expansion point).
    MP : ndarray
        Nominal packed plant parameters.
    scratch : ndarray, shape (>= N_AFFINE_SCRATCH,)
        Receives ``sin/cos`` of alpha and beta (for :func:`gs_solve_trig`).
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
    t = affine_terms(x, MP)
    for i in range(gf.shape[0]):
        for j in range(gf.shape[1]):
            gf[i, j] = t[i * gf.shape[1] + j]
    for k in range(3):
        ff[k] = t[9 + k]
        fs[k] = t[12 + k]
    sa, ca, sb, cb = t[15], t[16], t[17], t[18]
    g01, g02, g11, g12, g21, g22 = attitude_gs(sa, ca, sb, 1.0 / cb)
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
    return t[19], t[20]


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
