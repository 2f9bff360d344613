"""Cascaded PID kernel: bumpless start, the cascade as documented, anti-windup."""

from __future__ import annotations

import math

import numpy as np

from ghvppc.control import pid as Q
from ghvppc.control.affine import evaluate_affine
from ghvppc.control.diagnostics import G_OMEGA_V, G_SAT, G_SIGMA_I, G_SIGMA_O, N_DIAG
from ghvppc.control.params import PIDParams
from ghvppc.vehicle.params import PlantParams
from ghvppc.vehicle.trim import trim

DT = 0.005


def _setup(alpha_deg=1.0):
    plant = PlantParams(aero_variant="faithful")
    a = math.radians(alpha_deg)
    x = trim(4590.0, 33000.0, a, plant=plant).state(4590.0, 33000.0, a)
    return plant.pack(), x


def _step(CP, CS, x, cmd, cmd_dot, MP):
    u = np.zeros(3)
    d = np.zeros(N_DIAG)
    Q.pid_step(0.0, x, cmd, cmd_dot, DT, CP, CS, MP, u, d)
    return u, d


def test_bumpless_start_at_trim():
    MP, x = _setup()
    CP = PIDParams().pack()
    CS = np.zeros(Q.N_PID_STATE)
    cmd = x[6:9].copy()
    Q.pid_reset(0.0, x, cmd, CP, CS, MP)
    u, d = _step(CP, CS, x, cmd, np.zeros(3), MP)
    np.testing.assert_array_equal(u, x[12:15])
    assert d[G_SAT : G_SAT + 3].max() == 0.0


def test_cascade_equations():
    MP, x = _setup()
    # explicit gains (not the shipped defaults): the perturbation below must stay unsaturated
    p = PIDParams(
        kp_angle=(4.53, 4.53, 4.53), ki_angle=(22.1, 22.1, 22.1), kp_rate=(19.5, 19.5, 19.5),
        ki_rate=(215.0, 215.0, 215.0), kd_angle=(0.3, 0.2, 0.1),
    )  # fmt: skip
    CP = p.pack()
    CS = np.zeros(Q.N_PID_STATE)
    cmd = x[6:9].copy()
    Q.pid_reset(0.0, x, cmd, CP, CS, MP)
    cmd = cmd + np.radians([0.01, -0.005, 0.02])
    cmd_dot = np.array([1e-3, -2e-4, 5e-4])
    x[9:12] = (2e-4, -1e-4, 3e-4)
    CS[Q.QS_INT_A : Q.QS_INT_A + 3] = (1e-5, 2e-5, -1e-5)
    CS[Q.QS_INT_W : Q.QS_INT_W + 3] = (-1e-5, 1e-5, 2e-5)
    ef = CS[Q.QS_EF : Q.QS_EF + 3].copy()
    ia = CS[Q.QS_INT_A : Q.QS_INT_A + 3].copy()
    iw = CS[Q.QS_INT_W : Q.QS_INT_W + 3].copy()
    u, d = _step(CP, CS, x, cmd, cmd_dot, MP)
    assert d[G_SAT : G_SAT + 3].max() == 0.0
    gs, _fs, gf, _ff = evaluate_affine(x, MP)
    e = x[6:9] - cmd
    edot = (e - ef) / p.tau_derivative
    th_c = cmd_dot - np.array(p.kp_angle) * e - np.array(p.ki_angle) * ia
    th_c -= np.array(p.kd_angle) * edot
    np.testing.assert_allclose(d[G_SIGMA_O : G_SIGMA_O + 3], th_c, rtol=1e-12, atol=1e-16)
    w_c = np.linalg.solve(gs, th_c)
    np.testing.assert_allclose(d[G_OMEGA_V : G_OMEGA_V + 3], w_c, rtol=1e-9, atol=1e-15)
    ew = x[[10, 11, 9]] - w_c
    np.testing.assert_allclose(d[G_SIGMA_I : G_SIGMA_I + 3], ew, rtol=1e-9, atol=1e-15)
    a_c = -np.array(p.kp_rate) * ew - np.array(p.ki_rate) * iw
    np.testing.assert_allclose(gf @ (u - x[12:15]), a_c, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(CS[Q.QS_INT_A : Q.QS_INT_A + 3], ia + e * DT, rtol=1e-12)
    np.testing.assert_allclose(CS[Q.QS_INT_W : Q.QS_INT_W + 3], iw + ew * DT, rtol=1e-9)


def test_saturation_freezes_integrators():
    MP, x = _setup()
    CP = PIDParams().pack()
    CS = np.zeros(Q.N_PID_STATE)
    cmd = x[6:9].copy()
    Q.pid_reset(0.0, x, cmd, CP, CS, MP)
    cmd[0] += math.radians(10.0)
    before = CS[: Q.QS_U0].copy()
    u, d = _step(CP, CS, x, cmd, np.zeros(3), MP)
    assert d[G_SAT : G_SAT + 3].max() == 1.0
    assert np.all(np.abs(u) <= math.radians(20.0))
    np.testing.assert_array_equal(CS[: Q.QS_U0], before)
