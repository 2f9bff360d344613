"""Equations of motion of the winged-cone GHV (compiled, written once).

Twelve rigid-body states ``V, gamma, chi, h, x, y, alpha, beta, mu, p, q, r``
(wind-axis translational form, body-axis rotational form) plus the actuator
states, see :mod:`ghvppc.vehicle.layout`.  The derivation of every line is in
``docs/model.md``.

Conventions
-----------
* CD and CL are stability-axis coefficients, CY a body-axis side force.  They
  are rotated exactly into wind axes: wind drag ``D_w = D cos(beta) - Y sin(beta)``,
  cross-wind force ``C_w = D sin(beta) + Y cos(beta)``, lift ``L``.  The same
  ``C_w`` enters the gamma, chi, beta and mu equations.
* Moments about the c.g. from the moment reference centre, x_cg positive aft:
  ``M = qbar S c Cm + x_cg (D sin(alpha) + L cos(alpha))`` and
  ``N = qbar S b Cn + x_cg Y`` (K2005, TM-102610; the paper prints ``- x_cg Y``).
* External disturbances: ``F_D`` acts along the drag direction, ``F_Y`` along the
  cross-wind axis, ``F_L`` along the lift direction (paper eq. 1); ``M_x, M_y, M_z``
  are body-axis moments.
"""

from __future__ import annotations

import math

import numpy as np

from ghvppc._jit import njit
from ghvppc._layout import Layout, entry
from ghvppc._trig import sin_cos
from ghvppc.actuators.layout import (
    N_ACT_STATE,
    P_ACT_LIMIT,
    P_ACT_ORDER,
    P_ACT_RATE,
    P_ACT_TAU,
    P_ACT_WN,
    P_ACT_ZETA,
)
from ghvppc.actuators.servo import actuator_sample, servo_rates
from ghvppc.aero.kernels import N_AERO_WORK, RAD2DEG, ensure_fold, folded_totals
from ghvppc.aero.kernels import reset_work as reset_aero_work
from ghvppc.atmosphere.us76 import (
    density_and_sound_speed,
    density_and_sound_speed_inline,
    sound_speed_inline,
)
from ghvppc.vehicle.layout import (
    CH_FD,
    CH_FL,
    CH_FY,
    CH_MX,
    CH_MY,
    CH_MZ,
    D_AMPLITUDE,
    D_CHANNEL,
    D_DURATION,
    D_FREQ,
    D_KIND,
    D_PHASE,
    D_T0,
    K_HALFSINE,
    K_PULSE,
    K_SINE,
    K_STEP,
    N_PLANT,
    N_POINT,
    N_UT,
    P_ALPHA_SCALE,
    P_B,
    P_C,
    P_EARTH,
    P_GM,
    P_JX,
    P_JY,
    P_JZ,
    P_MASS,
    P_RE,
    P_S,
    P_UNC,
    P_UNC_VARYING,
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
    S_CHI,
    S_DA,
    S_DA_DOT,
    S_DE,
    S_DE_DOT,
    S_DR,
    S_DR_DOT,
    S_GAMMA,
    S_H,
    S_MU,
    S_P,
    S_Q,
    S_R,
    S_V,
    S_X,
    U_CD,
    U_CL,
    U_CLL,
    U_CM,
    U_CN,
    U_CY,
    U_JX,
    U_JY,
    U_JZ,
    U_MASS,
    U_QBAR,
    UT_ACOS,
    UT_ASIN,
    UT_C,
)

#: the plant derivative's work array: caches and the sample point (results never depend
#: on its contents on entry)
PLANT_WORK = Layout(
    "plant work array",
    [
        entry(
            "PW_AERO",
            "aero",
            "1",
            "the aero work array (ghvppc.aero.kernels.AERO_WORK: folded matrix and its key)",
            size=N_AERO_WORK,
        ),
        entry("PW_T", "t", "s", "time the harmonics below were evaluated at (NaN: none)"),
        entry("PW_HS", "hs", "1", "sum_k sin(k t/2) at PW_T (harmonics)"),
        entry("PW_HC", "hc", "1", "sum_k cos(k t/2) at PW_T (harmonics)"),
        entry(
            "PW_POINT",
            "point",
            "1",
            "the sample point of the state being differentiated (SAMPLE_POINT)",
            size=N_POINT,
        ),
    ],
    size_const="N_WORK",
)
# <layout PLANT_WORK>
PW_AERO = 0  # 356 x aero [1]
PW_T = 356  # t [s]
PW_HS = 357  # hs [1]
PW_HC = 358  # hc [1]
PW_POINT = 359  # 10 x point [1]
N_WORK = 369  # floats in plant work array
# </layout>
PLANT_WORK.verify(globals())


