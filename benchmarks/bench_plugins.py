"""Third-party controller cost against the built-ins, in one process (prints; not a test).

Usage: ``python benchmarks/bench_plugins.py [--repeat 15] [--scenario faithful-pitch-step]``

Runs, each timed as ``ghvppc.simulate.engine.run(spec)`` after a warm-up (compile
excluded), interleaved A/B/A/B, best of ``--repeat``:

* ``pid`` (built-in: registered like a plugin, its loop disk-cached);
* ``AttitudePD`` (``examples/controllers/attitude_pd.py``, compiled plugin, its
  specialised loop): the ratio the issue asks for (plugin / ``-c pid``);
* ``WrappedPID``: the built-in PID kernels as a plugin (same work as ``pid``, bit-identical
  result): isolates the cost of the plugin mechanism itself;
* ``lqr`` (built-in fixed gain) and the same law as a Python controller
  (:class:`ghvppc.control.protocol.FixedGainController`, bit-identical): the per-step
  cost of a plain-Python controller and its overhead over the compiled loop.

Also prints the one-off compile time of a plugin's specialised loop.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

from ghvppc.control.pid import N_PID_STATE, pid_reset, pid_step

ROOT = Path(__file__).resolve().parents[1]


@njit
def _wrapped_reset(t, x, cmd, dt, CP, CS, MP):
    pid_reset(t, x, cmd, CP, CS, MP)


@njit
def _wrapped_step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
    pid_step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)


class WrappedPID:
    """The built-in PID kernels as a compiled plugin."""

    name = "wrapped-pid"
    state_size = N_PID_STATE
    reset = staticmethod(_wrapped_reset)
    step = staticmethod(_wrapped_step)

    def __init__(self, cp: np.ndarray) -> None:
        self.cp = cp

    def pack(self) -> np.ndarray:
        return self.cp


def _example():
    path = ROOT / "examples" / "controllers" / "attitude_pd.py"
    spec = importlib.util.spec_from_file_location("attitude_pd_bench", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod.AttitudePD


def _best(fn, repeat):
    return min(_time(fn) for _ in range(repeat))


def _time(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--scenario", default="faithful-pitch-step")
    args = ap.parse_args()

    from ghvppc.control.protocol import FixedGainController
    from ghvppc.simulate.api import build_run_spec
    from ghvppc.simulate.engine import run

    sc = args.scenario
    s_pid = build_run_spec(sc, "pid")
    t0 = time.perf_counter()
    s_apd = build_run_spec(sc, _example()())
    s_wrap = build_run_spec(sc, WrappedPID(s_pid.controller_params))
    s_lqr = build_run_spec(sc, "lqr")
    gain = np.array(json.loads(s_lqr.attrs["parameters"])["controller"]["gain"])
    s_py = dataclasses.replace(s_lqr, python_controller=FixedGainController(s_lqr.x0[12:15], gain))
    run(s_pid)
    t0 = time.perf_counter()
    run(s_apd)
    compile_apd = time.perf_counter() - t0
    for s in (s_wrap, s_lqr, s_py):
        run(s)
    np.testing.assert_array_equal(run(s_wrap).x, run(s_pid).x)  # the mechanism changes nothing
    np.testing.assert_array_equal(run(s_py).x, run(s_lqr).x)

    n = s_pid.n_steps
    best = {k: float("inf") for k in ("pid", "apd", "wrap", "lqr")}
    for _ in range(args.repeat):
        for key, spec in (("pid", s_pid), ("apd", s_apd), ("wrap", s_wrap), ("lqr", s_lqr)):
            best[key] = min(best[key], _time(lambda spec=spec: run(spec)))
    py = _best(lambda: run(s_py), max(3, args.repeat // 3))
    print(f"scenario {sc}: {n} steps, best of {args.repeat} (interleaved), compile excluded")
    ms = {k: v * 1e3 for k, v in best.items()}
    us = {k: v / n * 1e6 for k, v in best.items()}
    r_apd = best["apd"] / best["pid"]
    r_wrap = best["wrap"] / best["pid"]
    print(f"  pid (built-in)      {ms['pid']:8.2f} ms {us['pid']:6.2f} us/step")
    print(f"  AttitudePD (plugin) {ms['apd']:8.2f} ms {us['apd']:6.2f} us/step/pid {r_apd:.3f}")
    print(f"  WrappedPID (plugin) {ms['wrap']:8.2f} ms {us['wrap']:6.2f} us/step/pid {r_wrap:.3f}")
    print(f"  lqr (built-in)      {ms['lqr']:8.2f} ms {us['lqr']:6.2f} us/step")
    print(
        f"  lqr as Python ctrl  {py * 1e3:8.2f} ms {py / n * 1e6:6.2f} us/step "
        f"(+{(py - best['lqr']) / n * 1e6:.2f} us/step over compiled; /lqr {py / best['lqr']:.1f})"
    )
    print(f"  first run of AttitudePD (compiles its loop): {compile_apd:.1f} s")


if __name__ == "__main__":
    main()
