"""ghvppc tune / benchmark / reproduce --tuned: determinism, resume, storage, files, bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ghvppc.cli.main import main
from ghvppc.control.registry import BUILTIN
from ghvppc.control.search import overrides_from
from ghvppc.scenarios.controllers import build_controller, search_space
from ghvppc.scenarios.loader import load_scenario
from ghvppc.scenarios.registry import scenario_names
from ghvppc.vehicle.params import PlantParams

optuna = pytest.importorskip("optuna")

CMD = ["tune", "faithful-pitch-step", "-c", "pid", "--seed", "0", "--workers", "1"]


def _trials(out: Path) -> list[tuple[int, dict[str, float], float]]:
    from ghvppc.tuning.study import STUDY_FILE

    names = optuna.study.get_all_study_names(storage=f"sqlite:///{out / STUDY_FILE}")
    assert len(names) == 1
    st = optuna.load_study(study_name=names[0], storage=f"sqlite:///{out / STUDY_FILE}")
    return [(t.number, t.params, t.value) for t in st.trials]


def test_same_seed_same_trials_and_resume(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    """The issue's exact command twice gives the same trials; --resume to 14 ends with 14.

    Resuming also gives the trials of an uninterrupted 14-trial study (the sampler seed
    depends only on the seed and the number of finished trials).
    """
    a, b, c = tmp_path / "A", tmp_path / "B", tmp_path / "C"
    assert main([*CMD, "--trials", "10", "--out", str(a)]) == 0
    assert main([*CMD, "--trials", "10", "--out", str(b)]) == 0
    ta, tb = _trials(a), _trials(b)
    assert len(ta) == 10
    assert ta == tb  # bit-identical parameters and objective values
    assert main([*CMD, "--trials", "14", "--out", str(a), "--resume"]) == 0
    ta14 = _trials(a)
    assert len(ta14) == 14
    assert ta14[:10] == ta  # nothing recomputed or changed
    assert main([*CMD, "--trials", "14", "--out", str(c)]) == 0
    assert _trials(c) == ta14
    for name in ("best.toml", "best.json", "trials.parquet", "history.png"):
        assert (a / name).is_file()
    import pandas as pd

    frame = pd.read_parquet(a / "trials.parquet")
    assert len(frame) == 14 and {"value", "param.kp_rate", "attr.err_overshoot_pct"} <= set(
        frame.columns
    )
    best = json.loads((a / "best.json").read_text())
    assert best["value"] == min(v for _, _, v in ta14)
    # the best-parameter file is a scenario that 'ghvppc run --config' accepts
    capsys.readouterr()
    run_out = tmp_path / "run"
    rc = main(["run", "--config", str(a / "best.toml"), "--out", str(run_out), "--no-figures"])
    assert rc == 0, capsys.readouterr().err
    sc = load_scenario(a / "best.toml")
    assert sc.controllers == ("pid",)
    want = overrides_from(search_space("pid"), best["params"])
    assert sc.controller_params["pid"]["kp_rate"] == want["kp_rate"]


def test_parallel_workers_reach_the_total(tmp_path: Path) -> None:
    """--workers 2: two processes on one SQLite file finish exactly --trials trials."""
    out = tmp_path / "P"
    args = [*CMD[:-2], "--workers", "2", "--trials", "4", "--set", "duration=3", "--out", str(out)]
    assert main(args) == 0
    tr = _trials(out)
    assert len(tr) == 4 and all(math.isfinite(v) for _, _, v in tr)


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--trials", "0"], "--trials must be"),
        (["-c", "pidd"], "did you mean 'pid'"),
        (["--objective", "fast"], "unknown 'fast'"),
        (["--workers", "0"], "--workers must be"),
        (["--resume"], "does not exist"),
        (["--set", "durration=3"], "did you mean 'duration'"),
        (["--storage", "notascheme://x"], "--storage"),
    ],
)
def test_bad_input_exits_2_one_line(
    extra: list[str], fragment: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "bad"
    args = [*CMD, "--trials", "2", "--out", str(out), *extra]
    if extra[:1] == ["-c"]:
        args = ["tune", "faithful-pitch-step", *extra, "--trials", "2", "--out", str(out)]
    code = main(args)
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert fragment in err and len(err.splitlines()) == 1, err
    assert not out.exists()


def test_existing_study_needs_resume_and_sweeps_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "S"
    assert main([*CMD, "--trials", "1", "--set", "duration=2", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main([*CMD, "--trials", "2", "--set", "duration=2", "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    # resuming with other inputs is refused (the study proves what it was made from)
    rc = main([*CMD, "--trials", "2", "--set", "duration=3", "--out", str(out), "--resume"])
    assert rc == 2 and "other inputs" in capsys.readouterr().err
    rc = main(["tune", "paper-pitch-shock", "-c", "nppc", "--out", str(tmp_path / "x")])
    assert rc == 2 and "shock sweep" in capsys.readouterr().err


@pytest.mark.parametrize("name", [*BUILTIN, "lqr"])
def test_search_space_points_are_valid_parameters(name: str) -> None:
    """Every declared dimension names a real field; the corners of the box validate."""
    space = search_space(name)
    assert space
    x0 = np.zeros(18)
    x0[0], x0[3] = 4590.0, 33000.0
    if name == "lqr":
        pytest.importorskip("scipy")
        from ghvppc.simulate.api import initial_state

        x0 = initial_state(load_scenario("paper-pitch-step"))
    for corner in ("low", "high"):
        values = {d.name: getattr(d, corner) for d in space}
        built = build_controller(name, PlantParams(), x0, overrides_from(space, values))
        assert np.all(np.isfinite(built.params))


def test_failed_run_scores_a_graded_penalty() -> None:
    """A run that stops early costs FAIL_BASE * (2 - t_stop / T), no exception."""
    import xarray as xr

    from ghvppc.tuning.objectives import FAIL_BASE, score_run

    t = np.linspace(0.0, 2.0, 401)
    e = np.where(t > 1.0, np.nan, 0.01 * t)
    ds = xr.Dataset(
        {"e_alpha": ("time", e), "delta_e": ("time", np.zeros_like(t))},
        coords={"time": t},
        attrs={"termination_reason": "nonfinite_state", "termination_time": 1.0},
    )
    info = {"duration": 4.0, "step_channel": "alpha", "step_time": 0.5, "step_size_deg": 2.0}
    s = score_run(ds, info)
    assert not s.completed
    assert s.value == pytest.approx(FAIL_BASE * (2.0 - 1.0 / 4.0))


def test_objective_terms_are_the_metrics_the_claims_judge() -> None:
    """The tuner's error overshoot / settling are the metrics module's numbers for the run."""
    import ghvppc
    from ghvppc.tuning.objectives import OBJECTIVES, W_ACT, W_OS, W_SAT, score_run

    res = ghvppc.simulate("paper-pitch-step", "pid", duration=4.0)
    terms = score_run(res.to_xarray(), res.info).terms
    m = res.metrics()
    assert terms["err_overshoot_pct"] == m["alpha.err_overshoot_pct"]
    assert terms["err_settling_time"] == m["alpha.err_settling_time"]
    ds = res.to_xarray()
    values = {name: score_run(ds, res.info, name).value for name in OBJECTIVES}
    assert all(math.isfinite(v) and 0.0 < v < 10.0 for v in values.values())
    # step-error = ITAE + the documented penalty terms (weights in docs/tuning.md)
    t = score_run(ds, res.info).terms
    want = t["itae"] + W_OS * t["err_overshoot_pct"] / 100 + W_SAT * t["sat_time_s"]
    assert values["step-error"] == pytest.approx(want + W_ACT * t["activity"], rel=1e-12)
    assert values["itae"] == t["itae"]


@pytest.mark.parametrize("name", scenario_names())
def test_scenario_toml_round_trip(name: str, tmp_path: Path) -> None:
    from ghvppc.tuning.overrides import scenario_toml

    sc = load_scenario(name)
    path = tmp_path / "s.toml"
    path.write_text(scenario_toml(sc, "header\nline two"), encoding="utf-8")
    assert load_scenario(path) == sc


def test_benchmark_and_reproduce_tuned(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A tiny benchmark writes its report, and reproduce --tuned reports both verdicts."""
    out = tmp_path / "bench"
    args = ["benchmark", "paper-pitch-step", "--controllers", "nppc,pid", "--trials", "2"]
    rc = main([*args, "--set", "duration=4", "--out", str(out), "--top", "2"])
    assert rc == 0, capsys.readouterr().err
    md = (out / "benchmark.md").read_text()
    assert "The paper's claims" in md and "| pid | tuned |" in md
    for f in ("benchmark.json", "pareto.png", "tuned.toml", "pid/study.db", "nppc/best.toml"):
        assert (out / f).is_file(), f
    doc = json.loads((out / "benchmark.json").read_text())
    assert set(doc["params"]) == {"nppc", "pid"}
    capsys.readouterr()
    rep = tmp_path / "rep"
    rc = main(
        ["reproduce", "--scenario", "paper-pitch-step", "--set", "duration=4", "--tuned",
         str(out), "--no-figures", "-j", "1", "--out", str(rep)]
    )  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    report = (rep / "report.md").read_text()
    assert "Claims with equally tuned baselines" in report
    assert (rep / "paper-pitch-step" / "pid" / "tuned" / "metrics.json").is_file()
    # a folder that is not a benchmark: exit 2, one line
    capsys.readouterr()
    rc = main(["reproduce", "--tuned", str(tmp_path), "--out", str(tmp_path / "r2")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "--tuned" in err and len(err.splitlines()) == 1
