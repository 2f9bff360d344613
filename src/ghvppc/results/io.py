"""Atomic file writing: write to a temporary file in the target folder, then rename.

Temporary files are created with :func:`os.open` and mode ``0o666``, so the
kernel applies the process umask exactly as for any other file (the umask is
never read or changed: changing it is process-wide and races with other
threads creating files).
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

__all__ = [
    "atomic_path",
    "new_file",
    "write_atomic",
    "write_bytes_atomic",
    "write_netcdf_atomic",
    "write_text_atomic",
]

#: mode of new files before the umask (the usual ``0666 & ~umask``)
FILE_MODE = 0o666


def new_file(path: str | os.PathLike[str]) -> None:
    """Create the empty file ``path`` (must not exist) with ``0o666 & ~umask``."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, FILE_MODE)
    os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    The temporary (``.NAME.XXXXXXXX.tmp``) already exists, empty, with the
    permissions the umask gives a new file.  On any exception it is removed and
    ``path`` is untouched.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(100):
        tmp_path = target.parent / f".{target.name}.{secrets.token_hex(4)}.tmp"
        try:
            new_file(tmp_path)
            break
        except FileExistsError:  # pragma: no cover - 32 random bits collided
            continue
    else:  # pragma: no cover
        raise FileExistsError(f"cannot create a temporary file next to {str(target)!r}")
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise


def write_atomic(path: str | os.PathLike[str], writer: Callable[[Path], object]) -> Path:
    """Call ``writer(tmp_path)`` and atomically move the result to ``path``."""
    with atomic_path(path) as tmp:
        writer(tmp)
    return Path(path)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Atomically write a UTF-8 text file."""
    return write_atomic(path, lambda p: p.write_text(text, encoding="utf-8"))


def write_netcdf_atomic(ds: Any, path: str | os.PathLike[str], **kwargs: Any) -> Path:
    """Write an xarray Dataset as netCDF atomically, rendering it in memory first.

    HDF5 never writes to the disk itself: the file is built in memory and then
    written with one ordinary ``write``, so a full disk is a plain
    ``OSError(ENOSPC)`` instead of an HDF5 error cascade (and, in a worker
    process, a crash).  ``kwargs`` go to :meth:`xarray.Dataset.to_netcdf`
    (``engine``, ``encoding``, ``format``...).
    """
    import io

    buf = io.BytesIO()
    engine = kwargs.get("engine")
    if engine == "scipy":
        data = bytes(ds.to_netcdf(None, **kwargs))
    else:
        ds.to_netcdf(buf, **kwargs)
        data = buf.getvalue()
    return write_bytes_atomic(path, data)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    """Atomically write ``data`` (one ``write``, then ``fsync``) as the file ``path``."""

    def write(p: Path) -> None:
        with open(p, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())

    return write_atomic(path, write)
