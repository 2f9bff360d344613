"""Dual-loop integral sliding-mode control (paper §3.2, eqs. 20-26), one kernel, three modes.

The outer loop works on an error transformation chosen by ``mode``:

* ``MODE_RAW`` (DSMC): ``eps = e``, ``d eps/d e = 1``, ``d eps/d t = 0``;
* ``MODE_NOVEL`` (NPPC): T2 on the AAC bounds with PCR, :func:`ghvppc.ppc.novel_step`;
* ``MODE_CONVENTIONAL`` (PPC): T1 on the eq. (8) funnel, :func:`ghvppc.ppc.conventional_step`.

The PPC maths lives in :mod:`ghvppc.ppc` (no second copy here).  Per channel
``i in (alpha, beta, mu)`` with ``e = Theta - Theta_d`` (``e_mu`` wrapped to
``(-pi, pi]``), ``(eps, T_d, T_c) = (eps, d eps/d e, d eps/d t)`` and the reference
``eps_r`` (NPPC: ``eps_r = T2(0; rho_L, rho_U)``, the virtual image of a zero error,
with ``eps_r_dot = T_cr``; otherwise ``eps_r = T_cr = 0``)::

    v       = eps - eps_r
    sigma_o = v + c_o I_o,                       I_o = int v dt             (21)
    e_dot*  = (-(T_c - T_cr) - c_o v - k1 s(sigma_o) - k2 sigma_o) / T_d - D_sE s(sigma_o)
    omega_v = g_s^{-1} (Theta_dot_d - f_s + e_dot*)                          (24)

which makes ``sigma_o_dot = -k1 s - k2 sigma_o + T_d (Delta_s - D_sE s)`` (22, 27):
with the true ``e_dot = g_s omega + f_s + Delta_s - Theta_dot_d`` and
``v_dot = T_d e_dot + T_c - T_cr``.  Inner loop on ``omega = [q, r, p]``::

    omega_d = omega_v,  omega_dot_d = (omega_f+ - omega_f) / dt  (omega_f: 1st-order filter, tau_w)
    e_w     = omega - omega_d,   sigma_i = e_w + c_i I_i,   I_i = int e_w dt (25)
    U       = g_f^{-1} (omega_dot_d - f_f - c_i e_w - D_fE s(sigma_i) - k3 s(sigma_i) - k4 sigma_i)

``s`` is ``tanh(sigma/phi)`` (default, Remark 6), ``sign`` or ``sat(sigma/phi)``.
``U`` is clipped to the deflection limit; when a surface is clipped in amplitude,
or (ideal actuator model) asked to move further than its rate limit allows in one
step, *both* loops freeze their integrators (conditional integration); the integral
contributions ``c I`` are also clamped to ``+-imax``.  A PCR reset of a channel
clears that channel's outer integrator (a new convergence period starts afresh).

Parameter array ``CP`` (``IP_*``, length :data:`N_ISMC_PARAMS`) and state array
``CS`` (``IS_*``, length :data:`N_ISMC_STATE`) are documented in
``docs/controllers.md``; ``pack()`` of :class:`ghvppc.control.params.NPPCParams`,
:class:`~ghvppc.control.params.PPCParams` and :class:`~ghvppc.control.params.DSMCParams`
fills ``CP``.
"""

from __future__ import annotations

import math

