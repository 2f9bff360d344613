"""The cold-start helper that compiles the plant's RK step in a second process
(:mod:`ghvppc.simulate.precompile`)."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest
from numba import njit

from ghvppc.simulate import loop, precompile
from ghvppc.simulate.api import build_run_spec
from ghvppc.simulate.engine import LoopBuffers, samples_needed


def test_plant_step_signature_is_the_loops_call():
    """The child compiles the step for exactly the argument types the loop's call
    resolves to (otherwise this process would compile the step again).  A copy of the
    loop whose step is a stub records them, without compiling the plant."""

    @njit
    def stub(t, x, u, p, data, dt, A, b, c, K, xs, work, xout):  # noqa: ARG001
        xout[0] = np.nan  # the loop stops after one step (health check)

    @njit
    def reset(t, x, cmd, dt, CP, CS, MP):  # noqa: ARG001
        pass

    @njit
    def step(t, x, pt, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):  # noqa: ARG001
        pass

    adv = loop.advance.py_func
    advance = njit(inline="always")(
        types.FunctionType(adv.__code__, {**adv.__globals__, "rk_step": stub}, "advance")
    )
    probe = loop.specialise(
        loop.run_loop, "run_loop",
        {"advance": advance, "controller_reset": reset, "controller_step": step},
        "signature_probe", cache=False,
    )  # fmt: skip
    spec = build_run_spec("faithful-pitch-step", "nppc", overrides={"duration": 0.1})
    out = LoopBuffers.allocate(samples_needed(spec))
    P, D, MP = spec.plant.pack(), spec.plant.disturbance_table(), spec.model_plant.pack()
    from ghvppc.integrate.tableaus import get_tableau

    tab = get_tableau(spec.integrator)
    probe(
        spec.x0, spec.t0, spec.dt, spec.n_steps, P, D, tab.A, tab.b, tab.c,
        spec.cmd_times, spec.cmd_values, spec.tau_prefilter,
        spec.controller_params, np.zeros(spec.controller_state_size), MP,
        loop.default_health(), spec.decimation, *out.arrays(),
    )  # fmt: skip
    assert stub.signatures == [precompile.plant_step_signature()]


def test_no_child_when_disabled_or_warm(monkeypatch, tmp_path):
    """``GHVPPC_PARALLEL_COMPILE=0``, or a cache index already there: nothing starts."""
    monkeypatch.setitem(precompile.state, "started", False)
    monkeypatch.setenv("GHVPPC_PARALLEL_COMPILE", "0")
    assert not precompile.enabled()
    assert precompile.start() is False
    monkeypatch.setitem(precompile.state, "started", False)
    monkeypatch.setenv("GHVPPC_PARALLEL_COMPILE", "1")
    index = tmp_path / "index.nbi"
    index.write_bytes(b"")
    monkeypatch.setattr(precompile, "_index_path", lambda d: index)
    assert precompile.start() is False
    assert precompile.state["popen"] is None or precompile.state["popen"].poll() is not None


def test_failed_child_falls_back_to_compiling_here(monkeypatch):
    """A child that fails leaves the step to this process: the first request for the
    step waits for the child, then asks numba's cache as before (one use only)."""
    if not precompile.enabled():
        pytest.skip("one CPU: no second process")
    monkeypatch.setitem(precompile.state, "started", False)
    monkeypatch.setitem(precompile.state, "popen", None)
    monkeypatch.setattr(precompile, "_cold", lambda d: True)
    monkeypatch.setattr(
        precompile, "_command", lambda: [sys.executable, "-c", "raise SystemExit(3)"]
    )
    leaf, _sig = precompile._leaf()
    monkeypatch.setattr(leaf._cache, "load_overload", leaf._cache.load_overload)  # restored
    cache = loop.rk_step._cache
    original = cache.load_overload
    asked = []
    monkeypatch.setattr(cache, "load_overload", lambda sig, ctx: asked.append(sig))
    assert precompile.start() is True
    hook = cache.load_overload
    sig = precompile.plant_step_signature()
    assert hook(sig, None) is None  # waited for the child, then numba's (stubbed) cache
    assert asked == [sig]
    assert precompile.state["popen"].returncode == 3
    assert precompile.state["hit"] is True
    assert cache.load_overload is not hook  # the hook removed itself
    # the leaf kernel's hook: the helper is gone, so no wait; then numba's own load
    leaf_hook = leaf._cache.load_overload
    leaf_hook(_sig, leaf.targetctx)
    assert leaf._cache.load_overload is not leaf_hook
    monkeypatch.setattr(cache, "load_overload", original)