def new_work() -> np.ndarray:
    """A work array for :func:`derivative` / :func:`forces_moments` (NaN-filled)."""
    return np.full(N_WORK, np.nan)


@njit(cache=True, inline="always")
def reset_work(w):
    """Mark the work array's caches empty (the folded aero matrix and the harmonics)."""
    reset_aero_work(w)
    w[PW_T] = np.nan


@njit(cache=True, inline="always")
def harmonics(t):
    """``(sum_k sin(k theta), sum_k cos(k theta))`` for k = 1..4, theta = t/2.

    Eq. (28)'s frequencies 0.5, 1, 1.5, 2 rad/s are the first four harmonics of
    0.5 rad/s, so one sine and one cosine give all of them (angle addition).
    """
    th = 0.5 * t
    s1 = math.sin(th)
    c1 = math.cos(th)
    c2 = c1 * c1 - s1 * s1
    s2 = 2.0 * s1 * c1
    c3 = c2 * c1 - s2 * s1
    s3 = s2 * c1 + c2 * s1
    c4 = c2 * c2 - s2 * s2
    s4 = 2.0 * s2 * c2
    return s1 + s2 + s3 + s4, c1 + c2 + c3 + c4


@njit(cache=True, inline="always")
def time_varying(P):
    """Whether any uncertainty of ``P`` has a harmonic part (``a cos phi`` or ``a sin phi``).

    Read from the flag ``P[P_UNC_VARYING]`` that :meth:`PlantParams.pack` derives from
    the uncertainty block (one load instead of 22 compares: 0.7 ms per 100 s run).
    When no term has a harmonic part, :func:`uncertainty_h` is ``((1 + c) + 0 hs) + 0 hc
    = 1 + c`` for every finite ``(hs, hc)`` (also for ``1 + c = 0`` and for the ``-0.0``
    of ``a cos phi`` with ``a = 0``), so the harmonics can be replaced by zeros with
    bit-identical results.  A hand-made ``P`` with harmonic terms must set the flag.
    """
    return P[P_UNC_VARYING] != 0.0


@njit(cache=True, inline="always")
def harmonics_at(t, P, w):
    """:func:`harmonics` at ``t`` as the uncertainties of ``P`` need them.

    ``(0, 0)`` when no uncertainty is time-varying (:func:`time_varying`: exact);
    otherwise the value is cached in the work array ``w`` (``PW_T``, ``PW_HS``,
    ``PW_HC``) keyed on the bits of ``t``: RK4's stages 2 and 3 share ``t + dt/2``, and
    stage 4's ``t + dt`` is usually the next step's ``t``.  A cache hit returns the very
    values :func:`harmonics` computed for that ``t`` (the cache is not state).
    """
    if not time_varying(P):
        return 0.0, 0.0
    if w.shape[0] < N_WORK:
        raise ValueError("plant work array too short (need N_WORK entries)")
    if w[PW_T] == t:
        return w[PW_HS], w[PW_HC]
    hs, hc = harmonics(t)
    w[PW_T] = t
    w[PW_HS] = hs
    w[PW_HC] = hc
    return hs, hc


@njit(cache=True, inline="always")
def uncertainty_h(hs, hc, P, i):
    """``1 + Delta_i`` from precomputed :func:`harmonics` ``(hs, hc)``."""
    k = P_UNC + N_UT * i
    return 1.0 + P[k + UT_C] + P[k + UT_ACOS] * hs + P[k + UT_ASIN] * hc


