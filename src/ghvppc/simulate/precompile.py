"""A first run with an empty kernel cache compiles the plant's RK step in a second process.

(And, first, the controllers' aero leaf kernel ``moments_jac_tuple``.)

Why
---
A first ``simulate()`` with an empty cache compiles two independent trees of kernels
before the loop that joins them: the plant's RK step (the inlined derivative and the
folded aero kernels, about half of the work) and the trim and controller kernels.
numba compiles in one thread, under a process-wide lock.  :func:`start` compiles the
plant's step in a child process *while* this process trims and compiles the
controller; the child writes the step to the disk cache, and when this process's loop
needs the step it loads it from there (:func:`_wait_then_load`) instead of compiling
it.  The compiled code is the same: the loop links the same optimised module whether
the step was compiled here or loaded from the cache (``tools/golden.py --check``).

When
----
Only when all of these hold (else nothing happens and everything compiles here, as
before):

* the kernels are disk-cached (:mod:`ghvppc._jitcache` found a folder, or
  ``NUMBA_CACHE_DIR`` is set) and the plant's step has no cache index yet (the
  first compiled run of these sources);
* this process may run on at least two CPUs (``os.sched_getaffinity``);
* ``GHVPPC_PARALLEL_COMPILE`` is not ``0``.

Safety
------
The child is started by :func:`start` (called by :func:`ghvppc.simulate.api.simulate`,
not by campaign workers), never by an import.  It asks the kernel
to kill it when this process exits (``PR_SET_PDEATHSIG``, :mod:`ghvppc._procs`) and
writes nothing but numba's cache files (each written to a temporary file and renamed:
a reader never sees half a file).  If it fails, is killed, or takes longer than
:data:`WAIT_S`, the step compiles here as it would have without it.  Its output goes
to ``/dev/null``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["PLANT_STEP_ARGS", "enabled", "plant_step_signature", "start", "state"]

#: the longest this process waits for the child before compiling the step itself, s
WAIT_S = 300.0
#: poll interval while waiting for the child, s
POLL_S = 0.02

#: the argument types of the loop's ``rk_step(t, x, u, P, D, dt, A, b, c, K, xs, pc,
#: xn)`` call: ``f`` float64, ``1``/``2`` a C-contiguous float64 array of that rank
#: (every array the loop passes is a borrowed C view; a test checks this against the
#: types the loop's call resolves to)
PLANT_STEP_ARGS = "f1112f2112111"

_ROOT = Path(__file__).resolve().parents[2]  # the folder holding the ghvppc package

#: the child (``popen``), whether the loop's step request matched the child's signature
#: (``hit``: True, False or None before any request), and the seconds waited
state: dict[str, Any] = {"popen": None, "hit": None, "waited_s": 0.0, "started": False}


def plant_step_signature() -> tuple[Any, ...]:
    """numba argument types of :data:`PLANT_STEP_ARGS`."""
    from numba import types

    kinds = {
        "f": types.float64,
        "1": types.Array(types.float64, 1, "C"),
        "2": types.Array(types.float64, 2, "C"),
    }
    return tuple(kinds[k] for k in PLANT_STEP_ARGS)


def enabled() -> bool:
    """Whether a cold start may compile in a second process (see the module docstring)."""
    if os.environ.get("GHVPPC_PARALLEL_COMPILE", "1").strip() in ("0", "", "false", "no"):
        return False
    try:
        return len(os.sched_getaffinity(0)) >= 2
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return (os.cpu_count() or 1) >= 2


def _index_path(dispatcher: Any) -> Path | None:
    """The disk-cache index file of ``dispatcher`` (None: not disk-cached)."""
    try:
        return Path(dispatcher._cache._cache_file._index_path)
    except AttributeError:  # NullCache (cache=False) or another numba's internals
        return None


def _cold(dispatcher: Any) -> bool:
    """Whether ``dispatcher`` is disk-cached but has neither a cache index nor a
    compiled signature yet (nothing of it compiled with these sources)."""
    index = _index_path(dispatcher)
    return index is not None and not index.exists() and not dispatcher.signatures


def _leaf() -> tuple[Any, tuple[Any, ...]]:
    """The controllers' aero leaf kernel (``moments_jac_tuple``, all arguments float64)
    and its argument types: the helper compiles it first, as this process's controller
    compile asks for it a few seconds in."""
    from numba import types

    from ghvppc.aero._kernel_generated import moments_jac_tuple

    leaf: Any = moments_jac_tuple
    return leaf, (types.float64,) * leaf.py_func.__code__.co_argcount


def _command() -> list[str]:
    """The child's command line."""
    code = f"from ghvppc.simulate.precompile import _child; _child({os.getpid()})"
    return [sys.executable, "-c", code]


def start() -> bool:
    """Start compiling the plant's RK step in a child process if this is a cold start.

    Idempotent (at most one child per process); returns whether a child was started.
    """
    if state["started"]:
        return False
    state["started"] = True
    if not enabled():
        return False
    from ghvppc.simulate.loop import rk_step as step

    rk_step: Any = step  # a numba dispatcher
    if not _cold(rk_step):
        return False
    env = dict(os.environ)
    path = env.get("PYTHONPATH")
    env["PYTHONPATH"] = str(_ROOT) + (os.pathsep + path if path else "")
    try:
        popen = subprocess.Popen(
            _command(), env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL, cwd=str(_ROOT), close_fds=True,
        )  # fmt: skip
    except OSError:
        return False
    state["popen"] = popen
    cache = rk_step._cache
    original = cache.load_overload

    def _wait_then_load(sig: Any, target_context: Any) -> Any:
        cache.load_overload = original  # one use: later requests go straight to numba
        args = tuple(getattr(sig, "args", sig))
        state["hit"] = args == plant_step_signature()
        if state["hit"]:
            t0 = time.perf_counter()
            _wait(popen, WAIT_S)
            state["waited_s"] = time.perf_counter() - t0
        return original(sig, target_context)

    cache.load_overload = _wait_then_load
    leaf, leaf_sig = _leaf()
    index = _index_path(leaf)
    if index is not None and _cold(leaf):
        leaf_cache = leaf._cache
        leaf_original = leaf_cache.load_overload

        def _wait_for_leaf(sig: Any, target_context: Any) -> Any:
            leaf_cache.load_overload = leaf_original
            if tuple(getattr(sig, "args", sig)) == leaf_sig:
                # the helper writes the leaf's index after its data, then goes on
                end = time.perf_counter() + WAIT_S
                while popen.poll() is None and not index.exists() and time.perf_counter() < end:
                    time.sleep(POLL_S)
            return leaf_original(sig, target_context)

        leaf_cache.load_overload = _wait_for_leaf
    return True


def _wait(popen: subprocess.Popen[bytes], timeout: float) -> None:
    """Wait for ``popen`` to exit; kill it after ``timeout`` seconds."""
    try:
        popen.wait(timeout)
    except subprocess.TimeoutExpired:
        popen.kill()
        popen.wait()


def _child(parent: int) -> None:  # pragma: no cover - runs in the child process
    """The child: die with the parent, compile the plant's step into the disk cache."""
    from ghvppc._procs import set_parent_death_signal

    set_parent_death_signal()
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)
    leaf, leaf_sig = _leaf()
    leaf.compile(leaf_sig)
    from ghvppc.simulate import loop

    step: Any = loop.rk_step  # a numba dispatcher
    step.compile(plant_step_signature())
