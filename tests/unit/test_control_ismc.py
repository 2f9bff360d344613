"""Dual-loop ISMC kernel: control laws (eqs. 21-26 as derived), equilibrium, anti-windup.

The laws are checked by reconstructing, from the kernel's outputs and an independent
evaluation of the affine model and of the PPC core, the closed-loop identities they
are designed to enforce (to ~1e-10 relative: pure floating-point re-association).
"""

from __future__ import annotations

import decimal
import math

import numpy as np
import pytest

from ghvppc.control import ismc as I
from ghvppc.control.affine import evaluate_affine
from ghvppc.control.diagnostics import (
    G_EPS,
    G_EPS_REF,
    G_OMEGA_DDOT,
    G_OMEGA_V,
    G_RHO_L,
    G_RHO_U,
    G_SAT,
    G_SIGMA_I,
    G_SIGMA_O,
    N_DIAG,
)
from ghvppc.control.params import DSMCParams, NPPCParams, PPCParams
from ghvppc.ppc.reset import conventional_step, novel_step
from ghvppc.vehicle.params import PlantParams
from ghvppc.vehicle.trim import trim

MODES = {
    "dsmc": (I.MODE_RAW, DSMCParams),
    "nppc": (I.MODE_NOVEL, NPPCParams),
    "ppc": (I.MODE_CONVENTIONAL, PPCParams),
}
DT = 0.005


def _trim_state(variant="paper", alpha_deg=0.0):
    plant = PlantParams(aero_variant=variant)
    a = math.radians(alpha_deg)
    tr = trim(4590.0, 33000.0, a, plant=plant)
    return plant.pack(), tr.state(4590.0, 33000.0, a)


def _run_step(mode, CP, CS, x, cmd, cmd_dot, t, MP):
    u = np.zeros(3)
    diag = np.zeros(N_DIAG)
    I.ismc_step(mode, t, x, cmd, cmd_dot, DT, CP, CS, MP, u, diag)
    return u, diag


