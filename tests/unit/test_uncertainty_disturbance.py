"""Uncertainty factors (paper eq. 3 and 28) and external disturbances in the plant kernels.

Exactness: a disturbance or an uncertainty factor enters ``derivative`` as one
extra term or one extra factor, so the change it makes is reproduced to a few
roundings of the quantities involved (tolerances 1e-12 to 1e-14 relative).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ghvppc.atmosphere import gravity
from ghvppc.vehicle import layout as L
from ghvppc.vehicle.eom import derivative, disturbances, forces_moments, new_work, uncertainty
from ghvppc.vehicle.params import (
    EQ28_PHASES,
    DisturbanceEvent,
    Perturbation,
    PlantParams,
    Uncertainty,
)

NO_D = np.zeros((0, L.N_DCOL))


def xdot_of(x, plant, t=0.0, D=NO_D):
    out = np.zeros(L.N_STATE)
    derivative(t, x, x[12:15].copy(), plant.pack(), D, new_work(), out)
    return out


def state(V=4590.0, gamma=0.0, chi=0.0, h=33000.0, alpha=1.0, beta=0.0, mu=0.0,
          p=0.0, q=0.0, r=0.0, de=0.0, da=0.0, dr=0.0):  # fmt: skip
    """State vector from degrees (angles and deflections) and rad/s (rates)."""
    x = np.zeros(L.N_STATE)
    x[L.S_V], x[L.S_GAMMA], x[L.S_CHI], x[L.S_H] = V, math.radians(gamma), math.radians(chi), h
    x[L.S_ALPHA], x[L.S_BETA], x[L.S_MU] = map(math.radians, (alpha, beta, mu))
    x[L.S_P], x[L.S_Q], x[L.S_R] = p, q, r
    x[L.S_DE], x[L.S_DA], x[L.S_DR] = map(math.radians, (de, da, dr))
    return x


STATE_1 = state(V=5200, gamma=-6, chi=30, h=36000, alpha=6, beta=3, mu=25, p=0.2, q=-0.1,
                r=0.05, de=-8, da=4, dr=6)  # fmt: skip
STATE_2 = state(V=3100, gamma=8, chi=-120, h=29000, alpha=11, beta=-4, mu=-50, p=-0.3, q=0.25,
                r=-0.15, de=15, da=-12, dr=-18)  # fmt: skip


@pytest.mark.parametrize(
    "channel,index,inertia",
    [("M_x", L.S_P, "Jx"), ("M_y", L.S_Q, "Jy"), ("M_z", L.S_R, "Jz")],
)
def test_moment_disturbance_changes_rate_by_m_over_j(channel, index, inertia):
    ev = DisturbanceEvent(channel=channel, kind="pulse", t0=1.0, duration=0.5, amplitude=1e6)
    plant = PlantParams(disturbances=[ev])
    D = plant.disturbance_table()
    x = STATE_1
    before, during, after = (xdot_of(x, plant, t=t, D=D) for t in (0.999, 1.2, 1.5))
    j = getattr(plant.vehicle, inertia)
    # the difference of two rounded quotients: allow a few ulps of |rate|
    assert during[index] - before[index] == pytest.approx(1e6 / j, rel=1e-12, abs=1e-15)
    np.testing.assert_array_equal(after, before)  # the window is t0 <= t < t0 + duration
    others = [k for k in range(L.N_STATE) if k != index]
    np.testing.assert_array_equal(during[others], before[others])


def test_force_disturbances_enter_along_wind_axes(plant):
    x = STATE_2
    m, vel = plant.vehicle.mass, x[0]
    b, mu, gam = x[L.S_BETA], x[L.S_MU], x[L.S_GAMMA]
    base = xdot_of(x, plant)
    for ch, amp in (("F_D", 1e5), ("F_Y", 1e5), ("F_L", 1e5)):
        pl = PlantParams(disturbances=[DisturbanceEvent(channel=ch, kind="step", amplitude=amp)])
        d = xdot_of(x, pl, t=0.5, D=pl.disturbance_table()) - base
        if ch == "F_D":
            assert d[L.S_V] == pytest.approx(-amp / m, rel=1e-9)
        elif ch == "F_Y":
            assert d[L.S_BETA] == pytest.approx(amp / (m * vel), rel=1e-9)
            assert d[L.S_GAMMA] == pytest.approx(-amp * math.sin(mu) / (m * vel), rel=1e-9)
        else:
            assert d[L.S_ALPHA] == pytest.approx(-amp / (m * vel * math.cos(b)), rel=1e-9)
            assert d[L.S_CHI] == pytest.approx(
                amp * math.sin(mu) / (m * vel * math.cos(gam)), rel=1e-9
            )


def test_disturbance_kinds():
    rows = [
        DisturbanceEvent(channel="M_x", kind="step", t0=1.0, duration=0.1, amplitude=3.0),
        DisturbanceEvent(channel="M_y", kind="sine", t0=1.0, duration=2.0, amplitude=2.0,
                         frequency=3.0, phase=0.4),
        DisturbanceEvent(channel="M_z", kind="halfsine", t0=2.0, duration=0.5, amplitude=5.0),
        DisturbanceEvent(channel="M_z", kind="pulse", t0=2.1, duration=0.1, amplitude=1.0),
    ]  # fmt: skip
    D = PlantParams(disturbances=rows).disturbance_table()
    assert disturbances(0.5, D) == (0.0,) * 6
    out = disturbances(2.15, D)
    assert out[3] == 3.0  # a step ignores its duration
    assert out[4] == pytest.approx(2.0 * math.sin(3.0 * 1.15 + 0.4), rel=1e-14)
    assert out[5] == pytest.approx(5.0 * math.sin(math.pi * 0.15 / 0.5) + 1.0, rel=1e-14)
    assert disturbances(3.0, D) == (0.0, 0.0, 0.0, 3.0, 0.0, 0.0)


# ------------------------------------------------------------------ uncertainty


def test_mass_uncertainty_scales_aero_part_of_v_dot(plant):
    heavy = PlantParams(uncertainty=Uncertainty(mass=Perturbation(constant=0.1)))
    x = state(gamma=-4, alpha=3, beta=1)
    g = gravity(x[3])
    grav = -g * math.sin(x[1])
    aero_nom = xdot_of(x, plant)[0] - grav
    aero_heavy = xdot_of(x, heavy)[0] - grav
    assert aero_heavy == pytest.approx(aero_nom / 1.1, rel=1e-12)
    # gravity enters the wind-axis angles with the TRUE mass: q_w = L/(mV) - g cos/V
    xa = state(gamma=-4, alpha=3)
    lift = forces_moments(0.0, xa, plant.pack(), new_work())[0]
    m = plant.vehicle.mass * 1.1
    expect = -(lift - m * g * math.cos(xa[1])) / (m * xa[0])
    assert xdot_of(xa, heavy)[L.S_ALPHA] == pytest.approx(expect, rel=1e-9)


@pytest.mark.parametrize("t", [0.0, 1.3, 7.7, 42.0])
def test_eq28_delta_form(t):
    plant = PlantParams(uncertainty=Uncertainty.eq28())
    P = plant.pack()
    for name, idx in (("CD", L.U_CD), ("CY", L.U_CY), ("CL", L.U_CL),
                      ("Cl", L.U_CLL), ("Cm", L.U_CM), ("Cn", L.U_CN)):  # fmt: skip
        x = EQ28_PHASES[name]
        delta = 0.1 * (
            math.sin(0.5 * t + x) + math.sin(t + x) + math.sin(1.5 * t + x) + math.sin(2 * t + x)
        )
        assert uncertainty(t, P, idx) == pytest.approx(1.0 + delta, rel=1e-14, abs=1e-15)
    assert EQ28_PHASES == pytest.approx(
        {"CD": 0.0, "CY": 0.8 * math.pi, "CL": 1.6 * math.pi, "Cl": 0.4 * math.pi,
         "Cm": 1.2 * math.pi, "Cn": 2.0 * math.pi}
    )  # fmt: skip
    for idx in (L.U_MASS, L.U_JX, L.U_JY, L.U_JZ, L.U_QBAR):
        assert uncertainty(t, P, idx) == 1.0


def test_eq28_factors_multiply_the_forces():
    t = 3.7
    nom = PlantParams()
    unc = PlantParams(uncertainty=Uncertainty.eq28())
    x = STATE_1
    a = forces_moments(t, x, nom.pack(), new_work())
    b = forces_moments(t, x, unc.pack(), new_work())
    P = unc.pack()
    assert b[0] / a[0] == pytest.approx(uncertainty(t, P, L.U_CL), rel=1e-13)
    assert b[1] / a[1] == pytest.approx(uncertainty(t, P, L.U_CD), rel=1e-13)
    assert b[2] / a[2] == pytest.approx(uncertainty(t, P, L.U_CY), rel=1e-13)
    assert b[3] / a[3] == pytest.approx(uncertainty(t, P, L.U_CLL), rel=1e-13)


def test_qbar_and_inertia_uncertainty():
    x = state(alpha=3, beta=2, p=0.1, q=0.05, r=-0.1)
    nom = PlantParams()
    q_up = PlantParams(uncertainty=Uncertainty(qbar=Perturbation(constant=0.2)))
    a = forces_moments(0.0, x, nom.pack(), new_work())
    b = forces_moments(0.0, x, q_up.pack(), new_work())
    for k in range(6):
        assert b[k] == pytest.approx(1.2 * a[k], rel=1e-13)
    j_up = PlantParams(uncertainty=Uncertainty(Jy=Perturbation(constant=-0.25)))
    # q_dot = ((Jz - Jx) p r + M) / (0.75 Jy): only the Jy divisor changes
    v = nom.vehicle
    expect = ((v.Jz - v.Jx) * x[9] * x[11] + a[4]) / (0.75 * v.Jy)
    assert xdot_of(x, j_up)[L.S_Q] == pytest.approx(expect, rel=1e-12)