@njit(cache=True, inline="always")
def uncertainty_f(hs, hc, P, i, varying):
    """:func:`uncertainty_h`, read as ``1 + c_i`` when ``varying`` is false (the same bits).

    ``varying`` is :func:`time_varying` of ``P``.  When it is false every ``a_i cos phi_i``
    and ``a_i sin phi_i`` is a zero (``PlantParams.pack`` counts NaN and inf as
    nonzero) and :func:`harmonics_at` gives ``(0, 0)``, so :func:`uncertainty_h` is
    ``((1 + c_i) + (+-0)) + (+-0) = 1 + c_i`` exactly (a signed zero added to ``1 + c_i``
    changes nothing, ``+0`` included): two loads and two multiply-adds fewer per factor,
    eleven factors per derivative.
    """
    if varying:
        return uncertainty_h(hs, hc, P, i)
    return 1.0 + P[P_UNC + N_UT * i + UT_C]


@njit(cache=True, inline="always")
def uncertainty(t, P, i):
    """Multiplicative factor ``1 + Delta_i(t)`` of uncertain quantity ``i`` (eq. 3, 28).

    ``Delta_i(t) = c_i + a_i [sin(0.5t + phi_i) + sin(t + phi_i) + sin(1.5t + phi_i)
    + sin(2t + phi_i)]``; eq. (28) is ``a_i = 0.1`` with its phases.  Evaluated as
    ``c_i + (a_i cos phi_i) sum_k sin(k t/2) + (a_i sin phi_i) sum_k cos(k t/2)``;
    the packed parameters hold ``c_i, a_i cos phi_i, a_i sin phi_i``.
    """
    hs, hc = harmonics(t)
    return uncertainty_h(hs, hc, P, i)


@njit(cache=True, inline="always")
def disturbances(t, D):
    """External disturbances at time ``t`` from the event table ``D``.

    Returns ``(F_D, F_Y, F_L, M_x, M_y, M_z)`` in N and N m.  Each row is active on
    ``t0 <= t < t0 + duration`` (a step ignores the duration).
    """
    out0 = 0.0
    out1 = 0.0
    out2 = 0.0
    out3 = 0.0
    out4 = 0.0
    out5 = 0.0
    if D.shape[0] == 0:
        # (without this test the empty loop cost ~10 ns per call in the RK loop)
        return out0, out1, out2, out3, out4, out5
    for j in range(D.shape[0]):
        kind = int(D[j, D_KIND])
        t0 = D[j, D_T0]
        if t < t0:
            continue
        dur = D[j, D_DURATION]
        amp = D[j, D_AMPLITUDE]
        if kind == K_STEP:
            v = amp
        elif t >= t0 + dur:
            continue
        elif kind == K_PULSE:
            v = amp
        elif kind == K_SINE:
            v = amp * math.sin(D[j, D_FREQ] * (t - t0) + D[j, D_PHASE])
        elif kind == K_HALFSINE:
            v = amp * math.sin(math.pi * (t - t0) / dur)
        else:
            v = 0.0
        ch = int(D[j, D_CHANNEL])
        if ch == CH_FD:
            out0 += v
        elif ch == CH_FY:
            out1 += v
        elif ch == CH_FL:
            out2 += v
        elif ch == CH_MX:
            out3 += v
        elif ch == CH_MY:
            out4 += v
        elif ch == CH_MZ:
            out5 += v
    return out0, out1, out2, out3, out4, out5


@njit(cache=True, inline="always")
def air_data(x):
    """Return ``(mach, qbar, rho, a)`` at the state (nominal, no uncertainty)."""
    return air_data_at(x[S_H], x[S_V])


@njit(cache=True, inline="always")
def air_data_at(h, v):
    """``(mach, qbar, rho, a)`` at altitude ``h`` and speed ``v`` (nominal US76)."""
    rho, a = density_and_sound_speed(h)
    return v / a, 0.5 * rho * v * v, rho, a


@njit(cache=True, inline="always")
def mach_at(h, v):
    """The Mach number of :func:`air_data_at` alone, bit for bit (no pressure: no ``pow``)."""
    return v / sound_speed_inline(h)


