"""Hostile input, every command: exit code, exactly one stderr line, no traceback, nothing
left in or beside ``--out``.

Every case runs the real command line in-process (``ghvppc.cli.main.main``); the
work folder (``tmp_path``, the current directory) is listed before and after and
must be unchanged (the hostile folders a case prepares are made before the first
listing).  Campaign folder damage is covered by ``test_campaign_integrity.py``
(final table equal to the clean one or the folder refused); here a damaged
folder given to the CLI must be refused with one line and left as it was.
"""

from __future__ import annotations

import errno
import os
import stat
import subprocess
from pathlib import Path

import pytest

from ghvppc.cli.main import main

STEP = "paper-pitch-step"
SHOCK = "paper-pitch-shock"
TINY = ["--set", "duration=1"]


def _listing(root: Path) -> list[tuple[str, int]]:
    out = []
    for dirpath, dirs, files in os.walk(root):
        for name in dirs + files:
            p = Path(dirpath) / name
            st = p.lstat()
            out.append((str(p.relative_to(root)), stat.S_IFMT(st.st_mode)))
    return sorted(out)


def _dev_leftovers() -> list[str]:
    return sorted(n for n in os.listdir("/dev") if n.startswith(".null.") or "ghvppc" in n)


def _check(argv: list[str], root: Path, capsys: pytest.CaptureFixture[str], code: int = 2,
           fragment: str | None = None) -> str:  # fmt: skip
    before = _listing(root)
    dev_before = _dev_leftovers()
    rc = main(argv)
    cap = capsys.readouterr()
    err_lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert "Traceback" not in cap.err + cap.out
    assert rc == code, cap.err
    assert len(err_lines) == 1, cap.err
    assert err_lines[0].startswith("error: "), err_lines[0]
    if fragment is not None:
        assert fragment in err_lines[0], err_lines[0]
    assert _listing(root) == before  # nothing left in or beside --out
    assert _dev_leftovers() == dev_before
    return err_lines[0]


@pytest.fixture
def work(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    return tmp_path


# ----------------------------------------------------------------------------- --set values
BAD_VALUES = ["nan", "inf", "-inf", "true", "'abc'", "'10'", "[1, 2]", "{a = 1}"]
NUMERIC_KEYS = [
    "plant.vehicle.mass", "plant.vehicle.Jy", "plant.actuators.limit_deg",
    "plant.actuators.rate_limit", "plant.uncertainty.mass.constant",
    "plant.uncertainty.Cm.amplitude", "duration", "dt", "seed", "initial.alpha_deg",
    "prefilter_tau", "output_decimation",
]  # fmt: skip


@pytest.mark.parametrize("value", BAD_VALUES)
@pytest.mark.parametrize("key", NUMERIC_KEYS)
def test_run_rejects_a_bad_numeric_value(work, capsys, key, value):
    line = _check(["run", STEP, "--set", f"{key}={value}", "--out", "o"], work, capsys)
    assert key.rsplit(".", 1)[-1] in line


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ('plant.disturbances=[{channel = "M_y", kind = "step", amplitude = nan}]', "amplitude"),
        ('plant.disturbances=[{channel = "M_y", kind = "step", amplitude = true}]', "boolean"),
        ("controller_params.lqr.q_angle=nan", "q_angle"),
        ("controller_params.lqr.r_input=-1", "r_input"),
        ("controller_params.lqr.q_rate=true", "q_rate"),
        ("commands.alpha_deg=[[0.0, nan]]", "alpha"),
        ("commands.alpha_deg=[[0.0, true]]", "boolean"),
        ("shock.amplitudes=[1e300]", "amplitude"),
        ("name='a\\nb'", "name"),
        ("name='paper-pitch-step\\n'", "name"),
        ("name='../../etc'", "name"),
        ("dt=1e-12", "memory"),
        ("plant.vehicle=" + "[" * 3000 + "]" * 3000, "nests"),
        ("duration=" + "[" * 40 + "1" + "]" * 40, "nests"),
    ],
)
def test_run_rejects_hostile_overrides(work, capsys, override, fragment):
    argv = ["run", STEP, "-c", "lqr", "--set", override, "--out", "o"]
    if override.startswith("shock"):
        argv = ["run", SHOCK, "--set", override, "--out", "o"]
    _check(argv, work, capsys, fragment=fragment)


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("seed=1e3", "must be an integer"),
        ("seed=3.0", "must be an integer"),
        ("output_decimation=2.0", "must be an integer"),
        ("plant.actuators.order=1.0", "must be an integer"),
        ("plant.actuators.order='1'", "not a number"),
        ("commands.alpha_deg=[[0.0, '5']]", "not a number"),
        ("controller_params.lqr.q_angle='1'", "q_angle"),
        ("controller_params.pid.kp_angle=['1', 1, 1]", "kp_angle"),
    ],
)
def test_run_rejects_text_and_floats_where_integers_go(work, capsys, override, fragment):
    # lax validation took "10" for 10 and 3.0 for the integer 3 (1e20 for a seed)
    controller = "lqr" if ".lqr." in override else "pid"
    argv = ["run", STEP, "-c", controller, "--set", override, *TINY, "--out", "o"]
    _check(argv, work, capsys, fragment=fragment)


