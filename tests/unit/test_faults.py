"""Faults: full disk, SIGKILL leftovers, orphaned workers, permissions, --out data loss, API.

Every test that kills a process kills the child it started, by that child's own
PID, and synchronises on an observed event (a file the child writes), never on
a sleep.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import ghvppc
from ghvppc.cli.main import main
from ghvppc.results import io as rio
from ghvppc.results.staging import MARKER, remove_stale_stages, staged_output

STEP = "paper-pitch-step"
RUN = ["run", STEP, "-c", "pid", "--set", "duration=1", "--jobs", "1", "--no-figures"]


def _one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith("error: ")]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# ----------------------------------------------------------------------------- full disk
def _enospc_after(monkeypatch: pytest.MonkeyPatch, n_ok: int) -> None:
    """Every atomic write after the first ``n_ok`` fails with ENOSPC (a full disk)."""
    real = rio.atomic_path
    count = [0]

    @contextlib.contextmanager
    def atomic_path(path):
        with real(path) as tmp:
            yield tmp
            count[0] += 1
            if count[0] > n_ok:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))

    monkeypatch.setattr(rio, "atomic_path", atomic_path)


@pytest.mark.parametrize("n_ok", [0, 1, 3])
def test_a_full_disk_leaves_nothing_and_one_line(tmp_path, capsys, monkeypatch, n_ok):
    _enospc_after(monkeypatch, n_ok)
    rc = main([*RUN, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    line = _one_error_line(err)
    assert rc == 1 and "No space left on device" in line
    assert list(tmp_path.iterdir()) == []  # no staging folder, no partial file


def _mount_tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                       capture_output=True, check=False)  # fmt: skip
    return r.returncode == 0


@pytest.mark.parametrize(
    "argv",
    [
        ["run", STEP, "-c", "nppc", "--set", "duration=4"],
        ["campaign", "faithful-reentry", "--runs", "12", "-c", "pid", "--workers", "2",
         "--set", "duration=10", "--batch-size", "1", "-q"],
    ],
    ids=["run", "campaign"],
)  # fmt: skip
def test_a_real_full_disk(tmp_path, argv):
    """A 256 KiB tmpfs: the command ends with one error line, no crash, no partial file."""
    disk = tmp_path / "disk"
    if os.geteuid() != 0 or not _mount_tmpfs(disk, "256k"):
        pytest.skip("cannot mount a tmpfs here")
    try:
        cmd = [sys.executable, "-m", "ghvppc.cli.main", *argv, "--out", str(disk / "o")]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert r.returncode == 1, r.stderr[-2000:]
        line = _one_error_line(r.stderr)
        assert "No space left on device" in line
        assert "Traceback" not in r.stderr and "h5py" not in r.stderr
        left = [str(p.relative_to(disk)) for p in disk.rglob("*")]
        if argv[0] == "run":
            assert left == []
        else:  # checkpoints are kept for --resume; no temporary survives
            assert not [p for p in left if p.endswith(".tmp")]
    finally:
        subprocess.run(["umount", str(disk)], check=False)


# ----------------------------------------------------------------------------- staging leftovers
def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def _fake_stage(parent: Path, name: str, pid: int | None, start: str = "") -> Path:
    from ghvppc.results.staging import _boot_id

    stage = parent / f".{name}.tmp-{pid or 0:08x}"
    stage.mkdir()
    (stage / "big.nc").write_bytes(b"x" * 1000)
    if pid is not None:
        import socket

        info = {"host": socket.gethostname(), "boot_id": _boot_id(), "pid": pid, "start": start}
        (stage / MARKER).write_text(json.dumps(info))
    return stage


def test_only_provably_stale_stages_of_ours_are_removed(tmp_path):
    from ghvppc.results.staging import _start_ticks

    dead = _fake_stage(tmp_path, "out", _dead_pid())
    mine = _fake_stage(tmp_path, "other", os.getpid(), _start_ticks(os.getpid()))
    reused = _fake_stage(tmp_path, "reused", os.getpid(), "1")  # our PID, another start time
    foreign = _fake_stage(tmp_path, "user", None)  # no marker: not provably ours
    removed = remove_stale_stages(tmp_path)
    assert sorted(removed) == sorted([dead, reused])
    assert mine.is_dir() and foreign.is_dir() and not dead.exists() and not reused.exists()


_STAGE_CHILD = """
import sys, time
from pathlib import Path
from ghvppc.results.staging import staged_output
with staged_output(sys.argv[1]) as stage:
    (stage / "partial.nc").write_bytes(b"x" * 4096)
    Path(sys.argv[2]).write_text(str(stage))
    while True:
        time.sleep(0.05)
