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


if __name__ == "__main__":
    main()
