"""The fixed-step RK4 trajectory (dt = 0.005 s, the paper's step) against SciPy's DOP853.

Both integrate the same ``derivative`` (ideal actuator, deflections held at
trim, no controller).  ``solve_ivp(method="DOP853", rtol=1e-12, atol=1e-12)``.

Choice of case.  Every trim in the fit's range (alpha 0-12 deg) at V0 = 4590
m/s, h0 = 33 km is open-loop unstable: short period +4.6 s^-1 (faithful) or
+1.37 s^-1 (paper variant), directional (beta, r) +4.2 s^-1 for both (see
docs/model.md).  A moment trim is not a flight equilibrium either (lift != weight,
no thrust), so no 10 s open-loop run stays at trim:

* paper variant at alpha = 2 deg: alpha reaches 136 deg within 6 s (the
  polynomials, fed 5 alpha[rad], never notice) -- not a sane trajectory;
* faithful at alpha = 1 deg (chosen): alpha_dot(0) = 1.6e-4 rad/s grows into a
  pitch-up to alpha ~ 16-21 deg by t ~ 1.5 s, where the faithful model has a
  stable high-alpha pitch equilibrium; alpha then oscillates there (bounded) for
  the rest of the 10 s.  Beyond 12 deg the polynomials are extrapolated, which
  is irrelevant for comparing two integrators of the same smooth ODE.

Why it is a meaningful comparison.  The RK4 global error at dt is estimated by
Richardson extrapolation, ``e(dt) = (x_dt - x_dt/2) * 16/15``.  If the step
halving ratio is r instead of 16 (measured 12-13.6 here) the true factor is
r/(r-1) instead of 16/15, a difference below 3 %.  DOP853 at 1e-12 is far more
accurate than RK4 at dt = 0.005 over this run (its local errors are ~1e-12
relative; RK4's are ~(lambda dt)^5/120 ~ 1e-10 relative per step), so the
deviation RK4 - DOP853 must *equal* the Richardson estimate: the test requires
``0.8 <= max|x_RK4 - x_DOP853| / max|e(dt)| <= 1.25`` per state (measured
1.01-1.02).  The reference's own error is measured with a second DOP853 run at
rtol = atol = 2.5e-14 (SciPy's floor is 100 eps): 0.13-0.19 % of the RK4 error
in the 10 s case (required < 5 %).  That catches any difference between the
two right-hand sides or a wrong RK4 step as well as a too-loose reference.

Lateral states in the 10 s case.  With beta = mu = p = r = 0 and equal elevons
the lateral channel is driven only by the fit's ~1e-18 rudder offset terms and by
the rounding of the assembled Cl, Cn, CY (their elevon pieces cancel, leaving a
few ulps of ~1e-4), amplified by the directional divergence (e^{4.2 t}).  That
is floating-point noise, not a solution either integrator resolves (beta stays
below 1e-5 rad; DOP853 treats it as below atol): the 10 s case checks only the
longitudinal states and that the lateral ones stay at noise level.  A second,
2 s case seeds the lateral channel (beta = 1e-5 rad, p = 1e-4 rad/s) so that
all 12 states are compared.  There RK4's error is smaller (shorter, milder run)
and DOP853's absolute tolerance 1e-12 is no longer negligible against it for
the small states (chi ~ 3e-4 rad: reference error 7 % of RK4's; V: 18 %), so the
criterion becomes ``0.8 e - 2 e_ref <= dev <= 1.25 e + 2 e_ref`` with ``e_ref`` the
measured reference error (measured dev/e = 0.85-0.95, i.e. dev = e - e_ref).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ghvppc.vehicle import layout as L
from ghvppc.vehicle.eom import derivative, new_work

DT = 0.005
#: a tighter DOP853 run estimates the 1e-12 reference's own error (SciPy's floor is 100 eps)
TIGHT = 2.5e-14
LONGITUDINAL = [L.S_V, L.S_GAMMA, L.S_H, L.S_X, L.S_ALPHA, L.S_Q]
LATERAL = [L.S_CHI, L.S_Y, L.S_BETA, L.S_MU, L.S_P, L.S_R]


def _dop853(x0, plant, T, t_eval, tol=1e-12):
    P = plant.pack()
    D = np.zeros((0, L.N_DCOL))
    pc = new_work()
    xd = np.zeros(L.N_STATE)
    u = x0[12:15].copy()

    def f(t, y):
        derivative(t, y, u, P, D, pc, xd)
        return xd.copy()

    sol = solve_ivp(f, (0.0, T), x0, method="DOP853", rtol=tol, atol=tol, t_eval=t_eval)
    assert sol.success, sol.message
    return sol.y.T


def _compare(integrate, plant, x0, T, every=20):
    n = int(round(T / DT))
    rk = integrate(x0, plant, DT, n, every=every)[:, :12]
    rk2 = integrate(x0, plant, DT / 2, 2 * n, every=2 * every)[:, :12]
    rk4 = integrate(x0, plant, DT / 4, 4 * n, every=4 * every)[:, :12]
    t_eval = np.linspace(0.0, T, n // every + 1)
    ref = _dop853(x0, plant, T, t_eval)[:, :12]
    tight = _dop853(x0, plant, T, t_eval, tol=TIGHT)[:, :12]
    dev = np.max(np.abs(rk - ref), axis=0)
    rich = np.max(np.abs(rk - rk2), axis=0) * 16.0 / 15.0
    ratio = np.max(np.abs(rk - rk2), axis=0) / np.max(np.abs(rk2 - rk4), axis=0)
    ref_err = np.max(np.abs(ref - tight), axis=0)
    return rk, ref, dev, rich, ratio, ref_err


def _agrees(dev, rich, ref_err):
    """dev = rich within the Richardson uncertainty (20 %) plus the reference's own error."""
    return 0.8 * rich - 2 * ref_err <= dev <= 1.25 * rich + 2 * ref_err