def test_memory_is_estimated_before_allocating(work, capsys, monkeypatch):
    # about 100 GiB asked for: refused on this machine only if it has less available, so
    # the available memory is pinned (16 GiB) and the test means the same everywhere
    import ghvppc.simulate.engine as engine

    monkeypatch.setattr(engine, "available_memory", lambda: 16 * 2**30)
    line = _check(["run", STEP, "--set", "duration=100", "--set", "dt=1e-6", "--out", "o"],
                  work, capsys, fragment="would need about")  # fmt: skip
    assert "GiB" in line and "16 GiB is available" in line


# ----------------------------------------------------------------------------- names
@pytest.mark.parametrize(
    "argv",
    [
        ["run", STEP + "\n"], ["run", "PAPER-PITCH-STEP"], ["run", STEP + "x"], ["run", ""],
        ["run", STEP, "-c", "nppc\nx"], ["run", STEP, "-c", "NPPC"], ["run", STEP, "-c", ""],
        ["reproduce", "--scenario", STEP + "x\n"],
        ["show", STEP + "\n"], ["campaign", STEP + "\n", "--runs", "1"],
        ["tolerance", SHOCK + "\n", "--disturbance", "shock"],
    ],
)  # fmt: skip
def test_names_match_the_whole_string(work, capsys, argv):
    extra = ["--out", "o"] if argv[0] != "show" else []
    _check(argv + extra, work, capsys)


@pytest.mark.parametrize(
    ("argv", "hint"),
    [
        (["campaign", STEP, "--runs", "1", "-c", "lqrr"], "did you mean 'lqr'"),
        (["tolerance", SHOCK, "-d", "shock", "-c", "lqrr"], "did you mean 'lqr'"),
        (["tune", STEP, "-c", "lqrr"], "did you mean 'lqr'"),
        (["campaign", STEP, "--runs", "1", "--executor", "thread"], "did you mean 'threads'"),
        (["tune", STEP, "-c", "pid", "--objective", "itea"], "did you mean 'itae'"),
        (["tolerance", SHOCK, "-d", "shokc"], "did you mean 'shock'"),
        (["tolerance", SHOCK, "-d", "M_x"], "did you mean 'M_y'"),
    ],
)  # fmt: skip
def test_unknown_names_get_the_closest_one(work, capsys, argv, hint):
    # the registry does not list lqr (a name built apart): "lqrr" had no hint in campaign,
    # tolerance and tune; --executor, --objective and --disturbance had none at all
    _check([*argv, "--out", "o"], work, capsys, fragment=hint)


