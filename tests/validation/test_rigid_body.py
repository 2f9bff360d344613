"""Torque-free rigid body: RK4 conserves rotational energy and |angular momentum| to order 4.

Switching the aerodynamics off with the existing API: at h = 1e8 m the US76
model (continued isothermally above 86 km) gives a density that underflows to
exactly 0.0, so qbar = 0 and every aero force and moment is exactly zero
(``0 * finite``).  The body-rate equations are then exactly Euler's torque-free
equations ``J w_dot = -w x (J w)``, independent of the other states.

The wind angles would still evolve with the body rates and, over 100 s of
tumbling, reach beta = 90 deg, where alpha_dot = ... / cos(beta) blows up; a
non-finite alpha then poisons the (zero) aero terms as 0 * inf = NaN.  The
driver therefore re-pins V, gamma, chi, h, x, y, alpha, beta, mu to their
initial values before each step.  This does not change the p, q, r iterates at
all: their derivative does not depend on the pinned states when qbar = 0.
(A plant option that switches the aero off would make the pinning unnecessary.)

Expected drift: RK4's local error per step is ~ (Omega h)^5 / 5! relative, with
Omega the largest rate of the motion (|w| times the inertia-ratio factor
max |J_j - J_k| / J_i <= 1.1); accumulated over T/h steps this bounds the
relative drift of an invariant by T Omega^5 h^4 / 120.  For the triaxial body
below (|w| = 0.37 rad/s, Omega <= 0.41 rad/s) and h = 0.05 s, T = 100 s that is
6e-8; observed 4e-10.  The order check: halving h must reduce the drift by 2^4 = 16
or more (an axisymmetric body, whose torque-free motion is a uniform precession,
shows the linear-oscillator value 2^5 = 32, since RK4's amplification factor for
a pure rotation is 1 - (w h)^6 / 144 + ...); accepted 12-40.
"""

from __future__ import annotations

import numpy as np
import pytest

from ghvppc.atmosphere import density_and_sound_speed
from ghvppc.vehicle import layout as L
from ghvppc.vehicle.eom import forces_moments, new_work
from ghvppc.vehicle.params import PlantParams, VehicleParams

VACUUM_H = 1.0e8
T = 100.0
W0 = np.array([0.3, 0.1, -0.2])
PIN = np.zeros(L.N_STATE, dtype=np.bool_)
PIN[:9] = True


def _x0():
    x = np.zeros(L.N_STATE)
    x[L.S_V], x[L.S_H], x[L.S_ALPHA], x[L.S_BETA] = 4590.0, VACUUM_H, 0.02, 0.01
    x[9:12] = W0
    x[12:15] = (0.05, -0.05, 0.02)
    return x


def _invariants(out, j):
    w = out[:, 9:12]
    energy = 0.5 * np.sum(j * w * w, axis=1)
    momentum = np.sqrt(np.sum((j * w) ** 2, axis=1))
    return energy, momentum


def test_aero_is_exactly_off_in_vacuum():
    rho, _a = density_and_sound_speed(VACUUM_H)
    assert rho == 0.0
    lift, drag, side, lr, mp, ny, mach, qbar = forces_moments(
        0.0, _x0(), PlantParams().pack(), new_work()
    )
    assert (lift, drag, side, lr, mp, ny, qbar) == (0.0,) * 7
    assert np.isfinite(mach)


@pytest.mark.parametrize(
    "jz,lo,hi", [(6101181.0, 12.0, 40.0), (7.5e6, 12.0, 40.0)], ids=["axisymmetric", "triaxial"]
)
def test_rk4_conserves_energy_and_momentum(integrate, jz, lo, hi):
    veh = VehicleParams(Jz=jz)
    plant = PlantParams(vehicle=veh)
    j = np.array([veh.Jx, veh.Jy, veh.Jz])
    drift = []
    for h in (0.05, 0.025):
        n = int(round(T / h))
        out = integrate(_x0(), plant, h, n, every=n // 200, pin=PIN)
        assert np.all(np.isfinite(out))
        e, m = _invariants(out, j)
        de = np.max(np.abs(e / e[0] - 1.0))
        dm = np.max(np.abs(m / m[0] - 1.0))
        omega = np.linalg.norm(W0) * 1.1
        bound = T * omega**5 * h**4 / 120.0
        assert de < bound and dm < bound, (h, de, dm, bound)
        drift.append((de, dm))
        # the rates do move (a real precession, not a trivial fixed point)
        assert np.max(np.abs(out[:, 10] - W0[1])) > 0.05
    ratio = np.array(drift[0]) / np.array(drift[1])
    assert np.all((ratio > lo) & (ratio < hi)), ratio


def test_axisymmetric_body_keeps_roll_rate_exactly(integrate):
    """Jy = Jz (the paper's vehicle): p_dot = (Jy - Jz) q r / Jx = 0 exactly."""
    out = integrate(_x0(), PlantParams(), 0.05, 2000, every=100, pin=PIN)
    assert np.all(out[:, 9] == W0[0])


def test_euler_part_with_aero_on_matches_torque_free_terms(integrate):
    """At 33 km (aero on) derivative minus the aero moments equals -w x (J w) / J."""
    from ghvppc.vehicle.eom import derivative

    plant = PlantParams(vehicle=VehicleParams(Jz=7.5e6))
    P = plant.pack()
    x = _x0()
    x[L.S_H] = 33000.0
    xd = np.zeros(L.N_STATE)
    derivative(0.0, x, x[12:15].copy(), P, np.zeros((0, L.N_DCOL)), new_work(), xd)
    *_, lr, mp, ny, _m, _q = forces_moments(0.0, x, P, new_work())
    v = plant.vehicle
    j = np.array([v.Jx, v.Jy, v.Jz])
    w = x[9:12]
    gyro = -np.cross(w, j * w)
    got = j * xd[9:12] - np.array([lr, mp, ny])
    np.testing.assert_allclose(got, gyro, rtol=1e-9, atol=1e-12 * np.abs([lr, mp, ny]).max())
