"""ghvppc reproduce on a reduced set: files, determinism, staging, claim rules."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from ghvppc.reproduce.claims import (
    FAILS,
    HOLDS,
    MISSING,
    READING_ANGLE,
    READING_ERROR,
    READINGS,
    SLOWER_FACTOR,
    evaluate_claims,
)
from ghvppc.reproduce.jobs import Outcome, open_dataset, plan
from ghvppc.reproduce.runner import reproduce, resolve_scenarios
from ghvppc.reproduce.staging import staged_output
from ghvppc.scenarios.loader import load_scenario


def _small() -> list:
    shock = load_scenario(
        "paper-pitch-shock", {"duration": 7.0, "shock.amplitudes": [5.0e6, 2.0e7]}
    )
    reentry = load_scenario("faithful-reentry", {"duration": 2.0, "controllers": ["nppc", "pid"]})
    step = load_scenario("paper-pitch-step", {"duration": 3.0})
    return [step, shock, reentry]


def test_reduced_reproduce_writes_expected_files(tmp_path: Path) -> None:
    out = tmp_path / "results"
    summary = reproduce(out, _small(), workers=2, figures=True)
    assert len(summary.outcomes) == 3 + 2 * 2 + 2 + 1
    for rel in (
        "paper-pitch-step/nppc", "paper-pitch-step/pid", "paper-pitch-step/dsmc",
        "paper-pitch-shock/ppc/shock_5MNm", "paper-pitch-shock/nppc/shock_20MNm",
        "faithful-reentry/nppc", "faithful-reentry/pid", "faithful-reentry/nppc/nominal",
    ):  # fmt: skip
        assert (out / rel / "timeseries.nc").is_file(), rel
        assert json.loads((out / rel / "metrics.json").read_text())["metrics"]
    with (out / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["scenario"] for r in rows} == {"paper-pitch-step", "paper-pitch-shock",
                                             "faithful-reentry"}  # fmt: skip
    assert {"alpha", "beta", "mu", "delta_e"} <= {r["channel"] for r in rows}
    report = (out / "report.md").read_text()
    assert "| Scenario | Claim | Reading | Figure | Measured | Rule | Verdict |" in report
    assert "Fig 6: alpha reading" in report and "Fig 7: error reading" in report  # both
    with (out / "claims.csv").open() as fh:
        claims = list(csv.DictReader(fh))
    both = {r["reading"] for r in claims if r["claim"] == "PID overshoots more than NPPC"}
    assert both == {"Fig 6: alpha", "Fig 7: error"}
    assert all(r["rule"] and r["verdict"] for r in claims)
    assert "NPPC does not overshoot" in report and "8 km" in report
    assert summary.figures and all((out / f).is_file() for f in summary.figures)
    assert {f.suffix for f in summary.figures} == {".png"}  # PDF and SVG only on request
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_results_do_not_depend_on_the_pool(tmp_path: Path) -> None:
    scs = _small()[:2]
    reproduce(tmp_path / "a", scs, workers=1, figures=False)
    reproduce(tmp_path / "b", scs, workers=2, figures=False)
    for job in plan(scs):
        da = open_dataset(tmp_path / "a" / job.reldir / "timeseries.nc")
        db = open_dataset(tmp_path / "b" / job.reldir / "timeseries.nc")
        for name in ("alpha", "delta_e", "e_alpha"):
            assert np.array_equal(da[name].values, db[name].values, equal_nan=True)


def test_staging_leaves_out_untouched_on_failure(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with pytest.raises(RuntimeError), staged_output(out) as stage:
        (stage / "half.txt").write_text("x")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    out.mkdir()
    (out / "old.txt").write_text("old")
    (out / "report.md").write_text("old report")
    with staged_output(out) as stage:
        (stage / "report.md").write_text("new report")
    assert (out / "report.md").read_text() == "new report"
    assert (out / "old.txt").read_text() == "old"


def test_resolve_scenarios_applies_overrides() -> None:
    scs = resolve_scenarios(["paper-pitch-step"], ["duration=4"])
    assert scs[0].duration == 4.0
    assert len(resolve_scenarios()) >= 7


def _outcome(ctrl: str, **metrics: object) -> Outcome:
    return Outcome(0, ctrl, "paper-pitch-step", ctrl, None, "", "completed", 15.0, 0.0,
                   dict(metrics))  # fmt: skip


def _verdicts(sc, outs) -> dict[tuple[str, str], str]:
    return {(c.claim, c.reading): c.verdict for c in evaluate_claims([sc], outs)}


def test_step_claim_rules_on_synthetic_metrics() -> None:
    sc = load_scenario("paper-pitch-step")
    A, E = READING_ANGLE, READING_ERROR
    outs = [
        _outcome("nppc", **{"alpha.overshoot_pct": 0.2, "alpha.settling_time": 1.0,
                            "alpha.err_overshoot_pct": 1.5, "alpha.err_settling_time": 0.4,
                            "alpha.rise_time": 0.5, "alpha.ss_error": 0.0}),
        _outcome("pid", **{"alpha.overshoot_pct": 5.0, "alpha.settling_time": 2.0,
                           "alpha.err_overshoot_pct": 1.8, "alpha.err_settling_time": 1.0,
                           "alpha.rise_time": 0.4, "alpha.ss_error": 0.0}),
        _outcome("dsmc", **{"alpha.overshoot_pct": 0.0, "alpha.settling_time": None,
                            "alpha.err_overshoot_pct": 0.0, "alpha.err_settling_time": 0.3,
                            "alpha.rise_time": 0.6, "alpha.ss_error": 0.0}),
    ]  # fmt: skip
    v = _verdicts(sc, outs)
    assert v[("NPPC does not overshoot", A)] == HOLDS
    assert v[("NPPC does not overshoot", E)] == FAILS  # 1.5 % past the prefiltered command
    assert v[("PID overshoots more than NPPC", A)] == HOLDS
    assert v[("PID overshoots more than NPPC", E)] == FAILS  # 1.8 vs 1.5: within 0.5 pp
    assert v[("DSMC converges more slowly than NPPC", A)] == HOLDS  # never settles
    assert v[("DSMC converges more slowly than NPPC", E)] == FAILS  # 0.3 s < 0.4 s
    assert v[("NPPC converges faster than PID and DSMC", A)] == HOLDS
    assert v[("NPPC converges faster than PID and DSMC", E)] == FAILS
    assert v[("NPPC's errors stay inside the performance bounds throughout", "")] == FAILS
    claims = evaluate_claims([sc], outs)
    for c in claims:  # each reading names its figure and the quantity it judges
        assert (c.figure, c.quantity) == READINGS[c.reading] if c.reading else not c.quantity
    # the two readings of a claim are adjacent
    idx = [i for i, c in enumerate(claims) if c.claim == "PID overshoots more than NPPC"]
    assert idx == [idx[0], idx[0] + 1]
    # "more slowly" needs a margin: within SLOWER_FACTOR (10 %) the two are not told apart
    near = dict(outs[2].metrics, **{"alpha.settling_time": 1.05})
    v = _verdicts(sc, [outs[0], outs[1], _outcome("dsmc", **near)])
    assert v[("DSMC converges more slowly than NPPC", A)] == FAILS  # 1.05 s vs 1.0 s
    assert v[("NPPC converges faster than PID and DSMC", A)] == FAILS
    near["alpha.settling_time"] = 1.0 * SLOWER_FACTOR * (1 + 1e-9)
    v = _verdicts(sc, [outs[0], outs[1], _outcome("dsmc", **near)])
    assert v[("DSMC converges more slowly than NPPC", A)] == HOLDS
    outs[0] = _outcome("nppc", **{"alpha.overshoot_pct": 3.0})
    v = _verdicts(sc, outs)
    assert v[("NPPC does not overshoot", A)] == FAILS
    assert v[("PID overshoots more than NPPC", A)] == HOLDS
    assert v[("NPPC does not overshoot", E)] == FAILS  # metric missing: NPPC not judged holds
    v = _verdicts(sc, outs[1:])
    assert v[("NPPC does not overshoot", A)] == MISSING
    assert v[("NPPC does not overshoot", E)] == MISSING


def test_concurrent_runs_must_fit_in_memory_together(monkeypatch, tmp_path) -> None:
    """Two runs that each fit but not together are refused with -j 2, accepted with -j 1."""
    import ghvppc.simulate.engine as engine
    from ghvppc.reproduce.runner import check_jobs_memory
    from ghvppc.scenarios.loader import load_scenario as load

    jobs = plan([load("paper-pitch-step")])[:2]
    need = [engine.run_memory(j.spec.n_steps, j.spec.decimation) for j in jobs]
    monkeypatch.setattr(engine, "available_memory", lambda: max(need) + min(need) // 2)
    check_jobs_memory(jobs, workers=1)
    with pytest.raises(engine.MemoryLimitError, match=r"2 concurrent runs .* would need about"):
        check_jobs_memory(jobs, workers=2)
    out = tmp_path / "out"
    with pytest.raises(engine.MemoryLimitError):
        reproduce(out, [load("paper-pitch-step")], workers=2, jobs=jobs)
    assert not out.exists()  # refused before any output