# ----------------------------------------------------------------------------- --config
def _config(kind: str, root: Path) -> Path:
    p = root / "cfg" / f"{kind}.toml"
    p.parent.mkdir(exist_ok=True)
    good = 'name = "x"\ndescription = "d"\nduration = 1.0\ncontrollers = ["pid"]\n'
    if kind == "binary":
        p.write_bytes(bytes(range(256)) * 64)
    elif kind == "utf16":
        p.write_text(good, encoding="utf-16")
    elif kind == "latin1":
        p.write_bytes('name = "é"\n'.encode("latin-1"))
    elif kind == "deep-arrays":
        p.write_text("v = " + "[" * 5000 + "]" * 5000 + "\n")
    elif kind == "deep-tables":
        p.write_text("v = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n")
    elif kind == "deep-headers":
        p.write_text("[" + ".".join(["a"] * 3000) + "]\n")
    elif kind == "deep-40":
        p.write_text(good + "notes = " + "[" * 40 + "1" + "]" * 40 + "\n")
    elif kind == "empty":
        p.write_text("")
    elif kind == "invalid":
        p.write_text("name = \n")
    elif kind == "huge":
        p.write_text(good + "notes = '" + "x" * (5 * 1024 * 1024) + "'\n")
    elif kind == "nul":
        p.write_text(good.replace("d", "d\x00", 1))
    elif kind == "nan-duration":
        p.write_text(good.replace("1.0", "nan"))
    elif kind == "bool-duration":
        p.write_text(good.replace("1.0", "true"))
    elif kind == "string-duration":
        p.write_text(good.replace("1.0", '"1.0"'))
    elif kind == "float-seed":
        p.write_text(good + "seed = 3.0\n")
    elif kind == "unknown-key":
        p.write_text(good + "durration = 3\n")
    elif kind == "directory":
        p.mkdir()
    elif kind == "fifo":
        os.mkfifo(p)
    elif kind == "missing":
        pass
    return p


CONFIG_KINDS = [
    "binary", "utf16", "latin1", "deep-arrays", "deep-tables", "deep-headers", "deep-40",
    "empty", "invalid", "huge", "nul", "nan-duration", "bool-duration", "string-duration",
    "float-seed", "unknown-key",
    "directory", "fifo", "missing",
]  # fmt: skip


@pytest.mark.parametrize("kind", CONFIG_KINDS)
def test_hostile_config_is_one_line(work, capsys, kind):
    cfg = _config(kind, work)
    _check(["run", "--config", str(cfg), "--out", "o"], work, capsys)


@pytest.mark.parametrize("kind", ["binary", "utf16", "deep-arrays"])
def test_hostile_dispersions_file_is_one_line(work, capsys, kind):
    cfg = _config(kind, work)
    _check(["campaign", STEP, "--runs", "1", "--dispersions", str(cfg), *TINY, "--out", "o"],
           work, capsys)  # fmt: skip


# ----------------------------------------------------------------------------- --out
def _out_target(kind: str, root: Path) -> str:
    if kind == "fifo":
        os.mkfifo(root / "fifo")
        return str(root / "fifo")
    if kind == "file":
        (root / "file").write_text("mine\n")
        return str(root / "file")
    if kind == "under-file":
        (root / "file").write_text("mine\n")
        return str(root / "file" / "sub")
    if kind == "dev-null":
        return "/dev/null"
    if kind == "proc":
        return "/proc/self/ghvppc-out"
    if kind == "proc-deep":
        return "/proc/ghvppc/a/b"
    if kind == "newline":
        return str(root / "a\nb")
    raise AssertionError(kind)


OUT_KINDS = ["fifo", "file", "under-file", "dev-null", "proc", "proc-deep", "newline"]
COMMANDS: dict[str, list[str]] = {
    "run": ["run", STEP, "-c", "pid", *TINY],
    "reproduce": ["reproduce", "--scenario", STEP, *TINY],
    "campaign": ["campaign", STEP, "--runs", "2", "-c", "pid", "--workers", "1", *TINY],
    "tolerance": ["tolerance", SHOCK, "--disturbance", "shock", "-c", "pid",
                  "--set", "duration=10"],
}  # fmt: skip


@pytest.mark.parametrize("kind", OUT_KINDS)
@pytest.mark.parametrize("command", list(COMMANDS))
def test_unusable_out_fails_before_any_work(work, capsys, command, kind):
    target = _out_target(kind, work)
    _check([*COMMANDS[command], "--out", target], work, capsys)


