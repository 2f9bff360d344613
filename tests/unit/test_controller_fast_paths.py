"""The controllers' one-transcendental kernels keep full relative accuracy (issue #9).

References are exact: :mod:`decimal` at 50 digits evaluates ``exp``/``ln`` of the
*same* rounded floats the kernel starts from (``x = rate t``, ``a = e - rho_L``,
``b = rho_U - e``), so only the kernel's own error is measured.

Tolerances, with ``u = 2**-53`` and libm's ``exp``/``expm1``/``log``/``log1p``
within one ulp (``2u``):

* ``exp_performance``: ``E`` and ``1 - E`` each within ``u + 2u`` (docstring),
  ``v0 E`` and ``v_inf (1 - E)`` one more ``u`` each, their positive sum one more:
  ``5u``; ``v_dot = -rate (v0 - v_inf) E``: ``3u + 3u``.  Asserted: ``8u``.
* ``t2_eval``'s eps: ``log1p((a - b)/b)`` with ``a - b`` exact: ``u`` (quotient) +
  ``2u`` (log1p), relative to eps; ``log(a/b)`` with ``|eps| > ln 2``: ``u / ln 2 +
  2u``.  Asserted: ``8u``.  ``ln a - ln b`` fails this near ``a = b`` (checked).
* ``moments_jac_tuple`` vs the 28 pieces of ``pieces_grad`` (assembled per total):
  the same polynomials summed in other orders, with merged coefficients (one
  rounding each, ``u |c|``).  Each evaluation errs by at most ``(n + 2) u S`` with
  ``S`` the sum of the absolute terms of the total (or of its derivative) and ``n``
  the depth of its sums (<= 20 here: 13-15 terms per piece, six pieces per total),
  so the difference is below ``44 u S = 4.9e-15 S``; asserted ``1e-14 S``.
"""

from __future__ import annotations

import math
from decimal import Decimal, getcontext

import numpy as np
import pytest

from ghvppc.aero import load_table
from ghvppc.aero._kernel_generated import moments_jac_tuple, pieces_grad
from ghvppc.aero.database import PIECE_NAMES
from ghvppc.aero.kernels import assemble_totals
from ghvppc.control.affine import affine_terms, evaluate_affine
from ghvppc.control.linalg3 import solve3_regularised, solve3_regularised_s
from ghvppc.ppc.performance import exp_performance
from ghvppc.ppc.transforms import t2_eval
from ghvppc.vehicle.layout import S_ALPHA, S_DE, S_H, S_P, S_V
from ghvppc.vehicle.params import PlantParams

getcontext().prec = 50
U = 2.0**-53
TOL = 8 * U


def _rel(x: float, ref: Decimal) -> float:
    return float(abs(Decimal(x) - ref) / abs(ref))


@pytest.mark.parametrize("rate", [0.5, 1.5, 2.0])
def test_exp_performance_full_relative_accuracy(rate: float) -> None:
    v0, vinf = 0.087, 0.0044
    ts = np.concatenate(
        [
            np.geomspace(1e-12, 60.0, 200) / rate,
            math.log(2.0) / rate * (1.0 + np.linspace(-1e-6, 1e-6, 41)),
        ]
    )
    for t in ts:
        v, vd = exp_performance(float(t), v0, vinf, rate)
        x = Decimal(rate * float(t))  # the kernel's rounded argument
        e = (-x).exp()
        v_ref = Decimal(v0) * e + Decimal(vinf) * (1 - e)
        vd_ref = -Decimal(rate) * (Decimal(v0) - Decimal(vinf)) * e
        assert _rel(v, v_ref) <= TOL, (t, v)
        assert _rel(vd, vd_ref) <= TOL, (t, vd)
    assert exp_performance(0.0, v0, vinf, rate)[0] == v0


def _eps_ref(e: float, rl: float, ru: float) -> Decimal:
    a = e - rl  # the kernel's rounded distances
    b = ru - e
    return (Decimal(a) / Decimal(b)).ln()


def test_t2_eps_full_relative_accuracy() -> None:
    rl, ru = -0.0011, 0.0013
    mid = 0.5 * (rl + ru)
    es = np.concatenate(
        [
            mid + np.geomspace(1e-15, 1e-4, 60),
            mid - np.geomspace(1e-15, 1e-4, 60),
            np.linspace(rl * 0.999, ru * 0.999, 101),
        ]
    )
    naive_worst = 0.0
    for e in es:
        e = float(e)
        ref = _eps_ref(e, rl, ru)
        if ref == 0:
            continue
        eps = t2_eval(e, rl, 0.0, ru, 0.0, 1e-9)[0]
        assert _rel(eps, ref) <= TOL, (e, eps, ref)
        naive = math.log(e - rl) - math.log(ru - e)
        naive_worst = max(naive_worst, _rel(naive, ref))
    # the test can fail: the former ln a - ln b cancels near a = b
    assert naive_worst > 1e3 * TOL


