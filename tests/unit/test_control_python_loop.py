"""The Python-controller path mirrors the compiled loop bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from ghvppc.control.builtin.fixed import FixedGain
from ghvppc.control.diagnostics import N_DIAG
from ghvppc.control.fixed import pack_fixed
from ghvppc.control.protocol import FixedGainController
from ghvppc.integrate.tableaus import RK4
from ghvppc.simulate.evaluation import StepScenario
from ghvppc.simulate.loop import N_SUMMARY_DIAG, controller_loop, default_health
from ghvppc.simulate.python_loop import run_python_controller
from ghvppc.vehicle.params import DisturbanceEvent

# a stabilising fixed gain for the paper variant at trim (pitch, roll/yaw, rates)
GAINS = np.array(
    [
        [-3.0, 0.0, 2.0, -1.0, -1.5, 0.0],
        [-3.0, 0.0, -2.0, 1.0, -1.5, 0.0],
        [0.0, -4.0, 0.0, 0.0, 0.0, 1.5],
    ]
)


def _buffers(m):
    return [
        np.zeros(m), np.zeros((m, 18)), np.zeros((m, 3)), np.zeros((m, 3)),
        np.zeros((m, 3)), np.zeros((m, N_DIAG)), np.zeros(m, dtype=np.int64), np.zeros(m),
        np.zeros((0, N_SUMMARY_DIAG)),
    ]  # fmt: skip


@pytest.mark.parametrize("decim", [1, 7])
def test_python_fixed_controller_is_bit_identical(decim):
    sc = StepScenario(
        variant="paper",
        step_deg=(1.0, 0.2, 2.0),
        t_final=3.0,
        disturbances=(DisturbanceEvent(channel="M_x", kind="pulse", t0=2.5, duration=0.1,
                                       amplitude=2e5),),
    )  # fmt: skip
    plant = sc.plant()
    x0 = sc.initial_state()
    ct, cv = sc.commands()
    P, D, MP, H = plant.pack(), plant.disturbance_table(), plant.nominal().pack(), default_health()
    n = int(round(sc.t_final / sc.dt))
    m = n // decim + 3
    b1 = _buffers(m)
    r1 = controller_loop(FixedGain)(x0, 0.0, sc.dt, n, P, D, RK4.A, RK4.b, RK4.c, ct, cv, 0.3,
                                    pack_fixed(x0[12:15], GAINS), np.zeros(1), MP, H, decim,
                                    *b1)  # fmt: skip
    b2 = _buffers(m)
    ctrl = FixedGainController(x0[12:15], GAINS)
    r2 = run_python_controller(x0, 0.0, sc.dt, n, P, D, RK4, ct, cv, 0.3, ctrl, H, decim, *b2)
    assert r1 == r2
    assert r1[1] == 0
    for a, b in zip(b1, b2, strict=True):
        np.testing.assert_array_equal(a, b)
    # the run did something: the deflections moved
    assert np.ptp(b1[4][: r1[0], 0]) > 1e-3


def test_python_controller_failure_is_reported():
    """A controller returning NaN stops the loop with 'nonfinite_control'."""

    class Bad:
        def reset(self, t, x, cmd):
            pass

        def step(self, t, x, cmd, cmd_dot):
            return (np.full(3, np.nan) if t > 0.1 else x[12:15]), None

    sc = StepScenario(variant="paper", t_final=1.0)
    plant = sc.plant()
    x0 = sc.initial_state()
    ct, cv = sc.commands()
    n = 200
    b = _buffers(n + 3)
    saved, code, t = run_python_controller(
        x0, 0.0, sc.dt, n, plant.pack(), plant.disturbance_table(), RK4, ct, cv, 0.3, Bad(),
        default_health(), 1, *b,
    )  # fmt: skip
    assert code == 3
    assert t == pytest.approx(0.105)
    assert saved == 22


def test_python_controller_through_the_engine_entry_point():
    """``engine.run`` with ``python_controller`` equals the compiled fixed-gain run."""
    from ghvppc.simulate.engine import RunSpec, run

    sc = StepScenario(variant="paper", step_deg=(1.0, 0.0, 0.0), t_final=3.0)
    x0 = sc.initial_state()
    ct, cv = sc.commands()
    common = dict(plant=sc.plant(), x0=x0, t_final=sc.t_final, cmd_times=ct, cmd_values=cv)
    r1 = run(RunSpec(**common, controller=FixedGain,
                     controller_params=pack_fixed(x0[12:15], GAINS)))  # fmt: skip
    r2 = run(RunSpec(**common, python_controller=FixedGainController(x0[12:15], GAINS)))
    assert r1.termination == r2.termination == "completed"
    np.testing.assert_array_equal(r1.x, r2.x)
    np.testing.assert_array_equal(r1.u, r2.u)
    np.testing.assert_array_equal(r1.diag, r2.diag)