@njit(cache=True, inline="always")
def cg_transfer(cm, cn, cl_, cd, cy, sa, ca, kx_c, kx_b):
    """Pitch and yaw moment coefficients about the c.g. from those about the m.r.c.

    ``Cm_cg = Cm + (x_cg / c) (CD sin(alpha) + CL cos(alpha))`` and
    ``Cn_cg = Cn + (x_cg / b) CY`` (x_cg positive aft; K2005, TM-102610 -- the paper
    prints ``- x_cg Y``), with ``kx_c = x_cg / c`` and ``kx_b = x_cg / b``.  The map is
    linear, so the same function transfers the deflection derivatives of the
    coefficients (:func:`ghvppc.vehicle.moments.cg_moment_coefficients`).  The one
    place the moment transfer is written.
    """
    return cm + kx_c * (cd * sa + cl_ * ca), cn + kx_b * cy


@njit(cache=True, inline="always")
def gravity_at(gm, re, h):
    """Inverse-square gravity ``GM / (R_E + h)^2`` and the radius ``R_E + h``.

    The one place the plant and the controllers' model compute gravity (the same
    law as :func:`ghvppc.atmosphere.gravity.gravity`, with the constants taken from
    the packed parameters).
    """
    rad = re + h
    return gm / (rad * rad), rad


@njit(cache=True, inline="always")
def wind_axis_terms(lift, drag, side, fdd, fdy, fdl, g, inv_v, inv_mv, cg, sb, cb, smu, cmu):
    """Wind-axis forces and the force/gravity rates of the flight-path frame.

    Stability-axis drag and body side force rotated exactly into wind axes
    (``D_w = D cos(beta) - Y sin(beta) + F_D``, cross-wind ``C_w = D sin(beta) +
    Y cos(beta) + F_Y``, ``L_w = L + F_L``), then ``q_w = (L_w - m g cos(gamma)
    cos(mu)) / (m V)``, ``r_w = (C_w + m g cos(gamma) sin(mu)) / (m V)`` and the
    heading rate from the forces ``chi_dot_F = (L_w sin(mu) + C_w cos(mu)) / (m V
    cos(gamma))`` (docs/model.md).  Used by the plant and by the controllers'
    nominal drift ``f_s`` (:mod:`ghvppc.control.affine`): written once.

    Returns ``(D_w, C_w, L_w, q_w, r_w, chi_dot_F)``.
    """
    d_w = drag * cb - side * sb + fdd
    c_w = drag * sb + side * cb + fdy
    l_w = lift + fdl
    g_v = g * inv_v
    qw = l_w * inv_mv - g_v * cg * cmu
    rw = c_w * inv_mv + g_v * cg * smu
    chi_force = (l_w * smu + c_w * cmu) * inv_mv / cg
    return d_w, c_w, l_w, qw, rw, chi_force


@njit(cache=True, inline="always")
def attitude_drift(qw, rw, chi_force, sb, inv_cb, sg):
    """The drift ``f_s`` of the wind angles ``[alpha, beta, mu]`` (paper eq. 18).

    ``Theta_dot = g_s [q, r, p] + f_s`` with ``f_s = [-q_w / cos(beta), r_w,
    q_w tan(beta) + chi_dot_F sin(gamma)]``: the plant's attitude equations and the
    controllers' model both take it from here.
    """
    return -qw * inv_cb, rw, qw * sb * inv_cb + chi_force * sg


@njit(cache=True, inline="always")
def attitude_gs(sa, ca, sb, inv_cb):
    """The six non-trivial entries of ``g_s`` (eq. A.3) for ``omega = [q, r, p]``.

    ``g_s = [[1, -sin(alpha) tan(beta), -cos(alpha) tan(beta)], [0, -cos(alpha),
    sin(alpha)], [0, sin(alpha)/cos(beta), cos(alpha)/cos(beta)]]``; returns
    ``(g01, g02, g11, g12, g21, g22)``.  The plant's attitude kinematics and the
    controllers' model both use these entries (written once).
    """
    tb = sb * inv_cb
    return -sa * tb, -ca * tb, -ca, sa, sa * inv_cb, ca * inv_cb


@njit(cache=True, inline="always")
def euler_rates(jx, jy, jz, p, q, r, l_roll, m_pitch, n_yaw):
    """Body-axis Euler equations with a diagonal inertia tensor: ``(p_dot, q_dot, r_dot)``.

    ``J_x p_dot = (J_y - J_z) q r + L`` and cyclic, with ``L, M, N`` the total body
    moments about the c.g.; the plant and the controllers' model share it.
    """
    return (
        ((jy - jz) * q * r + l_roll) / jx,
        ((jz - jx) * p * r + m_pitch) / jy,
        ((jx - jy) * p * q + n_yaw) / jz,
    )