from ghvppc._jit import njit, nrt_switch
from ghvppc._layout import Layout, entry
from ghvppc.actuators.servo import clip
from ghvppc.control.affine import affine_terms, gs_solve_trig
from ghvppc.control.diagnostics import (
    G_E,
    G_EPS,
    G_EPS_REF,
    G_OMEGA_DDOT,
    G_OMEGA_V,
    G_OUTSIDE,
    G_RESET,
    G_RHO_L,
    G_RHO_U,
    G_SIGMA_I,
    G_SIGMA_O,
)
from ghvppc.control.limits import limit_commands, limit_entries
from ghvppc.control.linalg3 import solve3_regularised_s
from ghvppc.ppc.params import CP_SIZE as PPC_CONV_SIZE
from ghvppc.ppc.params import CS_SIZE as PPC_CONV_STATE
from ghvppc.ppc.params import CS_T0 as PPC_CONV_T0
from ghvppc.ppc.params import NP_ETA as PPC_NOVEL_ETA
from ghvppc.ppc.params import NP_KAPPA_MIN as PPC_NOVEL_KAPPA_MIN
from ghvppc.ppc.params import NP_LAMBDA as PPC_NOVEL_LAMBDA
from ghvppc.ppc.params import NP_SIZE as PPC_NOVEL_SIZE
from ghvppc.ppc.params import NS_SIZE as PPC_NOVEL_STATE
from ghvppc.ppc.params import NS_T0 as PPC_NOVEL_T0
from ghvppc.ppc.performance import exp_decay
from ghvppc.ppc.reset import (
    conventional_init,
    conventional_step,
    novel_current_bounds,
    novel_init,
    pcr_update_bounds_decays,
    period_decays,
)
from ghvppc.ppc.transforms import t2_eval
from ghvppc.vehicle.layout import S_ALPHA, S_P, S_Q, S_R

MODE_RAW = 0
MODE_NOVEL = 1
MODE_CONVENTIONAL = 2

#: numba options of the kernels that inline :func:`ismc_reset`/:func:`ismc_step` (the
#: built-ins' ``reset``/``step``): IEEE division (``error_model="numpy"``, not a fastmath
#: flag: NaN and inf propagate as before).  A float division by zero gives inf/NaN -- a
#: non-finite command ends the run (``nonfinite_control``) -- instead of numba's default
#: test of every divisor and a ``ZeroDivisionError`` out of ``simulate``; the same values
#: otherwise (one NPPC sample: ~20 ns of ~460 ns fewer).  No reference counting
#: (``_nrt=False``, as the loop's plant step; where numba has the switch): the kernels
#: allocate nothing, and the loop calls them with borrowed arrays, whose 16
#: ``NRT_incref``/``NRT_decref`` calls per sample did nothing but cost ~70 ns (1.4 ms of a
#: 100 s NPPC run); an allocation in such a kernel is a compile error, not a leak.
KERNEL_OPTIONS: dict[str, object] = {
    "cache": True,
    "error_model": "numpy",
    **({"_nrt": False} if nrt_switch() else {}),
}

SWITCH_SIGN = 0
SWITCH_TANH = 1
SWITCH_SAT = 2

#: per-channel stride of the packed PPC parameters / states inside CP / CS
PPC_PARAM_STRIDE = max(PPC_NOVEL_SIZE, PPC_CONV_SIZE)
PPC_STATE_STRIDE = max(PPC_NOVEL_STATE, PPC_CONV_STATE)

_CH = ("alpha", "beta", "mu")
_RATE = ("q", "r", "p")

