"""ghvppc._jit: a kernel loads from the disk cache without numba's registry refresh,
numba's inliner fix is applied when something first compiles, and a user's own
functions keep numba's behaviour (fresh interpreters: earlier tests' compilations
and imports would hide what a new process does)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from numba.core import caching

from ghvppc import _jit

# a ghvppc kernel (cached, called from Python), a user's cached function, and a user's
# function compiled after the cached load (it needs the registries the load skipped)
_CODE = """
import json, sys
import numpy as np
from numba import njit
from numba.core import caching
from ghvppc import _jit
from ghvppc.actuators.servo import clip
import mine
before = _jit._state["shared"]
out = [clip(3.0, 0.0, 1.0), clip(-2.0, 0.0, 1.0), clip(0.25, 0.0, 1.0)]
hits = sum(clip.stats.cache_hits.values())
no_registries = "numba.np.arraymath" not in sys.modules
mine_out = mine.twice(1.5)
user = njit(lambda n: np.sum(np.arange(n) * 2.0))
print(json.dumps({
    "shared_before": before, "clip": out, "hits": hits, "no_registries": no_registries,
    "ours": type(clip._cache).__name__, "mine": type(mine.twice._cache) is caching.FunctionCache,
    "mine_out": mine_out, "mine_hits": sum(mine.twice.stats.cache_hits.values()),
    "user": user(4), "shared_after": _jit._state["shared"],
    "inline_ir_replaced": hasattr(
        __import__("numba.core.inline_closurecall", fromlist=["x"]).InlineWorker.inline_ir,
        "__wrapped__"),
}))
"""


def _fresh(tmp_path: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["GHVPPC_CACHE_DIR"] = str(tmp_path / "ghv")
    user = tmp_path / "user"
    user.mkdir(exist_ok=True)
    (user / "mine.py").write_text(
        "from numba import njit\n\n@njit(cache=True)\ndef twice(x):\n    return 2.0 * x\n"
    )
    env["PYTHONPATH"] = str(user) + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run(
        [sys.executable, "-c", _CODE], capture_output=True, text=True, check=True, env=env
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_cached_kernel_loads_without_the_registry_refresh(tmp_path):
    cold = _fresh(tmp_path)  # compiles clip and twice into the (empty) caches
    warm = _fresh(tmp_path)  # loads both
    for res in (cold, warm):
        assert res["clip"] == [1.0, 0.0, 0.25]
        assert res["mine_out"] == 3.0
        assert res["user"] == 12.0  # compiled after the cached load: registries loaded then
        assert res["ours"] == "_LoadWithoutRefresh"
        assert res["mine"] is True  # the user's function keeps numba's own cache class
        # numba's inliner fix: not applied by importing the kernels, applied once
        # anything compiles (here the user's lambda at the latest)
        assert res["shared_before"] is None
        assert res["shared_after"] is True
        assert res["inline_ir_replaced"] is True
    assert cold["hits"] == 0 and cold["mine_hits"] == 0
    assert warm["hits"] == 1 and warm["mine_hits"] == 1
    # the warm process ran clip from the cache before anything compiled: numba's
    # typing/lowering registries (numba.np.arraymath among them) were not loaded
    assert warm["no_registries"] is True
    assert cold["no_registries"] is False  # the compile loaded them (the test can fail)


def test_a_failing_fast_load_falls_back_to_numbas_own(monkeypatch):
    calls = []

    def numbas(self, sig, target_context):
        calls.append(sig)
        return "numba's"

    def broken(self, sig, target_context):
        raise OSError("unreadable cache file")

    monkeypatch.setattr(caching.Cache, "load_overload", numbas)
    cache = object.__new__(_jit._LoadWithoutRefresh)
    monkeypatch.setattr(cache, "_load_overload", broken.__get__(cache), raising=False)
    from numba.core.registry import cpu_target

    assert cache.load_overload("sig", cpu_target.target_context) == "numba's"
    # a miss (nothing cached for the signature) goes the same way: numba then compiles
    monkeypatch.setattr(cache, "_load_overload", lambda sig, ctx: None, raising=False)
    assert cache.load_overload("sig2", cpu_target.target_context) == "numba's"
    assert calls == ["sig", "sig2"]


@pytest.mark.parametrize("bare", [True, False])
def test_njit_returns_numbas_dispatcher_with_the_fast_cache(bare):
    def f(x):
        return x + 1.0

    disp = _jit.njit(f) if bare else _jit.njit(cache=False)(f)
    assert disp.py_func is f
    assert disp(1.0) == 2.0
    # without cache=True numba's NullCache stays (nothing to load)
    assert type(disp._cache) is caching.NullCache


def test_the_cache_folder_is_checked_once_per_folder(monkeypatch, tmp_path):
    from ghvppc import _jitcache
    from ghvppc.actuators import servo

    impl = vars(caching).get("CacheImpl") or vars(caching)["_CacheImpl"]
    ours = [c for c in impl._locator_classes if c.__name__ == "GhvppcCacheLocator"]
    if not ours:
        pytest.skip("ghvppc's cache placement is not installed (NUMBA_CACHE_DIR set?)")
    checks: list[str] = []
    fail = {"on": True}

    def numbas_check(self):
        checks.append(self.get_cache_path())
        if fail["on"]:
            raise OSError("read-only")

    monkeypatch.setattr(caching._CacheLocator, "ensure_cache_path", numbas_check)
    monkeypatch.setattr(_jitcache, "_checked", set())
    funcs = [servo.clip.py_func, servo.servo_rates.py_func]  # one source folder
    # a folder that fails is not remembered: numba then tries its own locators
    for fn in funcs:
        assert ours[0].from_function(fn, fn.__code__.co_filename) is None
    assert len(checks) == 2
    fail["on"] = False
    for fn in funcs:
        assert ours[0].from_function(fn, fn.__code__.co_filename) is not None
    assert len(checks) == 3 and len(set(checks)) == 1  # checked once, then remembered
