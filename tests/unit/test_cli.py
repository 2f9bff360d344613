"""The ghvppc command line: exit codes, one-line errors, nothing written on failure."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ghvppc.cli.main import main


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["run", "paper-pitch-stp"], "did you mean 'paper-pitch-step'"),
        (["run", "paper-pitch-step", "-c", "nppcc"], "did you mean 'nppc'"),
        (["run", "paper-pitch-step", "--set", "durration=3"], "did you mean 'duration'"),
        (["run", "paper-pitch-step", "--set", "duration=abc"], "duration"),
        (["run", "paper-pitch-step", "--set", "dt=-0.005"], "dt: Input should be greater than 0"),
        (["run", "paper-pitch-step", "--set", "plant.actuators.limit_deg=500"], "limit_deg"),
        (["run", "paper-pitch-step", "--set", "noequals"], "key=value"),
        (["run", "paper-pitch-step", "--bogus"], "No such option"),
        (["run"], "missing SCENARIO"),
        (["reproduce", "--scenario", "faithful-reentri"], "did you mean 'faithful-reentry'"),
        (["reproduce", "--set", "plant.uncertainty.mass.constnt=1"], "did you mean 'constant'"),
        (["show", "nope-nope"], "unknown scenario"),
    ],
)
def test_bad_input_exits_2_with_one_line(
    args: list[str], fragment: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    extra = ["--out", str(out)] if args[0] in ("run", "reproduce") and "--bogus" not in args else []
    code, _stdout, err = _run(args + extra, capsys)
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ")
    assert fragment in lines[0]
    assert "Traceback" not in err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_config_file_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "my.toml"
    cfg.write_text(
        'name = "x"\ndescription = "d"\nduration = 5.0\ncontrollers = ["pid"]\ndt = -1\n'
    )
    code, _o, err = _run(["run", "--config", str(cfg), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "dt" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
    code, _o, err = _run(["run", "paper-pitch-step", "--config", str(cfg)], capsys)
    assert code == 2 and "not both" in err


def test_list_and_show(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _err = _run(["list"], capsys)
    assert code == 0
    for name in ("paper-pitch-step", "faithful-reentry", "nppc", "dsmc"):
        assert name in out
    code, out, _err = _run(["show", "paper-pitch-step"], capsys)
    assert code == 0 and 'name = "paper-pitch-step"' in out
    code, out, _err = _run(["show", "paper-pitch-step", "--set", "duration=3"], capsys)
    assert code == 0 and json.loads(out)["duration"] == 3.0


def test_run_writes_expected_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "res"
    (out / "keep").mkdir(parents=True)
    code, stdout, err = _run(
        ["run", "paper-pitch-step", "-c", "pid", "-c", "nppc", "--set", "duration=3",
         "--out", str(out), "--no-figures", "-j", "1"],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    base = out / "paper-pitch-step"
    for ctrl in ("pid", "nppc"):
        assert (base / ctrl / "timeseries.nc").is_file()
        doc = json.loads((base / ctrl / "metrics.json").read_text())
        assert doc["controller"] == ctrl and doc["metrics"]["termination"] == "completed"
    assert (base / "metrics.csv").is_file() and (base / "report.md").is_file()
    assert (out / "keep").is_dir()  # unrelated entries of --out are left alone
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_console_script_subprocess(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", "import sys; from ghvppc.cli.main import main; sys.exit(main())",
         "run", "paper-pitch-step", "--set", "dt=-1", "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "dt" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_console_script_entry_exits_with_complete_results(tmp_path: Path) -> None:
    """The installed ``ghvppc`` script is ``entry``: main's exit code, every file whole.

    ``entry`` freezes the heap before the interpreter's teardown (no collections at
    exit); the run's files must be complete anyway (they were closed and renamed into
    place before ``main`` returned): the metrics parse and the time series opens.
    In-process ``main`` leaves the collector as it found it.
    """
    import gc
    import tomllib

    import xarray as xr

    meta = tomllib.loads((Path(__file__).resolve().parents[2] / "pyproject.toml").read_text())
    assert meta["project"]["scripts"]["ghvppc"] == "ghvppc.cli.main:entry"
    out = tmp_path / "o"
    proc = subprocess.run(
        [sys.executable, "-m", "ghvppc.cli.main", "run", "paper-pitch-step", "-c", "pid",
         "--set", "duration=0.2", "--no-figures", "--out", str(out)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    base = out / "paper-pitch-step"
    doc = json.loads((base / "pid" / "metrics.json").read_text())
    assert doc["metrics"]["termination"] == "completed"
    with xr.open_dataset(base / "pid" / "timeseries.nc") as ds:
        assert float(ds["time"][-1]) == pytest.approx(0.2)  # the whole run, to t_f
    assert gc.isenabled()
    assert main(["run", "paper-pitch-step", "--set", "dt=-1", "--out", str(tmp_path / "x")]) == 2
    assert gc.isenabled() and not (tmp_path / "x").exists()