def test_rk4_matches_dop853_over_10s_open_loop(integrate, trimmed):
    plant, x0 = trimmed("faithful", 1.0)
    rk, ref, dev, rich, ratio, ref_err = _compare(integrate, plant, x0, 10.0)
    # the run is the bounded pitch-up described in the module docstring
    alpha = np.degrees(ref[:, L.S_ALPHA])
    assert 14.0 < alpha.max() < 25.0 and 14.0 < alpha[-1] < 25.0
    assert np.all(np.isfinite(rk)) and np.all(rk[:, L.S_V] > 3500.0)
    for k in LONGITUDINAL:
        # RK4 is in its asymptotic range (halving ratio near 16) and the deviation from
        # DOP853 is the RK4 error predicted by Richardson extrapolation
        assert 10.0 < ratio[k] < 19.0, (L.STATE_NAMES[k], ratio[k])
        assert 0.8 <= dev[k] / rich[k] <= 1.25, (L.STATE_NAMES[k], dev[k], rich[k])
        assert ref_err[k] < 0.05 * rich[k]  # the reference is 20x better than RK4 here
    # absolute size of the RK4 error over 10 s
    assert dev[L.S_ALPHA] < 1e-6 and dev[L.S_Q] < 1e-5 and dev[L.S_V] < 1e-3
    # lateral channel: noise-level in both integrations
    for k in (L.S_BETA, L.S_MU, L.S_P, L.S_R):
        assert np.max(np.abs(rk[:, k])) < 1e-4 and np.max(np.abs(ref[:, k])) < 1e-4


def test_rk4_matches_dop853_all_states_with_lateral_seed(integrate, trimmed):
    plant, x0 = trimmed("faithful", 1.0)
    x0 = x0.copy()
    x0[L.S_BETA], x0[L.S_P] = 1e-5, 1e-4
    rk, ref, dev, rich, ratio, ref_err = _compare(integrate, plant, x0, 2.0)
    # the lateral states are far above the ~1e-9 rad noise floor of the unseeded case
    for k in (L.S_BETA, L.S_MU, L.S_P, L.S_R):
        assert np.max(np.abs(ref[:, k])) > 1e-6
    for k in LONGITUDINAL + LATERAL:
        assert 13.0 < ratio[k] < 19.0, (L.STATE_NAMES[k], ratio[k])
        assert _agrees(dev[k], rich[k], ref_err[k]), (L.STATE_NAMES[k], dev[k], rich[k], ref_err[k])
        assert ref_err[k] < 0.5 * rich[k]
