"""Static trim demand along the paper-reentry command profile vs direct trims."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ghvppc.scenarios.loader import load_scenario
from ghvppc.scenarios.trim_demand import trim_demand


def test_zero_amplitude_is_the_direct_moment_trim():
    """With eq. (28) off, the demand at alpha_cmd is what ``ghvppc.trim`` finds.

    Both are root solves of the same moment: brentq to 1e-12 rad, Newton to a
    moment residual of 1e-14 (|dCm/d delta| ~ 0.2 / rad -> 5e-14 rad); 1e-10 rad
    covers both with margin.
    """
    from ghvppc.vehicle.trim import trim

    sc = load_scenario("paper-reentry")
    d = trim_demand(sc, 0.0, times=[20.0, 40.0])
    for k, t in enumerate(d.t):
        a = math.radians(sc.commands.value_deg("alpha", float(t)))
        tr = trim(sc.initial.V, sc.initial.h, a, plant=sc.plant.nominal())
        assert tr.converged
        assert d.delta[k] == pytest.approx(tr.delta_e, abs=1e-10)
        assert tr.delta_e == pytest.approx(tr.delta_a, abs=1e-12)


def test_full_amplitude_zeroes_the_perturbed_pitch_acceleration():
    """At t = 13.5 s (the documented -25 deg) the demand zeroes q_dot of the true plant.

    Independent check through the compiled equations of motion with eq. (28) active
    at time t: |q_dot(delta)| must be below the slope times the root tolerance.
    """
    from ghvppc.vehicle.eom import derivative, new_work
    from ghvppc.vehicle.layout import N_DCOL, N_STATE, S_ALPHA, S_DA, S_DE, S_H, S_Q, S_V

    sc = load_scenario("paper-reentry")
    t = 13.5
    d = trim_demand(sc, 1.0, times=[t])
    assert math.degrees(d.delta[0]) < -20.0  # beyond the paper's limit (the finding)
    P = sc.plant.pack()  # eq. (28) perturbations, no structural draw (constants 0)

    def qdot(delta: float) -> float:
        x = np.zeros(N_STATE)
        x[S_V], x[S_H], x[S_ALPHA] = sc.initial.V, sc.initial.h, d.alpha_cmd[0]
        x[S_DE] = x[S_DA] = delta
        out = np.zeros(N_STATE)
        derivative(t, x, x[12:15].copy(), P, np.zeros((0, N_DCOL)), new_work(), out)
        return float(out[S_Q])

    h = 1e-6
    slope = (qdot(d.delta[0] + h) - qdot(d.delta[0] - h)) / (2 * h)
    assert abs(qdot(d.delta[0])) <= abs(slope) * 1e-9


def test_demand_grows_with_the_amplitude_and_peak():
    peaks = [trim_demand("paper-reentry", s, times=np.arange(12.0, 15.0, 0.05)).peak()[0]
             for s in (0.0, 0.5, 1.0)]  # fmt: skip
    assert peaks[0] < peaks[1] < peaks[2]
    with pytest.raises(ValueError, match="scale"):
        trim_demand("paper-reentry", -0.1)