#: the commands that take --out besides COMMANDS (tiny runs if a check were missing)
OTHER_OUT_COMMANDS: dict[str, list[str]] = {
    "tune": ["tune", STEP, "-c", "pid", "--trials", "1", *TINY],
    "benchmark": ["benchmark", STEP, "-c", "pid", "--trials", "1", "--top", "1", *TINY],
    "feasibility": ["feasibility", "-c", "pid", "--limits-deg", "20"],
}  # fmt: skip
ALL_OUT_COMMANDS = {**COMMANDS, **OTHER_OUT_COMMANDS}


@pytest.mark.parametrize("value", ["", " "])
@pytest.mark.parametrize("command", list(ALL_OUT_COMMANDS))
def test_empty_out_is_not_the_current_folder(work, capsys, command, value):
    # Path("") is ".": an unset shell variable in --out "$DIR" wrote into the cwd
    _check([*ALL_OUT_COMMANDS[command], "--out", value], work, capsys, fragment="--out")


@pytest.mark.parametrize("kind", ["newline", "under-file", "file", "proc-deep"])
@pytest.mark.parametrize("command", list(OTHER_OUT_COMMANDS))
def test_tune_benchmark_feasibility_check_out_like_the_others(work, capsys, command, kind):
    # these checked --out with their own code (a line break went through, feasibility
    # made the folder before any work); now with check_output_dir like every command
    target = _out_target(kind, work)
    _check([*OTHER_OUT_COMMANDS[command], "--out", target], work, capsys, fragment="--out")


@pytest.mark.parametrize("kind", ["under-file", "dev-null", "proc", "directory", "newline"])
def test_loops_checks_its_figure_before_the_analysis(work, capsys, kind):
    # a figure under a file or in /proc failed with exit code 1 after the analysis
    target = {
        "under-file": "file/x.png", "dev-null": "/dev/null/x.png", "proc": "/proc/x.png",
        "directory": "d.png", "newline": "a\nb.png",
    }[kind]  # fmt: skip
    (work / "file").write_text("mine\n")
    (work / "d.png").mkdir()
    _check(["loops", "-c", "pid", "--figure", target], work, capsys, fragment="--figure")


def _deny_writes_under(monkeypatch: pytest.MonkeyPatch, folder: Path, code: int) -> None:
    """Make every mkdir/open-for-write under ``folder`` fail (a read-only or full disk)."""
    real_mkdir, real_open = os.mkdir, os.open

    def under(p: object) -> bool:
        return str(os.path.abspath(os.fspath(p))).startswith(str(folder))  # type: ignore[arg-type]

    def mkdir(p, *a, **k):
        if under(p):
            raise OSError(code, os.strerror(code), str(p))
        return real_mkdir(p, *a, **k)

    def open_(p, flags, *a, **k):
        if under(p) and flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT):
            raise OSError(code, os.strerror(code), str(p))
        return real_open(p, flags, *a, **k)

    monkeypatch.setattr(os, "mkdir", mkdir)
    monkeypatch.setattr(os, "open", open_)


@pytest.mark.parametrize("code", [errno.EROFS, errno.EACCES, errno.EPERM])
@pytest.mark.parametrize("command", list(COMMANDS))
def test_read_only_out_fails_before_any_work(work, capsys, monkeypatch, command, code):
    ro = work / "ro"
    ro.mkdir()
    _deny_writes_under(monkeypatch, ro, code)
    line = _check([*COMMANDS[command], "--out", str(ro / "out")], work, capsys)
    assert os.strerror(code) in line


def _chattr(flag: str, path: Path) -> bool:
    try:
        r = subprocess.run(["chattr", flag, str(path)], capture_output=True, check=False)
    except OSError:
        return False
    return r.returncode == 0


@pytest.mark.parametrize("command", list(COMMANDS))
def test_immutable_out_fails_before_any_work(work, capsys, command):
    imm = work / "immutable"
    imm.mkdir()
    if not _chattr("+i", imm):
        pytest.skip("chattr +i is not available here")
    try:
        _check([*COMMANDS[command], "--out", str(imm / "out")], work, capsys)
        _check([*COMMANDS[command], "--out", str(imm)], work, capsys)
    finally:
        _chattr("-i", imm)


