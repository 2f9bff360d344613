"""CLI conventions (issue #12): --version, -h everywhere, comma lists, one -j, plain progress."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import typer

from ghvppc._clicompat import split_names
from ghvppc._progress import Reporter, plural
from ghvppc.cli.main import app, main

#: a plain (non-terminal) log line: "YYYY-MM-DD HH:MM:SS LEVEL message"
PLAIN_LINE = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d (DEBUG|INFO|WARNING|ERROR) \S")


def _commands() -> dict[str, object]:
    group = typer.main.get_command(app)
    return dict(group.commands)  # type: ignore[attr-defined]


def test_version_flag(capsys: pytest.CaptureFixture[str]) -> None:
    from ghvppc import __version__

    for flag in ("--version", "-V"):
        assert main([flag]) == 0
        assert capsys.readouterr().out.strip() == f"ghvppc {__version__}"


def test_short_help_on_the_root_and_every_subcommand(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["-h"]) == 0
    root = capsys.readouterr().out
    names = sorted(_commands())
    assert {"reproduce", "run", "campaign", "tolerance", "list", "show"} <= set(names)
    for name in names:
        assert name in root
        assert main([name, "-h"]) == 0, name
        out = capsys.readouterr().out
        assert out.startswith(f"Usage: ghvppc {name}"), (name, out[:80])
        assert "-h, --help" in out


def test_minus_j_has_one_meaning_in_every_command() -> None:
    """Wherever -j exists it is --jobs (worker processes), with --workers as the same option."""
    seen = []
    for name, cmd in _commands().items():
        for param in cmd.params:  # type: ignore[attr-defined]
            opts = set(getattr(param, "opts", [])) | set(getattr(param, "secondary_opts", []))
            if "-j" in opts or "--jobs" in opts or "--workers" in opts:
                assert {"-j", "--jobs", "--workers"} <= opts, (name, opts)
                seen.append(name)
    assert {"reproduce", "run", "campaign", "tolerance"} <= set(seen)


def test_controller_options_take_comma_lists_and_repeats() -> None:
    assert split_names(None) is None
    assert split_names(["nppc,pid", "dsmc"]) == ["nppc", "pid", "dsmc"]
    assert split_names(["nppc", "pid", "nppc"]) == ["nppc", "pid"]
    assert split_names("a, b,,") == ["a", "b"]
    assert split_names([" , "]) == []
    for name, cmd in _commands().items():
        for param in cmd.params:  # type: ignore[attr-defined]
            opts = getattr(param, "opts", [])
            if "-c" not in opts:
                continue
            if "--controllers" in opts:  # several: repeatable, each value may be a comma list
                assert param.multiple, name
            else:  # a command about one controller (e.g. tune) takes exactly one name
                assert opts == ["--controller", "-c"] or set(opts) == {"--controller", "-c"}, name
                assert not param.multiple, name


def test_run_with_a_comma_list(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    args = ["run", "paper-pitch-step", "-c", "pid,lqr", "--set", "duration=0.5",
            "--no-figures", "-j", "1", "--out", str(out)]  # fmt: skip
    assert main(args) == 0, capsys.readouterr().err
    assert sorted(p.name for p in (out / "paper-pitch-step").iterdir() if p.is_dir()) == [
        "lqr",
        "pid",
    ]
    capsys.readouterr()
    assert main(["run", "paper-pitch-step", "-c", ",", "--out", str(tmp_path / "x")]) == 2
    assert "at least one name" in capsys.readouterr().err


def test_plural() -> None:
    assert plural(1, "run") == "1 run"
    assert plural(0, "run") == "0 runs"
    assert plural(2000, "simulation") == "2,000 simulations"


def test_campaign_end_line_counts_simulations() -> None:
    from ghvppc.campaign.cli import _simulated_line

    assert _simulated_line(1000, 2, 1000) == "2,000 simulations (1,000 runs x 2 controllers)"
    assert _simulated_line(1, 1, 1) == "1 simulation (1 run x 1 controller)"
    assert _simulated_line(3, 2, 5) == (
        "6 simulations (3 runs x 2 controllers); 2 runs were stored already"
    )


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_plain_progress_lines_are_rate_limited(caplog: pytest.LogCaptureFixture) -> None:
    """100 steps over 50 s with one line per 5 s at most: <= 10 progress lines + start + end."""
    from rich.console import Console

    clock = _Clock()
    caplog.set_level("INFO", logger="ghvppc.progress")
    with Reporter(Console(file=open(os.devnull, "w")), every=5.0, clock=clock) as rep:
        assert not rep.interactive
        rep.stage("runs", 100, "run")
        for i in range(100):
            clock.t += 0.5
            rep.advance(detail=f"run-{i}")
        rep.end("all completed")
    msgs = [r.getMessage() for r in caplog.records if r.name == "ghvppc.progress"]
    assert msgs[0] == "runs: started (100 runs)"
    assert msgs[-1] == "runs: 100/100 runs done in 0:00:50; all completed"
    middle = msgs[1:-1]
    assert 1 <= len(middle) <= 50.0 / 5.0
    assert middle[0].startswith("runs: 10/100 runs (10 %), 0:00:05 elapsed, about 0:00:45 left")
    assert middle[0].endswith("last run-9")


LONG = "paper-pitch-step-with-a-name-long-enough-to-be-cut-by-an-eighty-column-table"


def test_piped_run_logs_plain_timestamped_lines_and_full_names(tmp_path: Path) -> None:
    """stdout and stderr are pipes: no live bar, every stage as a line, no truncated names."""
    from ghvppc.scenarios.registry import packaged_path

    text = packaged_path("paper-pitch-step").read_text(encoding="utf-8")
    cfg = tmp_path / "long.toml"
    cfg.write_text(re.sub(r'(?m)^name = ".*"$', f'name = "{LONG}"', text), encoding="utf-8")
    env = dict(os.environ, GHVPPC_PROGRESS_EVERY="0", COLUMNS="80")
    proc = subprocess.run(
        [sys.executable, "-c", "import sys; from ghvppc.cli.main import main; sys.exit(main())",
         "run", "--config", str(cfg), "-c", "pid", "--set", "duration=0.5", "-j", "1",
         "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert lines and all(PLAIN_LINE.match(ln) for ln in lines), proc.stderr
    joined = "\n".join(lines)
    for stage in ("runs: started (1 run)", "runs: 1/1 run done", "figures: started",
                  "figures: 1/1 scenario done", "claims and report: done"):  # fmt: skip
        assert stage in joined, joined
    assert "\x1b[" not in proc.stderr + proc.stdout  # no terminal control codes
    assert f"{LONG}/pid" in proc.stdout  # the table's run name in full
    assert "…" not in proc.stdout


def test_verbose_adds_detail(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["run", "paper-pitch-step", "-c", "pid", "--set", "duration=0.5", "--no-figures",
            "-j", "1", "--out", str(tmp_path / "o")]  # fmt: skip
    assert main(args) == 0
    quiet = capsys.readouterr().err
    assert main([*args, "-v"]) == 0
    loud = capsys.readouterr().err
    assert "run paper-pitch-step/pid: completed" not in quiet
    assert "run paper-pitch-step/pid: completed" in loud


def test_plain_progress_heartbeat_when_nothing_finishes(caplog: pytest.LogCaptureFixture) -> None:
    """A long first step (cold JIT) is not silent: a line after HEARTBEAT s without one."""
    from rich.console import Console

    from ghvppc._progress import HEARTBEAT

    clock = _Clock()
    caplog.set_level("INFO", logger="ghvppc.progress")
    rep = Reporter(Console(file=open(os.devnull, "w")), clock=clock, heartbeat=False)
    rep.stage("runs", 41, "run")
    clock.t = HEARTBEAT - 1.0
    assert not rep.beat()
    clock.t = HEARTBEAT + 1.0
    assert rep.beat()
    assert not rep.beat()  # not again before another HEARTBEAT s
    rep.end()
    clock.t = 10 * HEARTBEAT
    assert not rep.beat()  # between stages: nothing to report
    msgs = [r.getMessage() for r in caplog.records if "still running" in r.getMessage()]
    assert msgs == [
        "runs: still running, 0/41 runs (0 %), 0:00:31 elapsed"
        " (the first runs include compiling the numba kernels; cached after)"
    ]


def test_piped_campaign_logs_its_progress(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Not a terminal: the campaign's runs as plain timestamped lines, honest end counts."""
    out = tmp_path / "c"
    args = ["campaign", "paper-pitch-step", "--runs", "2", "-c", "lqr", "-c", "pid", "--set",
            "duration=0.5", "-j", "1", "--seed", "3", "--out", str(out), "--no-plots"]  # fmt: skip
    assert main(args) == 0
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    plain = [ln for ln in lines if PLAIN_LINE.match(ln)]
    assert any("runs: started (2 runs)" in ln for ln in plain), cap.err
    assert any("runs: 2/2 runs done in" in ln for ln in plain), cap.err
    assert "(1 worker)" in cap.err and "1 workers" not in cap.err
    assert "4 simulations (2 runs x 2 controllers) in" in cap.out


def test_terminal_logging_goes_through_the_bar_console() -> None:
    """On a terminal, records are printed by rich on the bar's console (above the bar)."""
    import io
    import logging

    from rich.console import Console
    from rich.logging import RichHandler

    from ghvppc._progress import configure_logging, reset_logging

    buf = io.StringIO()
    con = Console(file=buf, force_terminal=True, width=100)
    try:
        handler = configure_logging(con)
        assert isinstance(handler, RichHandler) and handler.console is con
        with Reporter(con) as rep:
            assert rep.interactive
            rep.stage("runs", 2, "run")
            logging.getLogger("ghvppc.simulate.api").warning("a run stopped early")
            rep.advance(detail="a")
        assert "a run stopped early" in buf.getvalue()
    finally:
        reset_logging()
    assert handler not in logging.getLogger().handlers
