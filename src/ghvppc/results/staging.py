"""Output folders: check they can be written before any work, stage, merge into place.

* :func:`check_output_dir` -- before a command does any work: ``--out`` must be a
  folder (or not exist yet) on a file system where this process can create
  entries, both inside it and next to it (where the staging folder goes).  A
  FIFO, ``/dev/null``, a path under ``/proc``, a read-only or immutable folder
  fail here with one line (:class:`OutputError`), before anything runs.
* :func:`staged_output` -- everything is written into a hidden staging folder
  ``.NAME.tmp-XXXXXXXX`` next to ``out`` and merged into ``out`` only when all of
  it succeeded.  The merge replaces only the files this run wrote; every other
  entry of ``out`` (earlier results, a user's own files) is left alone.
* A staging folder carries a marker (``.ghvppc-stage``: host, boot id, PID and
  start time of the process that made it).  A later run removes staging folders
  whose marker proves that they are ours and that the process that made them no
  longer exists (a SIGKILL leaves them behind); anything else is left alone.

Folders are created with :func:`os.mkdir` (mode ``0o777``) and files with mode
``0o666``: the kernel applies the umask; the umask itself is never changed.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import secrets
import shutil
import socket
from collections.abc import Iterator
from pathlib import Path

__all__ = [
    "MARKER",
    "OutputError",
    "check_output_dir",
    "check_output_file",
    "remove_stale_stages",
    "staged_output",
    "written_files",
]

#: marker file of a staging folder
MARKER = ".ghvppc-stage"


class OutputError(ValueError):
    """The output folder cannot be used (one-line message)."""


# ----------------------------------------------------------------------------- identity
def _boot_id() -> str:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:  # pragma: no cover - not Linux
        return ""


def _start_ticks(pid: int) -> str:
    """Start time of process ``pid`` (clock ticks since boot; '' if unknown or gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return ""
    # the command name (field 2) may contain spaces and parentheses
    fields = stat[stat.rfind(")") + 2 :].split()
    return fields[19] if len(fields) > 19 else ""


def _identity(pid: int | None = None) -> dict[str, object]:
    pid = os.getpid() if pid is None else pid
    return {"host": socket.gethostname(), "boot_id": _boot_id(), "pid": pid,
            "start": _start_ticks(pid)}  # fmt: skip


def _alive(pid: int, start: str) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        pass
    except OSError:  # pragma: no cover
        return True
    now = _start_ticks(pid)
    return not (start and now and now != start)  # a reused PID is another process


def _is_stale(folder: Path) -> bool:
    """The marker proves ``folder`` is a staging folder of a process that is gone."""
    try:
        info = json.loads((folder / MARKER).read_text(encoding="utf-8"))
        host, boot, pid, start = info["host"], info["boot_id"], int(info["pid"]), str(info["start"])
    except (OSError, ValueError, KeyError, TypeError):
        return False  # no (readable) marker: not provably ours
    if host != socket.gethostname():
        return False  # another machine sharing the folder: cannot tell
    if boot and boot != _boot_id():
        return True  # made before the last reboot
    return not _alive(pid, start)


def remove_stale_stages(parent: str | os.PathLike[str]) -> list[Path]:
    """Remove the staging folders in ``parent`` left by dead processes; return them."""
    removed: list[Path] = []
    base = Path(parent)
    try:
        entries = list(base.iterdir())
    except OSError:
        return removed
    for entry in entries:
        name = entry.name
        if not (name.startswith(".") and ".tmp-" in name):
            continue
        if entry.is_symlink() or not entry.is_dir():
            continue
        if _is_stale(entry):
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
    return removed


# ----------------------------------------------------------------------------- checks
def _nearest_existing(path: Path) -> Path:
    p = path
    while not (p.exists() or p.is_symlink()):
        if p.parent == p:
            break
        p = p.parent
    return p


def _probe(folder: Path, what: str, out: Path) -> None:
    """Create and remove an entry in ``folder``; a failure is an :class:`OutputError`."""
    probe = folder / f".ghvppc-probe-{secrets.token_hex(4)}"
    try:
        os.mkdir(probe, 0o700)
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        if exc.errno == errno.EEXIST:  # pragma: no cover - 32 random bits collided
            return
        raise OutputError(
            f"cannot write {what} {str(out)!r}: {reason} (in {str(folder)!r})"
        ) from None
    with contextlib.suppress(OSError):
        os.rmdir(probe)


def _absolute(path: str | os.PathLike[str], what: str) -> Path:
    """``path`` made absolute; a line break in it is an :class:`OutputError`."""
    target = Path(os.path.abspath(os.fspath(path)))
    if "\n" in str(target) or "\r" in str(target):
        raise OutputError(f"{what} {str(path)!r} contains a line break")
    return target


def check_output_dir(out: str | os.PathLike[str], what: str = "--out") -> Path:
    """Check that ``out`` can become (or be merged into) an output folder.

    Parameters
    ----------
    out : path
        The output folder.
    what : str
        How the message names it (``--out``).

    Returns
    -------
    Path
        ``out`` made absolute.

    Raises
    ------
    OutputError
        ``out`` exists and is not a folder (a file, FIFO, device), lies under a
        non-folder, or entries cannot be created in it or next to it (read-only,
        immutable, ``/proc``, permissions).
    """
    target = _absolute(out, what)
    if target.exists() or target.is_symlink():
        if not target.is_dir():
            raise OutputError(f"{what} {str(out)!r} exists and is not a folder")
        _probe(target, what, Path(out))
    anc = _nearest_existing(target.parent)
    if not anc.is_dir():
        raise OutputError(f"{what} {str(out)!r}: {str(anc)!r} is not a folder")
    _probe(anc, what, Path(out))
    return target


def check_output_file(path: str | os.PathLike[str], what: str) -> Path:
    """Check, before any work, that the file ``path`` can be written (atomically).

    Its folder must exist and take new entries (the file is written to a temporary
    name there and renamed); ``path`` itself must not be a folder or a special file.
    Returns ``path`` made absolute; raises :class:`OutputError` (one line naming
    ``what``) otherwise.
    """
    target = _absolute(path, what)
    if (target.exists() or target.is_symlink()) and not target.is_file():
        raise OutputError(f"{what} {str(path)!r} exists and is not a regular file")
    if not target.parent.is_dir():
        what_is = "is not a folder" if target.parent.exists() else "does not exist"
        raise OutputError(f"{what}: folder {str(target.parent)!r} {what_is}")
    _probe(target.parent, what, Path(path))
    return target


# ----------------------------------------------------------------------------- staging
def _make_stage(parent: Path, name: str) -> Path:
    for _ in range(100):
        stage = parent / f".{name}.tmp-{secrets.token_hex(4)}"
        try:
            os.mkdir(stage, 0o777)
        except FileExistsError:  # pragma: no cover - collision
            continue
        from ghvppc.results.io import write_text_atomic

        try:
            write_text_atomic(stage / MARKER, json.dumps(_identity()) + "\n")
        except BaseException:
            shutil.rmtree(stage, ignore_errors=True)
            raise
        return stage
    raise OutputError(f"cannot create a staging folder in {str(parent)!r}")  # pragma: no cover


def written_files(stage: str | os.PathLike[str]) -> list[Path]:
    """Files of a staging folder, relative to it (the marker excluded)."""
    root = Path(stage)
    out = []
    for dirpath, _dirs, files in os.walk(root):
        for f in files:
            rel = (Path(dirpath) / f).relative_to(root)
            if rel != Path(MARKER):
                out.append(rel)
    return sorted(out)


def _conflicts(stage: Path, out: Path) -> str | None:
    for dirpath, dirs, files in os.walk(stage):
        rel = Path(dirpath).relative_to(stage)
        for d in dirs:
            t = out / rel / d
            if (t.exists() or t.is_symlink()) and not t.is_dir():
                return f"{str(t)!r} is a file where this run writes a folder"
        for f in files:
            t = out / rel / f
            if t.is_dir() and not t.is_symlink():
                return f"{str(t)!r} is a folder where this run writes a file"
    return None


def _commit(stage: Path, out: Path) -> None:
    """Merge ``stage`` into ``out``: replace only the files the stage has.

    Entries of ``out`` that the stage does not have are left alone, so ``--out``
    may hold earlier results or a user's files.  Type conflicts (a file where
    the stage has a folder) are detected before anything is moved.
    """
    (stage / MARKER).unlink(missing_ok=True)
    if not (out.exists() or out.is_symlink()):
        os.replace(stage, out)
        return
    if not out.is_dir():
        raise OutputError(f"--out {str(out)!r} exists and is not a folder")
    clash = _conflicts(stage, out)
    if clash is not None:
        raise OutputError(f"cannot merge the results into {str(out)!r}: {clash}")
    for dirpath, dirs, files in os.walk(stage):
        rel = Path(dirpath).relative_to(stage)
        for d in dirs:
            t = out / rel / d
            if not t.is_dir():
                os.mkdir(t, 0o777)
        for f in files:
            os.replace(Path(dirpath) / f, out / rel / f)
    shutil.rmtree(stage, ignore_errors=True)


@contextlib.contextmanager
def staged_output(out: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a fresh staging folder next to ``out``; on success merge it into ``out``.

    Staging folders that dead processes left next to ``out`` are removed first
    (:func:`remove_stale_stages`).  On any exception the staging folder is
    removed and ``out`` is untouched.
    """
    target = Path(os.path.abspath(os.fspath(out)))
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_stages(target.parent)
    stage = _make_stage(target.parent, target.name)
    try:
        yield stage
        _commit(stage, target)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
