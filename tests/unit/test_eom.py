"""``ghvppc.vehicle.eom.derivative`` against independent computations.

The main check (:func:`test_wind_axis_equations_match_body_axis_kinematics`)
does not use the wind-axis equations at all.  It builds the body attitude
``C_bn = C_bw(alpha, beta) C_wn(mu, gamma, chi)`` and the NED velocity, moves them
along the exact flow for a short time ``+-eps`` (attitude by the matrix
exponential of the body rates, velocity by Newton's law with the aero forces
rotated from stability to body axes and gravity in NED), and reads the wind
angles back from the moved attitude and velocity.  A central difference of the
recovered angles gives ``V, gamma, chi, alpha, beta, mu`` rates; body rates come
from the vector form ``J w_dot = M_cg - w x (J w)`` with
``M_cg = M_mrc + r x F`` (``r`` from the c.g. to the moment reference centre,
``+x_cg`` forward).  Aero coefficients come from the public
``ghvppc.aero.coefficients`` and the atmosphere from ``ghvppc.atmosphere``.

Tolerance of that check: the 4-point central difference (error O(eps^4)) at
``eps = 4e-3`` s has a truncation error ~ eps^4 |f^(5)| / 30 ~ 1e-11 relative for
rates <= 1 s^-1, and a rounding error ~ 1.5 * 1.1e-16 * |value| / eps, which for
V (~5000 m/s, recovered as a vector norm) is ~2e-10 m/s^2 and for the angles
~1e-14 rad/s.  Hence ``rtol = 1e-9`` with ``atol = 1e-9`` (m/s^2, rad/s, rad/s^2);
observed: worst 1.2e-10 relative (the V rounding).  The other checks compare
closed-form expressions evaluated in a different order: ~1e-13 relative.
Uncertainty factors and disturbance inputs: tests/unit/test_uncertainty_disturbance.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

import ghvppc.aero as aero
from ghvppc.atmosphere import atmosphere, gravity
from ghvppc.vehicle import layout as L
from ghvppc.vehicle.eom import derivative, forces_moments, new_work
from ghvppc.vehicle.params import (
    DisturbanceEvent,
    PlantParams,
    VehicleParams,
)

NO_D = np.zeros((0, L.N_DCOL))


def xdot_of(x, plant, t=0.0, D=NO_D, u=None):
    out = np.zeros(L.N_STATE)
    P = plant.pack() if isinstance(plant, PlantParams) else plant
    u = x[12:15].copy() if u is None else u
    derivative(t, x, u, P, D, new_work(), out)
    return out


def state(V=4590.0, gamma=0.0, chi=0.0, h=33000.0, alpha=1.0, beta=0.0, mu=0.0,
          p=0.0, q=0.0, r=0.0, de=0.0, da=0.0, dr=0.0, xn=0.0, ye=0.0):  # fmt: skip
    """State vector from degrees (angles and deflections) and rad/s (rates)."""
    x = np.zeros(L.N_STATE)
    x[L.S_V], x[L.S_GAMMA], x[L.S_CHI], x[L.S_H] = V, math.radians(gamma), math.radians(chi), h
    x[L.S_X], x[L.S_Y] = xn, ye
    x[L.S_ALPHA], x[L.S_BETA], x[L.S_MU] = map(math.radians, (alpha, beta, mu))
    x[L.S_P], x[L.S_Q], x[L.S_R] = p, q, r
    x[L.S_DE], x[L.S_DA], x[L.S_DR] = map(math.radians, (de, da, dr))
    return x


def aero_forces(x, plant):
    """Independent aero: (L, D, Y) N and (roll, pitch, yaw) about the MRC, N m, and qbar."""
    v = plant.vehicle
    atm = atmosphere(x[L.S_H])
    rho, a = float(atm.density), float(atm.speed_of_sound)
    qbar = 0.5 * rho * x[0] ** 2
    c = aero.coefficients(
        x[0] / a, x[6], x[7], x[12], x[13], x[14], x[9], x[10], x[11], x[0],
        variant=plant.aero_variant,
    )  # fmt: skip
    qs = qbar * v.S
    forces = qs * float(c["CL"]), qs * float(c["CD"]), qs * float(c["CY"])
    moments = np.array([qs * v.b * c["Cl"], qs * v.c * c["Cm"], qs * v.b * c["Cn"]], dtype=float)
    return forces, moments, qbar


# ------------------------------------------------------------------ rotation matrices


def r1(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])


def r2(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])


def r3(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])


def skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def angles_from(c_bn, v_n):
    """(V, gamma, chi, alpha, beta, mu) from body attitude and NED velocity."""
    v_b = c_bn @ v_n
    vel = float(np.linalg.norm(v_n))
    alpha = math.atan2(v_b[2], v_b[0])
    beta = math.asin(v_b[1] / vel)
    gamma = -math.asin(v_n[2] / vel)
    chi = math.atan2(v_n[1], v_n[0])
    c_wn = (r2(alpha) @ r3(-beta)).T @ c_bn
    mu = math.atan2(c_wn[1, 2], c_wn[2, 2])
    return np.array([vel, gamma, chi, alpha, beta, mu])


def independent_rates(x, plant, dist=(0.0,) * 6):
    """Rigid-body rates of a flat-Earth state by body-axis kinematics (see module doc)."""
    v = plant.vehicle
    m = v.mass
    vel, gam, chi, alpha, beta, mu = x[0], x[1], x[2], x[6], x[7], x[8]
    w = x[9:12].copy()
    (lift, drag, side), m_mrc, _ = aero_forces(x, plant)
    c_bw = r2(alpha) @ r3(-beta)
    c_wn = r1(mu) @ r2(gam) @ r3(chi)
    c_bn = c_bw @ c_wn
    f_b = r2(alpha) @ np.array([-drag, side, -lift])  # stability -> body axes
    fdd, fdy, fdl, mdx, mdy, mdz = dist
    f_b = f_b + c_bw @ np.array([-fdd, fdy, -fdl])  # disturbances act along wind axes
    g = gravity(x[3])
    v_n = c_wn.T @ np.array([vel, 0.0, 0.0])
    a_n = c_bn.T @ f_b / m + np.array([0.0, 0.0, g])

    def at(e):
        return angles_from(expm(-skew(w) * e) @ c_bn, v_n + e * a_n)

    eps = 4e-3
    d = (8 * (at(eps) - at(-eps)) - (at(2 * eps) - at(-2 * eps))) / (12 * eps)
    jv = np.array([v.Jx, v.Jy, v.Jz])
    m_cg = m_mrc + np.cross([v.x_cg, 0.0, 0.0], r2(alpha) @ np.array([-drag, side, -lift]))
    wdot = (m_cg + np.array([mdx, mdy, mdz]) - np.cross(w, jv * w)) / jv
    out = np.zeros(12)
    out[[0, 1, 2, 6, 7, 8]] = d
    out[3] = -v_n[2]
    out[4], out[5] = v_n[0], v_n[1]
    out[9:12] = wdot
    return out


STATES = [
    state(),
    state(V=5200, gamma=-6, chi=30, h=36000, alpha=6, beta=3, mu=25, p=0.2, q=-0.1,
          r=0.05, de=-8, da=4, dr=6),
    state(V=3100, gamma=8, chi=-120, h=29000, alpha=11, beta=-4, mu=-50, p=-0.3, q=0.25,
          r=-0.15, de=15, da=-12, dr=-18),
    state(V=6800, gamma=2, chi=170, h=41000, alpha=2, beta=1, mu=70, p=0.05, q=0.02,
          r=0.3, de=1, da=1, dr=1),
]  # fmt: skip


@pytest.mark.parametrize("variant", ["faithful", "paper"])
@pytest.mark.parametrize("k", range(len(STATES)))
def test_wind_axis_equations_match_body_axis_kinematics(k, variant):
    plant = PlantParams(aero_variant=variant)
    x = STATES[k]
    got = xdot_of(x, plant)[:12]
    ref = independent_rates(x, plant)
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)


def test_wind_axis_equations_with_disturbance_forces():
    dist = (2.0e5, -1.5e5, 3.0e5, 4.0e5, -6.0e5, 2.5e5)
    events = [
        DisturbanceEvent(channel=ch, kind="step", t0=0.0, amplitude=a)
        for ch, a in zip(L.DISTURBANCE_CHANNELS, dist, strict=True)
    ]
    plant = PlantParams(disturbances=events)
    x = STATES[1]
    got = xdot_of(x, plant, t=1.0, D=plant.disturbance_table())[:12]
    ref = independent_rates(x, plant, dist)
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)


def test_pure_longitudinal_hand_computation(plant):
    """beta = mu = p = r = 0, equal elevons: closed-form longitudinal equations."""
    x = state(V=4590, gamma=-3, h=33000, alpha=2, q=0.05, de=-5, da=-5)
    v = plant.vehicle
    (lift, drag, side), m_mrc, _ = aero_forces(x, plant)
    g = gravity(x[3])
    m, vel, gam, alpha = v.mass, x[0], x[1], x[6]
    got = xdot_of(x, plant)
    assert got[L.S_V] == pytest.approx(-drag / m - g * math.sin(gam), rel=1e-13)
    assert got[L.S_GAMMA] == pytest.approx((lift - m * g * math.cos(gam)) / (m * vel), rel=1e-12)
    assert got[L.S_ALPHA] == pytest.approx(
        x[10] - (lift - m * g * math.cos(gam)) / (m * vel), rel=1e-12
    )
    m_cg = m_mrc[1] + v.x_cg * (drag * math.sin(alpha) + lift * math.cos(alpha))
    assert got[L.S_Q] == pytest.approx(m_cg / v.Jy, rel=1e-12)
    assert got[L.S_H] == pytest.approx(vel * math.sin(gam), rel=1e-15)
    assert got[L.S_X] == pytest.approx(vel * math.cos(gam), rel=1e-15)
    assert got[L.S_Y] == 0.0
    assert abs(side) < 1e-6  # only the fit's ~1e-18 rudder offsets remain


def test_euler_equation_gyroscopic_terms(plant):
    """J_i w_i_dot minus the aero moment about the c.g. is exactly (J_j - J_k) w_j w_k.

    Both sides are a few roundings of sums of the terms: tolerance 1e-13 of their
    magnitude.
    """
    v = plant.vehicle
    x = state(alpha=3, beta=1, p=0.4, q=-0.2, r=0.3, de=2, da=-3, dr=4)
    got = xdot_of(x, plant)
    _, _, _, lroll, mpitch, nyaw, _, _ = forces_moments(0.0, x, plant.pack(), new_work())
    p, q, r = x[9:12]
    for rate, j, aero_m, gyro in (
        (got[L.S_P], v.Jx, lroll, (v.Jy - v.Jz) * q * r),
        (got[L.S_Q], v.Jy, mpitch, (v.Jz - v.Jx) * p * r),
        (got[L.S_R], v.Jz, nyaw, (v.Jx - v.Jy) * p * q),
    ):
        assert rate * j - aero_m == pytest.approx(gyro, abs=1e-13 * (abs(aero_m) + abs(gyro)))
    assert (v.Jy - v.Jz) * q * r == 0.0  # the paper's vehicle is axisymmetric (Jy = Jz)


@pytest.mark.parametrize("variant", ["faithful", "paper"])
def test_symmetric_flight_stays_symmetric(trimmed, variant):
    """beta = mu = p = r = 0 with delta_e = delta_a and the trim rudder: no lateral motion.

    The left/right elevon roll, yaw and side-force pieces cancel exactly; what remains
    are the published fit's ~1e-18 constant terms of CY_dr, Cl_dr, Cn_dr (e.g.
    -1.43e-18 + 1.86e-19 Ma in CY_dr).  They give |Cl| <~ 1e-18, i.e. lateral
    accelerations <~ qbar S b / Jx * 1e-18 = 1143 * 1e-18 ~ 1e-15 rad/s^2.  A real
    asymmetry is far larger: beta = 1e-6 rad alone gives p_dot ~ 2e-8 rad/s^2.
    """
    plant, x = trimmed(variant, 1.0)
    for gamma in (0.0, -0.1, 0.2):
        for dq in (0.0, 0.03):
            xs = x.copy()
            xs[L.S_GAMMA] = gamma
            xs[L.S_Q] = dq
            xs[L.S_DE] = xs[L.S_DA] = x[L.S_DE] + 0.01
            xd = xdot_of(xs, plant)
            lateral = xd[[L.S_CHI, L.S_Y, L.S_BETA, L.S_MU, L.S_P, L.S_R]]
            assert np.all(np.abs(lateral) < 1e-14), lateral
    # a tiny sideslip is visible far above that floor
    xb = x.copy()
    xb[L.S_BETA] = 1e-6
    assert abs(xdot_of(xb, plant)[L.S_P]) > 1e-9


def test_yaw_transfer_is_plus_xcg_side_force(plant):
    """N = qbar S b Cn + x_cg Y (K2005, TM-102610), not the paper's - x_cg Y.

    A sideslip makes a side force Y; with p = q = r = 0 (no gyroscopic term),
    Jz (r_dot(x_cg) - r_dot(0)) must be +x_cg Y.
    """
    x = state(alpha=2, beta=2)
    no_x = PlantParams(vehicle=VehicleParams(x_cg=0.0))
    (lift, drag, side), m_mrc, _ = aero_forces(x, plant)
    assert abs(side) > 1e3
    jz = plant.vehicle.Jz
    diff = jz * (xdot_of(x, plant)[L.S_R] - xdot_of(x, no_x)[L.S_R])
    assert diff == pytest.approx(plant.vehicle.x_cg * side, rel=1e-9)
    assert jz * xdot_of(x, no_x)[L.S_R] == pytest.approx(m_mrc[2], rel=1e-9)
    # the sign matters: with -x_cg Y the difference would be the opposite number
    assert np.sign(diff) == np.sign(side)


def test_exact_wind_axis_rotation_of_drag_and_side_force(plant):
    """V_dot = -(D cos(beta) - Y sin(beta))/m - g sin(gamma): side force enters V_dot."""
    x = state(alpha=4, beta=5, gamma=0.0, dr=15)
    (lift, drag, side), _, _ = aero_forces(x, plant)
    m = plant.vehicle.mass
    b = x[L.S_BETA]
    expected = -(drag * math.cos(b) - side * math.sin(b)) / m
    got = xdot_of(x, plant)[L.S_V]
    assert got == pytest.approx(expected, rel=1e-12)
    # both rotation terms are far above the 1e-12 tolerance at this state, so dropping
    # either (the paper's eq. 1 has -D/m) would fail the check above
    assert abs(side * math.sin(b)) > 1e-6 * abs(drag)
    assert 1 - math.cos(b) > 1e-6
    # the same cross-wind force C = D sin(beta) + Y cos(beta) drives beta_dot (p = r = mu = 0)
    c_w = drag * math.sin(b) + side * math.cos(b)
    assert xdot_of(x, plant)[L.S_BETA] == pytest.approx(c_w / (m * x[0]), rel=1e-12)


def test_flat_vs_spherical_earth(plant):
    sph = PlantParams(earth="spherical")
    x = STATES[1].copy()
    x[L.S_X] = 2.0e6  # latitude 2000 km / R_E north
    f = xdot_of(x, plant)
    s = xdot_of(x, sph)
    re = sph.pack()[L.P_RE]
    rad = re + x[L.S_H]
    vel, gam, chi = x[0], x[1], x[2]
    lat = x[L.S_X] / re
    assert s[L.S_GAMMA] - f[L.S_GAMMA] == pytest.approx(vel * math.cos(gam) / rad, rel=1e-9)
    assert s[L.S_CHI] - f[L.S_CHI] == pytest.approx(
        vel * math.cos(gam) * math.sin(chi) * math.tan(lat) / rad, rel=1e-9
    )
    # the transport rate cancels in mu_dot; alpha, beta, V and the body rates are unchanged
    for k in (L.S_V, L.S_ALPHA, L.S_BETA, L.S_MU, L.S_P, L.S_Q, L.S_R, L.S_H):
        assert s[k] == f[k], L.STATE_NAMES[k]
    assert s[L.S_X] == pytest.approx(f[L.S_X] * re / rad, rel=1e-14)
    assert s[L.S_Y] == pytest.approx(f[L.S_Y] * re / (rad * math.cos(lat)), rel=1e-14)


def test_work_array_caches_are_not_state():
    """The harmonics cache (keyed on t) and the zero-amplitude shortcut change no bit.

    The same derivatives at a sequence of times that revisits and repeats times (like
    RK4's stages), once through one reused work array and once each with a fresh one,
    for a plant with eq. (28) uncertainties (cache used) and without (harmonics skipped:
    compared with the factors computed from the harmonics, i.e. ``forces_moments``).
    """
    from numba import njit

    from ghvppc.vehicle.eom import harmonics, harmonics_at, time_varying, uncertainty_h
    from ghvppc.vehicle.params import Uncertainty

    x = np.zeros(L.N_STATE)
    x[[L.S_V, L.S_H, L.S_ALPHA, L.S_BETA, L.S_MU]] = [4590.0, 33000.0, 0.02, 0.001, 0.003]
    x[[L.S_P, L.S_Q, L.S_R, L.S_DE, L.S_DA, L.S_DR]] = [0.01, -0.02, 0.005, 0.03, -0.01, 0.002]
    u = np.zeros(3)
    times = [0.0, 0.0025, 0.0025, 0.005, 0.005, 7.3, 0.0025, 7.3]
    for unc, varying in ((Uncertainty.eq28(), True), (Uncertainty(), False)):
        plant = PlantParams(uncertainty=unc)
        P, D = plant.pack(), plant.disturbance_table()
        w = new_work()
        for t in times:
            reused = np.empty(L.N_STATE)
            fresh = np.empty(L.N_STATE)
            derivative(t, x, u, P, D, w, reused)
            derivative(t, x, u, P, D, new_work(), fresh)
            np.testing.assert_array_equal(reused, fresh)

        @njit
        def at(t, P, w):
            return harmonics_at(t, P, w), harmonics(t), time_varying(P)

        (hs, hc), exact, flag = at(7.3, P, new_work())
        assert flag is varying
        assert (hs, hc) == (exact if varying else (0.0, 0.0))
        if not varying:
            # the shortcut's claim: every factor 1 + Delta_i is the same with the true
            # harmonics as with (0, 0)
            @njit
            def factors(P, hs, hc):
                return [uncertainty_h(hs, hc, P, i) for i in range(L.N_UNC)]

            assert factors(P, *exact) == factors(P, 0.0, 0.0)
