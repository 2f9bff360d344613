"""The loop's summary record (what a campaign run records) holds the full record's values.

``record="summary"`` gives the loop no rows for ``cmd_dot``, ``u`` and ``diag`` and
rows for the :data:`~ghvppc.simulate.loop.SUMMARY_DIAG` columns instead
(``simulate.engine.LOOP_OUTPUTS``); everything a campaign reads from it must be the
full record's bytes, on completed, diverged (the failing-step record) and decimated
runs, in the compiled and the Python-controller loop.
"""

from __future__ import annotations

import numpy as np
import pytest

from ghvppc.campaign.cases import FixedGainCase, ScenarioCase
from ghvppc.campaign.dispersions import load_dispersions
from ghvppc.campaign.worker import SeriesSpec, _base_row, result_row, series_grid, simulate_view
from ghvppc.control.diagnostics import DIAGNOSTICS
from ghvppc.scenarios.loader import load_scenario
from ghvppc.simulate.engine import (
    LoopBuffers,
    RunSpec,
    result_from,
    run,
    run_into,
    samples_needed,
)
from ghvppc.simulate.loop import N_SUMMARY_DIAG, SUMMARY_DIAG, diag_offsets

DRAW = {"mass": 0.15, "Jx": -0.1, "Jy": 0.2, "Jz": -0.2}


def _summary(spec: RunSpec):  # type: ignore[no-untyped-def]
    buf = LoopBuffers.allocate(samples_needed(spec), record="summary")
    return result_from(spec, buf, *run_into(spec, buf), views=True)


def _assert_summary_of(summary, full) -> None:  # type: ignore[no-untyped-def]
    assert summary.termination == full.termination
    assert summary.termination_time == full.termination_time
    for name in ("t", "x", "cmd", "flags", "mach"):
        a, b = getattr(summary, name), getattr(full, name)
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), name
    assert summary.cmd_dot.shape == (0, 3) and summary.u.shape == (0, 3)
    assert summary.diag.shape == (full.t.size, N_SUMMARY_DIAG)
    for e in SUMMARY_DIAG.entries:  # the columns of the same names, bit for bit
        a = summary.diag[:, SUMMARY_DIAG.slice(e.name)]
        b = full.diag[:, DIAGNOSTICS.slice(e.name)]
        assert a.tobytes() == b.tobytes(), e.name


@pytest.mark.parametrize(
    ("scenario", "controller", "overrides"),
    [
        ("faithful-reentry", "nppc", {"duration": 3.0}),
        ("faithful-reentry", "pid", {"duration": 2.0, "output_decimation": 7}),
        # diverges at ~9 s: the failing step's record (NaN diagnostics) is the last row
        ("faithful-reentry", "nppc", {"duration": 20.0, "health.max_alpha_deg": 1.0}),
    ],
)
def test_summary_record_is_the_full_records_columns(scenario, controller, overrides):
    case = ScenarioCase(load_scenario(scenario, overrides), load_dispersions("paper-reentry"))
    spec = case.build(controller, DRAW, 0)
    full = run(spec)
    assert full.completed is ("health.max_alpha_deg" not in overrides)
    summary = _summary(spec)
    _assert_summary_of(summary, full)
    if not full.completed:
        assert np.all(np.isnan(summary.diag[-1]))
    # the campaign's row and series: the same with either record
    grid = series_grid(*case.timing(), 0.1)
    variables = ("e_alpha", "delta_e", "rho_lower_alpha", "rho_upper_mu", "h")
    sspec = SeriesSpec(every=0.1, variables=variables)
    base = _base_row(0, controller, DRAW)
    row_f, ser_f = result_row(case, base, spec, full, sspec, grid)
    row_s, ser_s = result_row(case, base, spec, simulate_view(spec, "summary"), sspec, grid)
    assert list(row_s) == list(row_f)
    assert all(row_s[k] == row_f[k] or (row_s[k] != row_s[k] and row_f[k] != row_f[k])
               for k in row_f)  # fmt: skip
    for v in variables:
        assert ser_s[v].tobytes() == ser_f[v].tobytes(), v


def test_summary_record_of_a_python_controller_loop():
    from dataclasses import replace

    from ghvppc.control.fixed import FIXED_PARAMS
    from ghvppc.control.protocol import FixedGainController

    case = FixedGainCase(dispersions=load_dispersions("paper-reentry"), duration=0.5)
    spec = case.build("fixed", {"mass": 0.1, "Jx": 0.0, "Jy": 0.0, "Jz": 0.0}, 0)
    values = FIXED_PARAMS.unpack(spec.controller_params)
    ctl = FixedGainController(np.asarray(values["u0"]), np.reshape(values["gains"], (3, -1)))
    py = replace(spec, python_controller=ctl)
    _assert_summary_of(_summary(py), run(py))


def test_summary_cases_and_buffers():
    assert ScenarioCase.record == "summary" and FixedGainCase.record == "summary"
    assert diag_offsets(N_SUMMARY_DIAG) == tuple(
        SUMMARY_DIAG.index(n) for n in ("rho_lower", "rho_upper", "pcr_reset", "outside")
    )
    assert diag_offsets(len(DIAGNOSTICS)) == tuple(
        DIAGNOSTICS.index(n) for n in ("rho_lower", "rho_upper", "pcr_reset", "outside")
    )
    with pytest.raises(ValueError, match="columns"):
        diag_offsets(5)
    case = FixedGainCase(duration=0.5)
    spec = case.build("fixed", {}, 0)
    short = LoopBuffers.allocate(samples_needed(spec), record="summary")
    short.summary_diag = short.summary_diag[:-1]  # a recorded group too short: refused
    with pytest.raises(ValueError, match="needs"):
        run_into(spec, short)
