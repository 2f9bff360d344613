"""PCR mechanism, per-step kernels of both schemes and the PrescribedPerformance wrapper."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from ghvppc.ppc import (
    CS_KL,
    CS_KU,
    CS_LAST_OUTSIDE,
    CS_OUTSIDE_COUNT,
    CS_SIZE,
    CS_T0,
    NS_E0,
    NS_G02_EFF,
    NS_LAST_RESET,
    NS_PEAK_SEARCH,
    NS_RESET_COUNT,
    NS_SC,
    NS_SIZE,
    NS_T0,
    OUT_EPS,
    OUT_OUTSIDE,
    OUT_RESET,
    OUT_RHO_L,
    OUT_RHO_U,
    OUT_SIZE,
    ConventionalPPCParams,
    NovelPPCParams,
    PPCOutput,
    PrescribedPerformance,
    aac_factor,
    conventional_state_new,
    conventional_step,
    novel_current_bounds,
    novel_init,
    novel_state_new,
    novel_step,
    pcr_update,
)

P = NovelPPCParams(lam=1.5, eta=2.0, zeta=0.15, xi=0.3, g01=1.0, g02=5.0, z0=0.5, a=2.0)
PA = P.to_array()
C = ConventionalPPCParams(rho0=1.0, rho_inf=0.05, l=1.0, M=0.5)
CA = C.to_array()
DT = 0.005


def inside_signal(t: float, e0: float) -> float:
    """Error decaying faster than the funnel: stays inside for e0 = 3."""
    return e0 * math.exp(-4.0 * t)


def test_state_layouts() -> None:
    s = novel_state_new()
    assert s.shape == (NS_SIZE,) and math.isnan(s[NS_T0]) and s[NS_RESET_COUNT] == 0.0
    novel_init(1.0, -2.0, PA, s)
    assert s[NS_T0] == 1.0 and s[NS_E0] == -2.0
    assert s[NS_SC] == aac_factor(-2.0, P.z0, P.a) and s[NS_G02_EFF] == P.g02
    assert s[NS_RESET_COUNT] == 0.0 and s[NS_LAST_RESET] == 0.0
    c = conventional_state_new()
    assert c.shape == (CS_SIZE,) and math.isnan(c[CS_T0])
    assert sorted(
        {NS_T0, NS_SC, NS_E0, NS_RESET_COUNT, NS_LAST_RESET, NS_G02_EFF, NS_PEAK_SEARCH}
    ) == list(range(NS_SIZE))


def test_signal_staying_inside_triggers_no_reset() -> None:
    s = novel_state_new()
    e0 = 3.0
    novel_init(0.0, e0, PA, s)
    for k in range(1, 2001):
        t = k * DT
        e = inside_signal(t, e0)
        r = novel_step(t, e, PA, s)
        assert r[OUT_RESET] == 0.0 and r[OUT_OUTSIDE] == 0.0
        assert r[OUT_RHO_L] < e < r[OUT_RHO_U]
    assert s[NS_RESET_COUNT] == 0.0 and s[NS_T0] == 0.0


@pytest.mark.parametrize("side", ["upper", "lower"])
def test_leaving_bounds_triggers_exactly_one_reset(side: str) -> None:
    """Inside signal; at step k_jump a disturbance pushes the error 2 beyond a bound of the
    current period, after which it decays again (faster than the funnel).  Exactly one
    reset, at k_jump; the new period starts there and contains the error."""
    s = novel_state_new()
    e0 = 3.0
    novel_init(0.0, e0, PA, s)
    k_jump = 800
    t_jump = k_jump * DT
    lo_j, _, up_j, _ = novel_current_bounds(t_jump, PA, s)
    e_jump = (up_j + 2.0) if side == "upper" else (lo_j - 2.0)
    resets = []
    for k in range(1, 1601):
        t = k * DT
        if k < k_jump:
            e = inside_signal(t, e0)
        else:
            e = e_jump * math.exp(-4.0 * (t - t_jump))
        if k == k_jump:
            old_lo, _, old_up, _ = novel_current_bounds(t, PA, s)
            assert not (old_lo < e < old_up)
        r = novel_step(t, e, PA, s)
        if r[OUT_RESET]:
            resets.append(k)
            assert s[NS_T0] == t and s[NS_E0] == e
            assert math.copysign(1.0, s[NS_SC]) == math.copysign(1.0, e)
        assert r[OUT_OUTSIDE] == 0.0
        assert r[OUT_RHO_L] < e < r[OUT_RHO_U]
        assert all(math.isfinite(v) for v in r)
    assert resets == [k_jump]
    assert s[NS_RESET_COUNT] == 1.0


@pytest.mark.parametrize("rule", ["running_peak", "reset_instant"])
def test_aac_after_a_reset_running_peak_or_reset_instant(rule: str) -> None:
    """A shock-like excursion: the error leaves the funnel and keeps growing for 0.2 s
    (to 4x its value at the reset), then decays.  Running peak: one reset, the period
    follows the growth (restarted at each new peak, not counted) and starts its decay
    at the peak with the peak's AAC factor.  Reset instant: s_c from the first sample;
    the error outgrows the 5 % containment margin and PCR must fire again and again."""
    pa = P.model_copy(update={"aac_rule": rule}).to_array()
    s = novel_state_new()
    novel_init(0.0, 0.01, pa, s)
    k_jump, k_peak = 400, 440
    e_j = 4.0 * P.g02  # beyond the funnel; the new one is sized by containment of e0
    assert e_j > novel_current_bounds(k_jump * DT, pa, s)[2]
    resets, peak_e, peak_t = [], None, None
    for k in range(1, 1601):
        t = k * DT
        if k < k_jump:
            e = 0.01 * math.exp(-4.0 * t)
        elif k <= k_peak:  # linear growth from e_j to 4 e_j
            e = e_j * (1.0 + 3.0 * (k - k_jump) / (k_peak - k_jump))
        else:
            e = 4.0 * e_j * math.exp(-4.0 * (t - k_peak * DT))
        r = novel_step(t, e, pa, s)
        if r[OUT_RESET]:
            resets.append(k)
        if k == k_peak:
            peak_e, peak_t = s[NS_E0], s[NS_T0]
        assert r[OUT_RHO_L] < e < r[OUT_RHO_U]  # inside at every sample, both rules
    if rule == "running_peak":
        assert resets == [k_jump]
        assert peak_e == pytest.approx(4.0 * e_j) and peak_t == pytest.approx(k_peak * DT)
        assert s[NS_SC] == aac_factor(4.0 * e_j, P.z0, P.a)
        assert s[NS_PEAK_SEARCH] == 0.0  # ended at the first non-growing sample
    else:
        assert resets[0] == k_jump and len(resets) > 1
        assert all(k_jump <= k <= k_peak for k in resets)


def test_held_error_resets_again_when_the_new_funnel_shrinks_past_it() -> None:
    """A constant offset larger than the steady-state funnel cannot stay inside: PCR fires
    again each time the new period's bound decays onto it (counts are exposed)."""
    s = novel_state_new()
    novel_init(0.0, 0.0, PA, s)
    n_reset = 0
    for k in range(1, 2001):
        r = novel_step(k * DT, 2.0, PA, s)
        n_reset += int(r[OUT_RESET])
        assert r[OUT_RHO_L] < 2.0 < r[OUT_RHO_U]
    assert n_reset == s[NS_RESET_COUNT] > 1


