"""The campaign's fast path gives exactly the numbers of the ordinary path.

* compiled metrics (:mod:`ghvppc.campaign.fastmetrics`) == ``compute_metrics`` on the
  result's xarray Dataset, value for value (``==`` and the same type, ``None`` where
  undefined), key order included, for every built-in controller, step and reentry
  scenarios, completed and failed runs;
* its summation == ``np.sum`` bit for bit on random vectors of many lengths;
* the compiled range check == the NumPy one on ``SimulationResult.mach``;
* a draw that only changes the true plant builds the same run as the full path;
* a run simulated into reused buffers (views) gives the row of a fresh ``engine.run``.

No tolerance anywhere: the claim is bit-identity.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ghvppc.campaign.cases import FixedGainCase, ScenarioCase
from ghvppc.campaign.dispersions import load_dispersions
from ghvppc.campaign.fastmetrics import in_database_range as compiled_range
from ghvppc.campaign.fastmetrics import np_sum
from ghvppc.campaign.fastmetrics import run_metrics as fast_metrics
from ghvppc.campaign.worker import (
    ALPHA_RANGE_TOLERANCE_DEG,
    SeriesSpec,
    _base_row,
    in_database_range,
    result_row,
    series_grid,
    simulate_view,
)
from ghvppc.metrics import compute_metrics
from ghvppc.scenarios.loader import load_scenario
from ghvppc.simulate.api import run_metrics as reference_metrics
from ghvppc.simulate.engine import compiled_kernels, run
from ghvppc.simulate.loop import H_ALPHA_POLY_HI, H_ALPHA_POLY_LO, H_MACH_HI, H_MACH_LO


def _same(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    diff = {k: (a[k], b[k]) for k in a if not (a[k] == b[k] and type(a[k]) is type(b[k]))}
    assert not diff


def test_summation_is_numpys():
    rng = np.random.default_rng(5)
    lengths = [*range(0, 300), *rng.integers(300, 50_000, 60).tolist()]
    for n in lengths:
        a = rng.standard_normal(n) * 10.0 ** rng.uniform(-6, 6)
        assert np_sum(a) == np.sum(a), n


CASES = [
    ("faithful-reentry", "nppc", {"duration": 12.0}),
    ("faithful-reentry", "pid", {"duration": 12.0}),
    ("faithful-reentry", "dsmc", {"duration": 6.0}),
    ("paper-pitch-step", "ppc", {"duration": 4.0}),
    ("faithful-pitch-step", "nppc", {"duration": 4.0}),
    # a health limit below the commanded alpha: the run diverges at ~9 s (truncated, failed)
    ("faithful-reentry", "nppc", {"duration": 20.0, "health.max_alpha_deg": 1.0}),
]


@pytest.mark.parametrize(("scenario", "controller", "overrides"), CASES)
def test_compiled_metrics_equal_compute_metrics(scenario, controller, overrides):
    case = ScenarioCase(load_scenario(scenario, overrides), load_dispersions("paper-reentry"))
    draw = {"mass": 0.15, "Jx": -0.1, "Jy": 0.2, "Jz": -0.2}
    spec = case.build(controller, draw, 0)
    result = run(spec)
    assert result.completed is ("health.max_alpha_deg" not in overrides)
    info = json.loads(spec.attrs["scenario_info"])
    ref = reference_metrics(result, info)  # through to_xarray, as ScenarioResult.metrics()
    _same(ref, case.metrics(result, spec))
    # the same through reused buffers (views, no Mach arrays), and from the summary record
    _same(ref, case.metrics(simulate_view(spec), spec))
    _same(ref, case.metrics(simulate_view(spec, "summary"), spec))


def test_compiled_metrics_of_failed_and_generic_runs():
    d = load_dispersions("paper-reentry")
    case = FixedGainCase(dispersions=d, duration=0.6, faults={1: "nan"})
    draw = {"mass": 0.1, "Jx": 0.0, "Jy": 0.0, "Jz": 0.0}
    for i in range(2):  # run 1 ends at once with a non-finite control
        result = run(case.build("fixed", draw, i))
        _same(dict(compute_metrics(result)), fast_metrics(result))
        _same(dict(compute_metrics(result, step=("alpha", 0.2, math.radians(1.0)))),
              fast_metrics(result, step=("alpha", 0.2, math.radians(1.0))))  # fmt: skip


def test_compiled_range_check_equals_numpy():
    case = ScenarioCase(load_scenario("faithful-reentry", {"duration": 3.0}),
                        load_dispersions("paper-reentry"))  # fmt: skip
    spec = case.build("nppc", {"mass": 0.0, "Jx": 0.0, "Jy": 0.0, "Jz": 0.0}, 0)
    r = run(spec)
    scale = float(spec.plant.alpha_factor)
    tol = scale * math.radians(ALPHA_RANGE_TOLERANCE_DEG)
    for lo_shift in (0.0, 0.02, 0.05, 0.3):  # limits that cut through the recorded alpha
        H = spec.health.copy()
        H[H_ALPHA_POLY_LO] = float(np.min(r.x[:, 6]) * scale) + lo_shift
        for m_hi in (24.0, float(np.max(r.mach)), float(np.max(r.mach)) - 1e-9):
            H[H_MACH_HI] = m_hi
            ap = r.x[:, 6] * scale
            want = bool(np.all((r.mach >= H[H_MACH_LO]) & (r.mach <= H[H_MACH_HI])
                               & (ap >= H[H_ALPHA_POLY_LO] - tol)
                               & (ap <= H[H_ALPHA_POLY_HI] + tol)))  # fmt: skip
            from dataclasses import replace

            assert in_database_range(r, replace(spec, health=H)) is want
            # the recorded Mach numbers and Mach computed from the states: the same answer
            assert compiled_range(r.x, H, scale, tol, r.mach) is want
            assert compiled_range(r.x, H, scale, tol) is want


def test_true_plant_draw_builds_the_full_path_spec_and_row():
    d = load_dispersions("paper-reentry")
    case = ScenarioCase(load_scenario("faithful-reentry", {"duration": 2.0}), d)
    grid = series_grid(*case.timing(), 0.1)
    sspec = SeriesSpec(every=0.1)
    for i, draw in enumerate(({"mass": 0.2, "Jx": -0.2, "Jy": 0.1, "Jz": 0.0},
                              {"mass": -0.5, "Jx": 0.3, "Jy": -0.8, "Jz": 0.05})):  # fmt: skip
        for ctrl in ("nppc", "pid"):
            fast = case.build(ctrl, draw, i)
            sc, sweep = case.scenario_for(draw)
            from ghvppc.simulate.api import build_run_spec

            full = build_run_spec(sc, ctrl, sweep)
            assert fast.plant == full.plant and fast.model_plant == full.model_plant
            for f in ("x0", "cmd_times", "cmd_values", "controller_params", "health"):
                np.testing.assert_array_equal(getattr(fast, f), getattr(full, f))
            for f in ("controller_state_size", "dt", "t_final", "integrator", "tau_prefilter",
                      "decimation", "is_ppc"):  # fmt: skip
                assert getattr(fast, f) == getattr(full, f)
            kf, kr = compiled_kernels(fast.controller), compiled_kernels(full.controller)
            assert (kf.reset, kf.step) == (kr.reset, kr.step)
            assert repr(fast.controller) == repr(full.controller)
            assert fast.attrs["scenario_info"] == full.attrs["scenario_info"]
            base = _base_row(i, ctrl, draw)
            row_f, ser_f = result_row(case, base, fast, simulate_view(fast), sspec, grid)
            row_r, ser_r = result_row(case, base, full, run(full), sspec, grid)
            row_s, ser_s = result_row(case, base, fast, simulate_view(fast, "summary"), sspec,
                                      grid)  # fmt: skip
            _same(row_r, row_f)
            _same(row_r, row_s)
            for v in ser_r:
                np.testing.assert_array_equal(ser_r[v], ser_f[v])
                np.testing.assert_array_equal(ser_r[v], ser_s[v])


def test_rejected_true_plant_draw_keeps_the_scenarios_message():
    d = load_dispersions("paper-reentry")
    case = ScenarioCase(load_scenario("faithful-reentry", {"duration": 1.0}), d)
    with pytest.raises(Exception, match="invalid scenario") as fast:
        case.build("nppc", {"mass": -2.0, "Jx": 0.0, "Jy": 0.0, "Jz": 0.0}, 0)
    sc_err = None
    try:
        case.scenario_for({"mass": -2.0, "Jx": 0.0, "Jy": 0.0, "Jz": 0.0})
    except Exception as exc:
        sc_err = str(exc)
    assert str(fast.value) == sc_err


def test_compiled_bound_check_equals_numpy():
    from ghvppc.campaign.fastmetrics import ever_outside
    from ghvppc.control.diagnostics import G_OUTSIDE, N_DIAG

    rng = np.random.default_rng(0)
    values = [np.nan, np.inf, -np.inf, 0.5, np.nextafter(0.5, 1.0), 1.0, 0.3]
    for _ in range(300):
        d = np.zeros((int(rng.integers(0, 40)), N_DIAG))
        if d.shape[0]:
            d[:, int(rng.integers(0, N_DIAG))] = 1.0  # other columns must not matter
            for _ in range(int(rng.integers(0, 3))):
                i, k = int(rng.integers(0, d.shape[0])), int(rng.integers(0, 3))
                d[i, G_OUTSIDE + k] = values[int(rng.integers(0, len(values)))]
        want = bool(np.any(np.nan_to_num(d[:, G_OUTSIDE : G_OUTSIDE + 3], nan=0.0) > 0.5))
        assert ever_outside(d) is want


def test_fused_pass_equals_the_general_blocks():
    """``_all``'s fused passes (all samples finite) == its general blocks, on random runs.

    Random errors, deflections, bounds that the error crosses now and then, reset
    values, aero flags, uniform and non-uniform times, PPC or not: every sum, duration
    and count (out-of-bounds intervals included) must be the same number.
    """
    from ghvppc.campaign import fastmetrics as fm
    from ghvppc.control.diagnostics import G_RESET, G_RHO_L, G_RHO_U
    from ghvppc.vehicle.layout import S_ALPHA

    rng = np.random.default_rng(11)
    for trial in range(120):
        n = int(rng.integers(2, 2500)) if trial % 7 else int(rng.integers(2, 140))
        t = np.cumsum(rng.uniform(1e-3, 1e-2, n)) if trial % 3 else 0.005 * np.arange(n)
        x = rng.standard_normal((n, 18)) * 0.01
        cmd = rng.standard_normal((n, 3)) * 0.01
        diag = rng.standard_normal((n, 36)) * 0.01
        e = x[:, S_ALPHA : S_ALPHA + 3] - cmd
        diag[:, G_RHO_L : G_RHO_L + 3] = e - rng.uniform(-0.002, 0.02, (n, 3))
        diag[:, G_RHO_U : G_RHO_U + 3] = e + rng.uniform(-0.002, 0.02, (n, 3))
        diag[:, G_RESET : G_RESET + 3] = rng.uniform(0.0, 1.0, (n, 3))
        flags = rng.integers(0, 4, n) * (rng.uniform(size=n) < 0.3)
        F, B = fm._scratch(n)
        t_ref = float(t[n // 2] * (trial % 4 > 1))
        band = 0.005 + 0.015 * (trial % 5 == 0)
        args = (t, x, cmd, diag, fm._diag_columns(diag), flags, bool(trial % 2), t_ref, band,
                fm.SS_FRACTION, 0.01, rng.uniform(0.1, 5.0))  # fmt: skip
        general = fm._all(*args, F, B, 0)
        for mode in (1, 2):  # the fused rows, the single pass
            fused = fm._all(*args, F, B, mode)
            assert np.array_equal(fused, general, equal_nan=True), (trial, mode)


def test_shared_overrides_equal_the_deep_copy_and_leave_the_base_alone():
    import copy

    from ghvppc.scenarios.loader import apply_overrides

    base = load_scenario("faithful-reentry").model_dump(mode="json")
    base["plant"]["disturbances"] = [{"amplitude": 1.0, "times": [1.0, 2.0]}]  # a list path
    keep = copy.deepcopy(base)
    ov = {"plant.uncertainty.mass.constant": 0.1, "plant.uncertainty.Jy.constant": -0.2,
          "plant.disturbances.0.amplitude": 0.5, "plant.new_table.x": "2.5"}  # fmt: skip
    shared = apply_overrides({"plant": base["plant"]}, ov, share=True)
    assert shared == apply_overrides({"plant": base["plant"]}, ov)
    assert shared["plant"]["new_table"]["x"] == 2.5
    assert base == keep  # nothing of the base was modified
    assert shared["plant"]["uncertainty"]["CD"] is base["plant"]["uncertainty"]["CD"]  # shared
    assert shared["plant"]["disturbances"][0]["times"] is base["plant"]["disturbances"][0]["times"]


def test_with_plant_is_replace_without_revalidation_and_copies_the_run_arrays():
    import dataclasses

    from ghvppc.simulate.api import build_run_spec

    sc = load_scenario("faithful-reentry", {"duration": 1.0})
    base = build_run_spec(sc, "nppc", None)
    plant = base.plant.model_copy(update={"alpha_factor": 1.25})
    new = base.with_plant(plant)
    ref = dataclasses.replace(base, plant=plant)  # the constructor's checks, run again
    for f in dataclasses.fields(base):
        a, b = getattr(new, f.name), getattr(ref, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        else:
            assert a is b or a == b, f.name
    assert new.plant is plant and base.plant is not plant
    for f in ("x0", "controller_params"):  # a run may write them: never the base's arrays
        assert not np.shares_memory(getattr(new, f), getattr(base, f))
    with pytest.raises(TypeError, match="PlantParams"):
        base.with_plant({"mass": 1.0})  # type: ignore[arg-type]


def _series_reference(result, spec, variables, t_grid):
    """The series extraction before Session 8: every recorded time searched."""
    from ghvppc.campaign.worker import _STATE_INDEX
    from ghvppc.simulate.loop import diag_offsets
    from ghvppc.vehicle.layout import S_ALPHA

    n = t_grid.size
    t = np.asarray(result.t, dtype=np.float64)
    step_idx = np.rint((t - spec.t0) / spec.dt).astype(np.int64)
    want = np.rint((t_grid - spec.t0) / spec.dt).astype(np.int64)
    if step_idx.size:
        pos = np.minimum(np.searchsorted(step_idx, want), step_idx.size - 1)
        ok = step_idx[pos] == want
    else:
        pos = np.zeros(n, dtype=np.int64)
        ok = np.zeros(n, dtype=bool)
    out = {}
    rows = pos[ok]
    for name in variables:
        v = np.full(n, np.nan, dtype=np.float32)
        if step_idx.size:
            if name.startswith("e_"):
                ch = ("alpha", "beta", "mu").index(name[2:])
                col = result.x[rows, S_ALPHA + ch] - result.cmd[rows, ch]
            elif name.startswith("rho_"):
                if not spec.is_ppc:
                    out[name] = v
                    continue
                ch = ("alpha", "beta", "mu").index(name.rsplit("_", 1)[1])
                rho_l, rho_u, _, _ = diag_offsets(result.diag.shape[1])
                off = rho_l if name.startswith("rho_lower") else rho_u
                col = result.diag[rows, off + ch]
            else:
                col = result.x[rows, _STATE_INDEX[name]]
            v[ok] = col.astype(np.float32)
        out[name] = v
    return out


def test_series_rows_guessed_equal_the_searched_rows():
    """The series read at guessed, verified rows == every recorded time searched.

    Completed and diverged (truncated) runs, PPC and not, the full and the summary
    record, output decimation 1 and 3, grids that skip samples, and results whose times
    the guess does not fit (shifted, a sample missing, a repeated final sample, empty):
    the same arrays, NaN where NaN.
    """
    from dataclasses import replace

    from ghvppc.campaign.worker import SERIES_VARIABLES, _series_of

    names = tuple(SERIES_VARIABLES)
    d = load_dispersions("paper-reentry")
    draw = {"mass": 0.1, "Jx": 0.0, "Jy": 0.0, "Jz": 0.0}
    checked = 0
    for scenario, ctrl, ov, record in [
        ("faithful-reentry", "nppc", {"duration": 3.0}, "full"),
        ("faithful-reentry", "nppc", {"duration": 3.0}, "summary"),
        ("faithful-reentry", "pid", {"duration": 3.0, "output_decimation": 3}, "full"),
        ("faithful-reentry", "nppc", {"duration": 20.0, "health.max_alpha_deg": 1.0}, "full"),
    ]:  # fmt: skip
        spec = ScenarioCase(load_scenario(scenario, ov), d).build(ctrl, draw, 0)
        r = run(spec) if record == "full" else simulate_view(spec, record)  # used at once
        assert r.completed is ("health.max_alpha_deg" not in ov)
        for every in (spec.dt * spec.decimation, 0.1, 0.35):
            grid = series_grid(spec.t0, spec.dt, spec.n_steps, spec.decimation, every)
            variants = [r, replace(r, t=r.t + 0.4 * spec.dt), replace(r, t=r.t[:0]),
                        replace(r, t=np.delete(r.t, 7)),
                        replace(r, t=np.append(r.t[:-1], r.t[-1] + spec.dt))]  # fmt: skip
            for v in variants:
                m = v.t.size
                v = replace(v, x=r.x[:m], cmd=r.cmd[:m], diag=r.diag[:m])
                got = _series_of(v, spec, names, grid)
                ref = _series_reference(v, spec, names, grid)
                assert list(got) == list(ref)
                for k in ref:
                    assert got[k].dtype == np.float32
                    np.testing.assert_array_equal(got[k], ref[k])
                checked += 1
    assert checked == 60
