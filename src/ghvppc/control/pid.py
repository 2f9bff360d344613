"""Cascaded PID baseline (paper §4.1 "classical PID controller that has been finely tuned").

Per channel (alpha, beta, mu outer; q, r, p inner)::

    Theta_dot_c = Theta_dot_d - Kp_a e - Ki_a I_a - Kd_a e_dot_f         (angle PI(D))
    omega_c     = g_s^{-1} Theta_dot_c                                  (kinematics only)
    e_w         = omega - omega_c
    a_c         = -Kp_w e_w - Ki_w I_w                                  (rate PI)
    U           = U_0 + g_f^{-1} a_c                                    (allocation)

``e_dot_f`` is a dirty derivative ``(e - e_f)/tau_d`` of the angle error
(``tau_d e_f' = e - e_f``).  ``U_0`` are the deflections at the reset (trim):
the start is bumpless and the rate-loop integrators find every new trim.

Fair baseline: the PID uses the *same* kinematic transformation ``g_s`` and the
*same* state-dependent control allocation ``g_f^{-1}`` (with the same
regularised solve) as the sliding-mode controllers, so the comparison isolates
the control law; it does *not* use the model drifts ``f_s``, ``f_f`` (no dynamic
inversion), which is what makes it a classical, gain-scheduled PID.

Anti-windup: conditional integration (both loops' integrators frozen while a
surface command is clipped or rate limited) and clamps ``|K_i I| <= imax``.

Parameter array ``CP`` (``QP_*``, :data:`N_PID_PARAMS`) and state ``CS``
(``QS_*``, :data:`N_PID_STATE`): see ``docs/controllers.md``;
:class:`ghvppc.control.params.PIDParams` packs ``CP``.
"""

from __future__ import annotations

import math

from ghvppc._jit import njit
from ghvppc._layout import Layout, entry
from ghvppc.actuators.servo import clip
from ghvppc.control.affine import (
    affine_terms,
    gs_solve_trig,
)
from ghvppc.control.diagnostics import G_E, G_OMEGA_V, G_SIGMA_I, G_SIGMA_O
from ghvppc.control.ismc import channel_errors
from ghvppc.control.limits import limit_commands, limit_entries
from ghvppc.control.linalg3 import solve3_regularised_s
from ghvppc.vehicle.layout import S_DE, S_P, S_Q, S_R

_CH = ("alpha", "beta", "mu")
_RATE = ("q", "r", "p")

# --- parameter layout ------------------------------------------------------------------
PID_PARAMS = Layout(
    "PID parameters",
    [
        *limit_entries("QP"),
        entry("QP_TAU_D", "tau_derivative", "s", "dirty-derivative time constant of the D term"),
        entry("QP_FF", "feedforward", "1", "1: command-rate feedforward in the angle loop"),
        entry("QP_KP_A", "kp_angle", "1/s", "angle-loop P gain", size=3, labels=_CH),
        entry("QP_KI_A", "ki_angle", "1/s^2", "angle-loop I gain", size=3, labels=_CH),
        entry("QP_KD_A", "kd_angle", "1", "angle-loop D gain", size=3, labels=_CH),
        entry("QP_KP_W", "kp_rate", "1/s", "rate-loop P gain", size=3, labels=_RATE),
        entry("QP_KI_W", "ki_rate", "1/s^2", "rate-loop I gain", size=3, labels=_RATE),
        entry("QP_IMAX_A", "imax_angle", "rad/s", "clamp of |Ki_a int e|", size=3, labels=_CH),
        entry("QP_IMAX_W", "imax_rate", "rad/s^2", "clamp of |Ki_w int e_w|", size=3, labels=_RATE),
    ],
    size_const="N_PID_PARAMS",
)
# <layout PID_PARAMS>
QP_LIMIT = 0  # limit [rad]
QP_RATE = 1  # rate_limit [rad/s]
QP_RCOND = 2  # rcond_min [1]
QP_DLS = 3  # dls_damping [1]
QP_ANTIWINDUP = 4  # antiwindup [1]
QP_TAU_D = 5  # tau_derivative [s]
QP_FF = 6  # feedforward [1]
QP_KP_A = 7  # 3 x kp_angle [1/s]
QP_KI_A = 10  # 3 x ki_angle [1/s^2]
QP_KD_A = 13  # 3 x kd_angle [1]
QP_KP_W = 16  # 3 x kp_rate [1/s]
QP_KI_W = 19  # 3 x ki_rate [1/s^2]
QP_IMAX_A = 22  # 3 x imax_angle [rad/s]
QP_IMAX_W = 25  # 3 x imax_rate [rad/s^2]
N_PID_PARAMS = 28  # floats in PID parameters
# </layout>
PID_PARAMS.verify(globals())

# --- state layout ----------------------------------------------------------------------
PID_STATE = Layout(
    "PID state",
    [
        entry("QS_INT_A", "int_angle", "rad s", "angle-error integrals", size=3, labels=_CH),
        entry("QS_INT_W", "int_rate", "rad", "rate-error integrals", size=3, labels=_RATE),
        entry(
            "QS_U0",
            "u0",
            "rad",
            "deflections at the reset",
            size=3,
            labels=("delta_e", "delta_a", "delta_r"),
        ),
        entry(
            "QS_EF",
            "e_f",
            "rad",
            "filtered angle error (dirty-derivative state)",
            size=3,
            labels=_CH,
        ),
        entry("QS_SAT", "saturated", "1", "1 if the last command saturated"),
    ],
    size_const="N_PID_STATE",
)
# <layout PID_STATE>
QS_INT_A = 0  # 3 x int_angle [rad s]
QS_INT_W = 3  # 3 x int_rate [rad]
QS_U0 = 6  # 3 x u0 [rad]
QS_EF = 9  # 3 x e_f [rad]
QS_SAT = 12  # saturated [1]
N_PID_STATE = 13  # floats in PID state
# </layout>
PID_STATE.verify(globals())


