"""Honest run statuses (issue #12): completed vs tracked, step-exact termination, round trips."""

from __future__ import annotations

import math
import pydoc
from pathlib import Path

import numpy as np
import pytest

import ghvppc
from ghvppc.control.diagnostics import N_DIAG
from ghvppc.metrics import TRACK_BAND, TRACK_MAX_OUTSIDE_FRACTION, tracking_criterion
from ghvppc.results.result import SimulationResult, step_time
from ghvppc.simulate.api import simulate


@pytest.fixture(scope="module")
def lqr_faithful() -> ghvppc.simulate.api.ScenarioResult:
    # the case: lqr on faithful-pitch-step ends ~16-19 deg off the command
    return simulate("faithful-pitch-step", "lqr")


def test_completed_is_not_tracked(lqr_faithful, tmp_path: Path) -> None:
    res = lqr_faithful
    assert res.completed and res.termination == "completed"
    m = res.metrics()
    assert m["termination"] == "completed"
    assert m["tracked"] == 0 and res.tracked is False
    assert m["alpha.final_max_abs"] > math.radians(10.0)
    assert m["tracked_reason"].startswith("final |e_alpha|")
    path = res.save(tmp_path / "lqr.nc")
    import xarray as xr

    with xr.open_dataset(path) as ds:
        assert ds.attrs["termination_reason"] == "completed"
        assert ds.attrs["tracked"] == "no"
        assert ds.attrs["tracked_reason"] == m["tracked_reason"]
        assert ds.attrs["tracking_criterion"] == tracking_criterion()


def test_a_clean_step_is_tracked() -> None:
    res = simulate("faithful-pitch-step", "nppc", duration=6.0)
    m = res.metrics()
    assert m["tracked"] == 1 and m["tracked_reason"] == "" and res.tracked


def test_tracked_rule_on_synthetic_errors() -> None:
    """The band and the time fraction, on a hand-made error series (rule of docs/metrics.md)."""
    from ghvppc.metrics import compute_metrics

    t = np.linspace(0.0, 10.0, 1001)
    base = _synthetic(t, np.zeros_like(t))
    assert compute_metrics(base)["tracked"] == 1
    # outside the band for 0.9 s of 10 s (< 10 %), back inside at the end: tracked
    e = np.where((t >= 2.0) & (t < 2.9), 2.0 * TRACK_BAND, 0.0)
    m = compute_metrics(_synthetic(t, e))
    assert m["alpha.time_off_band"] == pytest.approx(0.9, abs=1e-9)
    assert m["tracked"] == 1
    # outside for 1.5 s (> 10 % of 10 s): not tracked
    e = np.where((t >= 2.0) & (t < 3.5), 2.0 * TRACK_BAND, 0.0)
    m = compute_metrics(_synthetic(t, e))
    assert m["alpha.time_off_band"] > TRACK_MAX_OUTSIDE_FRACTION * 10.0
    assert m["tracked"] == 0 and "for 1.5 s" in m["tracked_reason"]
    # inside nearly all the time but off at the end: not tracked
    e = np.where(t >= 9.95, 1.5 * TRACK_BAND, 0.0)
    m = compute_metrics(_synthetic(t, e))
    assert m["tracked"] == 0 and m["tracked_reason"].startswith("final |e_alpha|")
    # a run that did not complete is never tracked
    m = compute_metrics(_synthetic(t, np.zeros_like(t), termination="diverged"))
    assert m["tracked"] == 0 and m["tracked_reason"] == "run did not complete"


def _synthetic(t: np.ndarray, e_alpha: np.ndarray, termination: str = "completed") -> object:
    n = t.size
    x = np.zeros((n, 18))
    x[:, 0], x[:, 3] = 4590.0, 33000.0
    cmd = np.zeros((n, 3))
    x[:, 6] = e_alpha
    return SimulationResult(
        t=t, x=x, cmd=cmd, cmd_dot=np.zeros((n, 3)), u=np.zeros((n, 3)),
        diag=np.zeros((n, N_DIAG)), flags=np.zeros(n, dtype=np.int64), mach=np.full(n, 15.0),
        qbar=np.full(n, 5e4), termination=termination, termination_time=float(t[-1]),
        dt=float(t[1] - t[0]),
    )  # fmt: skip


def test_termination_time_is_step_exact() -> None:
    assert step_time(0.0, 0.005, 3302) == 16.51
    assert 3301 * 0.005 + 0.005 == 16.509999999999998  # what the file used to store
    res = simulate("paper-reentry", "nppc", duration=20.0)
    assert res.termination == "diverged"
    k = res.termination_step
    assert k > 0 and res.termination_time == step_time(0.0, res.dt, k)
    assert repr(res.termination_time) == f"{k * 0.005:.3f}".rstrip("0").rstrip(".")
    ds = res.to_xarray()
    assert ds.attrs["termination_step"] == k
    assert ds.attrs["termination_time"] == res.termination_time
    assert ds.attrs["tracked"] == "no" and ds.attrs["tracked_reason"] == "run did not complete"


