"""Affine model of eq. (18): g_f, f_f, g_s, f_s against the plant, and the 3x3 solvers.

Tolerances
----------
* Central differences of the compiled plant derivative with step h = 1e-6 rad: the
  truncation error is h^2/6 |f'''| (the polynomials in degrees have third derivatives
  of order 1e-3 per deg^3 -> ~1e1 per rad^3 times qbar S c / J ~ 1e1, i.e. ~1e-11) and the
  rounding error eps |f| / h ~ 1e-16 * 1e1 / 1e-6 = 1e-9.  Entries of g_f are O(1-10)
  rad/s^2 per rad, so an absolute tolerance of 1e-6 (relative ~1e-7) is loose by two
  orders of magnitude and still catches any wrong scale, sign or transfer term (those
  are >= 1e-3).
* Identities that hold algebraically (g_s omega + f_s = plant alpha/beta/mu rates,
  g_f delta0 + f_f = plant angular acceleration) are checked to 1e-12 relative.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ghvppc.control.affine import evaluate_affine, gs_matrix, gs_solve
from ghvppc.control.linalg3 import rcond3, solve3, solve3_regularised
from ghvppc.vehicle.eom import derivative, new_work
from ghvppc.vehicle.params import PlantParams
from ghvppc.vehicle.trim import trim

RATE_IDX = [10, 11, 9]  # plant q, r, p in the paper's omega order


def _state(variant: str, alpha_deg: float, beta: float, mu: float, rates, dd, gamma=0.02):
    plant = PlantParams(aero_variant=variant)
    tr = trim(4590.0, 33000.0, math.radians(alpha_deg), plant=plant)
    x = tr.state(4590.0, 33000.0, math.radians(alpha_deg), beta=beta, mu=mu, gamma=gamma)
    x[9:12] = rates
    x[12:15] += dd
    return plant, x


def _plant_rates(x, P):
    pc = new_work()
    xd = np.empty(18)
    derivative(0.0, x, x[12:15].copy(), P, np.zeros((0, 7)), pc, xd)
    return xd


CASES = [
    ("paper", 0.0, 0.0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ("paper", 5.0, 0.03, 0.4, (0.1, -0.05, 0.07), (0.02, -0.03, 0.05)),
    ("faithful", 1.5, -0.02, -0.3, (-0.2, 0.04, -0.06), (-0.05, 0.04, -0.1)),
    ("faithful", 8.0, 0.05, 1.0, (0.3, 0.1, 0.2), (0.1, 0.1, 0.2)),
]


@pytest.mark.parametrize(("variant", "a", "b", "mu", "rates", "dd"), CASES)
def test_gf_matches_finite_differences_of_plant(variant, a, b, mu, rates, dd):
    plant, x = _state(variant, a, b, mu, rates, dd)
    P = plant.pack()
    _gs, _fs, gf, _ff = evaluate_affine(x, P)
    h = 1e-6
    fd = np.zeros((3, 3))
    for j in range(3):
        xp = x.copy()
        xm = x.copy()
        xp[12 + j] += h
        xm[12 + j] -= h
        fd[:, j] = (_plant_rates(xp, P)[RATE_IDX] - _plant_rates(xm, P)[RATE_IDX]) / (2 * h)
    np.testing.assert_allclose(gf, fd, rtol=0, atol=1e-6)
    # the elevons act in pitch with the same sign (TE up = nose up), and as a roll couple
    assert gf[0, 0] > 0 and gf[0, 1] > 0
    assert gf[2, 1] > 0 > gf[2, 0]


@pytest.mark.parametrize(("variant", "a", "b", "mu", "rates", "dd"), CASES)
def test_local_affine_form_is_exact_at_current_deflections(variant, a, b, mu, rates, dd):
    plant, x = _state(variant, a, b, mu, rates, dd)
    P = plant.pack()
    gs, fs, gf, ff = evaluate_affine(x, P)
    xd = _plant_rates(x, P)
    np.testing.assert_allclose(gf @ x[12:15] + ff, xd[RATE_IDX], rtol=1e-12, atol=1e-12)
    w = x[RATE_IDX]
    np.testing.assert_allclose(gs @ w + fs, xd[6:9], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(("variant", "a", "b", "mu", "rates", "dd"), CASES)
def test_gs_is_the_jacobian_of_the_true_kinematics(variant, a, b, mu, rates, dd):
    """A.3 checked against d(alpha, beta, mu)_dot / d(q, r, p) of the plant."""
    plant, x = _state(variant, a, b, mu, rates, dd)
    P = plant.pack()
    gs, _fs, _gf, _ff = evaluate_affine(x, P)
    h = 1e-6
    fd = np.zeros((3, 3))
    for j, k in enumerate(RATE_IDX):
        xp = x.copy()
        xm = x.copy()
        xp[k] += h
        xm[k] -= h
        fd[:, j] = (_plant_rates(xp, P)[6:9] - _plant_rates(xm, P)[6:9]) / (2 * h)
    # the rates also enter the forces only through the rate pieces of CL/CD/CY, which
    # are absent from the database (no q-dependence of lift): g_s is the full Jacobian
    np.testing.assert_allclose(gs, fd, rtol=0, atol=1e-8)


@settings(max_examples=50, deadline=None)
@given(
    alpha=st.floats(-0.5, 0.5),
    beta=st.floats(-1.2, 1.2),
    y=st.lists(st.floats(-10, 10), min_size=3, max_size=3),
)
def test_gs_closed_form_inverse(alpha, beta, y):
    gs = np.empty((3, 3))
    gs_matrix(alpha, beta, gs)
    w = np.array(gs_solve(alpha, beta, *y))
    np.testing.assert_allclose(gs @ w, y, rtol=1e-12, atol=1e-11)
    assert math.isclose(np.linalg.det(gs), -1.0 / math.cos(beta), rel_tol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=12, max_size=12))
def test_solve3_matches_numpy(vals):
    a = np.array(vals[:9]).reshape(3, 3) + 4.0 * np.eye(3)
    v = np.array(vals[9:])
    if abs(np.linalg.det(a)) < 1e-3:
        return
    x = np.array(solve3(a, *v))
    np.testing.assert_allclose(a @ x, v, rtol=1e-9, atol=1e-9 * np.abs(a).max() * 10)
    x2 = np.array(solve3_regularised(a, *v, 0.0, 1e-3)[:3])
    np.testing.assert_array_equal(x, x2)


def test_regularised_solve_falls_back_to_damped_least_squares():
    a = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 2.0]])  # singular
    v = np.array([1.0, 3.0, 4.0])
    assert rcond3(a) == 0.0
    x0, x1, x2, used = solve3_regularised(a, *v, 1e-4, 1e-3)
    assert used == 1.0
    lam2 = 1e-6 * np.sum(a**2)
    ref = a.T @ np.linalg.solve(a @ a.T + lam2 * np.eye(3), v)
    np.testing.assert_allclose([x0, x1, x2], ref, rtol=1e-10)
    # least squares on the singular pair: both rows ask for x0 + x1 = 1 and 3 -> 2
    assert math.isclose(x0 + x1, 2.0, rel_tol=1e-4)
    assert math.isclose(x2, 2.0, rel_tol=1e-4)


def test_gf_conditioning_at_the_paper_condition():
    """g_f of the three surfaces is well conditioned at Mach 15, 33 km (direct solve)."""
    for variant in ("paper", "faithful"):
        plant, x = _state(variant, 0.0, 0.0, 0.0, (0, 0, 0), (0, 0, 0))
        _gs, _fs, gf, _ff = evaluate_affine(x, plant.pack())
        assert np.linalg.cond(gf) < 20.0
        assert rcond3(gf) > 1e-2