def test_reset_at_exact_bound_and_new_funnel_margin() -> None:
    s = novel_state_new()
    novel_init(0.0, 1.0, PA, s)
    lo, _, up, _ = novel_current_bounds(0.5, PA, s)
    assert pcr_update(0.5, up, PA, s) == 1.0  # e == rho_U counts as leaving
    assert s[NS_LAST_RESET] == 1.0
    new_lo, _, new_up, _ = novel_current_bounds(0.5, PA, s)
    assert new_lo < up < new_up
    assert new_up >= (1 + P.containment_margin) * up * (1 - 1e-15)
    assert pcr_update(0.5 + DT, up, PA, s) == 0.0 and s[NS_LAST_RESET] == 0.0


def test_large_excursion_enlarges_error_side_bound() -> None:
    s = novel_state_new()
    novel_init(0.0, 0.2, PA, s)
    e = -40.0  # far beyond g02 = 5
    r = novel_step(1.0, e, PA, s)
    assert r[OUT_RESET] == 1.0
    assert s[NS_G02_EFF] > P.g02
    assert r[OUT_RHO_L] == pytest.approx(-(1 + P.containment_margin) * 40.0, rel=1e-14)
    assert r[OUT_RHO_L] < e < r[OUT_RHO_U]


def test_trigger_margin_fires_before_the_bound() -> None:
    pm = NovelPPCParams(**{**P.model_dump(), "trigger_margin": 0.01}).to_array()
    s = novel_state_new()
    novel_init(0.0, 2.0, pm, s)
    lo, _, up, _ = novel_current_bounds(0.1, pm, s)
    e_in = up - 0.02 * (up - lo)
    e_band = up - 0.005 * (up - lo)
    assert pcr_update(0.1, e_in, pm, s) == 0.0
    assert pcr_update(0.1, e_band, pm, s) == 1.0


def test_nan_state_is_initialised_not_reset() -> None:
    s = novel_state_new()
    r = novel_step(2.0, -0.7, PA, s)
    assert r[OUT_RESET] == 0.0 and s[NS_RESET_COUNT] == 0.0
    assert s[NS_T0] == 2.0 and s[NS_E0] == -0.7 and s[NS_SC] < 0
    assert r[OUT_RHO_L] < -0.7 < r[OUT_RHO_U]


