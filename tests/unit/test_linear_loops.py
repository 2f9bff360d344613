"""Loop margins of PID/LQR at the trim point, and the linear model against the plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ghvppc.scenarios.linear import broken_loop, closed_loop_poles, loop_analysis


@pytest.fixture(scope="module", params=["pid", "lqr"])
def analysis(request):
    return loop_analysis("paper-pitch-step", request.param)


def _unstable(an, gains) -> int:
    return int(np.sum(closed_loop_poles(an.plant, an.controller_ss, gains).real > 0.0))


def test_lower_gain_margin_is_where_the_closed_loop_changes_stability(analysis):
    """Scaling loop i by k: the RHP pole count changes between k = 0.98 gm and 1.02 gm."""
    base = _unstable(analysis, np.ones(3))
    # the slow trajectory (phugoid/height) mode is not regulated by an attitude controller
    assert base == 1
    assert [m.name for m in analysis.closed_loop_modes() if m.eigenvalue.real > 0] == [
        "phugoid/height"
    ]
    for i, lp in enumerate(analysis.loops):
        assert math.isinf(lp.gain_margin)
        g = lp.gain_margin_lower
        assert 0.0 < g < 1.0
        above, below = np.ones(3), np.ones(3)
        above[i], below[i] = 1.02 * g, 0.98 * g
        assert _unstable(analysis, above) == base
        assert _unstable(analysis, below) > base


def test_phase_and_delay_margin_at_the_gain_crossover(analysis):
    for i, lp in enumerate(analysis.loops):
        L = broken_loop(analysis.plant, analysis.controller_ss, i)
        h = complex(np.asarray(L(1j * lp.phase_crossover_freq)).reshape(-1)[0])
        assert abs(h) == pytest.approx(1.0, rel=1e-6)
        pm = (math.degrees(np.angle(h)) + 180.0) % 360.0
        assert pm == pytest.approx(lp.phase_margin_deg % 360.0, abs=1e-4)
        assert lp.delay_margin == pytest.approx(
            math.radians(lp.phase_margin_deg) / lp.phase_crossover_freq, rel=1e-12
        )
        # well above the sampling delay (ZOH at dt = 5 ms ~ 2.5 ms)
        assert lp.delay_margin > 0.005


def test_linear_step_response_matches_the_nonlinear_plant():
    """Symmetric elevon step of size d from the trim: linear vs nonlinear alpha, q.

    The nonlinear run integrates xdot = f(x, u0 + du) - f(x0, u0) (the moment trim
    is not a force equilibrium; its constant drift is what the linear model leaves
    out, TrimPoint.xdot0), so the difference is the Taylor remainder, O(d^2): halving
    d must quarter it (ratio 4 up to the O(d^3) share), and the remainder relative
    to the response is O(d) (d = 1e-3 rad -> well below 1 %).
    """
    from scipy.integrate import solve_ivp
    from scipy.linalg import expm

    from ghvppc.vehicle.linearize import PLANT_STATES, linearize, state_derivative
    from ghvppc.vehicle.params import PlantParams

    sys_ = linearize(4590.0, 33000.0, math.radians(1.0), states=PLANT_STATES)
    plant = PlantParams()
    x0 = np.array(sys_.trim.state)
    f0 = state_derivative(x0, plant)
    T = np.linspace(0.0, 0.6, 61)
    ia, iq = PLANT_STATES.index("alpha"), PLANT_STATES.index("q")

    def remainder(d: float) -> tuple[float, float]:
        du = np.array([d, d, 0.0])

        def rhs(_t, z):
            x = x0.copy()
            x[:12] = z
            x[12:15] += du
            return state_derivative(x, plant) - f0

        sol = solve_ivp(rhs, (0.0, T[-1]), x0[:12], t_eval=T, method="DOP853",
                        rtol=1e-12, atol=1e-14)  # fmt: skip
        nl = sol.y.T - x0[:12]
        n = sys_.A.shape[0]
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = sys_.A
        M[:n, n] = sys_.B @ du
        lin = np.array([(expm(M * t)[:n, n]) for t in T])
        err = max(np.max(np.abs(nl[:, k] - lin[:, k])) for k in (ia, iq))
        size = max(np.max(np.abs(lin[:, k])) for k in (ia, iq))
        return float(err), float(size)

    e1, s1 = remainder(1e-3)
    e2, s2 = remainder(2e-3)
    assert s1 > 0 and e1 / s1 < 1e-2
    assert 3.5 < e2 / e1 < 4.5


def test_cli_loops_json(capsys):
    import json

    from ghvppc.cli.main import main

    assert main(["loops", "paper-pitch-step", "-c", "lqr", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc[0]["controller"] == "lqr" and len(doc[0]["loops"]) == 3
    assert main(["loops", "paper-pitch-step", "-c", "nppc"]) == 2


def test_linear_pid_is_the_compiled_law_to_first_order():
    """The linear PID's output for a small state perturbation vs one compiled pid_step.

    Right after the reset (integrators 0, e_f = e) the linear model gives
    du = Dc dx + Cc z0 with z0 = (0, 0, e); the compiled law evaluates g_s, g_f at
    the perturbed state, so the two differ by O(|dx|^2): halving dx quarters it.
    """
    from ghvppc.control.diagnostics import N_DIAG
    from ghvppc.control.pid import N_PID_STATE, pid_reset, pid_step
    from ghvppc.scenarios.controllers import build_controller
    from ghvppc.scenarios.loader import load_scenario
    from ghvppc.vehicle.layout import STATE_NAMES

    an = loop_analysis("paper-pitch-step", "pid")
    plant, ctrl = an.plant, an.controller_ss
    names = list(plant.state_labels)
    x0 = np.array(plant.trim.state)
    model = load_scenario("paper-pitch-step").plant.nominal()
    MP = model.pack()
    CP = build_controller("pid", model, x0).params
    direction = np.zeros(len(names))
    for s, v in (("alpha", 1.0), ("beta", -0.5), ("mu", 0.7), ("p", 0.3), ("q", -0.4), ("r", 0.2)):
        direction[names.index(s)] = v
    cmd = x0[6:9].copy()
    where = [STATE_NAMES.index(s) for s in names]
    iang = [names.index(s) for s in ("alpha", "beta", "mu")]

    def mismatch(eps: float) -> tuple[float, float]:
        dx = eps * direction
        x = x0.copy()
        x[where] += dx
        CS = np.zeros(N_PID_STATE)
        pid_reset(0.0, x, cmd, CP, CS, MP)
        u = np.zeros(3)
        pid_step(0.0, x, cmd, np.zeros(3), 1.0, CP, CS, MP, u, np.zeros(N_DIAG))
        z0 = np.zeros(ctrl.nstates)
        z0[6:9] = dx[iang]
        lin = ctrl.D @ dx + ctrl.C @ z0
        return float(np.max(np.abs((u - x0[12:15]) - lin))), float(np.max(np.abs(lin)))

    e1, s1 = mismatch(1e-5)
    e2, _ = mismatch(2e-5)
    assert e1 / s1 < 1e-3
    assert 3.5 < e2 / e1 < 4.5  # measured 4.00: purely quadratic