@njit(cache=True, inline="always")
def sample_point_at(h, alpha, beta, gamma, mu, w):
    """Write the sample point (layout :data:`SAMPLE_POINT`) of the given angles and altitude.

    ``w`` is a plant work array (:data:`PLANT_WORK`): the values go to its ``PW_POINT``
    slice.  ``sin``/``cos`` of each angle (:func:`ghvppc._trig.sin_cos`: inline
    polynomials for ``|angle| <= pi/4``, glibc's ``sincos`` beyond) and the nominal
    US76 density and speed of sound at ``h``
    (:func:`ghvppc.atmosphere.us76.density_and_sound_speed_inline`).  None of them
    depends on the model's parameters, so the plant (true parameters) and the
    controllers' model (nominal parameters) use the same floats.
    """
    k = PW_POINT
    w[k + PT_SIN_ALPHA], w[k + PT_COS_ALPHA] = sin_cos(alpha)
    w[k + PT_SIN_BETA], w[k + PT_COS_BETA] = sin_cos(beta)
    w[k + PT_SIN_GAMMA], w[k + PT_COS_GAMMA] = sin_cos(gamma)
    w[k + PT_SIN_MU], w[k + PT_COS_MU] = sin_cos(mu)
    rho, a = density_and_sound_speed_inline(h)
    w[k + PT_RHO] = rho
    w[k + PT_A] = a


@njit(cache=True, inline="always")
def sample_point(x, w):
    """:func:`sample_point_at` of the state ``x`` (written to ``w[PW_POINT:]``)."""
    sample_point_at(x[S_H], x[S_ALPHA], x[S_BETA], x[S_GAMMA], x[S_MU], w)


@njit(cache=True, inline="always")
def point_values(w):
    """The sample point stored in the work array ``w``, as a tuple in layout order."""
    k = PW_POINT
    return (
        w[k + PT_SIN_ALPHA], w[k + PT_COS_ALPHA], w[k + PT_SIN_BETA], w[k + PT_COS_BETA],
        w[k + PT_SIN_GAMMA], w[k + PT_COS_GAMMA], w[k + PT_SIN_MU], w[k + PT_COS_MU],
        w[k + PT_RHO], w[k + PT_A],
    )  # fmt: skip


@njit(cache=True, inline="always")
def aero_forces_at(
    v, alpha, beta, p, q, r, de, da, dr, alpha_scale, b, c, s, xcg,
    f_qbar, f_cl, f_cd, f_cy, f_cll, f_cm, f_cn, w,
):  # fmt: skip
    """:func:`aero_forces` at the sample point stored in ``w`` (``PW_POINT``).

    The density, speed of sound and ``sin``/``cos`` of alpha are read from the work
    array (:func:`sample_point` of the same state wrote them); everything else as in
    :func:`aero_forces`.  Returns ``(L, D, Y, Lroll, M, N, mach, qbar)``.
    """
    k = PW_POINT
    rho = w[k + PT_RHO]
    a = w[k + PT_A]
    mach = v / a
    qbar = 0.5 * rho * v * v
    qbar *= f_qbar
    ensure_fold(w, de * RAD2DEG, da * RAD2DEG, dr * RAD2DEG)
    half_inv_v = 0.5 / v
    cl_, cd, cy, cll, cm, cn = folded_totals(
        w,
        mach,
        alpha * alpha_scale,
        beta,
        p * b * half_inv_v,
        q * c * half_inv_v,
        r * b * half_inv_v,
    )
    cl_ *= f_cl
    cd *= f_cd
    cy *= f_cy
    cll *= f_cll
    cm *= f_cm
    cn *= f_cn
    cm_cg, cn_cg = cg_transfer(
        cm, cn, cl_, cd, cy, w[k + PT_SIN_ALPHA], w[k + PT_COS_ALPHA], xcg / c, xcg / b
    )
    qs = qbar * s
    return qs * cl_, qs * cd, qs * cy, qs * b * cll, qs * c * cm_cg, qs * b * cn_cg, mach, qbar