@njit(cache=True)
def pid_reset(t, x, cmd, CP, CS, MP):
    """Zero the integrators, store the current deflections as ``U_0``, seed ``e_f = e``."""
    for k in range(CS.shape[0]):
        CS[k] = 0.0
    for j in range(3):
        CS[QS_U0 + j] = x[S_DE + j]
        CS[QS_EF + j] = channel_errors(x, cmd, j)


@njit(cache=True, inline="always")
def pid_step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag, pt=None):
    """One sample of the cascaded PID (equations in the module docstring).

    The affine model as scalars (:func:`ghvppc.control.affine.affine_terms`, the
    sliding-mode controllers' path; the same values as ``affine_model``), inlined into
    the controller's compiled step: no array is passed on per sample and none of the
    model is kept in the state.

    Parameters
    ----------
    t : float
        Time, s.
    x : ndarray, shape (18,)
        Measured state.
    cmd, cmd_dot : ndarray, shape (3,)
        Prefiltered command and its derivative (rad, rad/s).
    dt : float
        Sample time, s.
    CP, CS : ndarray
        Parameters (``QP_*``) and state (``QS_*``, mutated).
    MP : ndarray
        Nominal packed plant parameters (for ``g_s``, ``g_f``).
    u_out : ndarray, shape (3,)
        Output deflection commands (rad), clipped to the limit.
    diag : ndarray
        Diagnostics: ``e``, ``sigma_outer`` (angle-loop output ``Theta_dot_c``),
        ``omega_v`` (rate command), ``sigma_inner`` (rate error), ``saturated``.
    pt : ndarray or None
        The loop's sample point of ``x`` (``step_at_point``), or ``None``: evaluated
        here (the same values).
    """
    (g00, g01, g02, g10, g11, g12, g20, g21, g22, ff0, ff1, ff2, fs0, fs1, fs2,
     sa, ca, sb, cb, _mach, _qbar) = affine_terms(x, MP, pt)  # fmt: skip
    tau_d = CP[QP_TAU_D]
    decay = math.exp(-dt / tau_d)
    y0 = 0.0
    y1 = 0.0
    y2 = 0.0
    for i in range(3):
        e = channel_errors(x, cmd, i)
        edot = (e - CS[QS_EF + i]) / tau_d
        CS[QS_EF + i] = e + (CS[QS_EF + i] - e) * decay
        yi = (
            CP[QP_FF] * cmd_dot[i]
            - CP[QP_KP_A + i] * e
            - CP[QP_KI_A + i] * CS[QS_INT_A + i]
            - CP[QP_KD_A + i] * edot
        )
        if i == 0:
            y0 = yi
        elif i == 1:
            y1 = yi
        else:
            y2 = yi
        diag[G_E + i] = e
        diag[G_SIGMA_O + i] = yi
    wq, wr, wp = gs_solve_trig(sa, ca, sb, cb, y0, y1, y2)
    ew0 = x[S_Q] - wq
    ew1 = x[S_R] - wr
    ew2 = x[S_P] - wp
    a0 = -CP[QP_KP_W] * ew0 - CP[QP_KI_W] * CS[QS_INT_W]
    a1 = -CP[QP_KP_W + 1] * ew1 - CP[QP_KI_W + 1] * CS[QS_INT_W + 1]
    a2 = -CP[QP_KP_W + 2] * ew2 - CP[QP_KI_W + 2] * CS[QS_INT_W + 2]
    d0, d1, d2, _used = solve3_regularised_s(
        g00, g01, g02, g10, g11, g12, g20, g21, g22, a0, a1, a2, CP[QP_RCOND], CP[QP_DLS]
    )
    sat = limit_commands(
        CS[QS_U0] + d0, CS[QS_U0 + 1] + d1, CS[QS_U0 + 2] + d2,
        x, CP[QP_LIMIT], CP[QP_RATE], dt, MP, u_out, diag,
    )  # fmt: skip
    CS[QS_SAT] = sat
    if not (sat > 0.5 and CP[QP_ANTIWINDUP] > 0.5):
        for i in range(3):
            e = diag[G_E + i]
            ew = ew0 if i == 0 else (ew1 if i == 1 else ew2)
            ia = CS[QS_INT_A + i] + e * dt
            iw = CS[QS_INT_W + i] + ew * dt
            ka = CP[QP_KI_A + i]
            kw = CP[QP_KI_W + i]
            if ka > 0.0:
                ia = clip(ia, -CP[QP_IMAX_A + i] / ka, CP[QP_IMAX_A + i] / ka)
            if kw > 0.0:
                iw = clip(iw, -CP[QP_IMAX_W + i] / kw, CP[QP_IMAX_W + i] / kw)
            CS[QS_INT_A + i] = ia
            CS[QS_INT_W + i] = iw
    diag[G_OMEGA_V] = wq
    diag[G_OMEGA_V + 1] = wr
    diag[G_OMEGA_V + 2] = wp
    diag[G_SIGMA_I] = ew0
    diag[G_SIGMA_I + 1] = ew1
    diag[G_SIGMA_I + 2] = ew2
