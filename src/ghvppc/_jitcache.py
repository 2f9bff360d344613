"""Where ghvppc's compiled kernels are cached on disk: explicit, and scoped to this package.

Why a folder of its own
-----------------------
numba's ``cache=True`` invalidates a cached function only when *its own* file
changes.  The hot kernels inline functions from other modules (the loop inlines
the RK step, which inlines the plant derivative, which inlines the aero
kernel), so an edited plant would otherwise keep running stale machine code.
The cache folder is therefore keyed on a hash of every source file of the
package: any change starts from a clean cache.

Where
-----
:func:`cache_dir`: ``<base>/numba-<source hash>`` with ``<base>`` =
``$GHVPPC_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/ghvppc``, else
``~/.cache/ghvppc``.  If ``NUMBA_CACHE_DIR`` is set, numba's own placement applies
to ghvppc's kernels too (you asked numba for it; the source-hash keying is then
yours to manage).  If no folder can be created, numba's default applies.

Scope: nothing process-wide
---------------------------
Importing ``ghvppc`` changes nothing in your process: no environment variable is
set, ``numba.config`` is untouched, and no folder is created or deleted.  When a
module of ghvppc that defines compiled kernels is imported, it calls
:func:`install` (idempotent), which puts a numba cache *locator* first in numba's
list.  That locator answers only for functions defined in this package's own
files; your own ``@njit(cache=True)`` functions are placed by numba as before.

Old folders (earlier versions or checkouts) are never removed behind your back;
:func:`prune` removes them when you call it.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import time
from pathlib import Path
from typing import Any

__all__ = ["cache_base", "cache_dir", "covers", "install", "prune"]

_ROOT = Path(__file__).resolve().parent
_state: dict[str, Any] = {"installed": False, "dir": None, "hash": None}
#: cache folders numba's locator check (exists, writable) has passed in this process
_checked: set[str] = set()


def _source_hash(root: Path = _ROOT) -> str:
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def covers(py_func: Any) -> bool:
    """Whether the source of ``py_func`` is one of this package's files (its compiled
    code may then be disk-cached here: the folder is keyed on those files' hash)."""
    code = getattr(py_func, "__code__", None)
    if code is None:
        return False
    here = os.path.abspath(code.co_filename)
    return os.path.commonpath([here, str(_ROOT)]) == str(_ROOT)


def cache_base() -> Path:
    """The folder holding ghvppc's kernel caches (one ``numba-<hash>`` folder per source)."""
    explicit = os.environ.get("GHVPPC_CACHE_DIR")
    if explicit:
        return Path(explicit)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "ghvppc"


def cache_dir() -> Path:
    """The cache folder of this package's sources (not created here)."""
    if _state["hash"] is None:
        _state["hash"] = _source_hash()
    return cache_base() / f"numba-{_state['hash']}"


def install() -> Path | None:
    """Place the disk cache of ghvppc's kernels in :func:`cache_dir`; return it.

    Idempotent; called by every module of the package that defines compiled
    kernels, before its decorators run.  Returns ``None`` (numba's own placement
    applies) when ``NUMBA_CACHE_DIR`` is set or the folder cannot be created.
    """
    if _state["installed"]:
        return _state["dir"]  # type: ignore[no-any-return]
    _state["installed"] = True
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    try:
        target = cache_dir()
        target.mkdir(parents=True, exist_ok=True)
    except (OSError, RuntimeError, KeyError):  # no writable home: numba keeps its default
        return None

    from numba.core import caching

    root = str(_ROOT)

    class GhvppcCacheLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
        """numba cache locator for functions defined in ghvppc's own files only."""

        def __init__(self, py_func: Any, py_file: str) -> None:
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            sub = os.path.relpath(os.path.dirname(os.path.abspath(py_file)), root)
            self._cache_path = os.path.join(str(target), sub)

        def get_cache_path(self) -> str:
            return self._cache_path

        def ensure_cache_path(self) -> None:
            # numba checks the folder per function (makedirs and a temporary file,
            # ~130 functions at import); once per folder is enough: its kernels
            # share it, and a folder that fails stays unchecked (numba then tries
            # its own locators, as before)
            if self._cache_path not in _checked:
                super().ensure_cache_path()
                _checked.add(self._cache_path)

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            here = os.path.abspath(py_file)
            if os.path.commonpath([here, root]) != root:
                return None  # not ours: numba's own locators decide
            return super().from_function(py_func, py_file)

    impl = vars(caching).get("CacheImpl") or vars(caching)["_CacheImpl"]  # newer / older numba
    impl._locator_classes.insert(0, GhvppcCacheLocator)
    _state["dir"] = target
    return target


#: how many of the most recently used cache folders :func:`prune` keeps by default
_KEEP = 3
#: a cache folder unused for this long may be pruned, s
_IDLE_S = 86400.0


def prune(keep: int = _KEEP, idle_s: float = _IDLE_S) -> list[Path]:
    """Remove old ``numba-*`` folders under :func:`cache_base`; return those removed.

    Keeps the current one and the ``keep - 1`` most recently used others (``keep``
    folders in all), and any used within ``idle_s`` seconds (another checkout or
    version may be compiling into it right now).  Only folders named ``numba-*``
    in the ghvppc cache base are candidates; nothing is pruned unless you call this.
    """
    base = cache_base()
    current = cache_dir()
    try:
        old = sorted(
            (p for p in base.glob("numba-*") if p.is_dir() and p != current),
            key=lambda p: p.stat().st_mtime,
            reverse=True,
        )
    except OSError:
        return []
    now = time.time()
    removed = []
    for p in old[max(keep - 1, 0) :]:
        try:
            if now - p.stat().st_mtime > idle_s:
                shutil.rmtree(p)
                removed.append(p)
        except OSError:
            continue
    return removed