def test_novel_step_outputs_and_bounds_after_reset() -> None:
    """The outputs refer to the post-update funnel (evaluated at t_r = 0 after a reset)."""
    s = novel_state_new()
    novel_init(0.0, 1.0, PA, s)
    r = novel_step(3.0, 2.5, PA, s)  # old funnel at t=3 is ~(-0.1, 0.04): reset
    assert r[OUT_RESET] == 1.0
    s_c = aac_factor(2.5, P.z0, P.a)
    assert r[OUT_RHO_U] == pytest.approx(s_c * P.g02)
    assert r[OUT_RHO_L] == pytest.approx(-s_c * P.g01)


# --------------------------------------------------------------------------- conventional
def test_conventional_leaving_funnel_raises_outside_and_stays_finite() -> None:
    s = conventional_state_new()
    r0 = conventional_step(0.0, 0.4, CA, s)
    assert s[CS_KL] == C.M and s[CS_KU] == 1.0 and r0[OUT_OUTSIDE] == 0.0
    flags = []
    for k in range(1, 801):
        t = k * DT
        e = 0.4 * math.exp(-3 * t) + (0.8 if k >= 400 else 0.0)  # step disturbance
        r = conventional_step(t, e, CA, s)
        assert all(math.isfinite(v) for v in r)
        assert r[OUT_RESET] == 0.0
        assert r[1] > 0
        flags.append(r[OUT_OUTSIDE])
        assert s[CS_LAST_OUTSIDE] == r[OUT_OUTSIDE]
        assert r[OUT_OUTSIDE] == float(not (r[OUT_RHO_L] < e < r[OUT_RHO_U]))
    first = flags.index(1.0) + 1
    assert first >= 400 and all(f == 1.0 for f in flags[first - 1 :])
    assert s[CS_OUTSIDE_COUNT] == sum(flags)


@pytest.mark.parametrize("e", [1e3, -1e3, 1.7e308, -1.7e308, 0.0])
def test_conventional_never_crashes(e: float) -> None:
    s = conventional_state_new()
    conventional_step(0.0, -0.1, CA, s)
    assert s[CS_KL] == 1.0 and s[CS_KU] == C.M
    r = conventional_step(1.0, e, CA, s)
    assert all(math.isfinite(v) for v in r)
    assert abs(r[OUT_EPS]) <= 0.5 * (abs(math.log(C.M)) + math.log(1 / C.kappa_min)) + 1e-9


# --------------------------------------------------------------------------- python API
def test_prescribed_performance_class_novel() -> None:
    ppc = PrescribedPerformance(P)
    assert ppc.scheme == "novel" and not ppc.initialized
    ppc.reset(e0=-3.0, t0=0.0)
    assert ppc.initialized and ppc.period_start == 0.0 and ppc.s_c < 0
    out = ppc.step(0.01, -2.9)
    assert isinstance(out, PPCOutput) and out.reset is False and out.outside is False
    assert out.rho_L < -2.9 < out.rho_U and out.deps_de > 0
    out = ppc.step(0.02, 4.0)
    assert out.reset is True and ppc.reset_count == 1 and ppc.period_start == 0.02
    ppc.reset(e0=1.0)
    assert ppc.reset_count == 0


def test_run_equals_repeated_step() -> None:
    t = np.arange(1, 400) * DT
    e = 2.0 * np.exp(-t) * np.cos(5 * t) + np.where(t > 1.0, 3.0, 0.0)
    a = PrescribedPerformance(P)
    b = PrescribedPerformance(P)
    a.reset(2.0)
    b.reset(2.0)
    tr = a.run(t, e)
    for i in range(t.size):
        o = b.step(float(t[i]), float(e[i]))
        assert o == (
            tr.eps[i],
            tr.deps_de[i],
            tr.deps_dt[i],
            tr.rho_L[i],
            tr.rho_U[i],
            bool(tr.reset[i]),
            bool(tr.outside[i]),
        )
    assert int(tr.reset.sum()) == a.reset_count == b.reset_count >= 1
    np.testing.assert_array_equal(a.state, b.state)
    with pytest.raises(ValueError):
        a.run([0.0, 1.0], [0.0])


def test_prescribed_performance_class_conventional() -> None:
    ppc = PrescribedPerformance(C)
    assert ppc.scheme == "conventional"
    ppc.reset(0.5)
    out = ppc.step(0.0, 0.5)
    assert out.rho_L == -C.M * C.rho0 and out.rho_U == C.rho0
    out = ppc.step(1.0, 5.0)
    assert out.outside is True and out.reset is False and ppc.outside_count == 1
    assert ppc.reset_count == 0
    with pytest.raises(AttributeError):
        _ = ppc.s_c
    with pytest.raises(TypeError):
        PrescribedPerformance({"lam": 1.0})  # type: ignore[arg-type]


@numba.njit(cache=False)
def _user_loop(params, state, n, dt):  # a controller-like compiled caller
    acc = 0.0
    for k in range(n):
        t = k * dt
        r = novel_step(t, 3.0 * math.exp(-t), params, state)
        acc += r[0] + r[5]
    return acc


def test_kernels_callable_from_user_njit_code() -> None:
    s = novel_state_new()
    acc = _user_loop(PA, s, 100, DT)
    assert math.isfinite(acc)
    assert OUT_SIZE == 7