# --- parameter layout (CP) -------------------------------------------------------------
ISMC_PARAMS = Layout(
    "ISMC parameters",
    [
        entry("IP_SWITCH", "switching", "1", "switching function: 0 sign, 1 tanh, 2 sat"),
        entry("IP_TAU_W", "tau_rate_filter", "s", "time constant of the omega_v filter"),
        *limit_entries("IP"),
        entry(
            "IP_EPS_REF",
            "eps_reference",
            "1",
            "NPPC: 0 regulate eps - T2(0) (zero-error target), 1 eps (paper)",
        ),
        entry("IP_C_O", "c_o", "1/s", "outer integral coefficient c_o", size=3, labels=_CH),
        entry("IP_K1", "k1", "1/s (DSMC: rad/s)", "outer switching gain k1", size=3, labels=_CH),
        entry("IP_K2", "k2", "1/s", "outer proportional gain k2", size=3, labels=_CH),
        entry("IP_DSE", "delta_sE", "rad/s", "bound of Delta_s (Assumption 1)", size=3, labels=_CH),
        entry("IP_PHI_O", "phi_outer", "1 (DSMC: rad)", "outer boundary layer", size=3, labels=_CH),
        entry("IP_IMAX_O", "imax_outer", "1 (DSMC: rad)", "clamp of |c_o I_o|", size=3, labels=_CH),
        entry("IP_C_I", "c_i", "1/s", "inner integral coefficient c_i", size=3, labels=_RATE),
        entry("IP_K3", "k3", "rad/s^2", "inner switching gain k3", size=3, labels=_RATE),
        entry("IP_K4", "k4", "1/s", "inner proportional gain k4", size=3, labels=_RATE),
        entry(
            "IP_DFE",
            "delta_fE",
            "rad/s^2",
            "bound of Delta_f (Assumption 1)",
            size=3,
            labels=_RATE,
        ),
        entry("IP_PHI_I", "phi_inner", "rad/s", "inner boundary layer", size=3, labels=_RATE),
        entry("IP_IMAX_I", "imax_inner", "rad/s", "clamp of |c_i I_i|", size=3, labels=_RATE),
        entry(
            "IP_PPC",
            "ppc",
            "1",
            f"per-channel ghvppc.ppc parameter arrays (NP_* or CP_*, zero-padded), "
            f"{PPC_PARAM_STRIDE} each (alpha, beta, mu)",
            size=3 * PPC_PARAM_STRIDE,
        ),
    ],
    size_const="N_ISMC_PARAMS",
)
# <layout ISMC_PARAMS>
IP_SWITCH = 0  # switching [1]
IP_TAU_W = 1  # tau_rate_filter [s]
IP_LIMIT = 2  # limit [rad]
IP_RATE = 3  # rate_limit [rad/s]
IP_RCOND = 4  # rcond_min [1]
IP_DLS = 5  # dls_damping [1]
IP_ANTIWINDUP = 6  # antiwindup [1]
IP_EPS_REF = 7  # eps_reference [1]
IP_C_O = 8  # 3 x c_o [1/s]
IP_K1 = 11  # 3 x k1 [1/s (DSMC: rad/s)]
IP_K2 = 14  # 3 x k2 [1/s]
IP_DSE = 17  # 3 x delta_sE [rad/s]
IP_PHI_O = 20  # 3 x phi_outer [1 (DSMC: rad)]
IP_IMAX_O = 23  # 3 x imax_outer [1 (DSMC: rad)]
IP_C_I = 26  # 3 x c_i [1/s]
IP_K3 = 29  # 3 x k3 [rad/s^2]
IP_K4 = 32  # 3 x k4 [1/s]
IP_DFE = 35  # 3 x delta_fE [rad/s^2]
IP_PHI_I = 38  # 3 x phi_inner [rad/s]
IP_IMAX_I = 41  # 3 x imax_inner [rad/s]
IP_PPC = 44  # 36 x ppc [1]
N_ISMC_PARAMS = 80  # floats in ISMC parameters
# </layout>
ISMC_PARAMS.verify(globals())