@njit(cache=True, inline="always")
def aero_forces(
    v, h, alpha, beta, p, q, r, de, da, dr, alpha_scale, b, c, s, xcg,
    f_qbar, f_cl, f_cd, f_cy, f_cll, f_cm, f_cn, w,
):  # fmt: skip
    """Aerodynamic forces and moments about the c.g. from scalars only.

    The hot-path core of :func:`forces_moments`.  ``f_*`` are the multiplicative
    uncertainty factors ``1 + Delta_i``.  Angles and deflections in rad.  ``w`` is
    the work array (length :data:`N_WORK`) holding the deflection-folded aero matrix
    (:func:`ghvppc.aero.kernels.ensure_fold`); its sample point is overwritten with
    that of ``(h, alpha, beta)`` (:func:`sample_point_at`, gamma and mu zero), then
    :func:`aero_forces_at` reads it.  Returns ``(L, D, Y, Lroll, M, N, mach, qbar)``.
    """
    sample_point_at(h, alpha, beta, 0.0, 0.0, w)
    return aero_forces_at(
        v, alpha, beta, p, q, r, de, da, dr, alpha_scale, b, c, s, xcg,
        f_qbar, f_cl, f_cd, f_cy, f_cll, f_cm, f_cn, w,
    )  # fmt: skip


@njit(cache=True, inline="always")
def _factors(hs, hc, P, varying=True):
    """The seven aerodynamic uncertainty factors (qbar, CL, CD, CY, Cl, Cm, Cn).

    ``varying`` as in :func:`uncertainty_f` (``True``: the full formula).
    """
    return (
        uncertainty_f(hs, hc, P, U_QBAR, varying),
        uncertainty_f(hs, hc, P, U_CL, varying),
        uncertainty_f(hs, hc, P, U_CD, varying),
        uncertainty_f(hs, hc, P, U_CY, varying),
        uncertainty_f(hs, hc, P, U_CLL, varying),
        uncertainty_f(hs, hc, P, U_CM, varying),
        uncertainty_f(hs, hc, P, U_CN, varying),
    )


@njit(cache=True, inline="always")
def forces_moments(t, x, P, pc):
    """True aerodynamic forces and moments about the c.g. at state ``x``.

    ``pc`` is the work array (length :data:`N_WORK`, e.g. :func:`new_work`) that
    caches the deflection-folded aero matrix.  Returns
    ``(L, D, Y, Lroll, M, N, mach, qbar)`` with L, D stability-axis lift and drag
    and Y the body side force (N), moments in N m.  Includes the multiplicative
    uncertainties on qbar and the six coefficients.
    """
    hs, hc = harmonics(t)
    fq, fcl, fcd, fcy, fcll, fcm, fcn = _factors(hs, hc, P)
    return aero_forces(
        x[S_V], x[S_H], x[S_ALPHA], x[S_BETA], x[S_P], x[S_Q], x[S_R], x[S_DE], x[S_DA], x[S_DR],
        P[P_ALPHA_SCALE], P[P_B], P[P_C], P[P_S], P[P_XCG],
        fq, fcl, fcd, fcy, fcll, fcm, fcn, pc,
    )  # fmt: skip


@njit(cache=True, inline="always")
def derivative(t, x, u, P, D, pc, xdot):
    """Time derivative of the full state (plant and actuators), written to ``xdot``.

    :func:`sample_point` of ``x`` into ``pc``, then :func:`derivative_at_point`.

    Parameters
    ----------
    t : float
        Time, s.
    x : ndarray, shape (18,)
        State (see :mod:`ghvppc.vehicle.layout`).
    u : ndarray, shape (3,)
        Commanded deflections ``delta_e, delta_a, delta_r`` (rad); used only by
        the first- and second-order servo models (the ideal actuator holds its
        deflection over the step).
    P : ndarray
        Packed plant parameters.
    D : ndarray, shape (n, 7)
        Disturbance event table.
    pc : ndarray, shape (N_WORK,)
        Work array (layout :data:`PLANT_WORK`): caches of the aero matrix folded for
        the current deflections (:func:`ghvppc.aero.kernels.ensure_fold`) and of the
        harmonics at the last time (:func:`harmonics_at`), and the sample point of
        ``x`` (overwritten); results do not depend on its contents.  :func:`new_work`
        makes one.
    xdot : ndarray, shape (18,)
        Output.
    """
    sample_point(x, pc)
    derivative_at_point(t, x, u, P, D, pc, xdot)