# ----------------------------------------------------------------------------- campaign options
@pytest.mark.parametrize(
    "extra",
    [
        ["--runs", "0"], ["--runs", "-3"], ["--runs", "abc"], ["--runs", "1e9"],
        ["--runs", "1000000000"], ["--workers", "0"], ["--workers", "65"],
        ["--workers", "100000"], ["--seed", "-1"], ["--seed", "x"], ["--batch-size", "0"],
        ["--series-every", "-1"], ["--series-every", "nan"], ["--dispersions", "nope"],
        ["--dispersions", "no/such.toml"], ["-c", ""], ["-c", "nppcc"], ["-c", "pid,x"],
        ["--executor", "gpu"], ["--sweep-value", "1e300"], ["--sweep-value", "nan"],
        ["--sweep-value", "inf"], ["--dask", "tcp://127.0.0.1:1", "--workers", "2"],
        ["--dask", "local", "--executor", "prange"], ["--dask", "local", "--executor", "gpu"],
        ["--set", "plant.vehicle.mass=nan"], ["--set", "seed=true"],
    ],
)  # fmt: skip
def test_campaign_rejects_bad_options(work, capsys, extra):
    base = ["campaign", SHOCK if "--sweep-value" in extra else STEP, "--out", "c", *TINY]
    if "--runs" not in extra:
        base += ["--runs", "2"]
    _check(base + extra, work, capsys)


def test_campaign_on_an_unreachable_dask_scheduler_fails_fast(work, capsys):
    line = _check(["campaign", STEP, "--runs", "2", "--dask", "tcp://127.0.0.1:1", *TINY,
                   "--out", "c"], work, capsys)  # fmt: skip
    assert "Dask scheduler" in line


@pytest.mark.parametrize("damage", ["no-manifest", "no-manifest-resume", "bad-manifest"])
def test_campaign_refuses_a_folder_it_cannot_trust(work, capsys, damage):
    folder = work / "c"
    (folder / "parts").mkdir(parents=True)
    (folder / "parts" / "part-00000.parquet").write_bytes(b"PAR1 not ours")
    if damage == "bad-manifest":
        (folder / "manifest.json").write_text("[" * 5000)
    argv = ["campaign", STEP, "--runs", "2", "-c", "pid", "--workers", "1", *TINY, "--out", "c"]
    if damage != "no-manifest":
        argv.append("--resume")
    _check(argv, work, capsys)


# ----------------------------------------------------------------------------- tolerance options
@pytest.mark.parametrize(
    "extra",
    [
        ["--metric", "nope"], ["--metric", "alpha.iae"], ["--rel-tol", "0"],
        ["--rel-tol", "1"], ["--rel-tol", "nan"], ["--band", "0"], ["--band", "nan"],
        ["--recovery", "-1"], ["--recovery", "nan"], ["--start", "0"], ["--start", "nan"],
        ["--start", "inf"], ["--workers", "65"], ["--disturbance", "nope"],
        ["--disturbance", "99"], ["-c", "ppcc"],
    ],
)  # fmt: skip
def test_tolerance_rejects_bad_options(work, capsys, extra):
    argv = ["tolerance", SHOCK, "--set", "duration=10", "--out", "t"]
    if "--disturbance" not in extra:
        argv += ["--disturbance", "shock"]
    _check(argv + extra, work, capsys)


def _tuned(kind: str, root: Path) -> Path:
    """A ``ghvppc benchmark`` folder whose ``benchmark.json`` is hostile."""
    import json

    folder = root / "bench" / kind
    folder.mkdir(parents=True)
    p = folder / "benchmark.json"
    good = {"format": "ghvppc-benchmark/1", "scenario": STEP,
            "params": {"pid": {"kp_angle": [1.0, 1.0, 1.0]}}}  # fmt: skip
    text = json.dumps(good)
    if kind == "deep-arrays":
        p.write_text("[" * 100_000 + "]" * 100_000)
    elif kind == "deep-objects":
        p.write_text('{"a": ' * 100_000 + "1" + "}" * 100_000)
    elif kind == "nan":
        p.write_text(text.replace("[1.0,", "[NaN,"))
    elif kind == "infinity":
        p.write_text(text.replace("[1.0,", "[-Infinity,"))
    elif kind == "duplicate-key":
        p.write_text(text.replace('"params"', f'"scenario": "{STEP}", "params"'))
    elif kind == "long-integer":
        p.write_text(text.replace("[1.0,", "[1" + "0" * 5000 + ","))
    elif kind == "huge":
        p.write_text(text[:-1] + ', "pad": "' + "x" * (5 * 1024 * 1024) + '"}')
    elif kind == "utf16":
        p.write_text(text, encoding="utf-16")
    elif kind == "fifo":
        os.mkfifo(p)
    return folder