def test_from_netcdf_returns_a_simulation_result(tmp_path: Path) -> None:
    res = simulate("paper-pitch-step", "nppc", duration=1.0)
    back = SimulationResult.from_netcdf(res.save(tmp_path / "r.nc"))
    assert type(back) is SimulationResult
    for name in ("t", "x", "cmd", "cmd_dot", "u", "flags", "mach", "qbar"):
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name), err_msg=name)
    np.testing.assert_array_equal(back.diag, res.diag)  # a PPC run stores every group
    assert back.termination == res.termination
    assert back.termination_time == res.termination_time
    assert back.termination_step == res.termination_step
    assert back.dt == res.dt and back.is_ppc == res.is_ppc
    assert back.attrs["controller"] == "nppc" and back.attrs["scenario"] == "paper-pitch-step"
    assert back.summary() == res.summary()


def test_help_of_ghvppc_simulate_is_the_function_doc() -> None:
    import inspect

    import ghvppc.simulate.engine  # noqa: F401  (binds ghvppc.simulate to the package)
    from ghvppc.simulate.api import simulate as fn

    text = pydoc.render_doc(ghvppc.simulate, renderer=pydoc.plaintext)
    first = inspect.cleandoc(fn.__doc__ or "").splitlines()[0]
    assert f"ghvppc.simulate - {first}" in text
    assert "overrides : mapping, optional" in text
    assert inspect.signature(ghvppc.simulate) == inspect.signature(fn)


def _air_data_reference(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mach and dynamic pressure from the recorded states, vectorised US76 (non-finite
    altitude read as 0 m): what ``result.mach``/``result.qbar`` held before the loop
    recorded them."""
    from ghvppc.atmosphere.us76 import atmosphere
    from ghvppc.vehicle.layout import S_H, S_V

    h = np.where(np.isfinite(x[:, S_H]), x[:, S_H], 0.0)
    atm = atmosphere(h)
    v = x[:, S_V]
    return v / atm.speed_of_sound, 0.5 * atm.density * v * v


def test_recorded_air_data_equals_the_vectorised_atmosphere() -> None:
    # the loop records Mach and qbar of every kept sample; bit for bit the values
    # of the vectorised atmosphere on the recorded states (one US76 implementation)
    for res in (
        simulate("paper-reentry", "nppc", duration=20.0),  # diverges
        simulate("faithful-pitch-step", "nppc", duration=2.0, output_decimation=7),
    ):
        mach, qbar = _air_data_reference(res.x)
        np.testing.assert_array_equal(res.mach, mach)
        np.testing.assert_array_equal(res.qbar, qbar)


def test_recorded_air_data_of_a_non_finite_altitude() -> None:
    from ghvppc.simulate.loop import recorded_air_data
    from ghvppc.vehicle.layout import N_STATE, S_H, S_V

    x = np.zeros((2, N_STATE))
    x[:, S_V] = 4590.0
    x[0, S_H] = np.nan
    x[1, S_H] = 0.0
    got = [recorded_air_data(row) for row in x]
    mach, qbar = _air_data_reference(x)
    assert got[0] == got[1] == (mach[0], qbar[0]) == (mach[1], qbar[1])


def _altitudes() -> np.ndarray:
    """Altitudes over every US76 layer: a grid, each layer base and its neighbouring
    floats, below sea level, above the top, and the non-finite ones."""
    from ghvppc.atmosphere.us76 import LAYER_BASE_GEOPOTENTIAL_M, geopotential_to_geometric

    bases = np.array([geopotential_to_geometric(hb) for hb in LAYER_BASE_GEOPOTENTIAL_M])
    near = np.concatenate([np.nextafter(bases, -np.inf), bases, np.nextafter(bases, np.inf)])
    grid = np.linspace(-2000.0, 120_000.0, 2001)
    return np.concatenate([grid, near, [np.nan, np.inf, -np.inf]])


def test_recorded_mach_is_the_mach_of_recorded_air_data() -> None:
    # the loop records Mach from the layer temperature alone (no pressure); it must be
    # the float recorded_air_data gives, at every altitude and for both speeds' signs
    from ghvppc.atmosphere.us76 import atmosphere_scalar, sound_speed_inline
    from ghvppc.simulate.loop import recorded_air_data, recorded_mach
    from ghvppc.vehicle.layout import N_STATE, S_H, S_V

    hs = _altitudes()
    x = np.zeros((hs.size, N_STATE))
    x[:, S_H] = hs
    x[:, S_V] = np.linspace(-100.0, 7000.0, hs.size)
    got = np.array([recorded_mach(row) for row in x])
    want = np.array([recorded_air_data(row)[0] for row in x])
    assert got.tobytes() == want.tobytes()
    finite = hs[np.isfinite(hs)]
    a_inline = np.array([sound_speed_inline(h) for h in finite])
    a_full = np.array([atmosphere_scalar(h)[3] for h in finite])
    assert a_inline.tobytes() == a_full.tobytes()


def test_qbar_is_evaluated_when_first_read() -> None:
    # the loop records no dynamic pressure: the result holds it deferred (also through
    # ScenarioResult.wrap) until the first read, which gives the recorded_air_data
    # values; a pickled result carries the array
    import pickle

    from ghvppc.results.result import Deferred
    from ghvppc.simulate.loop import recorded_air_data

    res = simulate("faithful-pitch-step", "nppc", duration=1.0)
    assert isinstance(res.stored("qbar"), Deferred)
    back = pickle.loads(pickle.dumps(res))
    assert isinstance(back.stored("qbar"), np.ndarray)
    want = np.array([recorded_air_data(row)[1] for row in res.x])
    first = res.qbar
    assert isinstance(res.stored("qbar"), np.ndarray) and res.qbar is first
    assert first.tobytes() == want.tobytes() == back.qbar.tobytes()
    assert res.series()["qbar"].values is first
