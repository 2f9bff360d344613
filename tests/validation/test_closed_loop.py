"""Closed loop on the real plant: step tracking, PCR under a torque shock, long runs.

Scenario (paper §4): V0 = 4590 m/s, h0 = 33 km, alpha0 = beta0 = mu0 = 0, zero rates,
trimmed deflections; raw step of alpha_d at t = 2 s through the 0.3 s prefilter; RK4 at
0.005 s; ideal rate/amplitude-limited actuators (+-20 deg, 10 rad/s);
``default_health()``; the loop compiled for each registry controller.

* paper-compatible aero: 5 deg step;
* faithful aero: the largest step holdable with >= 25 % elevon travel to spare, from trim:
  the trim elevon deflection reaches 15 deg at alpha_s = 1.893 deg; the step is
  floor(10 alpha_s) / 10 = 1.8 deg (trim deflection at 1.8 deg: 14.31 deg), the step of
  the packaged faithful-pitch-step scenario.

Thresholds (justification): the 5 deg prefiltered step needs an initial alpha_ddot of
5 deg / 0.3 s^2 ~ 1 rad/s^2, which is the whole pitch authority of both elevons at this
flight condition (q_dot ~ 2.8 rad/s^2 per rad x 0.35 rad), so a bang-bang start of a few
tenths of a second is physically required: "brief" is <= 0.6 s continuous and <= 1 s in
total; settled within the 2 % band in < 3 s (the prefilter alone needs 1.17 s); overshoot
< 10 %; lateral channels (commanded zero) within 0.01 deg.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ghvppc.control.diagnostics import G_E, G_OUTSIDE, G_RESET, G_RHO_L, G_RHO_U
from ghvppc.control.registry import names
from ghvppc.scenarios.loader import load_scenario
from ghvppc.simulate.engine import LoopBuffers
from ghvppc.simulate.evaluation import (
    StepScenario,
    alpha_at_trim_deflection,
    holdable_step,
    run_step,
    step_response,
)
from ghvppc.vehicle.params import DisturbanceEvent

CONTROLLERS = names()
LIMIT = math.radians(20.0)


@pytest.fixture(scope="module")
def faithful_step() -> float:
    return holdable_step("faithful")


def test_holdable_step_from_trim(faithful_step):
    a_s = alpha_at_trim_deflection(15.0, "faithful")
    assert 1.85 < a_s < 1.95
    assert faithful_step == 1.8


@pytest.mark.parametrize("name", ["faithful-pitch-step", "faithful-pitch-shock"])
def test_packaged_faithful_step_is_the_holdable_step(name, faithful_step):
    # the TOML is data and cannot call holdable_step: this keeps the two in one place
    alpha_cmd = load_scenario(name).commands.alpha_deg
    assert alpha_cmd[-1][1] == faithful_step


def _scenario(variant: str, step: float, **kw) -> StepScenario:
    return StepScenario(variant=variant, step_deg=(step, 0.0, 0.0), t_final=12.0, **kw)


@pytest.mark.parametrize("variant", ["paper", "faithful"])
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_alpha_step_tracking(controller, variant, faithful_step):
    step = 5.0 if variant == "paper" else faithful_step
    sc = _scenario(variant, step)
    run = run_step(controller, sc)
    assert run.termination == "completed"
    assert np.all(np.isfinite(run.x))
    m = step_response(run, sc)
    assert m["settling_time"] is not None and m["settling_time"] < 3.0, m
    assert m["overshoot_pct"] < 10.0, m
    amp = math.radians(step)
    final = run.t > sc.t_final - 1.0
    assert np.max(np.abs(run.x[final, 6] - amp)) < 0.02 * amp
    # actuators: inside the limits, saturated only briefly at the step, not at the end
    assert np.all(np.abs(run.x[:, 12:15]) <= LIMIT + 1e-12)
    total, longest = run.saturation_time(sc.dt)
    assert longest <= 0.6 and total <= 1.0, (total, longest)
    assert not np.any(run.saturated[run.t > sc.t_step + 3.0])
    if variant == "faithful":
        # the held step keeps 25 % of the elevon travel in reserve
        assert np.max(np.abs(run.x[final, 12:14])) <= 0.75 * LIMIT
    # three-channel controller: beta and mu held at zero
    assert np.max(np.abs(run.x[:, 7])) < math.radians(0.01)
    assert np.max(np.abs(run.x[:, 8])) < math.radians(0.01)


@pytest.mark.parametrize("variant", ["paper", "faithful"])
def test_nppc_error_stays_inside_its_bounds(variant, faithful_step):
    step = 5.0 if variant == "paper" else faithful_step
    run = run_step("nppc", _scenario(variant, step))
    d = run.diag
    for i in range(3):
        e = d[:, G_E + i]
        assert np.all(d[:, G_RHO_L + i] < e) and np.all(e < d[:, G_RHO_U + i])
        assert np.all(d[:, G_OUTSIDE + i] == 0.0)
    # the prefiltered step leaves the narrow steady-state funnel: PCR resets (alpha only)
    assert d[:, G_RESET].sum() >= 1
    assert d[:, G_RESET + 1 : G_RESET + 3].sum() == 0


def _shock(amplitude: float) -> tuple[DisturbanceEvent, ...]:
    return (
        DisturbanceEvent(channel="M_y", kind="halfsine", t0=2.0, duration=0.5, amplitude=amplitude),
    )


def test_torque_shock_pcr_resets_and_recovers():
    """1e7 N m half-sine (0.5 s, ~1.7x the elevons' pitch authority): |e| ~ 2.6 deg."""
    sc = StepScenario(variant="paper", step_deg=(0.0, 0.0, 0.0), t_final=10.0,
                      disturbances=_shock(1e7))  # fmt: skip
    run = run_step("nppc", sc)
    assert run.termination == "completed"
    d = run.diag
    after = run.t >= 2.0
    assert np.max(np.abs(d[after, G_E])) > math.radians(1.0)  # the shock did push it out
    assert d[after, G_RESET].sum() >= 1
    assert np.all(d[:, G_OUTSIDE] == 0.0)
    assert np.all((d[:, G_RHO_L] < d[:, G_E]) & (d[:, G_E] < d[:, G_RHO_U]))
    assert abs(d[-1, G_E]) < math.radians(0.01)


def test_torque_shock_conventional_ppc_reports_transgression():
    sc = StepScenario(variant="paper", step_deg=(0.0, 0.0, 0.0), t_final=10.0,
                      disturbances=_shock(1e7))  # fmt: skip
    run = run_step("ppc", sc)
    # fails the way the method fails: no crash, finite transform, transgression flagged
    assert run.termination in ("completed", "diverged")
    assert np.all(np.isfinite(run.diag[:-1]))
    out = run.diag[:, G_OUTSIDE]
    assert out[run.t < 2.0].sum() == 0
    assert out.sum() > 0
    # outside the fixed funnel the virtual error saturates and the error is not recovered
    assert abs(run.diag[-2, G_E]) > run.diag[-2, G_RHO_U]


def test_small_shock_faithful_nppc_resets_and_recovers():
    sc = StepScenario(variant="faithful", step_deg=(0.0, 0.0, 0.0), t_final=6.0,
                      disturbances=_shock(5e6))  # fmt: skip
    run = run_step("nppc", sc)
    assert run.termination == "completed"
    assert run.diag[run.t >= 2.0, G_RESET].sum() >= 1
    assert np.all(run.diag[:, G_OUTSIDE] == 0.0)
    assert abs(run.diag[-1, G_E]) < math.radians(0.01)


def test_nppc_and_plant_only_100s_runs_complete():
    """The 100 s hold that benchmarks/bench_plant.py times completes for both controllers.

    Cost is not asserted here (no wall-clock asserts in tests): the NPPC / plant-only
    time ratio is the benchmark's output (``python benchmarks/bench_plant.py``).
    """
    from ghvppc.control.builtin.fixed import FixedGain
    from ghvppc.control.builtin.nppc import NPPC
    from ghvppc.control.fixed import pack_fixed
    from ghvppc.control.ismc import N_ISMC_STATE
    from ghvppc.control.params import NPPCParams
    from ghvppc.integrate.tableaus import RK4
    from ghvppc.simulate.loop import controller_loop, default_health

    sc = StepScenario(variant="faithful", step_deg=(1.0, 0.0, 0.0), t_final=100.0)
    plant = sc.plant()
    x0 = sc.initial_state()
    ct, cv = sc.commands()
    P, D, MP, H = plant.pack(), plant.disturbance_table(), plant.nominal().pack(), default_health()
    n = 20000
    m = n + 3
    # the loop's output arguments, zeroed (LoopBuffers.arrays: their order and shapes)
    bufs = [np.zeros_like(a) for a in LoopBuffers.allocate(m).arrays()]
    # plant-only reference: a fixed LQR state feedback (benchmarks/bench_plant.py style)
    import scipy.linalg

    from ghvppc.vehicle.linearize import jacobians

    A, B = jacobians(x0, plant)
    idx = np.arange(6, 12)
    S = scipy.linalg.solve_continuous_are(
        A[np.ix_(idx, idx)], B[idx], np.diag([400.0] * 3 + [10.0] * 3), np.eye(3)
    )
    gains = -(B[idx].T @ S)

    def go(controller, CP, ns):
        return controller_loop(controller)(x0, 0.0, sc.dt, n, P, D, RK4.A, RK4.b, RK4.c, ct, cv,
                                           0.3, CP, np.zeros(ns), MP, H, 1, *bufs)  # fmt: skip

    cp_fixed = pack_fixed(x0[12:15], gains)
    assert go(FixedGain, cp_fixed, 1)[1] == 0
    assert go(NPPC, NPPCParams().pack(), N_ISMC_STATE)[1] == 0