@njit(cache=True, inline="always")
def derivative_at_point(t, x, u, P, D, pc, xdot):
    """:func:`derivative` with the sample point of ``x`` already in ``pc`` (``PW_POINT``).

    The caller wrote it with :func:`sample_point` of the same ``x`` (e.g. the simulation
    loop, which evaluates it once per step for the controller too); the result is the
    same bits as :func:`derivative`'s (which is this function after :func:`sample_point`).
    """
    # Each value is read where it is first needed: what the aero forces need first, the
    # rigid-body and servo inputs after the aero call (values read before the calls to
    # the polynomial kernel and libm would be kept live across them, i.e. spilled; the
    # loop's step is compiled without reference counting, so the order of the reads
    # costs no incref/decref pairs there).  Same operations as any other order.
    v = x[S_V]
    h = x[S_H]
    alpha = x[S_ALPHA]
    beta = x[S_BETA]
    p = x[S_P]
    q = x[S_Q]
    r = x[S_R]
    d0 = x[S_DE]
    d1 = x[S_DA]
    d2 = x[S_DR]

    varying = time_varying(P)
    hs, hc = harmonics_at(t, P, pc)
    fq, fcl, fcd, fcy, fcll, fcm, fcn = _factors(hs, hc, P, varying)
    # (each call stays below 30 arguments: CPython passes longer calls as *args, which
    # numba cannot inline and which cost a tuple per call)
    lift, drag, side, l_roll, m_pitch, n_yaw, _mach, _qbar = aero_forces_at(
        v, alpha, beta, p, q, r, d0, d1, d2, P[P_ALPHA_SCALE], P[P_B], P[P_C], P[P_S],
        P[P_XCG], fq, fcl, fcd, fcy, fcll, fcm, fcn, pc,
    )  # fmt: skip
    fdd, fdy, fdl, mdx, mdy, mdz = disturbances(t, D)
    m = P[P_MASS] * uncertainty_f(hs, hc, P, U_MASS, varying)
    jx = P[P_JX] * uncertainty_f(hs, hc, P, U_JX, varying)
    jy = P[P_JY] * uncertainty_f(hs, hc, P, U_JY, varying)
    jz = P[P_JZ] * uncertainty_f(hs, hc, P, U_JZ, varying)
    rb = rigid_body_rates_trig(
        v, x[S_CHI], h, x[S_X], point_values(pc), p, q, r, m, jx, jy, jz,
        lift, drag, side, l_roll + mdx, m_pitch + mdy, n_yaw + mdz, P[P_RE], P[P_GM],
        P[P_EARTH] == 0.0, fdd, fdy, fdl,
    )  # fmt: skip
    act = servo_rates(
        P[P_ACT_ORDER], P[P_ACT_LIMIT], P[P_ACT_RATE], P[P_ACT_TAU], P[P_ACT_WN], P[P_ACT_ZETA],
        d0, d1, d2, x[S_DE_DOT], x[S_DA_DOT], x[S_DR_DOT], u[0], u[1], u[2],
    )  # fmt: skip
    for k in range(N_PLANT):
        xdot[S_V + k] = rb[k]
    for k in range(N_ACT_STATE):
        xdot[S_DE + k] = act[k]