# --- state layout (CS) -----------------------------------------------------------------
ISMC_STATE = Layout(
    "ISMC state",
    [
        entry(
            "IS_INT_O",
            "int_outer",
            "s (DSMC: rad s)",
            "outer integrals int v dt",
            size=3,
            labels=_CH,
        ),
        entry(
            "IS_INT_I", "int_inner", "rad", "inner integrals int e_omega dt", size=3, labels=_RATE
        ),
        entry("IS_WF", "omega_f", "rad/s", "filtered omega_v", size=3, labels=_RATE),
        entry("IS_WF_INIT", "omega_f_init", "1", "1 once the filter holds a value"),
        entry("IS_SAT", "saturated", "1", "1 if the last command saturated (integrators frozen)"),
        entry(
            "IS_DLS", "dls_used", "1", "1 if the last allocation used the least-squares fallback"
        ),
        entry("IS_DECAY", "decay", "1", "cached exp(-dt / tau_w)"),
        entry("IS_DECAY_DT", "decay_dt", "s", "the dt the cached decay was computed for"),
        entry(
            "IS_PPC",
            "ppc",
            "1",
            f"per-channel ghvppc.ppc states (NS_* or CS_*), {PPC_STATE_STRIDE} each",
            size=3 * PPC_STATE_STRIDE,
        ),
    ],
    size_const="N_ISMC_STATE",
)
# <layout ISMC_STATE>
IS_INT_O = 0  # 3 x int_outer [s (DSMC: rad s)]
IS_INT_I = 3  # 3 x int_inner [rad]
IS_WF = 6  # 3 x omega_f [rad/s]
IS_WF_INIT = 9  # omega_f_init [1]
IS_SAT = 10  # saturated [1]
IS_DLS = 11  # dls_used [1]
IS_DECAY = 12  # decay [1]
IS_DECAY_DT = 13  # decay_dt [s]
IS_PPC = 14  # 21 x ppc [1]
N_ISMC_STATE = 35  # floats in ISMC state
# </layout>
ISMC_STATE.verify(globals())


#: below this magnitude ``tanh(z)`` rounds to ``z`` itself: ``tanh z = z (1 - z^2/3 + ...)``
#: falls short of ``z`` by less than ``|z| z^2/3 < |z| 2^-54 / 3``, under half the gap to
#: the next float towards zero (at least ``|z| 2^-54``), so ``z`` is the correctly rounded
#: value.  glibc's ``tanh`` takes its ``expm1`` path there and is one ulp off in 18-19 %
#: of such arguments (docs/speed.md, kernc6); the switching functions of a sliding
#: variable held at round-off level by the integral surface live there.
TANH_LINEAR_BELOW = 2.0**-27

#: below this magnitude (and from :data:`TANH_LINEAR_BELOW` up) ``tanh(z)`` is its Taylor
#: polynomial to ``z^21`` (:func:`tanh_small`), not glibc's ``expm1``-based ``tanh`` (two
#: dependent libm calls' worth of latency on the controller's per-channel chain).
TANH_POLY_BELOW = 0.25

# Taylor coefficients of tanh z = z (1 + sum_k TANH_Ck z^(2k)), k = 1..10: the floats
# nearest to the exact rationals of the recurrence (2k + 1) a_k = -sum_{i+j=k-1} a_i a_j,
# a_0 = 1 (-1/3, 2/15, -17/315, 62/2835, ...; test_tanh_taylor_coefficients).
TANH_C1 = -0.3333333333333333
TANH_C2 = 0.13333333333333333
TANH_C3 = -0.05396825396825397
TANH_C4 = 0.021869488536155203
TANH_C5 = -0.008863235529902197
TANH_C6 = 0.003592128036572481
TANH_C7 = -0.0014558343870513183
TANH_C8 = 0.000590027440945586
TANH_C9 = -0.00023912911424355248
TANH_C10 = 9.691537956929451e-05


@njit(cache=True, inline="always")
def tanh_small(z):
    """``tanh(z)`` for ``|z| < TANH_POLY_BELOW``: ``z + z w q(w)``, ``w = z^2``, in under one ulp.

    ``q`` is the Taylor series of ``(tanh z / z - 1) / w`` to ``w^9`` (coefficients
    ``TANH_C1..C10``), evaluated by Estrin's scheme (a short dependency chain).  For
    ``|z| < 1/4`` (``w < 1/16``) the series alternates with decreasing terms, so the
    omitted rest is below the first omitted term, ``|a_11| w^11 < 3.93e-5 2^-44 <
    2.3e-18`` relative (0.02 ulp); the correction ``z w q`` is at most ``|z|/48``, so
    its few roundings and those of the coefficients add under 0.1 ulp of ``z``; the
    final sum rounds once (0.5 ulp).  The result is within one ulp of ``tanh z``
    (faithfully rounded; measured: at most 0.58 ulp, correctly rounded in 99.7 % of
    100,000 seeded arguments, where glibc's ``tanh`` is in 67 %).  Odd exactly:
    ``tanh_small(-z) == -tanh_small(z)``.  NaN never reaches it (the caller's ``<``
    test fails for NaN).
    """
    w = z * z
    w2 = w * w
    w4 = w2 * w2
    w8 = w4 * w4
    e12 = TANH_C1 + TANH_C2 * w
    e34 = TANH_C3 + TANH_C4 * w
    e56 = TANH_C5 + TANH_C6 * w
    e78 = TANH_C7 + TANH_C8 * w
    e910 = TANH_C9 + TANH_C10 * w
    q = (e12 + e34 * w2) + (e56 + e78 * w2) * w4 + e910 * w8
    return z + z * (w * q)