"""


def test_a_sigkilled_run_leaves_a_stage_the_next_run_removes(tmp_path):
    flag = tmp_path / "staged"
    proc = subprocess.Popen([sys.executable, "-c", _STAGE_CHILD, str(tmp_path / "out"), str(flag)])
    try:
        while not flag.exists():
            assert proc.poll() is None, "child ended early"
            time.sleep(0.02)
        stage = Path(flag.read_text())
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert stage.is_dir()  # what SIGKILL leaves behind
    with staged_output(tmp_path / "out") as new:
        (new / "f.txt").write_text("ok")
    assert not stage.exists() and (tmp_path / "out" / "f.txt").read_text() == "ok"


# ----------------------------------------------------------------------------- orphans
def _children(pid: int) -> set[int]:
    out: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{p}/task")
        except OSError:
            continue
        for t in tasks:
            try:
                kids = Path(f"/proc/{p}/task/{t}/children").read_text().split()
            except OSError:
                continue
            for k in map(int, kids):
                if k not in out:
                    out.add(k)
                    todo.append(k)
    return out


def _start_time(pid: int) -> str | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rfind(")") + 2 :].split()
    if fields[0] == "Z":
        return None  # a zombie has exited
    return fields[19]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc")
def test_killing_a_campaign_driver_leaves_no_process_alive(tmp_path):
    out = tmp_path / "c"
    argv = [sys.executable, "-m", "ghvppc.cli.main", "campaign", "faithful-reentry", "--runs",
            "400", "-c", "pid", "--workers", "2", "--set", "duration=5", "--batch-size", "1",
            "--no-plots", "-q", "--seed", "1", "--out", str(out),
            "--executor", "processes"]  # fmt: skip
    # the pool's processes are what this is about (the default threads executor starts none)
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # fmt: skip
    procs: dict[int, str | None] = {}
    try:
        parts = out / "parts"
        while not (parts.is_dir() and any(parts.glob("part-*.parquet"))):  # a checkpoint
            assert proc.poll() is None, "campaign ended before its first checkpoint"
            time.sleep(0.02)
        procs = {p: _start_time(p) for p in _children(proc.pid)}
        assert len(procs) >= 3  # fork server, 2 workers (and the resource tracker)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 5.0
        alive = dict(procs)
        while alive and time.monotonic() < deadline:
            alive = {p: s for p, s in alive.items() if s is not None and _start_time(p) == s}
            time.sleep(0.05)
        assert not alive, f"still alive 5 s after the driver was killed: {sorted(alive)}"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for p, s in procs.items():  # only our own descendants, verified by start time
            if s is not None and _start_time(p) == s:
                with contextlib.suppress(OSError):
                    os.kill(p, signal.SIGKILL)


# ----------------------------------------------------------------------------- permissions
def test_files_and_folders_honour_the_umask(tmp_path, capsys):
    """Under umask 027 every file is 0640 and every folder 0750 (figures included).

    The test sets the umask of its own process for the duration of one
    in-process run (the library itself never touches it) and restores it.
    """
    args = ["run", STEP, "-c", "pid", "--set", "duration=1", "--jobs", "1"]
    old = os.umask(0o027)
    try:
        rc = main([*args, "--out", str(tmp_path / "o")])
    finally:
        os.umask(old)
    assert rc == 0, capsys.readouterr().err
    root = tmp_path / "o"
    modes = {p.relative_to(tmp_path): p.stat().st_mode & 0o777 for p in [root, *root.rglob("*")]}
    assert any(str(p).endswith(".png") for p in modes)
    for p, mode in modes.items():
        want = 0o750 if (tmp_path / p).is_dir() else 0o640
        assert mode == want, (p, oct(mode))


def test_atomic_writes_never_touch_the_umask(tmp_path, monkeypatch):
    def no_umask(*a):
        raise AssertionError("os.umask changes the mask of every thread")

    monkeypatch.setattr(os, "umask", no_umask)
    rio.write_text_atomic(tmp_path / "a.txt", "x")
    with staged_output(tmp_path / "out") as stage:
        (stage / "b.txt").write_text("y")
    assert (tmp_path / "a.txt").read_text() == "x" and (tmp_path / "out" / "b.txt").exists()


# ----------------------------------------------------------------------------- --out data loss
def test_run_never_deletes_what_it_did_not_write(tmp_path, capsys):
    out = tmp_path / "o"
    assert main([*RUN[:3], "dsmc", *RUN[4:], "--out", str(out)]) == 0
    mine = out / STEP / "notes.txt"
    mine.write_text("my own notes\n")
    (out / "old-scenario").mkdir()
    assert main([*RUN, "--out", str(out)]) == 0
    capsys.readouterr()
    assert mine.read_text() == "my own notes\n"
    assert (out / STEP / "dsmc" / "timeseries.nc").is_file()  # the earlier controller's results
    assert (out / STEP / "pid" / "timeseries.nc").is_file()
    report = (out / STEP / "report.md").read_text()
    assert "Not from this run" in report and "`dsmc/`" in report and "`notes.txt`" in report


def test_a_file_where_a_folder_goes_is_refused_before_anything_moves(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / STEP).write_text("a file named like the scenario folder\n")
    rc = main([*RUN, "--out", str(out)])
    line = _one_error_line(capsys.readouterr().err)
    assert rc == 2 and "is a file where this run writes a folder" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]
    assert [p.name for p in out.iterdir()] == [STEP]


# ----------------------------------------------------------------------------- Python API
@pytest.mark.parametrize(
    ("call", "exc", "name"),
    [
        (lambda: ghvppc.trim(4590.0, 33000.0, 0.01, max_iter=0), ValueError, "max_iter"),
        (lambda: ghvppc.trim(4590.0, 33000.0, 0.01, max_iter=True), TypeError, "max_iter"),
        (lambda: ghvppc.trim(4590.0, 33000.0, np.array([0.01, 0.02])), TypeError, "alpha"),
        (lambda: ghvppc.trim(4590.0, None, 0.01), TypeError, "altitude"),
        (lambda: ghvppc.trim(float("nan"), 33000.0, 0.01), ValueError, "velocity"),
        (lambda: ghvppc.trim(4590.0, 33000.0, float("inf")), ValueError, "alpha"),
        (lambda: ghvppc.trim(4590.0, 33000.0, 0.01, tol=0.0), ValueError, "tol"),
        (lambda: ghvppc.trim(4590.0, 33000.0, 0.01, plant="faithful"), TypeError, "plant"),
        (lambda: ghvppc.aero.coefficients(15, 0.03, 0, 0, 0, 0, 0, 0, 0, 0), ValueError,
         "velocity"),
        (lambda: ghvppc.aero.coefficients(15, None, 0, 0, 0, 0, 0, 0, 0, 4590), TypeError,
         "alpha"),
        (lambda: ghvppc.aero.coefficients(15, np.nan, 0, 0, 0, 0, 0, 0, 0, 4590), ValueError,
         "alpha"),
        (lambda: ghvppc.aero.coefficients(float("inf"), 0, 0, 0, 0, 0, 0, 0, 0, 4590),
         ValueError, "mach"),
        (lambda: ghvppc.aero.coefficients(15, "x", 0, 0, 0, 0, 0, 0, 0, 4590), TypeError,
         "alpha"),
        (lambda: ghvppc.aero.pieces(15, 0, None, 0, 0), TypeError, "delta_e"),
    ],
)  # fmt: skip
def test_public_functions_validate_their_arguments(call, exc, name):
    with pytest.raises(exc) as err:
        call()
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(name)


def test_trim_converges_only_after_a_step():
    tr = ghvppc.trim(4590.0, 33000.0, 0.01, max_iter=1)
    assert tr.iterations == 1 and not tr.converged  # one evaluation, no step taken yet
    assert ghvppc.trim(4590.0, 33000.0, 0.01).converged


def test_reproduce_report_names_stale_folders_it_does_not_cover(tmp_path, capsys):
    out = tmp_path / "r"
    (out / "paper-reentry" / "nppc").mkdir(parents=True)
    (out / "paper-reentry" / "nppc" / "timeseries.nc").write_bytes(b"an earlier run")
    argv = ["reproduce", "--scenario", STEP, "--set", "duration=1", "--jobs", "1",
            "--no-figures", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    report = (out / "report.md").read_text()
    assert "## Not from this run" in report and "`paper-reentry/`" in report
    assert (out / "paper-reentry" / "nppc" / "timeseries.nc").read_bytes() == b"an earlier run"
