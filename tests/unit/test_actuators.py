"""Actuator models: ideal rate/amplitude-limited ZOH, first- and second-order servos.

The servo tests run the production RK4 step through the compiled driver of
``tests/conftest.py`` with ``actuator_sample`` before every step, exactly as the
simulation loop does.  The plant is put at 1e8 m altitude, where the density
underflows to 0.0, so the (open-loop unstable) airframe cannot disturb the run;
the actuator equations do not depend on the airframe anyway.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ghvppc.vehicle import layout as L
from ghvppc.vehicle.eom import actuator_sample, derivative, new_work
from ghvppc.vehicle.params import ActuatorParams, PlantParams

LIM = math.radians(20.0)
RATE = 10.0
DT = 0.005
VACUUM = 1.0e8


def _x0(defl=(0.0, 0.0, 0.0)):
    x = np.zeros(L.N_STATE)
    x[L.S_V], x[L.S_H], x[L.S_ALPHA] = 4590.0, VACUUM, math.radians(1.0)
    x[12:15] = defl
    return x


def test_ideal_actuator_rate_and_amplitude_limits():
    P = PlantParams().pack()
    assert P[L.P_ACT_ORDER] == 0.0 and P[L.P_ACT_LIMIT] == LIM and P[L.P_ACT_RATE] == RATE
    x = _x0()
    u = np.array([1.0, -1.0, 0.02])  # beyond the limit, beyond the limit, within one step
    hist = [x[12:15].copy()]
    for _ in range(20):
        actuator_sample(x, u, P, DT)
        hist.append(x[12:15].copy())
    h = np.array(hist)
    step = np.abs(np.diff(h, axis=0))
    assert np.all(step <= RATE * DT * (1 + 1e-15))
    # ramps at exactly the rate limit until the amplitude limit, then holds it
    k = np.arange(21)
    np.testing.assert_allclose(h[:, 0], np.minimum(k * RATE * DT, LIM), rtol=0, atol=1e-15)
    np.testing.assert_allclose(h[:, 1], -np.minimum(k * RATE * DT, LIM), rtol=0, atol=1e-15)
    assert h[-1, 0] == LIM and h[-1, 1] == -LIM
    # a command within one step's reach is reached exactly and held
    assert np.all(h[1:, 2] == 0.02)


def test_ideal_actuator_holds_deflection_over_the_step():
    P = PlantParams().pack()
    x = _x0((0.1, -0.05, 0.2))
    x[L.S_H] = 33000.0
    xd = np.zeros(L.N_STATE)
    derivative(0.0, x, np.array([0.3, 0.3, 0.3]), P, np.zeros((0, L.N_DCOL)), new_work(), xd)
    assert np.all(xd[12:18] == 0.0)


def test_ideal_actuator_clips_state_already_beyond_limit():
    P = PlantParams().pack()
    x = _x0((0.5, -0.5, 0.0))
    actuator_sample(x, np.array([0.5, -0.5, 0.0]), P, DT)
    assert x[12] == LIM and x[13] == -LIM


@pytest.mark.parametrize("cmd", [0.05, 0.3, 1.0, -1.0])
def test_first_order_servo_rate_limit_and_step_tracking(integrate, cmd):
    plant = PlantParams(actuators=ActuatorParams(order=1))
    x0 = _x0()
    u = np.array([cmd, -0.5 * cmd, 0.25 * cmd])
    out = integrate(x0, plant, DT, 200, u=u, sample=True)
    d = out[:, 12:15]
    # every RK4 stage derivative is clipped to +-rate and the weights b are positive and
    # sum to 1, so no step can move farther than rate * dt (up to rounding)
    assert np.all(np.abs(np.diff(d, axis=0)) <= RATE * DT * (1 + 1e-12))
    assert np.all(np.abs(d) <= LIM)
    # tau = 0.02 s: after 1 s the error is e^{-50} of the step (after a short slew)
    np.testing.assert_allclose(d[-1], np.clip(u, -LIM, LIM), rtol=0, atol=1e-12)
    assert np.all(out[:, 15:18] == 0.0)  # rate states unused by the first-order model
    if abs(cmd) >= 0.3:  # large steps slew at the rate limit first
        assert np.isclose(np.abs(np.diff(d[:, 0])).max(), RATE * DT, rtol=1e-12)


@pytest.mark.parametrize("cmd", [0.05, 0.3, 1.0, -1.0])
def test_second_order_servo_rate_limit_and_step_tracking(integrate, cmd):
    plant = PlantParams(actuators=ActuatorParams(order=2))
    x0 = _x0()
    u = np.array([cmd, -0.5 * cmd, 0.25 * cmd])
    out = integrate(x0, plant, DT, 200, u=u, sample=True)
    d, ddot = out[:, 12:15], out[:, 15:18]
    # the rate state follows a rate command clipped to +-rate through a first-order lag
    # (time constant 1/(2 zeta wn) = 12 ms, z = -0.42 per step, where the RK4 stability
    # function lies in (0, 1)), so it stays inside +-rate
    assert np.all(np.abs(ddot) <= RATE)
    # wn = 60 rad/s, zeta = 0.7: settles in ~4/(zeta wn) = 0.1 s; after 1 s it is exact
    np.testing.assert_allclose(d[-1], np.clip(u, -LIM, LIM), rtol=0, atol=1e-12)
    np.testing.assert_allclose(ddot[-1], 0.0, atol=1e-10)


def test_second_order_servo_small_step_overshoot(integrate):
    """Linear regime: overshoot exp(-pi zeta / sqrt(1 - zeta^2)) = 4.60 % for zeta = 0.7.

    The command 0.02 rad asks at most wn/(2 zeta) * 0.02 = 0.86 rad/s, far from the
    rate limit.  With dt = 0.5 ms the peak near t_p = pi/(wn sqrt(1-zeta^2)) = 73 ms
    is sampled within 0.25 ms of its true time, where the response is flat to second
    order: the sampled peak is low by at most (wd * 0.25 ms)^2 / 2 * (1 + 1/overshoot)
    ~ 1.3e-3 of the overshoot (wd = 42.8 rad/s); RK4 at wn dt = 0.03 adds ~1e-8.
    Tolerance 0.2 % of the overshoot (observed -5.9e-5).
    """
    plant = PlantParams(actuators=ActuatorParams(order=2))
    cmd = 0.02
    out = integrate(_x0(), plant, 0.0005, 400, u=np.array([cmd, cmd, cmd]), sample=True)
    zeta = 0.7
    expected = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    peak = out[:, 12].max() / cmd - 1.0
    assert peak == pytest.approx(expected, rel=2e-3)


def test_servo_sample_clips_deflection_state():
    P = PlantParams(actuators=ActuatorParams(order=2)).pack()
    x = _x0((0.4, -0.4, 0.1))
    x[15:18] = (1.0, -1.0, 0.5)
    actuator_sample(x, np.zeros(3), P, DT)
    assert x[12] == LIM and x[13] == -LIM and x[14] == 0.1
    assert tuple(x[15:18]) == (1.0, -1.0, 0.5)  # the rate states are left alone