@njit(cache=True, inline="always")
def switch_fn(kind, sigma, phi):
    """Switching function of the reaching laws: sign, tanh(sigma/phi) or sat(sigma/phi).

    ``tanh`` is correctly rounded as ``z`` itself for ``|z| < 2^-27``
    (:data:`TANH_LINEAR_BELOW`), the polynomial :func:`tanh_small` (within one ulp)
    for ``|z| < 1/4`` (:data:`TANH_POLY_BELOW`); NaN and larger arguments go to
    ``math.tanh``.
    """
    if kind == SWITCH_SIGN:
        if sigma > 0.0:
            return 1.0
        if sigma < 0.0:
            return -1.0
        return 0.0
    z = sigma / phi
    if kind == SWITCH_SAT:
        return -1.0 if z < -1.0 else (1.0 if z > 1.0 else z)
    az = abs(z)
    if az < TANH_LINEAR_BELOW:
        return z
    if az < TANH_POLY_BELOW:
        return tanh_small(z)
    return math.tanh(z)


@njit(cache=True, inline="always")
def wrap_pi(a):
    """Wrap an angle to ``(-pi, pi]``."""
    if -math.pi < a <= math.pi:
        return a
    two_pi = 2.0 * math.pi
    w = a - two_pi * math.floor((a + math.pi) / two_pi)
    if w <= -math.pi:
        w += two_pi
    return w


@njit(cache=True, inline="always")
def rate_filter_step(w, f, decay, dt):
    """One sample of the rate-command filter: ``(omega_dot_d, new filter state)``.

    ``tau_w f_dot = w - f`` with ``w`` held over the step (exact discrete solution,
    ``decay = exp(-dt / tau_w)``): ``f+ = w + (f - w) decay``.  The derivative fed
    forward is the filter output's mean rate over the step, ``(f+ - f) / dt =
    (w - f)(1 - decay) / dt``: its transfer function ``((1 - d)/dt)(z - 1)/(z - d)``
    has gain exactly 1 on slow signals (a ramp of slope ``r`` gives ``r`` in steady
    state).  ``(w - f) / tau_w`` -- the continuous-time derivative at the sample, the
    former rule -- has DC gain ``(dt / tau_w) / (1 - decay) = 1 + dt/(2 tau_w) + ...``
    (1.130 at ``dt = 0.005``, ``tau_w = 0.02``): on the held input the filter lags by
    ``tau_w + dt/2``, half a sample more than the continuous filter.
    """
    f_new = w + (f - w) * decay
    return (f_new - f) / dt, f_new


@njit(cache=True, inline="always")
def channel_errors(x, cmd, i):
    """Tracking error of channel ``i`` (alpha, beta, mu), ``e_mu`` wrapped to (-pi, pi]."""
    e = x[S_ALPHA + i] - cmd[i]
    if i == 2:
        e = wrap_pi(e)
    return e


