"""Per-sample cost of the compiled NPPC controller and of its parts (prints figures; not a test).

Usage: ``python benchmarks/bench_controller.py [--repeat 5] [--n 100000]``

Each figure is the best of ``--repeat`` CPU-time measurements (``time.thread_time``)
of a compiled loop of ``--n`` calls, in ns per call.  As in the compiled
``run_loop``, every array the loop hands to a kernel is a borrowed view without a
reference count (:mod:`ghvppc._borrow`), so the figures are those of the kernel,
not of numba's atomics.  The state moves a little each call (time advances by one
sample, an angle by 1e-12 rad) so nothing is hoisted out of the loop.

* ``ismc_step NOVEL``: one whole NPPC sample (affine model, three PPC channels,
  both sliding loops, allocation, limits), at a trimmed faithful-model state with a
  1e-4 rad angle-of-attack error (inside the funnel: no PCR reset), ``t`` running
  over the first 100 s.
* ``affine_model``: ``g_s, f_s, g_f, f_f`` at the measured state.
* ``novel_channel x3``: the PPC part of one sample (PCR update, bounds, T2 at ``e``
  and at 0) for the three channels, each computing its own funnel decays
  (``ismc_step`` shares them between channels with equal exponents, so its PPC part
  costs less than this figure).
* single kernels: ``exp_performance``, ``t2_eval``, ``tanh``.

``--trajectory``: the controller on the states it really sees.  One 100 s
``faithful-reentry`` NPPC run through the compiled loop is recorded; then

* ``ismc_step on the run``: the same 20,001 samples fed to a compiled loop of
  ``ismc_step`` calls (the recorded ``t``, command, command rate and state, with the
  deflections the sample saw, i.e. before its actuator update), its ``u`` and
  diagnostics checked bit for bit against the run's;
* ``in the loop``: the run's loop against the same loop with a *replay* controller that
  reads the recorded commands (the plant, the record and the checks do the same work on
  the same trajectory, checked bit for bit), interleaved; the difference is what the
  controller costs inside the loop, per sample.

The fixed-state figure above is optimistic: on the run, the channels' errors, funnels and
switching arguments differ per sample and per channel (the ``tanh`` of an argument near 1
costs more than of a tiny one), and inside the loop the controller shares the caches and
branch predictors with the plant's step.

Run it against another checkout with ``PYTHONPATH=<checkout>/src`` for
before/after (alternate the two, the VM is shared and noisy).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle BLAS threads spin otherwise
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402


def _best_ns(fn, n, repeat, *args):
    fn(10, *args)
    best = math.inf
    for _ in range(repeat):
        t = time.thread_time()
        fn(n, *args)
        best = min(best, time.thread_time() - t)
    return best / n * 1e9


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--trajectory", action="store_true",
                    help="also time the controller on a recorded faithful-reentry run")  # fmt: skip
    args = ap.parse_args()

    from bench_plant import _setup

    import ghvppc
    from ghvppc._borrow import borrow
    from ghvppc.control.affine import N_AFFINE_SCRATCH, affine_model
    from ghvppc.control.diagnostics import N_DIAG
    from ghvppc.control.ismc import (
        IP_PPC,
        IS_PPC,
        MODE_NOVEL,
        PPC_PARAM_STRIDE,
        PPC_STATE_STRIDE,
        ismc_reset,
        ismc_step,
        novel_channel,
    )
    from ghvppc.control.registry import get_controller
    from ghvppc.ppc.performance import exp_performance
    from ghvppc.ppc.transforms import t2_eval

    @njit
    def many_ismc(n, x, cmd, cd, CP, CS, MP, u, diag):
        x = borrow(x)
        cmd = borrow(cmd)
        cd = borrow(cd)
        CP = borrow(CP)
        CS = borrow(CS)
        MP = borrow(MP)
        u = borrow(u)
        diag = borrow(diag)
        s = 0.0
        for i in range(n):
            t = (i % 20000) * 0.005
            ismc_step(MODE_NOVEL, t, x, cmd, cd, 0.005, CP, CS, MP, u, diag)
            s += u[0]
        return s

    @njit
    def many_affine(n, x, MP, sc, gs, fs, gf, ff):
        x = borrow(x)
        MP = borrow(MP)
        sc = borrow(sc)
        gs = borrow(gs)
        fs = borrow(fs)
        gf = borrow(gf)
        ff = borrow(ff)
        s = 0.0
        for _ in range(n):
            x[6] += 1e-12
            affine_model(x, MP, sc, gs, fs, gf, ff)
            s += gf[0, 0] + fs[0]
        return s

    @njit
    def many_channels(n, e0, CP, CS):
        CP = borrow(CP)
        CS = borrow(CS)
        s = 0.0
        for i in range(n):
            t = (i % 20000) * 0.005
            for c in range(3):
                pp = CP[IP_PPC + c * PPC_PARAM_STRIDE : IP_PPC + (c + 1) * PPC_PARAM_STRIDE]
                ps = CS[IS_PPC + c * PPC_STATE_STRIDE : IS_PPC + (c + 1) * PPC_STATE_STRIDE]
                r = novel_channel(t, e0 * (1.0 + 1e-3 * c), pp, ps)
                s += r[0] + r[1] + r[2] + r[7] + r[8]
        return s

    @njit
    def many_exp(n):
        s = 0.0
        for i in range(n):
            v, d = exp_performance(i * 5e-4, 0.08, 0.004, 2.0)
            s += v + d
        return s

    @njit
    def many_t2(n):
        s = 0.0
        for i in range(n):
            r = t2_eval(1e-3 + i * 1e-12, -0.02, 0.01, 0.08, -0.1, 1e-6)
            s += r[0] + r[1] + r[2]
        return s

    @njit
    def many_tanh(n):
        s = 0.0
        for i in range(n):
            s += math.tanh(0.3 + i * 1e-9)
        return s

    print(f"ghvppc from {Path(ghvppc.__file__).parent}")
    plant, x0, _ = _setup()
    MP = plant.nominal().pack()
    ctl = get_controller("nppc")
    CP = ctl().pack()
    CS = np.zeros(ctl.state_size)
    cmd = x0[6:9].copy()
    cmd[0] += 1e-4
    ismc_reset(MODE_NOVEL, 0.0, x0, cmd, CP, CS)
    CS_ch = CS.copy()
    n, rep = args.n, args.repeat
    ismc_args = (x0.copy(), cmd, np.zeros(3), CP, CS, MP, np.zeros(3), np.zeros(N_DIAG))
    aff_args = (x0.copy(), MP, np.zeros(N_AFFINE_SCRATCH), np.zeros((3, 3)), np.zeros(3))
    aff_args += (np.zeros((3, 3)), np.zeros(3))
    rows = [
        ("ismc_step NOVEL", _best_ns(many_ismc, n // 5, rep, *ismc_args)),
        ("affine_model", _best_ns(many_affine, n, rep, *aff_args)),
        ("novel_channel x3", _best_ns(many_channels, n // 5, rep, -1e-4, CP, CS_ch)),
        ("exp_performance", _best_ns(many_exp, n, rep)),
        ("t2_eval", _best_ns(many_t2, n, rep)),
        ("math.tanh", _best_ns(many_tanh, n, rep)),
    ]
    for name, ns in rows:
        print(f"{name:18s}: {ns:7.1f} ns per call")
    if args.trajectory:
        _trajectory(rep)


def _trajectory(repeat: int) -> None:
    """``--trajectory``: ``ismc_step`` on a recorded run, and its cost inside the loop."""
    from ghvppc._borrow import borrow, keep_alive
    from ghvppc.control.ismc import MODE_NOVEL, ismc_reset, ismc_step
    from ghvppc.simulate import engine
    from ghvppc.simulate.api import build_run_spec
    from ghvppc.simulate.loop import controller_loop, default_health
    from ghvppc.vehicle.layout import S_DE

    spec = build_run_spec("faithful-reentry", "nppc")
    tab = engine.get_tableau(spec.integrator)
    P, D = spec.plant.pack(), spec.plant.disturbance_table()
    MP = (spec.model_plant or spec.plant.nominal()).pack()
    x0 = np.ascontiguousarray(spec.x0, dtype=float)
    CP = np.ascontiguousarray(spec.controller_params, dtype=float)
    nst = int(spec.controller_state_size)
    out = engine.LoopBuffers.allocate(engine.samples_needed(spec))

    def loop_args(cp):
        return (x0, spec.t0, spec.dt, spec.n_steps, P, D, tab.A, tab.b, tab.c,
                np.asarray(spec.cmd_times, float), np.asarray(spec.cmd_values, float),
                spec.tau_prefilter, cp, np.zeros(nst), MP, default_health(), spec.decimation,
                *out.arrays())  # fmt: skip

    run_loop = controller_loop(engine.compiled_kernels(spec.controller))
    saved = run_loop(*loop_args(CP))[0]
    rec = [a[:saved].copy() for a in out.arrays()]
    T, X, CMD, CMDD, U, DG = rec[:6]
    XIN = X.copy()  # the state each sample saw: the deflections before its actuator update
    XIN[0, S_DE : S_DE + 3] = x0[S_DE : S_DE + 3]
    XIN[1:, S_DE : S_DE + 3] = X[:-1, S_DE : S_DE + 3]

    @njit(error_model="numpy")
    def on_run(T, XIN, CMD, CMDD, CP, CS, MP, U_out, D_out, dt):
        CP = borrow(CP)
        CS = borrow(CS)
        MP = borrow(MP)
        owners = (np.empty(XIN.shape[1]), np.zeros(3), np.zeros(D_out.shape[1]),
                  np.empty(3), np.empty(3))  # fmt: skip
        x = borrow(owners[0])
        u = borrow(owners[1])
        d = borrow(owners[2])
        cmd = borrow(owners[3])
        cd = borrow(owners[4])
        for k in range(XIN.shape[1]):
            x[k] = XIN[0, k]
        for j in range(3):
            cmd[j] = CMD[0, j]
        ismc_reset(MODE_NOVEL, T[0], x, cmd, CP, CS)
        for i in range(T.shape[0]):
            for k in range(XIN.shape[1]):
                x[k] = XIN[i, k]
            for j in range(3):
                cmd[j] = CMD[i, j]
                cd[j] = CMDD[i, j]
            for k in range(d.shape[0]):
                d[k] = 0.0
            ismc_step(MODE_NOVEL, T[i], x, cmd, cd, dt, CP, CS, MP, u, d)
            for j in range(3):
                U_out[i, j] = u[j]
            for k in range(d.shape[0]):
                D_out[i, k] = d[k]
        return keep_alive(owners)

    @njit
    def replay_reset(t, x, cmd, dt, CP, CS, MP):
        CS[0] = 0.0

    @njit
    def replay_step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
        k = int(CS[0])
        for j in range(3):
            u_out[j] = CP[3 * k + j]
        CS[0] = k + 1.0

    class Replay:
        name = "replay"
        reset = staticmethod(replay_reset)
        step = staticmethod(replay_step)

    Uh, Dh = np.empty_like(U), np.empty_like(DG)

    def step_on_run():
        on_run(T, XIN, CMD, CMDD, CP, np.zeros(nst), MP, Uh, Dh, spec.dt)

    step_on_run()
    same = np.array_equal(Uh.view(np.int64), U.view(np.int64)) and np.array_equal(
        Dh.view(np.int64), DG.view(np.int64)
    )
    replay_loop = controller_loop(Replay)
    CPR = np.ascontiguousarray(U.ravel())
    replay_loop(*loop_args(CPR))
    same_run = np.array_equal(out.x[:saved], X)
    times: dict[str, list[float]] = {"step": [], "loop": [], "replay": []}
    for _ in range(max(repeat, 3) * 3):
        for key, fn in (("step", step_on_run), ("loop", lambda: run_loop(*loop_args(CP))),
                        ("replay", lambda: replay_loop(*loop_args(CPR)))):  # fmt: skip
            t = time.thread_time()
            fn()
            times[key].append(time.thread_time() - t)
    best = {k: min(v) for k, v in times.items()}
    paired = np.median(np.subtract(times["loop"], times["replay"]))
    print(f"on the recorded faithful-reentry run ({saved} samples; u and diag bit for bit: "
          f"{same}, replayed trajectory bit for bit: {same_run}):")  # fmt: skip
    print(f"ismc_step on the run: {best['step'] / saved * 1e9:7.1f} ns per sample")
    print(f"loop, NPPC          : {best['loop'] * 1e3:7.2f} ms")
    print(f"loop, replayed u    : {best['replay'] * 1e3:7.2f} ms")
    print(f"NPPC in the loop    : {(best['loop'] - best['replay']) / saved * 1e9:7.1f} ns per "
          f"sample (best minus best; median of paired differences "
          f"{paired / saved * 1e9:.1f})")  # fmt: skip


if __name__ == "__main__":
    main()
