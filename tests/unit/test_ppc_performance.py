"""Performance functions (eqs. 8, 10-12), AAC factor and parameter objects.

Finite-difference tolerance
---------------------------
Central differences ``D_h f(x) = (f(x+h) - f(x-h)) / (2h)`` have truncation error
``h^2 |f'''| / 6`` and rounding error ``<= 2 delta / (2h) = delta / h``, where ``delta``
bounds the absolute evaluation error of ``f`` (a few ulps of the magnitudes involved,
``delta = 8 u (|v0| + |v_inf|)`` here, u = 2.2e-16).  With ``h = 1e-6 * scale`` the
rounding term dominates (~1e-9 relative).  The test tolerance is ten times the sum, with
``|f'''|`` bounded analytically (``rate^3 |v0 - v_inf|``).  A relative error of 1e-6 in
the analytic derivative is therefore detected (see ``test_fd_checker_can_fail``).
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from pydantic import ValidationError

from ghvppc.ppc import (
    NP_A,
    NP_AAC_RULE,
    NP_CONTAIN_MARGIN,
    NP_ETA,
    NP_G01,
    NP_G02,
    NP_KAPPA_MIN,
    NP_LAMBDA,
    NP_SIZE,
    NP_TRIGGER_MARGIN,
    NP_XI,
    NP_Z0,
    NP_ZETA,
    ConventionalPPCParams,
    NovelPPCParams,
    aac_factor,
    aac_initial_bound,
    evaluate_aac_factor,
    evaluate_exp_performance,
    evaluate_g_pair,
    evaluate_novel_bounds,
    exp_performance,
    g_pair,
    max_containable_error,
    novel_bounds,
    sign_pos,
)

U = np.finfo(np.float64).eps

P = NovelPPCParams(lam=1.5, eta=2.0, zeta=0.15, xi=0.3, g01=1.0, g02=5.0, z0=0.5, a=2.0)


def central(f, x: float, h: float) -> float:
    return (f(x + h) - f(x - h)) / (2.0 * h)


def assert_fd(f, x: float, analytic: float, h: float, f3: float, delta: float) -> None:
    """Assert |D_h f(x) - analytic| <= 10 (h^2 f3 / 6 + delta / h)."""
    fd = central(f, x, h)
    tol = 10.0 * (h * h * f3 / 6.0 + delta / h)
    assert abs(fd - analytic) <= tol, (fd, analytic, abs(fd - analytic), tol)


def test_fd_checker_can_fail() -> None:
    v0, vinf, rate, t = 3.0, 0.2, 1.3, 0.7
    _, d = exp_performance(t, v0, vinf, rate)
    f = lambda s: exp_performance(s, v0, vinf, rate)[0]  # noqa: E731
    args = (1e-6, rate**3 * abs(v0 - vinf), 8 * U * (abs(v0) + abs(vinf)))
    assert_fd(f, t, d, *args)
    with pytest.raises(AssertionError):
        assert_fd(f, t, d * (1.0 + 1e-6), *args)


# --------------------------------------------------------------------------- eq. 8
@pytest.mark.parametrize(
    ("v0", "vinf", "rate"),
    [(1.0, 0.1, 1.0), (5.0, 0.05, 3.0), (0.2, 1.0, 0.5), (10.0, 10.0, 2.0), (2.0, 0.3, 0.01)],
)
@pytest.mark.parametrize("t", [0.0, 0.3, 1.7, 6.0])
def test_exp_performance_value_and_fd(v0: float, vinf: float, rate: float, t: float) -> None:
    v, d = exp_performance(t, v0, vinf, rate)
    assert v == pytest.approx((v0 - vinf) * math.exp(-rate * t) + vinf, rel=1e-15)
    f = lambda s: exp_performance(s, v0, vinf, rate)[0]  # noqa: E731
    assert_fd(f, t, d, 1e-6, rate**3 * abs(v0 - vinf), 8 * U * (abs(v0) + abs(vinf)))


def test_exp_performance_limits() -> None:
    v, d = exp_performance(0.0, 2.0, 0.1, 1.0)
    assert v == 2.0 and d == pytest.approx(-1.9)
    v, d = exp_performance(1e6, 2.0, 0.1, 1.0)
    assert v == 0.1 and d == 0.0


def test_evaluate_exp_performance_matches_kernel() -> None:
    t = np.linspace(0, 5, 11).reshape(11, 1)
    rho, rd = evaluate_exp_performance(t, 2.0, 0.1, 1.2)
    assert rho.shape == (11, 1)
    for i in range(11):
        assert (rho[i, 0], rd[i, 0]) == exp_performance(float(t[i, 0]), 2.0, 0.1, 1.2)


# --------------------------------------------------------------------------- eq. 10
@pytest.mark.parametrize("t", [0.0, 0.2, 1.0, 3.0])
def test_g_pair_fd(t: float) -> None:
    g1, g1d, g2, g2d = g_pair(t, P.lam, P.eta, P.zeta, P.xi, P.g01, P.g02)
    assert g1 == pytest.approx((P.g01 - P.zeta / P.lam) * math.exp(-P.lam * t) + P.zeta / P.lam)
    assert g2 == pytest.approx((P.g02 - P.xi / P.eta) * math.exp(-P.eta * t) + P.xi / P.eta)
    args = (P.lam, P.eta, P.zeta, P.xi, P.g01, P.g02)
    f1 = lambda s: g_pair(s, *args)[0]  # noqa: E731
    f2 = lambda s: g_pair(s, *args)[2]  # noqa: E731
    d1 = 8 * U * (P.g01 + P.zeta / P.lam)
    d2 = 8 * U * (P.g02 + P.xi / P.eta)
    assert_fd(f1, t, g1d, 1e-6, P.lam**3 * abs(P.g01 - P.zeta / P.lam), d1)
    assert_fd(f2, t, g2d, 1e-6, P.eta**3 * abs(P.g02 - P.xi / P.eta), d2)


def test_g_pair_ode_identity() -> None:
    """g1' = zeta - lambda g1 and g2' = xi - eta g2 (the paper's "rates")."""
    for t in (0.0, 0.5, 2.0):
        g1, g1d, g2, g2d = g_pair(t, P.lam, P.eta, P.zeta, P.xi, P.g01, P.g02)
        assert g1d == pytest.approx(P.zeta - P.lam * g1, rel=1e-12, abs=1e-14)
        assert g2d == pytest.approx(P.xi - P.eta * g2, rel=1e-12, abs=1e-14)


def test_evaluate_g_pair_shapes_and_override() -> None:
    g1, g1d, g2, g2d = evaluate_g_pair([0.0, 1.0], P)
    assert g2[0] == P.g02
    _, _, g2b, _ = evaluate_g_pair([0.0], P, g02=7.0)
    assert g2b[0] == 7.0


# --------------------------------------------------------------------------- eq. 11
def test_sign_pos_convention() -> None:
    assert sign_pos(0.0) == 1.0
    assert sign_pos(-0.0) == 1.0
    assert sign_pos(-1e-300) == -1.0
    assert sign_pos(3.0) == 1.0


@pytest.mark.parametrize("e0", [1e-6, 0.1, 0.49, 0.5, 0.51, 1.0, 4.0, 50.0, 1e10])
def test_aac_sign_symmetry(e0: float) -> None:
    sp = aac_factor(e0, P.z0, P.a)
    sm = aac_factor(-e0, P.z0, P.a)
    assert sm == -sp
    assert sp == math.tanh(max(e0, P.z0) / P.a)
    assert math.tanh(P.z0 / P.a) <= abs(sp) <= 1.0


def test_aac_zero_error_is_positive_minimum() -> None:
    assert aac_factor(0.0, P.z0, P.a) == math.tanh(P.z0 / P.a)


def test_printed_eq11_gives_wrong_side_funnel() -> None:
    """Documented discrepancy: eq. (11) as printed gives s_c > 0 for e0 = -4 (< -z0), so
    the error-side bound g2 sits on the positive side and e0 is outside the funnel."""
    e0 = -4.0
    printed = math.tanh(e0 / P.a) if e0 > P.z0 else math.tanh(P.z0 / P.a)
    assert printed > 0
    lo, _, up, _ = novel_bounds(0.0, printed, P.lam, P.eta, P.zeta, P.xi, P.g01, P.g02)
    assert not (lo < e0 < up)
    s_c = aac_factor(e0, P.z0, P.a)
    lo, _, up, _ = novel_bounds(0.0, s_c, P.lam, P.eta, P.zeta, P.xi, P.g01, P.g02)
    assert lo < e0 < up


def test_evaluate_aac_factor() -> None:
    e0 = np.array([-3.0, 0.0, 0.2, 3.0])
    s = evaluate_aac_factor(e0, P)
    assert s[0] == -s[3]
    assert s[1] == s[2] == math.tanh(P.z0 / P.a)


# --------------------------------------------------------------------------- eq. 12
@pytest.mark.parametrize("s_c", [0.3, 0.9, -0.3, -0.9])
@pytest.mark.parametrize("t", [0.0, 0.4, 2.5])
def test_novel_bounds_branch_and_fd(s_c: float, t: float) -> None:
    args = (s_c, P.lam, P.eta, P.zeta, P.xi, P.g01, P.g02)
    lo, lod, up, upd = novel_bounds(t, *args)
    g1, _, g2, _ = g_pair(t, P.lam, P.eta, P.zeta, P.xi, P.g01, P.g02)
    h1, h2 = -s_c * g1, s_c * g2
    assert lo == min(h1, h2) and up == max(h1, h2)
    f_lo = lambda s: novel_bounds(s, *args)[0]  # noqa: E731
    f_up = lambda s: novel_bounds(s, *args)[2]  # noqa: E731
    f3 = max(P.lam**3 * abs(P.g01 - P.zeta / P.lam), P.eta**3 * abs(P.g02 - P.xi / P.eta))
    delta = 8 * U * (P.g01 + P.g02 + P.zeta / P.lam + P.xi / P.eta)
    assert_fd(f_lo, t, lod, 1e-6, f3, delta)
    assert_fd(f_up, t, upd, 1e-6, f3, delta)


def test_steady_state_funnel_and_documented_bound() -> None:
    for e0 in (3.0, -3.0):
        s_c = aac_factor(e0, P.z0, P.a)
        lo, _, up, _ = novel_bounds(1e3, s_c, P.lam, P.eta, P.zeta, P.xi, P.g01, P.g02)
        side, over = abs(s_c) * P.xi / P.eta, abs(s_c) * P.zeta / P.lam
        if e0 > 0:
            assert (lo, up) == pytest.approx((-over, side))
        else:
            assert (lo, up) == pytest.approx((-side, over))
        sym = abs(s_c) * P.steady_state_bound
        assert lo <= -sym and up >= sym
        assert min(-lo, up) == pytest.approx(sym)


# --------------------------------------------------------------------------- containment
@pytest.mark.parametrize("e0", [0.0, 1e-9, 0.3, 0.5, 2.0, 4.0, 4.9, 5.0, 7.5, 40.0, 1e6, 1e200])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_period_funnel_contains_e0_with_margin(e0: float, sign: float) -> None:
    e = sign * e0
    lo, _, up, _ = evaluate_novel_bounds(np.array([0.0]), e, P)
    lo0, up0 = float(lo[0]), float(up[0])
    assert lo0 < e < up0
    m = P.containment_margin
    side = up0 if e >= 0 else -lo0
    assert side >= (1 + m) * abs(e) * (1 - 4 * U)


def test_no_enlargement_when_paper_funnel_already_contains() -> None:
    s_c = aac_factor(1.0, P.z0, P.a)
    assert aac_initial_bound(1.0, s_c, P.g02, P.containment_margin) == P.g02
    s_c = aac_factor(4.9, P.z0, P.a)  # g02 tanh(4.9/2) = 4.92 < 1.05 * 4.9
    g = aac_initial_bound(4.9, s_c, P.g02, P.containment_margin)
    assert g == pytest.approx(1.05 * 4.9 / abs(s_c)) and g > P.g02


def test_initial_bound_is_capped_and_finite() -> None:
    g = aac_initial_bound(1.7e308, 1e-300, 1.0, 0.05)
    assert math.isfinite(g) and g == 1e300


@pytest.mark.parametrize(
    ("g02", "z0", "a"),
    [(5.0, 0.5, 2.0), (5.0, 4.8, 2.0), (1.0, 0.5, 2.0), (3.0, 0.1, 2.9999), (10.0, 20.0, 1.0)],
)
def test_max_containable_error_is_the_exact_threshold(g02: float, z0: float, a: float) -> None:
    """Un-enlarged funnel at t_r = 0 contains e0 iff |e0| < E_max (both signs)."""
    emax = max_containable_error(g02, z0, a)
    assert emax > 0
    for sign in (1.0, -1.0):
        for fac, inside in ((1 - 1e-7, True), (1 + 1e-7, False), (0.5, True), (2.0, False)):
            e0 = sign * emax * fac
            s_c = aac_factor(e0, z0, a)
            lo, _, up, _ = novel_bounds(0.0, s_c, 1.0, 1.0, 0.1, 0.1, 1.0, g02)
            assert (lo < e0 < up) is inside, (e0, lo, up)


def test_max_containable_error_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        max_containable_error(0.0, 1.0, 1.0)


# --------------------------------------------------------------------------- params
def test_param_array_layout() -> None:
    p = P.to_array()
    assert p.shape == (NP_SIZE,) and p.dtype == np.float64
    expected = {
        NP_LAMBDA: P.lam,
        NP_ETA: P.eta,
        NP_ZETA: P.zeta,
        NP_XI: P.xi,
        NP_G01: P.g01,
        NP_G02: P.g02,
        NP_Z0: P.z0,
        NP_A: P.a,
        NP_KAPPA_MIN: P.kappa_min,
        NP_CONTAIN_MARGIN: P.containment_margin,
        NP_TRIGGER_MARGIN: P.trigger_margin,
        NP_AAC_RULE: 1.0 if P.aac_rule == "running_peak" else 0.0,
    }
    assert sorted(expected) == list(range(NP_SIZE))
    for k, v in expected.items():
        assert p[k] == v
    assert NovelPPCParams.from_array(p) == P
    q = P.model_copy(update={"aac_rule": "reset_instant"})
    assert q.to_array()[NP_AAC_RULE] == 0.0 and NovelPPCParams.from_array(q.to_array()) == q
    bad = p.copy()
    bad[NP_AAC_RULE] = 0.5
    with pytest.raises(ValueError, match="aac_rule"):
        NovelPPCParams.from_array(bad)
    c = ConventionalPPCParams(rho0=2.0, rho_inf=0.1, l=1.0, M=0.5)
    assert ConventionalPPCParams.from_array(c.to_array()) == c


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("lam", 0.0),
        ("eta", -1.0),
        ("zeta", 0.0),
        ("xi", -0.1),
        ("g01", 0.0),
        ("g02", -5.0),
        ("z0", 0.0),
        ("a", 0.0),
        ("kappa_min", 0.5),
        ("kappa_min", 0.0),
        ("containment_margin", 0.0),
        ("trigger_margin", 0.5),
        ("trigger_margin", -0.1),
        ("lam", float("nan")),
        ("g02", float("inf")),
    ],
)
def test_novel_params_validation_names_field(field: str, value: float) -> None:
    kw = P.model_dump()
    kw[field] = value
    with pytest.raises(ValueError, match=field) as exc:
        NovelPPCParams(**kw)
    assert isinstance(exc.value, ValidationError)


def test_params_frozen_and_forbid_extra() -> None:
    with pytest.raises(ValidationError):
        P.lam = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="lambda"):
        NovelPPCParams(**P.model_dump(), **{"lambda": 1.0})
    with pytest.raises(ValueError, match="M"):
        ConventionalPPCParams(rho0=1.0, rho_inf=0.1, l=1.0, M=1.5)
    with pytest.raises(ValueError, match="shape"):
        NovelPPCParams.from_array(np.zeros(3))


def test_kernels_are_numba_dispatchers() -> None:
    for k in (exp_performance, g_pair, aac_factor, aac_initial_bound, novel_bounds, sign_pos):
        assert isinstance(k, numba.core.registry.CPUDispatcher)
