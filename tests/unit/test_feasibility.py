"""Feasibility map: the bracketing/bisection per row, the outputs, one real row."""

from __future__ import annotations

import csv
import json
import math

import pytest

from ghvppc.campaign import feasibility as F
from ghvppc.campaign.tolerance import Evaluation


class _Threshold:
    """A fake case: feasible below ``b(limit)``, completes below ``c(limit)``."""

    calls = 0

    def __init__(self, scenario: str, limit_deg: float) -> None:
        self.limit_deg = float(limit_deg)

    def evaluate(self, controller: str, scale: float) -> Evaluation:
        type(self).calls += 1
        b = 0.5 + 0.05 * (self.limit_deg - 20.0)
        c = b + 0.1
        return Evaluation(scale, scale <= b, "completed" if scale <= c else "diverged", 0.0,
                          {"completes": scale <= c})  # fmt: skip


def test_search_brackets_and_bisects_to_the_tolerance(monkeypatch):
    monkeypatch.setattr(F, "_Case", _Threshold)
    tol = 0.01
    row = F._search(_Threshold("x", 22.0), "pid", tol)
    b, c = 0.6, 0.7
    assert row.status == "converged" and row.completes_status == "converged"
    assert row.boundary <= b < row.hi and row.hi - row.boundary <= tol * row.hi
    assert row.completes <= c < row.completes_hi
    # shared evaluations: the second search reuses the first one's points
    assert len(row.evaluations) == len({e.amplitude for e in row.evaluations})
    row = F._search(_Threshold("x", 35.0), "pid", tol)
    assert row.status == "survives_all" and len(row.evaluations) == 1


def test_full_amplitude_limit_bisects_between_rows(monkeypatch):
    monkeypatch.setattr(F, "_Case", _Threshold)
    rows = [F._search(_Threshold("x", lim), "pid", 0.01) for lim in (20.0, 25.0, 30.0, 35.0)]
    lo, hi = F._full_amplitude_limit("x", "pid", rows, "bounds", 0.05)
    assert lo < 30.0 <= hi and hi - lo <= 0.05  # b(limit) = 1 at exactly 30 deg
    lo, hi = F._full_amplitude_limit("x", "pid", rows, "completes", 0.05)
    assert lo < 28.0 <= hi and hi - lo <= 0.05


def test_static_boundary_interpolates():
    assert F.static_boundary([0, 0.5, 1.0], [10.0, 20.0, 30.0], 25.0) == pytest.approx(0.75)
    assert F.static_boundary([0, 1.0], [10.0, 20.0], 30.0) == 1.0
    assert math.isnan(F.static_boundary([0, 1.0], [10.0, 20.0], 5.0))


def test_bad_requests():
    with pytest.raises(F.FeasibilityError, match="did you mean 'pid'"):
        F.validate_request(["pdi"], [20.0], 0.01, "paper-reentry")
    with pytest.raises(F.FeasibilityError, match="limits"):
        F.validate_request(["pid"], [100.0], 0.01, "paper-reentry")
    with pytest.raises(F.FeasibilityError, match="unknown scenario"):
        F.validate_request(["pid"], [20.0], 0.01, "paper-rentry")


def test_one_real_row_and_the_written_files(tmp_path):
    """paper-reentry with PID: infeasible at the paper's point, feasible at 30 deg."""
    fmap = F.feasibility_map(["pid"], [20.0, 30.0], tol=0.1, static_points=2, limit_tol_deg=6.0)
    low, high = fmap.row("pid", 20.0), fmap.row("pid", 30.0)
    assert high.status == "survives_all"
    assert 0.0 < low.boundary < 1.0 and low.status == "converged"
    ev = {e.amplitude: e for e in low.evaluations}
    assert ev[low.boundary].survived and not ev[min(low.hi, 1.0)].survived
    assert not ev[1.0].survived  # the paper's point, as the issue reports
    paths = F.write_map(fmap, tmp_path)
    assert sorted(p.name for p in paths) == sorted(
        ["feasibility.json", "feasibility.csv", "feasibility.md", "feasibility.png"]
    )
    doc = json.loads((tmp_path / "feasibility.json").read_text())
    assert doc["rows"][0]["controller"] == "pid"
    with (tmp_path / "feasibility.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == sum(len(r.evaluations) for r in fmap.rows)
    assert "| 20 |" in (tmp_path / "feasibility.md").read_text()


def test_report_section_from_the_written_map(tmp_path, monkeypatch):
    """reproduce's report includes a map found in OUT/feasibility (copied, figure linked)."""
    from ghvppc.reproduce.report import feasibility_section
    from ghvppc.reproduce.runner import _feasibility
    from ghvppc.scenarios.loader import load_scenario

    monkeypatch.setattr(F, "_Case", _Threshold)
    monkeypatch.setattr(F, "validate_request", lambda *a: None)
    fmap = F.feasibility_map(["pid", "nppc"], [20.0, 30.0], tol=0.05, static_points=2,
                             limit_tol_deg=1.0)  # fmt: skip
    out = tmp_path / "out"
    F.write_map(fmap, out / "feasibility")
    stage = tmp_path / "stage"
    got = _feasibility(out, stage, [load_scenario("paper-reentry")])
    assert got is not None
    doc, fig = got
    assert fig == "feasibility/feasibility.png"
    assert sorted(p.name for p in (stage / "feasibility").iterdir()) == sorted(
        ["feasibility.json", "feasibility.csv", "feasibility.md", "feasibility.png"]
    )
    text = "\n".join(feasibility_section(doc, fig))
    r = fmap.row("pid", 20.0)
    assert f"| 20 | {100 * r.boundary:.1f} / {100 * r.completes:.1f} |" in text
    assert "![feasible region per controller](feasibility/feasibility.png)" in text
    # a run without the map's scenario gets no section
    assert _feasibility(out, stage, [load_scenario("paper-pitch-step")]) is None


def test_committed_map_is_current():
    """docs/feasibility/ matches the code: at the paper's 20 deg row, every controller's
    recorded boundary is feasible and the recorded first infeasible amplitude is not.

    If this fails, controller defaults or the plant changed: regenerate with
    ``ghvppc feasibility --out docs/feasibility`` and update the numbers quoted in
    README.md and docs/linear.md.
    """
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "docs" / "feasibility" / "feasibility.json"
    doc = json.loads(path.read_text())
    case = F._Case(doc["scenario"], 20.0)
    for r in doc["rows"]:
        if r["limit_deg"] != 20.0:
            continue
        stale = "docs/feasibility is stale: run `ghvppc feasibility --out docs/feasibility`"
        assert case.evaluate(r["controller"], r["boundary"]).survived, stale
        assert not case.evaluate(r["controller"], r["hi"]).survived, stale
