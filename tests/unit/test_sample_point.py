"""The sample point shared by the controller and the RK step's first stage (bit for bit).

The simulation loop evaluates the state's trig and air data once per step
(:func:`ghvppc.vehicle.eom.sample_point`), hands them to a point-taking controller step
and lets the RK step's first stage read them (``make_rk_step(..., point=...)``).  Every
check here is an exact comparison with the path that evaluates them itself: sharing
must change no bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from ghvppc.control.builtin.fixed import FixedGain
from ghvppc.control.builtin.nppc import NPPC
from ghvppc.control.diagnostics import N_DIAG
from ghvppc.control.errors import ControllerError
from ghvppc.control.registry import from_object
from ghvppc.integrate.rk import make_rk_step
from ghvppc.integrate.tableaus import get_tableau
from ghvppc.simulate import loop
from ghvppc.vehicle.eom import N_WORK, PW_POINT, derivative, new_work, sample_point
from ghvppc.vehicle.layout import (
    N_POINT,
    PT_A,
    PT_COS_MU,
    PT_RHO,
    PT_SIN_ALPHA,
    S_ALPHA,
    S_BETA,
    S_DA,
    S_DE,
    S_DR,
    S_GAMMA,
    S_H,
    S_MU,
    S_Q,
)
from ghvppc.vehicle.params import PlantParams
from ghvppc.vehicle.trim import trim


def _states(n=6, seed=7):
    """Trimmed faithful-model states with perturbed angles, rates and deflections."""
    plant = PlantParams(aero_variant="faithful")
    a = math.radians(1.0)
    x0 = trim(4590.0, 33000.0, a, plant=plant).state(4590.0, 33000.0, a)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x = x0.copy()
        for k in (S_ALPHA, S_BETA, S_MU, S_GAMMA):
            x[k] += rng.uniform(-0.05, 0.05)
        x[S_Q] += rng.uniform(-0.02, 0.02)
        x[S_H] += rng.uniform(-500.0, 500.0)
        out.append(x)
    return plant, out


def test_point_layout_is_in_the_plant_work_array():
    assert PW_POINT + N_POINT <= N_WORK
    assert {PT_SIN_ALPHA, PT_COS_MU, PT_RHO, PT_A} <= set(range(N_POINT))


def test_rk_step_reading_the_callers_point_is_the_plain_step():
    """loop.rk_step (first stage from the caller's point) = the derivative's own RK4 step.

    The point is written *before* the deflection states change (as the loop writes it
    before the controller and the actuator sample): it must not depend on them.
    """
    plant, states = _states()
    P = plant.pack()
    D = np.zeros((0, 7))
    tb = get_tableau("rk4")
    plain = make_rk_step(derivative, refcount=False, ieee_division=True)
    n = states[0].size
    u = np.zeros(3)
    for x in states:
        pa = new_work()
        pb = new_work()
        sample_point(x, pa)
        x = x.copy()
        x[S_DE] += 0.01
        x[S_DA] -= 0.02
        x[S_DR] += 0.005
        K = np.empty((tb.stages, n))
        xs = np.empty(n)
        xa = np.empty(n)
        xb = np.empty(n)
        dt = 0.005
        loop.rk_step(0.0, x, u, P, D, dt, tb.A, tb.b, tb.c, K, xs, pa, xa)
        plain(0.0, x, u, P, D, dt, tb.A, tb.b, tb.c, K, xs, pb, xb)
        assert xa.tobytes() == xb.tobytes()


@njit(inline="always")
def _toy_point(x, work):  # pragma: no cover - compiled
    work[0] = math.sin(x[0])


@njit(inline="always")
def _toy_at_point(t, x, u, p, data, work, dxdt):  # pragma: no cover - compiled
    dxdt[0] = x[1]
    dxdt[1] = -p[0] * work[0] + u[0]


@njit(inline="always")
def _toy(t, x, u, p, data, work, dxdt):  # pragma: no cover - compiled
    _toy_point(x, work)
    _toy_at_point(t, x, u, p, data, work, dxdt)


@pytest.mark.parametrize("tableau", ["euler", "rk4"])
def test_generic_step_with_a_point_is_the_plain_step(tableau):
    """A pendulum split into point (sin x0) and rest steps as the unsplit one, bit for bit;
    without the caller's point the first stage reads a stale value (the test can fail)."""
    tb = get_tableau(tableau)
    split = make_rk_step(_toy_at_point, point=_toy_point)
    whole = make_rk_step(_toy)
    assert split is not whole and make_rk_step(_toy_at_point, point=_toy_point) is split
    p = np.array([9.81])
    u = np.array([0.3])
    none = np.zeros(1)
    K = np.empty((tb.stages, 2))
    xs = np.empty(2)
    xa, xb = np.array([0.4, -0.1]), np.array([0.4, -0.1])
    na, nb = np.empty(2), np.empty(2)
    wa, wb = np.zeros(1), np.zeros(1)
    for k in range(50):
        _toy_point(xa, wa)  # the caller's point at x
        split(k * 0.01, xa, u, p, none, 0.01, tb.A, tb.b, tb.c, K, xs, wa, na)
        whole(k * 0.01, xb, u, p, none, 0.01, tb.A, tb.b, tb.c, K, xs, wb, nb)
        assert na.tobytes() == nb.tobytes()
        xa, na = na, xa
        xb, nb = nb, xb
    wa[0] = 0.0  # a stale point: the first stage must read it
    split(0.0, xa, u, p, none, 0.01, tb.A, tb.b, tb.c, K, xs, wa, na)
    whole(0.0, xb, u, p, none, 0.01, tb.A, tb.b, tb.c, K, xs, wb, nb)
    assert na.tobytes() != nb.tobytes()


@pytest.mark.parametrize("name", ["nppc", "ppc", "dsmc", "pid"])
def test_step_at_point_is_its_step(name):
    """A built-in's point-taking kernel gives its plain kernel's commands, diagnostics, state."""
    import importlib

    from ghvppc.control.registry import BUILTIN

    module, cls = BUILTIN[name].split(":")
    ctl = getattr(importlib.import_module(module), cls)
    plant, states = _states()
    MP = PlantParams(aero_variant="faithful").pack()
    CP = ctl().pack()
    cmd = np.array([states[0][S_ALPHA] + 0.01, 0.0, 0.0])
    cmd_dot = np.array([0.001, 0.0, 0.0])
    csa = np.zeros(ctl.state_size)
    csb = np.zeros(ctl.state_size)
    ctl.reset(0.0, states[0], cmd, 0.005, CP, csa, MP)
    ctl.reset(0.0, states[0], cmd, 0.005, CP, csb, MP)
    w = new_work()
    for k, x in enumerate(states):
        ua, ub = np.zeros(3), np.zeros(3)
        da, db = np.zeros(N_DIAG), np.zeros(N_DIAG)
        sample_point(x, w)
        pt = w[PW_POINT : PW_POINT + N_POINT]
        t = 0.005 * k
        ctl.step_at_point(t, x, pt, cmd, cmd_dot, 0.005, CP, csa, MP, ua, da)
        ctl.step(t, x, cmd, cmd_dot, 0.005, CP, csb, MP, ub, db)
        assert ua.tobytes() == ub.tobytes()
        assert da.tobytes() == db.tobytes()
        assert csa.tobytes() == csb.tobytes()


def test_the_loop_binds_step_at_point_when_present_else_an_adapter():
    assert loop.point_step(NPPC) is NPPC.step_at_point
    adapter = loop.point_step(FixedGain)
    assert adapter is not FixedGain.step
    assert loop.point_step(FixedGain) is adapter  # one adapter per step


def test_a_plain_python_step_at_point_is_rejected():
    class Half(FixedGain):
        name = "half"

        @staticmethod
        def step_at_point(*args):  # a plain function: not compiled
            return None

    with pytest.raises(ControllerError, match="step_at_point must be compiled"):
        from_object(Half)