@njit(cache=True, inline="always")
def rigid_body_rates_trig(
    v, chi, h, xpos, trig, p, q, r, m, jx, jy, jz,
    lift, drag, side, l_roll, m_pitch, n_yaw, re, gm, flat, fdd, fdy, fdl,
):  # fmt: skip
    """The twelve rigid-body rates from the forces and moments (scalars only).

    ``lift, drag, side`` are the aerodynamic forces (stability-axis lift and drag, body
    side force), ``l_roll, m_pitch, n_yaw`` the total body moments about the c.g.
    (aerodynamic plus disturbance), ``fdd, fdy, fdl`` the disturbance forces; mass and
    inertias already include eq. (28).  ``flat`` selects the flat-Earth position
    equations.  ``trig`` is the sample point (:func:`point_values`: ``sin``/``cos`` of
    alpha, beta, gamma, mu, then density and speed of sound, unused here).  Returns the
    rates in the order of ``xdot[0:12]``.
    """
    sa, ca, sb, cb, sg, cg, smu, cmu, _rho, _a = trig
    inv_v = 1.0 / v
    inv_m = 1.0 / m
    inv_mv = inv_m * inv_v
    inv_cb = 1.0 / cb

    g, rad = gravity_at(gm, re, h)
    d_w, c_w, l_w, qw, rw, chi_force = wind_axis_terms(
        lift, drag, side, fdd, fdy, fdl, g, inv_v, inv_mv, cg, sb, cb, smu, cmu
    )
    v_dot = -d_w * inv_m - g * sg
    gam_dot = (l_w * cmu - c_w * smu) * inv_mv - g * cg * inv_v
    chi_dot = chi_force
    s_chi, c_chi = sin_cos(chi)
    if flat:
        h_dot = v * sg
        x_dot = v * cg * c_chi
        y_dot = v * cg * s_chi
    else:
        # spherical non-rotating Earth: x = R_E * latitude, y = R_E * longitude
        lat = xpos / re
        gam_dot += v * cg / rad
        chi_dot += v * cg * s_chi * math.tan(lat) / rad
        h_dot = v * sg
        x_dot = re * v * cg * c_chi / rad
        y_dot = re * v * cg * s_chi / (rad * math.cos(lat))

    # wind-axis attitude kinematics: Theta_dot = g_s [q, r, p] + f_s (docs/model.md)
    g01, g02, g11, g12, g21, g22 = attitude_gs(sa, ca, sb, inv_cb)
    fs0, fs1, fs2 = attitude_drift(qw, rw, chi_force, sb, inv_cb, sg)
    alpha_dot = q + g01 * r + g02 * p + fs0
    beta_dot = g11 * r + g12 * p + fs1
    mu_dot = g21 * r + g22 * p + fs2

    # body-axis Euler equations with a diagonal inertia tensor
    p_dot, q_dot, r_dot = euler_rates(jx, jy, jz, p, q, r, l_roll, m_pitch, n_yaw)
    return (
        v_dot, gam_dot, chi_dot, h_dot, x_dot, y_dot,
        alpha_dot, beta_dot, mu_dot, p_dot, q_dot, r_dot,
    )  # fmt: skip


@njit(cache=True, inline="always")
def rigid_body_rates(
    v, gamma, chi, h, xpos, alpha, beta, mu, p, q, r, m, jx, jy, jz,
    lift, drag, side, l_roll, m_pitch, n_yaw, re, gm, flat, fdd, fdy, fdl,
):  # fmt: skip
    """:func:`rigid_body_rates_trig` from the angles (scalars only)."""
    sa, ca = sin_cos(alpha)
    sb, cb = sin_cos(beta)
    sg, cg = sin_cos(gamma)
    smu, cmu = sin_cos(mu)
    trig = (sa, ca, sb, cb, sg, cg, smu, cmu, 0.0, 0.0)
    return rigid_body_rates_trig(
        v, chi, h, xpos, trig, p, q, r, m, jx, jy, jz,
        lift, drag, side, l_roll, m_pitch, n_yaw, re, gm, flat, fdd, fdy, fdl,
    )  # fmt: skip


__all__ = [
    "N_WORK",
    "PLANT_WORK",
    "actuator_sample",
    "aero_forces",
    "air_data",
    "air_data_at",
    "attitude_drift",
    "attitude_gs",
    "cg_transfer",
    "euler_rates",
    "gravity_at",
    "mach_at",
    "new_work",
    "reset_work",
    "wind_axis_terms",
    "derivative",
    "derivative_at_point",
    "aero_forces_at",
    "point_values",
    "rigid_body_rates_trig",
    "sample_point",
    "sample_point_at",
    "disturbances",
    "forces_moments",
    "harmonics",
    "harmonics_at",
    "time_varying",
    "rigid_body_rates",
    "uncertainty",
    "uncertainty_f",
    "uncertainty_h",
]