def test_t2_derivatives_unchanged_in_value() -> None:
    for e in np.linspace(-0.001, 0.0012, 23):
        a, b = e + 0.0011, 0.0013 - e
        _eps, de, dt, _o = t2_eval(float(e), -0.0011, 0.01, 0.0013, -0.02, 1e-9)
        assert de == pytest.approx(1.0 / a + 1.0 / b, rel=4 * U)
        assert dt == pytest.approx(-0.01 / a + 0.02 / b, rel=1e-13)


def _abs_sums(mach: float, a: float, d: tuple[float, float, float]) -> tuple[np.ndarray, ...]:
    t = load_table()
    sv, sd = np.zeros(28), np.zeros(28)
    for i in range(28):
        sel = int(t.delta_sel[i])
        dv = d[sel] if sel >= 0 else 1.0
        for k in range(int(t.offsets[i]), int(t.offsets[i + 1])):
            c, km, ka, kd = t.coef[k], t.p_mach[k], t.p_alpha[k], t.p_delta[k]
            sv[i] += abs(c * mach**km * a**ka * dv**kd)
            if kd > 0:
                sd[i] += abs(c * kd * mach**km * a**ka * dv ** (kd - 1))
    return sv, sd


_TOTALS = ("CL", "CD", "CY", "Cl", "Cm", "Cn")
_MULT_INDEX = {"beta": 0, "p": 1, "q": 2, "r": 3}


def test_moments_jac_tuple_matches_the_pieces() -> None:
    rng = np.random.default_rng(7)
    t = load_table()
    for _ in range(60):
        m, a = rng.uniform(3.0, 25.0), rng.uniform(-5.0, 12.0)
        d = tuple(rng.uniform(-20.0, 20.0, 3))
        mult = tuple(rng.uniform(-0.05, 0.05, 4))  # beta, phat, qhat, rhat
        val, dal, dde = np.empty(28), np.empty(28), np.empty(28)
        pieces_grad(m, a, *d, val, dal, dde)
        ref_val = np.array(assemble_totals(val, *mult))
        sv, sd = _abs_sums(m, a, d)
        s_val, ref_jac, s_jac = np.zeros(6), np.zeros((3, 6)), np.zeros((3, 6))
        for i, name in enumerate(PIECE_NAMES):
            tot, kind = name.split("_")
            k = _TOTALS.index(tot)
            w = abs(mult[_MULT_INDEX[kind]]) if kind in _MULT_INDEX else 1.0
            s_val[k] += w * sv[i]
            sel = int(t.delta_sel[i])
            if sel >= 0:
                ref_jac[sel, k] += dde[i]
                s_jac[sel, k] += sd[i]
        got = np.array(moments_jac_tuple(m, a, *d, *mult))
        assert np.all(np.abs(got[:6] - ref_val) <= 1e-14 * s_val)
        assert np.all(np.abs(got[6:].reshape(3, 6) - ref_jac) <= 1e-14 * s_jac)
        assert got[6 + 2 * 6] == 0.0  # the rudder has no lift piece


def test_moments_jac_tuple_elevon_pair_cancels_exactly() -> None:
    """Equal elevon deflections: the antisymmetric pairs (CY, Cl, Cn) add exactly 0."""
    base = moments_jac_tuple(12.0, 3.0, 0.0, 0.0, 1.5, 0.01, 1e-3, 2e-3, -1e-3)
    for de in (-20.0, -3.3, 0.7, 17.0):
        r = moments_jac_tuple(12.0, 3.0, de, de, 1.5, 0.01, 1e-3, 2e-3, -1e-3)
        for k in (2, 3, 5):
            assert r[k] == base[k]
            assert r[6 + k] == -r[12 + k]  # and their Jacobian columns are opposite


def test_affine_terms_is_the_array_model() -> None:
    MP = PlantParams().nominal().pack()
    x = np.zeros(18)
    x[S_V], x[S_H] = 4590.0, 33000.0
    x[S_ALPHA : S_ALPHA + 3] = [0.03, 0.01, -0.02]
    x[S_P : S_P + 3] = [0.01, -0.02, 0.005]
    x[S_DE : S_DE + 3] = [0.05, -0.01, 0.02]
    _gs, fs, gf, ff = evaluate_affine(x, MP)
    t = affine_terms(x, MP)
    assert np.array_equal(np.array(t[:9]), gf.ravel())
    assert np.array_equal(np.array(t[9:12]), ff)
    assert np.array_equal(np.array(t[12:15]), fs)
    sa, ca, sb, cb = t[15:19]
    assert (sa, ca, sb, cb) == (math.sin(0.03), math.cos(0.03), math.sin(0.01), math.cos(0.01))


@pytest.mark.parametrize("rcond_min", [1e-4, 0.99])
def test_scalar_solve_is_the_array_solve(rcond_min: float) -> None:
    a = np.array([[2.0, 0.3, -0.1], [0.2, 1.5, 0.4], [-0.3, 0.1, 0.9]])
    r1 = solve3_regularised(a, 0.1, -0.2, 0.3, rcond_min, 1e-3)
    r2 = solve3_regularised_s(*a.ravel(), 0.1, -0.2, 0.3, rcond_min, 1e-3)
    assert r1 == r2
    assert r1[3] == (1.0 if rcond_min > 0.5 else 0.0)