@njit(cache=True)
def zero_error_reference(t, pp, ps):
    """Virtual image of a zero error in the current novel funnel and its time derivative.

    ``eps_ref(t) = T2(0; rho_L(t), rho_U(t))`` and ``d eps_ref / dt`` (the partial
    ``d T2 / d t`` at ``e = 0``), both from :mod:`ghvppc.ppc` (bounds of the channel's
    current convergence period, clamped T2).  The novel funnel always contains 0
    (``rho_L < 0 < rho_U``), so both are finite.
    """
    rl, rld, ru, rud = novel_current_bounds(t, pp, ps)
    eps_ref, _d0, tc_ref, _o0 = t2_eval(0.0, rl, rld, ru, rud, pp[PPC_NOVEL_KAPPA_MIN])
    return eps_ref, tc_ref


@njit(cache=True, inline="always")
def novel_channel(t, e, pp, ps):
    """:func:`ghvppc.ppc.novel_step` plus :func:`zero_error_reference`, bounds shared.

    The composition of the core's public kernels that ``novel_step`` itself performs
    (PCR update, bounds of the current period, clamped T2 at ``e``), with the T2 at
    ``e = 0`` evaluated on the same bounds instead of recomputing them (a test checks
    bit-identity with ``novel_step`` and ``zero_error_reference``).

    Returns
    -------
    tuple of float
        ``(eps, deps_de, deps_dt, rho_L, rho_U, reset, outside, eps_ref, deps_ref_dt)``.
    """
    d1, r1, d2, r2 = period_decays(t, pp, ps)
    return novel_channel_decays(t, e, pp, ps, d1, r1, d2, r2)


@njit(cache=True, inline="always")
def novel_channel_decays(t, e, pp, ps, d1, r1, d2, r2):
    """:func:`novel_channel` with the period's decays given (``pcr_update_bounds_decays``).

    ``ismc_step`` computes ``exp_decay`` of ``lam (t - t0)`` and ``eta (t - t0)`` once
    for all channels that share them (equal rates and period start: every channel
    until its first reset), instead of once per channel: the same floats.
    """
    reset, rl, rld, ru, rud = pcr_update_bounds_decays(t, e, pp, ps, d1, r1, d2, r2)
    kmin = pp[PPC_NOVEL_KAPPA_MIN]
    eps, de, dt, outside = t2_eval(e, rl, rld, ru, rud, kmin)
    eps_ref, _d0, tc_ref, _o0 = t2_eval(0.0, rl, rld, ru, rud, kmin)
    return eps, de, dt, rl, ru, reset, outside, eps_ref, tc_ref


@njit(cache=True, inline="always")
def ismc_reset(mode, t, x, cmd, CP, CS):
    """Initialise the ISMC state: zero integrators, PPC periods started at ``(t, e(t))``."""
    for k in range(CS.shape[0]):
        CS[k] = 0.0
    for i in range(3):
        e = channel_errors(x, cmd, i)
        pp = CP[IP_PPC + i * PPC_PARAM_STRIDE : IP_PPC + (i + 1) * PPC_PARAM_STRIDE]
        ps = CS[IS_PPC + i * PPC_STATE_STRIDE : IS_PPC + (i + 1) * PPC_STATE_STRIDE]
        if mode == MODE_NOVEL:
            novel_init(t, e, pp, ps)
        elif mode == MODE_CONVENTIONAL:
            conventional_init(t, e, pp, ps)


