"""Metrics: analytic cases with derived trapezoid/interpolation tolerances, counting, NaN."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from ghvppc.metrics import (
    StepSpec,
    compute_metrics,
    count_intervals,
    error_step_metrics,
    first_crossing,
    metrics_table,
    step_metrics,
    trapezoid,
    zoh_duration,
)

CH = ("alpha", "beta", "mu")
SURF = ("delta_e", "delta_a", "delta_r")


def make_ds(
    t: np.ndarray,
    *,
    actual: dict[str, np.ndarray] | None = None,
    command: dict[str, np.ndarray] | None = None,
    surfaces: dict[str, np.ndarray] | None = None,
    rho: dict[str, tuple[np.ndarray, np.ndarray]] | None = None,
    resets: dict[str, np.ndarray] | None = None,
    flags: np.ndarray | None = None,
    termination: str = "completed",
) -> xr.Dataset:
    """Minimal Dataset with the variable names of ``SimulationResult.to_xarray``."""
    n = t.size
    actual = actual or {}
    command = command or {}
    surfaces = surfaces or {}
    data: dict[str, tuple[str, np.ndarray]] = {}
    for ch in CH:
        y = actual.get(ch, np.zeros(n))
        c = command.get(ch, np.zeros(n))
        data[ch] = ("time", y)
        data[f"{ch}_cmd"] = ("time", c)
        data[f"e_{ch}"] = ("time", y - c)
    for s in SURF:
        data[s] = ("time", surfaces.get(s, np.zeros(n)))
        data[f"{s}_cmd"] = ("time", surfaces.get(s, np.zeros(n)))
    data["aero_validity_flags"] = (
        "time",
        (flags if flags is not None else np.zeros(n)).astype(np.int8),
    )
    for ch, (lo, up) in (rho or {}).items():
        data[f"rho_lower_{ch}"] = ("time", lo)
        data[f"rho_upper_{ch}"] = ("time", up)
        data[f"pcr_reset_{ch}"] = ("time", (resets or {}).get(ch, np.zeros(n)))
    return xr.Dataset(
        data,
        coords={"time": ("time", t)},
        attrs={"termination_reason": termination, "termination_time": float(t[-1])},
    )


# ----------------------------------------------------------------- analytic integrals
@pytest.mark.parametrize("h", [0.005, 0.02])
def test_first_order_error_integrals(h: float) -> None:
    # e(t) = A exp(-t/tau) from the run start (t_ref = 0).
    A, tau, T = 0.1, 0.5, 12.0
    t = np.arange(0.0, T + h / 2, h)
    e = A * np.exp(-t / tau)
    m = compute_metrics(make_ds(t, actual={"alpha": e}))
    tail = math.exp(-T / tau)  # truncation of the infinite integral
    # Euler-Maclaurin: trap - exact ~ (h^2/12)(f'(T) - f'(0)); factor 1.5 covers O(h^4).
    tol_iae = 1.5 * A * h**2 / (12 * tau) + A * tau * tail
    tol_ise = 1.5 * A**2 * h**2 / (6 * tau) + A**2 * tau / 2 * tail**2
    tol_itae = 1.5 * A * h**2 / 12 + A * tau * (T + tau) * tail
    assert m["alpha.iae"] == pytest.approx(A * tau, abs=tol_iae)
    assert m["alpha.ise"] == pytest.approx(A**2 * tau / 2, abs=tol_ise)
    assert m["alpha.itae"] == pytest.approx(A * tau**2, abs=tol_itae)
    # the leading error term is the predicted one (sign and size)
    assert m["alpha.iae"] - A * tau == pytest.approx(A * h**2 / (12 * tau), rel=0.05)
    assert m["alpha.itae"] - A * tau**2 == pytest.approx(-A * h**2 / 12, rel=0.05)
    assert m["alpha.max_abs"] == pytest.approx(A)
    assert m["alpha.rms"] == pytest.approx(math.sqrt(m["alpha.ise"] / T))
    assert m["beta.iae"] == 0.0 and m["beta.max_abs"] == 0.0


def test_trapezoid_and_zoh_helpers() -> None:
    t = np.array([0.0, 1.0, 3.0])
    assert trapezoid([1.0, 3.0, 3.0], t) == pytest.approx(2.0 + 6.0)
    assert trapezoid([5.0], [0.0]) == 0.0
    assert zoh_duration([True, False, True], t) == pytest.approx(1.0)
    assert zoh_duration([False, True, True], t) == pytest.approx(2.0)
    assert first_crossing(t, np.array([0.0, 0.5, 1.0]), 0.75) == pytest.approx(2.0)
    assert first_crossing(t, np.array([0.0, 0.5, 1.0]), 2.0) is None


# ----------------------------------------------------------------- step metrics
@pytest.mark.parametrize("amp_deg", [5.0, -3.0])
def test_first_order_step_rise_and_settling(amp_deg: float) -> None:
    h, tau, ts = 0.005, 0.4, 2.0
    A = math.radians(amp_deg)
    t = np.arange(0.0, 10.0 + h / 2, h)
    base = math.radians(1.0)
    y = base + np.where(t >= ts, A * (1.0 - np.exp(-(t - ts) / tau)), 0.0)
    c = base + np.where(t >= ts, A, 0.0)
    m = compute_metrics(
        make_ds(t, actual={"alpha": y}, command={"alpha": c}),
        step=StepSpec("alpha", ts, A),
    )
    # linear interpolation of a convex/concave exponential: crossing error <= h^2/(8 tau)
    tol = h**2 / (8 * tau)
    assert m["alpha.rise_time"] == pytest.approx(tau * math.log(9.0), abs=2 * tol)
    assert m["alpha.settling_time"] == pytest.approx(tau * math.log(50.0), abs=tol)
    assert m["alpha.overshoot_pct"] == 0.0
    # over the last 10 % (t >= 9 s) the error is A exp(-(t - ts)/tau) at most
    assert abs(m["alpha.ss_error"]) <= abs(A) * math.exp(-(9.0 - ts) / tau)
    assert m["alpha.ss_error"] * A < 0.0  # response below the command: e has -sign(A)
    assert m["step.channel"] == "alpha" and m["step.amplitude"] == A


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.7])
def test_second_order_overshoot(zeta: float) -> None:
    h, wn, ts = 0.005, 6.0, 1.0
    A = math.radians(-4.0)
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    t = np.arange(0.0, 15.0 + h / 2, h)
    s = np.maximum(t - ts, 0.0)
    z = 1.0 - np.exp(-zeta * wn * s) / math.sqrt(1 - zeta**2) * np.sin(wd * s + phi)
    y = np.where(t >= ts, A * z, 0.0)
    c = np.where(t >= ts, A, 0.0)
    m = compute_metrics(
        make_ds(t, actual={"alpha": y}, command={"alpha": c}),
        step=("alpha", ts, A),
    )
    mp = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    # sampled peak: within |y''(t_p)| (h/2)^2 / 2 = wn^2 Mp h^2 / 8 below the true one
    tol = wn**2 * mp * h**2 / 8
    assert m["alpha.overshoot_pct"] == pytest.approx(100 * mp, abs=100 * tol + 1e-12)
    assert m["alpha.overshoot_pct"] <= 100 * mp + 1e-9
    assert m["alpha.peak_time"] == pytest.approx(math.pi / wd, abs=h)


@pytest.mark.parametrize("amp_deg", [5.0, -2.0])
def test_error_step_metrics_against_the_prefiltered_command(amp_deg: float) -> None:
    # Prefiltered command c = A (1 - exp(-s/tau_f)); the response runs ahead of it by the
    # bump e = A a s exp(-s/tau) (s = t - t_s), so alpha never passes its final value but
    # the control error does overshoot: peak a tau / e at s = tau, ITAE = 2 a tau^3.
    h, ts, tau_f, tau, a = 0.005, 2.0, 0.3, 0.1, 1.0
    A = math.radians(amp_deg)
    t = np.arange(0.0, 10.0 + h / 2, h)
    s = np.maximum(t - ts, 0.0)
    c = np.where(t >= ts, A * (1.0 - np.exp(-s / tau_f)), 0.0)
    bump = a * s * np.exp(-s / tau)
    y = c + A * bump
    m = compute_metrics(
        make_ds(t, actual={"alpha": y}, command={"alpha": c}), step=StepSpec("alpha", ts, A)
    )
    assert m["alpha.overshoot_pct"] == 0.0  # the angle never passes the final command
    # sampled peak: at most max|bump''| (h/2)^2 / 2 = (a/tau) h^2 / 8 below the true one
    peak = a * tau / math.e
    assert m["alpha.err_overshoot_pct"] == pytest.approx(100 * peak, abs=100 * a / tau * h**2 / 8)
    assert m["alpha.err_overshoot_pct"] <= 100 * peak + 1e-9
    # ITAE: integrand s^2 a e^{-s/tau} has f'(0) = 0 and a negligible tail at 8 s, so the
    # trapezoid excess is O(h^4); bound it by the h^2 term at the largest |f''| = 2a.
    assert m["alpha.err_itae"] == pytest.approx(2 * a * tau**3, abs=2 * a * h**2 / 12 * 8.0)
    # 2 % settling: the later root of a s exp(-s/tau) = 0.02 (decreasing branch)
    from scipy.optimize import brentq

    s_set = brentq(lambda x: a * x * math.exp(-x / tau) - 0.02, tau, 20 * tau, xtol=1e-14)
    slope = abs(a * math.exp(-s_set / tau) * (1 - s_set / tau))
    curv = 2 * a / tau  # bound of |bump''| on the decreasing branch
    tol = curv * h**2 / 8 / slope  # linear interpolation of the crossing
    assert m["alpha.err_settling_time"] == pytest.approx(s_set, abs=tol)


def test_error_step_metrics_undefined_and_sign() -> None:
    t = np.linspace(0.0, 1.0, 11)
    e = np.full(11, -0.5)  # lag behind a positive step: no overshoot, never settles
    em = error_step_metrics(t, e, t_step=0.0, amplitude=1.0)
    assert em["err_overshoot_pct"] == 0.0 and em["err_settling_time"] is None
    em = error_step_metrics(t, e, t_step=0.0, amplitude=-1.0)  # ahead of a negative step
    assert em["err_overshoot_pct"] == pytest.approx(50.0)
    assert error_step_metrics(t, np.zeros(11), t_step=0.0, amplitude=1.0)[
        "err_settling_time"
    ] == pytest.approx(0.0)
    assert error_step_metrics(t, e, t_step=0.0, amplitude=0.0)["err_itae"] is None
    assert error_step_metrics(t, e, t_step=5.0, amplitude=1.0)["err_itae"] is None


def test_step_metrics_undefined_cases() -> None:
    t = np.linspace(0.0, 1.0, 11)
    sm = step_metrics(t, np.zeros(11), np.ones(11), t_step=0.0, amplitude=1.0)
    assert sm["rise_time"] is None and sm["settling_time"] is None
    assert sm["overshoot_pct"] == 0.0
    assert step_metrics(t, t, t, t_step=0.0, amplitude=0.0)["overshoot_pct"] is None
    assert step_metrics(t, t, t, t_step=5.0, amplitude=1.0)["peak_time"] is None
    with pytest.raises(ValueError):
        StepSpec("q", 1.0, 0.1)


def test_itae_weights_start_at_step() -> None:
    t = np.linspace(0.0, 4.0, 401)
    e = np.where(t < 1.0, 0.3, 0.0)  # error only before the step
    m = compute_metrics(
        make_ds(t, actual={"beta": e}), step={"channel": "alpha", "time": 1.0, "amplitude": 0.1}
    )
    assert m["beta.itae"] == pytest.approx(0.0, abs=1e-12)
    assert m["beta.iae"] > 0.29


# ----------------------------------------------------------------- PPC bounds and resets
def test_outside_interval_counting() -> None:
    t = np.arange(0.0, 10.0 + 0.05, 0.1)
    e = np.zeros_like(t)
    lo, up = np.full_like(t, -0.1), np.full_like(t, 0.1)
    e[(t > 1.95) & (t < 2.55)] = 0.2  # samples 2.0..2.5: 6 samples, 0.6 s
    e[(t > 4.95) & (t < 5.05)] = -0.1  # on the bound counts as outside: 0.1 s
    e[(t > 7.95)] = -0.5  # to the end: 8.0..10.0 -> 20 intervals, 2.0 s
    resets = np.zeros_like(t)
    resets[[25, 81]] = 1.0
    ds = make_ds(t, actual={"mu": e}, rho={"mu": (lo, up)}, resets={"mu": resets})
    m = compute_metrics(ds)
    assert m["mu.n_outside"] == 3
    assert m["mu.time_outside"] == pytest.approx(0.6 + 0.1 + 2.0)
    assert m["mu.pcr_resets"] == 2
    m2 = compute_metrics(ds, t_window=(4.0, 6.0))
    assert m2["mu.n_outside"] == 1 and m2["mu.time_outside"] == pytest.approx(0.1)
    assert count_intervals([True, True, False, True]) == 2
    assert count_intervals([]) == 0


def test_bounds_from_other_run() -> None:
    t = np.linspace(0.0, 2.0, 201)
    lo, up = np.full_like(t, -0.1), np.full_like(t, 0.1)
    nppc = make_ds(t, rho={"alpha": (lo, up)})
    pid = make_ds(t[::2], actual={"alpha": np.where(t[::2] >= 1.0, 0.5, 0.0)})
    m = compute_metrics(pid, bounds=nppc)
    assert m["alpha.n_outside"] == 1
    assert m["alpha.time_outside"] == pytest.approx(1.0)
    assert "alpha.pcr_resets" not in m
    assert "alpha.time_outside" not in compute_metrics(pid)


# ----------------------------------------------------------------- effort and limits
def test_effort_variation_and_limits() -> None:
    h = 0.01
    t = np.arange(0.0, 2.0 + h / 2, h)
    lim, rate = math.radians(20.0), 10.0
    # ramp at exactly the rate limit to the amplitude limit, then hold
    d = np.minimum(rate * t, lim)
    m = compute_metrics(make_ds(t, surfaces={"delta_e": d}))
    t_ramp = lim / rate
    assert m["delta_e.total_variation"] == pytest.approx(lim)
    assert m["delta_e.max_abs"] == pytest.approx(lim)
    # the ramp interval that ends on the limit is rate-limited only up to the sample grid
    assert m["delta_e.frac_rate_limit"] == pytest.approx(t_ramp / 2.0, abs=h / 2.0)
    # |d| >= 0.999 lim from t_ramp (within one sample) to the end
    assert m["delta_e.frac_amp_limit"] == pytest.approx((2.0 - t_ramp) / 2.0, abs=h / 2.0)
    exact_effort = rate**2 * t_ramp**3 / 3 + lim**2 * (2.0 - t_ramp)
    assert m["delta_e.effort"] == pytest.approx(exact_effort, rel=1e-3)
    assert m["delta_a.effort"] == 0.0 and m["delta_a.frac_amp_limit"] == 0.0
    assert m["limits.amplitude"] == pytest.approx(lim) and m["limits.rate"] == rate
    # custom limits
    m2 = compute_metrics(make_ds(t, surfaces={"delta_e": d}), amplitude_limit=0.1)
    assert m2["delta_e.frac_amp_limit"] > m["delta_e.frac_amp_limit"]


def test_aero_validity_times() -> None:
    t = np.linspace(0.0, 1.0, 11)
    flags = np.array([0, 1, 1, 3, 2, 0, 0, 0, 0, 0, 2])
    m = compute_metrics(make_ds(t, flags=flags))
    assert m["aero.time_mach_out"] == pytest.approx(0.3)
    assert m["aero.time_alpha_out"] == pytest.approx(0.2)  # last sample: no time
    assert m["aero.time_any_out"] == pytest.approx(0.4)


# ----------------------------------------------------------------- NaN tail, output types
def test_nan_tail_is_excluded() -> None:
    h = 0.01
    t = np.arange(0.0, 3.0 + h / 2, h)
    e = 0.05 * np.exp(-t)
    base = compute_metrics(make_ds(t, actual={"alpha": e}, surfaces={"delta_e": e}))
    t2 = np.append(t, t[-1] + h)
    e2 = np.append(e, np.nan)
    lo, up = np.full_like(t2, -0.1), np.full_like(t2, 0.1)
    lo[-1] = up[-1] = np.nan
    ds = make_ds(
        t2,
        actual={"alpha": e2, "beta": np.append(np.zeros_like(t), np.nan)},
        surfaces={"delta_e": e2},
        rho={"alpha": (lo, up)},
        termination="nonfinite_state",
    )
    m = compute_metrics(ds, step=("alpha", 0.0, 0.05))
    assert m["termination"] == "nonfinite_state"
    assert m["n_nonfinite"] == 1 and m["n_samples"] == t2.size
    for k in ("alpha.iae", "alpha.ise", "alpha.itae", "alpha.max_abs", "delta_e.effort"):
        assert m[k] == pytest.approx(base[k])
    assert m["alpha.time_outside"] == 0.0
    json.dumps(m, allow_nan=False)
    for v in m.values():
        assert v is None or type(v) in (float, int, str)


def test_accepts_simulation_result_like() -> None:
    t = np.linspace(0.0, 1.0, 5)
    ds = make_ds(t)

    class Fake:
        def to_xarray(self) -> xr.Dataset:
            return ds

    assert compute_metrics(Fake()) == compute_metrics(ds)


def test_metrics_table_long_format() -> None:
    t = np.linspace(0.0, 1.0, 11)
    m = compute_metrics(make_ds(t, actual={"alpha": 0.1 * t}), step=("alpha", 0.0, 0.1))
    df = metrics_table(
        [("step", "nppc", m), {"scenario": "step", "controller": "pid", "seed": 3, "metrics": m}]
    )
    assert list(df.columns[:4]) == ["scenario", "controller", "seed", "channel"]
    assert len(df) == 2 * 6
    row = df[(df.controller == "nppc") & (df.channel == "alpha")].iloc[0]
    assert row["iae"] == pytest.approx(m["alpha.iae"])
    assert row["termination"] == "completed"
    assert math.isnan(df[df.channel == "beta"]["overshoot_pct"].iloc[0])
    assert math.isnan(df[df.channel == "delta_e"]["iae"].iloc[0])


def test_real_result_layout_and_netcdf_roundtrip(tmp_path: Path) -> None:
    """Metrics of a SimulationResult, of its Dataset and of the re-opened netCDF agree."""
    from ghvppc.control.diagnostics import G_EPS, G_RESET, G_RHO_L, G_RHO_U, N_DIAG
    from ghvppc.results.result import SimulationResult

    n, dt = 401, 0.005
    t = np.arange(n) * dt
    x = np.zeros((n, 18))
    x[:, 0], x[:, 3] = 4590.0, 33000.0
    x[:, 6] = math.radians(5.0) * (1.0 - np.exp(-t / 0.2))
    x[:, 12] = x[:, 13] = -3.0 * x[:, 6]
    cmd = np.zeros((n, 3))
    cmd[:, 0] = math.radians(5.0)
    diag = np.zeros((n, N_DIAG))
    diag[:, G_RHO_L : G_RHO_L + 3] = -0.05
    diag[:, G_RHO_U : G_RHO_U + 3] = 0.2
    diag[:, G_EPS] = 0.1
    diag[100, G_RESET] = 1.0
    x[-1, :] = np.nan  # failing tail sample (nonfinite_state)
    diag[-1, :] = np.nan
    res = SimulationResult(
        t=t, x=x, cmd=cmd, cmd_dot=np.zeros((n, 3)), u=x[:, 12:15].copy(), diag=diag,
        flags=np.zeros(n, dtype=np.int64), mach=np.full(n, 15.0), qbar=np.full(n, 5e4),
        termination="nonfinite_state", termination_time=float(t[-1]), dt=dt, is_ppc=True,
        attrs={"scenario": "unit", "controller": "nppc"},
    )  # fmt: skip
    step = StepSpec("alpha", 0.0, math.radians(5.0))
    m_res = compute_metrics(res, step=step)
    assert compute_metrics(res.to_xarray(), step=step) == m_res
    assert m_res["termination"] == "nonfinite_state"
    assert m_res["n_nonfinite"] == 1
    assert m_res["alpha.pcr_resets"] == 1
    assert m_res["alpha.n_outside"] == 1  # e starts at -5 deg, below rho_L = -0.05 rad
    # outside while 0.0873 exp(-t/0.2) >= 0.05, i.e. until 0.2 ln(0.0873/0.05), to a sample
    t_out = 0.2 * math.log(math.radians(5.0) / 0.05)
    assert m_res["alpha.time_outside"] == pytest.approx(t_out, abs=dt)
    assert m_res["alpha.rise_time"] == pytest.approx(0.2 * math.log(9.0), abs=1e-4)
    assert m_res["delta_e.effort"] == pytest.approx(m_res["delta_a.effort"])
    json.dumps(m_res, allow_nan=False)
    pytest.importorskip("h5py")  # the h5netcdf engine needs it
    path = res.save(tmp_path / "run.nc")
    loaded = SimulationResult.from_netcdf(path)
    assert isinstance(loaded, SimulationResult)
    assert compute_metrics(loaded, step=step) == m_res