@pytest.mark.parametrize("name", list(MODES))
@pytest.mark.parametrize("variant", ["paper", "faithful"])
def test_zero_error_holds_the_attitude(name, variant):
    """Zero angle errors: omega_v holds the angles (g_s omega_v + f_s = 0, f_s from the
    forces and gravity, not zero at a moment trim) and, with the body rates already at
    omega_v, the deflections make the angular acceleration zero (g_f U + f_f = 0)."""
    mode, cls = MODES[name]
    MP, x = _trim_state(variant, 1.0)
    gs, fs, _gf, _ff = evaluate_affine(x, MP)
    w_hold = np.linalg.solve(gs, -fs)
    x[[10, 11, 9]] = w_hold
    CP = cls().pack()
    CS = np.zeros(I.N_ISMC_STATE)
    cmd = x[6:9].copy()
    I.ismc_reset(mode, 0.0, x, cmd, CP, CS)
    u, diag = _run_step(mode, CP, CS, x, cmd, np.zeros(3), 0.0, MP)
    gs, fs, gf, ff = evaluate_affine(x, MP)
    np.testing.assert_allclose(diag[G_OMEGA_V : G_OMEGA_V + 3], w_hold, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(gf @ u + ff, 0.0, atol=1e-10)
    assert np.all(diag[G_SAT : G_SAT + 3] == 0.0)
    np.testing.assert_allclose(diag[G_SIGMA_O : G_SIGMA_O + 3], 0.0, atol=1e-12)
    # the pitch rate that holds alpha is small but not zero (lift < weight at trim)
    assert 0.0 < abs(w_hold[0]) < 0.01


def _perturbed(variant="paper"):
    MP, x = _trim_state(variant, 2.0)
    x[6] += math.radians(0.02)
    x[7] += math.radians(-0.005)
    x[8] += math.radians(0.01)
    x[9:12] = (0.0002, -0.0003, 0.0001)
    return MP, x


@pytest.mark.parametrize("name", list(MODES))
def test_outer_and_inner_laws(name):
    """Reconstruct eqs. (22)/(24) and (25)/(26) from the outputs (no saturation)."""
    mode, cls = MODES[name]
    MP, x = _perturbed()
    base = cls()
    # non-zero robust terms so that every term of the laws is exercised
    p = base.model_copy(
        update={"outer": base.outer.model_copy(update={"delta_sE": (1e-4, 2e-4, 5e-5)})}
    )
    CP = p.pack()
    CS = np.zeros(I.N_ISMC_STATE)
    cmd = np.radians([2.0, 0.0, 0.0])
    cmd_dot = np.array([0.001, 0.0002, -0.0003])
    t = 0.7
    I.ismc_reset(mode, 0.0, x, cmd, CP, CS)
    # give the integrators and the rate filter a history
    scale = 1.0 if mode != I.MODE_RAW else 1e-3  # integral units: 1 (PPC) or rad (DSMC)
    CS[I.IS_INT_O : I.IS_INT_O + 3] = (1e-3 * scale, -2e-3 * scale, 3e-3 * scale)
    CS[I.IS_INT_I : I.IS_INT_I + 3] = (1e-5, -2e-5, 3e-5)
    probe = CS.copy()
    _u, d0 = _run_step(mode, CP, probe, x, cmd, cmd_dot, t, MP)
    CS[I.IS_WF : I.IS_WF + 3] = d0[G_OMEGA_V : G_OMEGA_V + 3] + (2e-4, -1e-4, 5e-5)
    # omega_v does not depend on the body rates: put them near it (small e_omega)
    x[[10, 11, 9]] = d0[G_OMEGA_V : G_OMEGA_V + 3] + (1e-4, 5e-5, -1e-4)
    CS[I.IS_WF_INIT] = 1.0
    ppc_before = CS[I.IS_PPC : I.IS_PPC + 3 * I.PPC_STATE_STRIDE].copy()
    wf_before = CS[I.IS_WF : I.IS_WF + 3].copy()
    io_before = CS[I.IS_INT_O : I.IS_INT_O + 3].copy()
    ii_before = CS[I.IS_INT_I : I.IS_INT_I + 3].copy()
    u, diag = _run_step(mode, CP, CS, x, cmd, cmd_dot, t, MP)
    assert np.all(diag[G_SAT : G_SAT + 3] == 0.0), np.degrees(u - x[12:15])
    gs, fs, gf, ff = evaluate_affine(x, MP)
    e = x[6:9] - cmd
    outer = p.outer
    wv = diag[G_OMEGA_V : G_OMEGA_V + 3]
    for i in range(3):
        if mode == I.MODE_RAW:
            eps, td, tc, eps_ref, tc_ref = e[i], 1.0, 0.0, 0.0, 0.0
        else:
            ps = ppc_before[i * I.PPC_STATE_STRIDE : (i + 1) * I.PPC_STATE_STRIDE].copy()
            pp = CP[I.IP_PPC + i * I.PPC_PARAM_STRIDE : I.IP_PPC + (i + 1) * I.PPC_PARAM_STRIDE]
            kern = novel_step if mode == I.MODE_NOVEL else conventional_step
            eps, td, tc, *_ = kern(
                t, e[i], pp[: (I.PPC_NOVEL_SIZE if mode == I.MODE_NOVEL else 5)], ps
            )
            if mode == I.MODE_NOVEL:
                eps_ref, tc_ref = I.zero_error_reference(t, pp[: I.PPC_NOVEL_SIZE], ps)
            else:
                eps_ref, tc_ref = 0.0, 0.0
        assert math.isclose(diag[G_EPS + i], eps, rel_tol=1e-12, abs_tol=1e-15)
        assert math.isclose(diag[G_EPS_REF + i], eps_ref, rel_tol=1e-12, abs_tol=1e-15)
        sigma = (eps - eps_ref) + outer.c_o[i] * io_before[i]
        assert math.isclose(diag[G_SIGMA_O + i], sigma, rel_tol=1e-12, abs_tol=1e-15)
        s = math.tanh(sigma / outer.phi[i])
        # eps_dot - eps_ref_dot predicted with omega = omega_v (nominal, Delta_s = 0)
        edot = gs[i] @ wv + fs[i] - cmd_dot[i]
        lhs = td * edot + tc - tc_ref
        rhs = (
            -outer.c_o[i] * (eps - eps_ref)
            - outer.k1[i] * s
            - outer.k2[i] * sigma
            - td * outer.delta_sE[i] * s
        )
        assert math.isclose(lhs, rhs, rel_tol=1e-9, abs_tol=1e-12 * max(1.0, abs(td)))
    # inner loop: omega_dot_d is the derivative of the filter state, and eq. (26)
    tau = p.common.tau_rate_filter
    wdd = diag[G_OMEGA_DDOT : G_OMEGA_DDOT + 3]
    decay = math.exp(-DT / tau)
    np.testing.assert_allclose(wdd, (wv - wf_before) * (1.0 - decay) / DT, rtol=1e-12)
    w = x[[10, 11, 9]]
    ew = w - wv
    inner = p.inner
    sig_i = ew + np.array(inner.c_i) * ii_before
    np.testing.assert_allclose(diag[G_SIGMA_I : G_SIGMA_I + 3], sig_i, rtol=1e-12, atol=1e-15)
    si = np.tanh(sig_i / np.array(inner.phi))
    target = (
        wdd
        - np.array(inner.c_i) * ew
        - (np.array(inner.delta_fE) + np.array(inner.k3)) * si
        - np.array(inner.k4) * sig_i
    )
    np.testing.assert_allclose(gf @ u + ff, target, rtol=1e-9, atol=1e-9)
    # integrators advanced by one Euler step (no saturation)
    np.testing.assert_allclose(
        CS[I.IS_INT_O : I.IS_INT_O + 3],
        io_before + (diag[G_EPS : G_EPS + 3] - diag[G_EPS_REF : G_EPS_REF + 3]) * DT,
        rtol=1e-12,
    )
    np.testing.assert_allclose(CS[I.IS_INT_I : I.IS_INT_I + 3], ii_before + ew * DT, rtol=1e-12)
    # the filter state followed the exact discrete solution
    np.testing.assert_allclose(
        CS[I.IS_WF : I.IS_WF + 3], wv + (wf_before - wv) * math.exp(-DT / tau), rtol=1e-12
    )


@pytest.mark.parametrize("name", list(MODES))
def test_saturation_clips_and_freezes_integrators(name):
    mode, cls = MODES[name]
    MP, x = _perturbed()
    CP = cls().pack()
    CS = np.zeros(I.N_ISMC_STATE)
    cmd = np.radians([12.0, 0.0, 0.0])  # a 10 deg error: the law saturates the elevons
    I.ismc_reset(mode, 0.0, x, cmd, CP, CS)
    CS[I.IS_INT_O : I.IS_INT_O + 3] = (0.01, -0.02, 0.03)
    before = CS[: I.IS_WF].copy()
    # t = 0: the NPPC funnel of the reset still contains the error (no PCR reset)
    u, diag = _run_step(mode, CP, CS, x, cmd, np.zeros(3), 0.0, MP)
    lim = math.radians(20.0)
    assert np.all(np.abs(u) <= lim)
    assert diag[G_SAT : G_SAT + 3].max() == 1.0
    np.testing.assert_array_equal(CS[: I.IS_WF], before)


def test_zero_error_reference_derivative_matches_finite_differences():
    p = NPPCParams()
    pp = p.funnel_alpha.to_array()
    ps = np.full(I.PPC_NOVEL_STATE, np.nan)
    from ghvppc.ppc.reset import novel_init

    for e0, t in ((-0.02, 0.3), (0.001, 1.7), (0.05, 0.05)):
        novel_init(0.0, e0, pp, ps)
        h = 1e-6
        ep, _ = I.zero_error_reference(t + h, pp, ps)
        em, _ = I.zero_error_reference(t - h, pp, ps)
        e_ref, d_ref = I.zero_error_reference(t, pp, ps)
        assert math.isfinite(e_ref)
        assert math.isclose(d_ref, (ep - em) / (2 * h), rel_tol=1e-6, abs_tol=1e-8)


@pytest.mark.parametrize(
    ("a", "w"), [(0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi),
                 (7.0, 7.0 - 2 * math.pi), (-7.0, -7.0 + 2 * math.pi)],
)  # fmt: skip
def test_wrap_pi(a, w):
    assert math.isclose(I.wrap_pi(a), w, abs_tol=1e-12)


def test_switch_functions():
    assert I.switch_fn(I.SWITCH_SIGN, -3.0, 1.0) == -1.0
    assert I.switch_fn(I.SWITCH_SIGN, 0.0, 1.0) == 0.0
    assert I.switch_fn(I.SWITCH_SAT, 0.5, 1.0) == 0.5
    assert I.switch_fn(I.SWITCH_SAT, -5.0, 1.0) == -1.0
    assert math.isclose(I.switch_fn(I.SWITCH_TANH, 0.3, 0.1), math.tanh(3.0))


def _tanh_correctly_rounded(z: float) -> float:
    """``tanh(z)`` rounded once to the nearest float (60-digit decimal, then ``float``).

    ``exp(2z) - 1`` loses at most the 19 leading digits to cancellation for the
    arguments used (``|z| >= 2^-60``), leaving 40 or more correct digits: far more than
    the 17 that decide the rounding.
    """
    with decimal.localcontext() as ctx:
        ctx.prec = 60
        e = (2 * decimal.Decimal(z)).exp()
        return float((e - 1) / (e + 1))


def _tanh_exact(z: float) -> decimal.Decimal:
    """``tanh(z)`` to 60 digits (the same evaluation as :func:`_tanh_correctly_rounded`)."""
    with decimal.localcontext() as ctx:
        ctx.prec = 60
        e = (2 * decimal.Decimal(z)).exp()
        return (e - 1) / (e + 1)


def test_small_argument_tanh_is_correctly_rounded():
    # below 2^-27 the switching function returns z, which must be tanh(z) correctly
    # rounded; above, it is the polynomial (test below) or libm's tanh.  Arguments:
    # every power of two from 2^-60 to 2^-20 and its neighbouring floats, and 400
    # seeded values in between.
    rng = np.random.default_rng(20261222)
    zs = []
    for e in range(-60, -19):
        p2 = 2.0**e
        zs += [p2, math.nextafter(p2, 0.0), math.nextafter(p2, 1.0)]
    zs += list(2.0 ** rng.uniform(-60.0, -20.0, 400))
    below = above = 0
    for z in zs:
        for v in (z, -z):
            got = I.switch_fn(I.SWITCH_TANH, v, 1.0)
            if abs(v) < I.TANH_LINEAR_BELOW:
                below += 1
                assert got == v == _tanh_correctly_rounded(v), v
            else:
                above += 1
                assert got == I.tanh_small(v), v
    assert below > 500 and above > 100
    # signed zero, NaN and the saturated ends go through as tanh gives them
    assert math.copysign(1.0, I.switch_fn(I.SWITCH_TANH, -0.0, 1.0)) == -1.0
    assert math.isnan(I.switch_fn(I.SWITCH_TANH, math.nan, 1.0))
    assert I.switch_fn(I.SWITCH_TANH, -math.inf, 1.0) == -1.0
    # from TANH_POLY_BELOW up: libm's tanh unchanged
    for v in (I.TANH_POLY_BELOW, 0.3, 0.99, 1.5, 20.0, 400.0):
        assert I.switch_fn(I.SWITCH_TANH, v, 1.0) == math.tanh(v)
        assert I.switch_fn(I.SWITCH_TANH, -v, 1.0) == math.tanh(-v)


def test_tanh_taylor_coefficients():
    # the floats nearest to the exact Taylor coefficients of tanh z / z - 1 (in z^2)
    from fractions import Fraction

    a = [Fraction(1)]
    for k in range(1, 11):
        a.append(-sum(a[i] * a[k - 1 - i] for i in range(k)) / (2 * k + 1))
    got = [getattr(I, f"TANH_C{k}") for k in range(1, 11)]
    assert got == [float(c) for c in a[1:]]
    assert a[1:4] == [Fraction(-1, 3), Fraction(2, 15), Fraction(-17, 315)]
    # the first omitted term bounds the truncation (alternating, decreasing for w < 1/16)
    a11 = -sum(a[i] * a[10 - i] for i in range(11)) / 23
    assert abs(float(a11)) * I.TANH_POLY_BELOW**22 < 2.3e-18


def test_polynomial_tanh_is_faithfully_rounded():
    # from 2^-27 to 1/4 the switching function's tanh is the polynomial: within one ulp
    # of the exact tanh (faithful rounding; the bound is derived in tanh_small's
    # docstring: 0.5 ulp final rounding + < 0.1 ulp correction and coefficient
    # roundings + 0.02 ulp truncation, the last two in ulps of z; tanh z > (47/48) z
    # here, so an ulp of the result is at least half an ulp of z: < 0.74 ulp), odd
    # exactly, and correctly rounded at least as often as libm's tanh.  Arguments:
    # powers of two from 2^-27 to 2^-3, their neighbours, both ends of the range and
    # 4,000 seeded values (log-uniform and uniform).
    rng = np.random.default_rng(20261223)
    zs = [I.TANH_LINEAR_BELOW, math.nextafter(I.TANH_POLY_BELOW, 0.0)]
    for e in range(-27, -2):
        p2 = 2.0**e
        zs += [p2, math.nextafter(p2, 0.0), math.nextafter(p2, 1.0)]
    zs += list(2.0 ** rng.uniform(-27.0, -2.0, 2000))
    zs += list(rng.uniform(0.0, I.TANH_POLY_BELOW, 2000))
    worst = 0.0
    poly_cr = libm_cr = 0
    n = 0
    for z in zs:
        if not (I.TANH_LINEAR_BELOW <= z < I.TANH_POLY_BELOW):
            continue
        n += 1
        got = I.switch_fn(I.SWITCH_TANH, z, 1.0)
        assert got == I.tanh_small(z)
        assert I.switch_fn(I.SWITCH_TANH, -z, 1.0) == -got
        exact = _tanh_exact(z)
        ulp = math.ulp(float(exact))
        err = abs(float((decimal.Decimal(got) - exact) / decimal.Decimal(ulp)))
        worst = max(worst, err)
        poly_cr += got == float(exact)
        libm_cr += math.tanh(z) == float(exact)
    assert n > 3900
    assert worst < 1.0
    assert poly_cr >= libm_cr


def test_novel_channel_is_novel_step_plus_reference():
    """The shared-bounds composition equals the core's novel_step bit for bit."""
    from ghvppc.ppc.reset import novel_init, novel_step

    pp = NPPCParams().funnel_alpha.to_array()
    rng = np.random.default_rng(1)
    for _ in range(200):
        ps1 = np.full(I.PPC_NOVEL_STATE, np.nan)
        novel_init(0.0, float(rng.normal(0, 0.02)), pp, ps1)
        ps2 = ps1.copy()
        ps3 = ps1.copy()
        t = float(rng.uniform(0.0, 5.0))
        e = float(rng.normal(0, 0.03))
        a = I.novel_channel(t, e, pp, ps1)
        b = novel_step(t, e, pp, ps2)
        assert a[:7] == b
        np.testing.assert_array_equal(ps1, ps2)
        # the reference is evaluated on the post-update (possibly reset) period
        novel_step(t, e, pp, ps3)
        assert a[7:] == I.zero_error_reference(t, pp, ps3)


def test_no_allocation_per_step():
    """The compiled step allocates nothing (scratch lives in CS): NRT statistics."""
    from numba import njit
    from numba.core.runtime import _nrt_python, rtsys

    MP, x = _trim_state("faithful", 1.0)
    CP = NPPCParams().pack()
    CS = np.zeros(I.N_ISMC_STATE)
    u = np.zeros(3)
    d = np.zeros(N_DIAG)
    z = np.zeros(3)

    @njit
    def many(n, x, CP, CS, MP, u, d, cmd, cd):
        for k in range(n):
            I.ismc_step(I.MODE_NOVEL, k * DT, x, cmd, cd, DT, CP, CS, MP, u, d)

    many(2, x, CP, CS, MP, u, d, z, z)
    was_enabled = _nrt_python.memsys_stats_enabled()
    _nrt_python.memsys_enable_stats()
    try:
        counts = []
        for n in (10, 2000):
            s0 = rtsys.get_allocation_stats()
            many(n, x, CP, CS, MP, u, d, z, z)
            s1 = rtsys.get_allocation_stats()
            counts.append(s1.alloc - s0.alloc)
    finally:
        if not was_enabled:
            _nrt_python.memsys_disable_stats()
    assert counts[0] == counts[1]  # only the call boundary, independent of the steps


@pytest.mark.parametrize("dt, tau", [(0.005, 0.02), (0.001, 0.02), (0.005, 0.1)])
def test_rate_filter_derivative_has_unit_gain_on_slow_signals(dt, tau):
    """omega_dot_d of a ramp is its slope; of a slow sine, its derivative.

    The former rule ``(w - f)/tau`` gave ``(dt/tau)/(1 - exp(-dt/tau))`` = 1.130 at
    dt = 5 ms, tau = 20 ms: this test fails on it by 13 % (tolerance 1e-9 relative).
    """
    decay = math.exp(-dt / tau)
    r, f, w = 0.7, 0.0, 0.0
    for k in range(int(40 * tau / dt)):  # 40 time constants: transient e^-40 gone
        w = r * k * dt
        wdd, f = I.rate_filter_step(w, f, decay, dt)
    assert wdd == pytest.approx(r, rel=1e-9)
    assert (dt / tau) / (1.0 - decay) > 1.0 + dt / (2.0 * tau) - 1e-12  # the old gain
    # slow sine (omega tau = 0.05): the filter's discrete frequency response
    # H(z) = ((1 - d)/dt)(z - 1)/(z - d) against j omega; |H/(j omega)| - 1 is
    # O((omega tau)^2) = 2.5e-3, its phase lag ~ omega (tau + dt/2)
    om = 0.05 / tau
    z = np.exp(1j * om * dt)
    h = (1.0 - decay) / dt * (z - 1.0) / (z - decay)
    assert abs(abs(h) / om - 1.0) < 2 * (om * tau) ** 2
    amp, f = [], 0.0
    ks = np.arange(int(round(8 * math.pi / (om * dt))))
    for k in ks:
        wdd, f = I.rate_filter_step(math.sin(om * k * dt), f, decay, dt)
        amp.append(wdd)
    tail = np.asarray(amp)[len(ks) // 2 :]
    assert np.max(np.abs(tail)) == pytest.approx(abs(h), rel=1e-3)


@pytest.mark.parametrize("case", ["shared", "one_reset", "own_rates"])
def test_shared_funnel_decays_are_the_per_channel_values(case):
    """ismc_step evaluates exp_decay once for channels with equal exponents (equal rates
    and period start); with equal, partly equal or all different exponents the funnel
    values are those of novel_channel evaluated per channel, bit for bit."""
    from ghvppc.ppc.params import NP_ETA, NP_LAMBDA, NS_T0

    MP, x = _trim_state("faithful", 1.0)
    CP = NPPCParams().pack()
    CS = np.zeros(I.N_ISMC_STATE)
    cmd = x[6:9] + np.array([2e-3, -1e-3, 3e-3])
    I.ismc_reset(I.MODE_NOVEL, 0.0, x, cmd, CP, CS)

    def ch(k, stride, base):
        return slice(base + k * stride, base + (k + 1) * stride)

    if case == "one_reset":
        CS[ch(1, I.PPC_STATE_STRIDE, I.IS_PPC)][NS_T0] = 0.37
    if case == "own_rates":
        for k in range(3):
            CP[ch(k, I.PPC_PARAM_STRIDE, I.IP_PPC)][NP_LAMBDA] *= 1.0 + 0.1 * k
            CP[ch(k, I.PPC_PARAM_STRIDE, I.IP_PPC)][NP_ETA] *= 1.0 - 0.1 * k
    t = 1.234
    ref = []
    for k in range(3):
        pp = CP[ch(k, I.PPC_PARAM_STRIDE, I.IP_PPC)].copy()
        ps = CS[ch(k, I.PPC_STATE_STRIDE, I.IS_PPC)].copy()
        ref.append(I.novel_channel(t, float(I.channel_errors(x, cmd, k)), pp, ps))
    _u, diag = _run_step(I.MODE_NOVEL, CP, CS, x, cmd, np.zeros(3), t, MP)
    for k in range(3):
        eps, _d, _t, rho_l, rho_u, _reset, _out, eps_ref, _tr = ref[k]
        assert diag[G_EPS + k] == eps
        assert diag[G_RHO_L + k] == rho_l
        assert diag[G_RHO_U + k] == rho_u
        assert diag[G_EPS_REF + k] == eps_ref


@pytest.mark.parametrize("name", list(MODES))
def test_builtin_steps_divide_as_ieee(name):
    """The built-ins' step kernels compile with IEEE division (``KERNEL_OPTIONS``): a zero
    divisor gives inf, here ``exp(-dt / tau_w) = exp(-inf) = 0`` (the filter then passes
    omega_v straight through), where numba's default error model raises
    ``ZeroDivisionError``; the values otherwise are those of the inlined ``ismc_step``."""
    from numba import njit

    from ghvppc.control.ismc import KERNEL_OPTIONS
    from ghvppc.control.registry import get_controller

    assert KERNEL_OPTIONS["error_model"] == "numpy"
    ctl = get_controller(name)
    mode, params = MODES[name]
    MP, x = _trim_state("faithful", 1.0)
    cmd = x[I.S_ALPHA : I.S_ALPHA + 3].copy()
    cmd[0] += 1e-3
    z = np.zeros(3)
    CP = params().pack()
    outs = []
    for kernels in (ctl, I):
        CS = np.zeros(I.N_ISMC_STATE)
        u, d = np.zeros(3), np.zeros(N_DIAG)
        if kernels is ctl:
            ctl.reset(0.0, x, cmd, DT, CP, CS, MP)
            for k in range(3):
                ctl.step(k * DT, x, cmd, z, DT, CP, CS, MP, u, d)
        else:
            I.ismc_reset(mode, 0.0, x, cmd, CP, CS)
            for k in range(3):
                I.ismc_step(mode, k * DT, x, cmd, z, DT, CP, CS, MP, u, d)
        outs.append((u, d, CS))
    for a, b in zip(*outs, strict=True):
        np.testing.assert_array_equal(a, b)

    CP0 = CP.copy()
    CP0[I.IP_TAU_W] = 0.0  # tau_w > 0 is validated: only a hand-made CP divides by zero
    CS = np.zeros(I.N_ISMC_STATE)
    u, d = np.zeros(3), np.zeros(N_DIAG)
    ctl.reset(0.0, x, cmd, DT, CP0, CS, MP)
    ctl.step(0.0, x, cmd, z, DT, CP0, CS, MP, u, d)
    assert CS[I.IS_DECAY] == 0.0 and np.all(np.isfinite(u))

    @njit  # numba's default error model, for contrast
    def default_step(t, x, cmd, cd, CP, CS, MP, u, d):
        I.ismc_step(mode, t, x, cmd, cd, DT, CP, CS, MP, u, d)

    CS[:] = 0.0
    I.ismc_reset(mode, 0.0, x, cmd, CP0, CS)
    with pytest.raises(ZeroDivisionError):
        default_step(0.0, x, cmd, z, CP0, CS, MP, u, d)


@pytest.mark.parametrize("name", list(MODES))
def test_builtin_kernels_compile_without_refcounting(name):
    """The built-ins' kernels take ``_nrt=False`` where numba has the switch
    (``KERNEL_OPTIONS``): the loop hands them borrowed arrays, whose incref/decref calls
    were pure cost; their values are those of the inlined ``ismc_step``
    (:func:`test_builtin_steps_divide_as_ieee`)."""
    from ghvppc._jit import nrt_switch
    from ghvppc.control.ismc import KERNEL_OPTIONS
    from ghvppc.control.registry import get_controller

    ctl = get_controller(name)
    for kernel in (ctl.reset, ctl.step):
        if nrt_switch():
            assert KERNEL_OPTIONS["_nrt"] is False
            assert kernel.targetoptions["_nrt"] is False
        else:  # pragma: no cover - a numba without the private switch
            assert "_nrt" not in KERNEL_OPTIONS