@njit(cache=True, inline="always")
def ismc_step(mode, t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag, pt=None):
    """One sample of the dual-loop ISMC (see the module docstring for the equations).

    Parameters
    ----------
    mode : int
        ``MODE_RAW``, ``MODE_NOVEL`` or ``MODE_CONVENTIONAL``.
    t : float
        Time, s.
    x : ndarray, shape (18,)
        Measured state.
    cmd, cmd_dot : ndarray, shape (3,)
        Prefiltered command ``[alpha_d, beta_d, mu_d]`` (rad) and its derivative.
    dt : float
        Sample time, s (integrators and the rate filter).
    CP, CS : ndarray
        Parameters (``IP_*``) and state (``IS_*``, mutated).
    MP : ndarray
        Nominal packed plant parameters (the model).
    u_out : ndarray, shape (3,)
        Output deflection commands (rad), already clipped to the limit.
    diag : ndarray
        Diagnostics (:mod:`ghvppc.control.diagnostics`).
    pt : ndarray or None
        The sample point of ``x`` from the simulation loop (the controller protocol's
        ``step_at_point``: :func:`ghvppc.control.affine.affine_terms` reads its
        trigonometric and air data instead of evaluating them); ``None``: evaluated here.
    """
    sw = int(CP[IP_SWITCH])

    # ---------------- outer loop: angles -> virtual rate command -----------------------
    # y_i holds e_dot*_i until the affine model's f_s is known (below)
    y0 = 0.0
    y1 = 0.0
    y2 = 0.0
    # funnel decays of the previous channel (exponents and values), reused when equal
    x1_prev = math.nan
    x2_prev = math.nan
    d1 = r1 = d2 = r2 = 0.0
    for i in range(3):
        e = channel_errors(x, cmd, i)
        eps_ref = 0.0
        tc_ref = 0.0
        if mode == MODE_RAW:
            eps = e
            td = 1.0
            tc = 0.0
            rho_l = 0.0
            rho_u = 0.0
            reset = 0.0
            outside = 0.0
        else:
            pp = CP[IP_PPC + i * PPC_PARAM_STRIDE : IP_PPC + (i + 1) * PPC_PARAM_STRIDE]
            ps = CS[IS_PPC + i * PPC_STATE_STRIDE : IS_PPC + (i + 1) * PPC_STATE_STRIDE]
            if mode == MODE_NOVEL:
                if math.isnan(ps[PPC_NOVEL_T0]):
                    novel_init(t, e, pp, ps)
                t_r = t - ps[PPC_NOVEL_T0]
                x1 = pp[PPC_NOVEL_LAMBDA] * t_r
                x2 = pp[PPC_NOVEL_ETA] * t_r
                if x1 != x1_prev:
                    d1, r1 = exp_decay(x1)
                    x1_prev = x1
                if x2 != x2_prev:
                    d2, r2 = exp_decay(x2)
                    x2_prev = x2
                eps, td, tc, rho_l, rho_u, reset, outside, er, tr = novel_channel_decays(
                    t, e, pp, ps, d1, r1, d2, r2
                )
                if CP[IP_EPS_REF] == 0.0:
                    eps_ref = er
                    tc_ref = tr
            else:
                if math.isnan(ps[PPC_CONV_T0]):
                    conventional_init(t, e, pp, ps)
                eps, td, tc, rho_l, rho_u, reset, outside = conventional_step(t, e, pp, ps)
            if reset > 0.5:
                CS[IS_INT_O + i] = 0.0
        c_o = CP[IP_C_O + i]
        ev = eps - eps_ref
        sigma = ev + c_o * CS[IS_INT_O + i]
        s = switch_fn(sw, sigma, CP[IP_PHI_O + i])
        edot = (-(tc - tc_ref) - c_o * ev - CP[IP_K1 + i] * s - CP[IP_K2 + i] * sigma) / td
        edot -= CP[IP_DSE + i] * s
        if i == 0:
            y0 = edot
        elif i == 1:
            y1 = edot
        else:
            y2 = edot
        diag[G_E + i] = e
        diag[G_RHO_L + i] = rho_l
        diag[G_RHO_U + i] = rho_u
        diag[G_EPS + i] = eps
        diag[G_EPS_REF + i] = eps_ref
        diag[G_RESET + i] = reset
        diag[G_OUTSIDE + i] = outside
        diag[G_SIGMA_O + i] = sigma
    # the affine model after the channels (it needs none of their values, they none of
    # its until here): the channels' latency-bound chain (T2, switching function, edot)
    # then overlaps the start of the model's independent work instead of waiting behind
    # it (the same operations: y_i = (Theta_dot_d - f_s) + e_dot*, as before)
    (g00, g01, g02, g10, g11, g12, g20, g21, g22, ff0, ff1, ff2, fs0, fs1, fs2,
     sa, ca, sb, cb, _mach, _qbar) = affine_terms(x, MP, pt)  # fmt: skip
    y0 = cmd_dot[0] - fs0 + y0
    y1 = cmd_dot[1] - fs1 + y1
    y2 = cmd_dot[2] - fs2 + y2
    wq, wr, wp = gs_solve_trig(sa, ca, sb, cb, y0, y1, y2)

    # ---------------- omega_dot_d: first-order filter on omega_v ------------------------
    tau = CP[IP_TAU_W]
    if CS[IS_WF_INIT] == 0.0:
        CS[IS_WF] = wq
        CS[IS_WF + 1] = wr
        CS[IS_WF + 2] = wp
        CS[IS_WF_INIT] = 1.0
    if CS[IS_DECAY_DT] != dt:
        CS[IS_DECAY] = math.exp(-dt / tau)
        CS[IS_DECAY_DT] = dt
    decay = CS[IS_DECAY]
    wdd0, CS[IS_WF] = rate_filter_step(wq, CS[IS_WF], decay, dt)
    wdd1, CS[IS_WF + 1] = rate_filter_step(wr, CS[IS_WF + 1], decay, dt)
    wdd2, CS[IS_WF + 2] = rate_filter_step(wp, CS[IS_WF + 2], decay, dt)

    # ---------------- inner loop: rates -> deflections ----------------------------------
    ew0 = x[S_Q] - wq
    ew1 = x[S_R] - wr
    ew2 = x[S_P] - wp
    v0 = 0.0
    v1 = 0.0
    v2 = 0.0
    for i in range(3):
        if i == 0:
            ew = ew0
            wdd = wdd0
        elif i == 1:
            ew = ew1
            wdd = wdd1
        else:
            ew = ew2
            wdd = wdd2
        c_i = CP[IP_C_I + i]
        sig = ew + c_i * CS[IS_INT_I + i]
        s = switch_fn(sw, sig, CP[IP_PHI_I + i])
        ffi = ff0 if i == 0 else (ff1 if i == 1 else ff2)
        vi = wdd - ffi - c_i * ew - (CP[IP_DFE + i] + CP[IP_K3 + i]) * s - CP[IP_K4 + i] * sig
        if i == 0:
            v0 = vi
        elif i == 1:
            v1 = vi
        else:
            v2 = vi
        diag[G_SIGMA_I + i] = sig
    u0, u1, u2, used = solve3_regularised_s(
        g00, g01, g02, g10, g11, g12, g20, g21, g22, v0, v1, v2, CP[IP_RCOND], CP[IP_DLS]
    )
    CS[IS_DLS] = used

    # ---------------- limits, anti-windup ----------------------------------------------
    sat = limit_commands(u0, u1, u2, x, CP[IP_LIMIT], CP[IP_RATE], dt, MP, u_out, diag)
    CS[IS_SAT] = sat
    if not (sat > 0.5 and CP[IP_ANTIWINDUP] > 0.5):
        for i in range(3):
            ew = ew0 if i == 0 else (ew1 if i == 1 else ew2)
            io = CS[IS_INT_O + i] + (diag[G_EPS + i] - diag[G_EPS_REF + i]) * dt
            ii = CS[IS_INT_I + i] + ew * dt
            c_o = CP[IP_C_O + i]
            c_i = CP[IP_C_I + i]
            mo = CP[IP_IMAX_O + i]
            mi = CP[IP_IMAX_I + i]
            if c_o > 0.0:
                io = clip(io, -mo / c_o, mo / c_o)
            if c_i > 0.0:
                ii = clip(ii, -mi / c_i, mi / c_i)
            CS[IS_INT_O + i] = io
            CS[IS_INT_I + i] = ii
    diag[G_OMEGA_V] = wq
    diag[G_OMEGA_V + 1] = wr
    diag[G_OMEGA_V + 2] = wp
    diag[G_OMEGA_DDOT] = wdd0
    diag[G_OMEGA_DDOT + 1] = wdd1
    diag[G_OMEGA_DDOT + 2] = wdd2
