"""``ghvppc modes`` (and the other linear-analysis commands): output and bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ghvppc.cli.main import main


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_modes_json_is_the_linear_model(capsys):
    from ghvppc.vehicle.linearize import linearize

    code, out, _err = _run(["modes", "--alpha-deg", "1", "--json"], capsys)
    assert code == 0
    doc = json.loads(out)
    lam = [complex(m["real"], m["imag"]) for m in doc["modes"]]
    ev = np.linalg.eigvals(linearize(4590.0, 33000.0, math.radians(1.0)).A)
    # every listed mode is an eigenvalue; pairs once: 9 roots = 8 modes + 1 conjugate
    assert len(doc["modes"]) == 8
    for z in lam:
        assert np.min(np.abs(ev - z)) <= 1e-12 * max(abs(z), 1.0)
    names = {m["name"] for m in doc["modes"]}
    assert names == {"short period", "directional", "spiral", "speed", "phugoid/height", "roll"}
    sp = [m for m in doc["modes"] if m["name"] == "short period"]
    unstable = max(sp, key=lambda m: m["real"])
    assert unstable["time_to_double"] == pytest.approx(math.log(2) / unstable["real"], rel=1e-15)
    assert doc["trim"]["alpha"] == pytest.approx(math.radians(1.0), rel=1e-15)


def test_modes_table(capsys):
    code, out, _ = _run(["modes", "--aero-variant", "paper"], capsys)
    assert code == 0
    assert "short period" in out and "directional" in out


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["modes", "--velocity", "-3"], "--velocity must be in"),
        (["modes", "--altitude", "nan"], "--altitude must be in"),
        (["modes", "--aero-variant", "papr"], "did you mean 'paper'"),
        (["modes", "--states", "alpha,qq"], "did you mean 'q'"),
        (["modes", "--alpha-deg", "40"], "no moment trim"),
        (["feasibility", "-c", "nppc,pdi"], "did you mean 'pid'"),
        (["feasibility", "--limits-deg", "1,2"], "every limit must be in [5, 60] deg"),
        (["feasibility", "--limits-deg", "a:b"], "--limits-deg must be"),
        (["feasibility", "--tol-percent", "90"], "--tol-percent must be in"),
        (["feasibility", "--scenario", "paper-rentry"], "unknown scenario"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, fragment, capsys, tmp_path):
    out = tmp_path / "out"
    extra = ["--out", str(out)] if args[0] == "feasibility" else []
    code, _out, err = _run(args + extra, capsys)
    assert not out.exists()
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert fragment in lines[0]
