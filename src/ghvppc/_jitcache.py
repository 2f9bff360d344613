"""Point numba's on-disk cache at a folder keyed by the package's source hash.

numba's ``cache=True`` invalidates a cached function only when *its own* file
changes.  The hot kernels inline functions from other modules (the loop inlines
the RK step, which inlines the plant derivative, which inlines the aero
kernel), so an edited plant would otherwise keep running stale machine code.
Keying the cache folder on a hash of every source file of the package makes any
change start from a clean cache.  A user-set ``NUMBA_CACHE_DIR`` is respected.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import time
from pathlib import Path

_KEEP = 3
#: a cache folder unused for this long may be pruned, s
_IDLE_S = 86400.0


def _source_hash(root: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def configure() -> Path | None:
    """Set the numba cache folder for this package; return it (None if left alone)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    try:
        root = Path(__file__).resolve().parent
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "ghvppc"
        target = base / f"numba-{_source_hash(root)}"
        target.mkdir(parents=True, exist_ok=True)
        # prune old caches: beyond the most recent few, and only when unused for a day
        # (another checkout or version of the package may be compiling into its own one
        # right now; removing it under a running process makes that process fail)
        old = sorted(
            (p for p in base.glob("numba-*") if p != target),
            key=lambda p: p.stat().st_mtime,
            reverse=True,
        )
        now = time.time()
        for p in old[_KEEP - 1 :]:
            if now - p.stat().st_mtime > _IDLE_S:
                shutil.rmtree(p, ignore_errors=True)
    except (OSError, RuntimeError, KeyError):  # no writable home: numba keeps its default
        return None
    os.environ["NUMBA_CACHE_DIR"] = str(target)
    numba_mod = sys.modules.get("numba")
    if numba_mod is not None:  # numba imported first: set its live config too
        numba_mod.config.CACHE_DIR = str(target)
    return target
