"""Trim (``ghvppc.vehicle.trim.trim``) checked through the equations of motion.

The trimmed deflections are put into a state vector and ``derivative`` is
evaluated: it recomputes the moments with ``forces_moments`` (the ``pieces``
kernel and the EOM's own transfer terms), not with the trim solver's
``pieces_grad`` Jacobian path.  Bounds (brief): moment coefficients < 1e-10 and
body angular accelerations < 1e-10 rad/s^2.  What is achievable: the coefficient
terms are ~1e-3, rounding ~1e-19; qbar S c / Jy = 159 s^-2 and qbar S b / Jx =
1143 s^-2 at V0, h0, so ~1e-16 to 1e-13 rad/s^2 (observed ~1e-13 at most).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ghvppc.vehicle import layout as L
from ghvppc.vehicle.eom import derivative, forces_moments, new_work
from ghvppc.vehicle.moments import cg_moment_coefficients
from ghvppc.vehicle.params import PlantParams
from ghvppc.vehicle.trim import TrimResult, trim

V0, H0 = 4590.0, 33000.0
CASES = [("faithful", a) for a in (0.0, 1.0, 2.0)] + [("paper", a) for a in (0.0, 1.0, 2.0, 5.0)]


def _rates(x, plant):
    xd = np.zeros(L.N_STATE)
    derivative(0.0, x, x[12:15].copy(), plant.pack(), np.zeros((0, L.N_DCOL)), new_work(), xd)
    return xd


@pytest.mark.parametrize("variant,alpha_deg", CASES)
def test_trim_zeroes_moments_through_derivative(variant, alpha_deg):
    plant = PlantParams(aero_variant=variant)
    alpha = math.radians(alpha_deg)
    tr = trim(V0, H0, alpha, plant=plant)
    assert isinstance(tr, TrimResult)
    assert tr.within_limits
    assert np.all(np.abs(tr.residual) < 1e-10)
    x = tr.state(V0, H0, alpha)
    assert x[L.S_ALPHA] == alpha and x[L.S_V] == V0 and x[L.S_H] == H0
    np.testing.assert_array_equal(x[12:15], tr.deflections)
    xd = _rates(x, plant)
    acc = xd[[L.S_P, L.S_Q, L.S_R]]
    assert np.all(np.abs(acc) < 1e-10), acc
    # the same from the moment coefficients recomputed at the trimmed deflections
    v = plant.vehicle
    *_, mach, qbar = forces_moments(0.0, x, plant.pack(), new_work())
    out = cg_moment_coefficients(
        mach, alpha, 0.0, *tr.deflections, 0.0, 0.0, 0.0, plant.alpha_factor, v.b, v.c, v.x_cg,
        np.empty(28), np.empty(28), np.empty(28), np.empty((3, 3)),
    )  # fmt: skip
    assert np.all(np.abs(out[:3]) < 1e-10)
    assert tr.mach == pytest.approx(mach, rel=1e-15) and tr.qbar == pytest.approx(qbar, rel=1e-15)
    # symmetric flight: equal elevons, no rudder
    assert abs(tr.delta_e - tr.delta_a) < 1e-12
    assert abs(tr.delta_r) < 1e-12
    # trim's own reported accelerations agree
    np.testing.assert_allclose(tr.angular_acceleration, acc, rtol=0, atol=1e-10)


@pytest.mark.parametrize("variant", ["faithful", "paper"])
def test_trim_with_sideslip_uses_asymmetric_deflections(variant):
    plant = PlantParams(aero_variant=variant)
    alpha, beta = math.radians(1.0), math.radians(1.0)
    tr = trim(V0, H0, alpha, beta, plant=plant)
    assert np.all(np.abs(tr.residual) < 1e-10)
    xd = _rates(tr.state(V0, H0, alpha, beta=beta), plant)
    assert np.all(np.abs(xd[[L.S_P, L.S_Q, L.S_R]]) < 1e-10)
    assert abs(tr.delta_e - tr.delta_a) > 1e-3 and abs(tr.delta_r) > 1e-3


def test_trim_state_helper_sets_angles():
    tr = trim(V0, H0, 0.01)
    x = tr.state(V0, H0, 0.01, beta=0.02, mu=0.03, gamma=-0.04)
    assert (x[L.S_BETA], x[L.S_MU], x[L.S_GAMMA]) == (0.02, 0.03, -0.04)
    assert np.all(x[[L.S_P, L.S_Q, L.S_R, L.S_X, L.S_Y, L.S_CHI]] == 0.0)
    assert np.all(x[15:18] == 0.0)


def test_paper_variant_needs_less_elevon_than_faithful():
    """5 alpha[rad] is ~11x smaller than alpha[deg]: the paper variant barely feels alpha."""
    f = trim(V0, H0, math.radians(2.0), plant=PlantParams())
    p = trim(V0, H0, math.radians(2.0), plant=PlantParams(aero_variant="paper"))
    assert abs(p.delta_e) < abs(f.delta_e) / 5
    # at alpha = 0 the two variants are the same polynomial evaluation
    f0 = trim(V0, H0, 0.0, plant=PlantParams())
    p0 = trim(V0, H0, 0.0, plant=PlantParams(aero_variant="paper"))
    assert f0.delta_e == p0.delta_e


def test_faithful_trim_at_5_deg_exceeds_limits():
    tr = trim(V0, H0, math.radians(5.0))
    assert not tr.within_limits
    assert np.all(np.abs(tr.residual) < 1e-10)  # converged, but beyond +-20 deg


@pytest.mark.parametrize("bad", [dict(velocity=0.0), dict(velocity=float("nan")),
                                 dict(altitude=-6000.0), dict(altitude=90000.0)])  # fmt: skip
def test_trim_rejects_bad_flight_condition(bad):
    kw = dict(velocity=V0, altitude=H0, alpha=0.0) | bad
    with pytest.raises(ValueError):
        trim(**kw)