TUNED_KINDS = ["deep-arrays", "deep-objects", "nan", "infinity", "duplicate-key",
               "long-integer", "huge", "utf16", "fifo"]  # fmt: skip


@pytest.mark.parametrize("kind", TUNED_KINDS)
def test_hostile_tuned_file_is_one_line(work, capsys, kind):
    # read with json.loads: deep nesting was a RecursionError (exit 1), NaN and duplicate
    # keys were taken, a FIFO blocked; now the data-file reader of --config (read_json)
    folder = _tuned(kind, work)
    _check(["reproduce", "--scenario", STEP, "--tuned", str(folder), *TINY, "--out", "o"],
           work, capsys, fragment="--tuned")  # fmt: skip


@pytest.mark.parametrize(
    "argv",
    [
        ["reproduce", "--scenario", "nope"], ["reproduce", "--jobs", "0"],
        ["reproduce", "--scenario", ""], ["reproduce", "--scenario", ","],
        ["reproduce", "--jobs", "65"], ["run", STEP, "--jobs", "65"],
        ["reproduce", "--scenario", STEP, "--set", "dt=1e-12"],
    ],
)  # fmt: skip
def test_reproduce_and_run_reject_bad_options(work, capsys, argv):
    _check([*argv, "--out", "o"], work, capsys)


# ----------------------------------------------------------------------------- counting
def test_the_suite_has_at_least_100_hostile_cases() -> None:
    n = len(BAD_VALUES) * len(NUMERIC_KEYS) + 14 + 1 + 11 + len(CONFIG_KINDS) + 3
    n += len(OUT_KINDS) * len(COMMANDS) + 3 * len(COMMANDS) + len(COMMANDS) + 25 + 1 + 3 + 16 + 5
    n += 5
    assert n >= 100


@pytest.mark.parametrize(
    ("controller", "override"),
    [
        ("nppc", "controller_params.nppc.funnel_alpha.lam=true"),
        ("nppc", "controller_params.nppc.funnel_alpha.lam=nan"),
        ("nppc", "controller_params.nppc.outer.k1=[inf, 1, 1]"),
        ("pid", "controller_params.pid.kp_angle=[true, 1, 1]"),
        ("ppc", "controller_params.ppc.funnel_alpha=" + "[" * 50 + "]" * 50),
    ],
)
def test_controller_parameters_reject_non_numbers(work, capsys, controller, override):
    _check(["run", STEP, "-c", controller, "--set", override, "--out", "o"], work, capsys)


def test_a_utf8_byte_order_mark_is_not_part_of_a_data_file(tmp_path):
    # Windows editors save UTF-8 with a BOM; tomllib and json then reported "Invalid
    # statement (line 1, column 1)" for a file that reads as valid everywhere else
    from ghvppc.scenarios.loader import read_json, read_toml

    toml = 'name = "x"\nduration = 1.0\n'
    (tmp_path / "plain.toml").write_text(toml, encoding="utf-8")
    (tmp_path / "bom.toml").write_text(toml, encoding="utf-8-sig")
    assert (tmp_path / "bom.toml").read_bytes()[:3] == b"\xef\xbb\xbf"
    assert read_toml(tmp_path / "bom.toml") == read_toml(tmp_path / "plain.toml")
    (tmp_path / "bom.json").write_text('{"a": [1.0, 2]}', encoding="utf-8-sig")
    assert read_json(tmp_path / "bom.json", "benchmark file") == {"a": [1.0, 2]}
