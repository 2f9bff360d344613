"""Two trajectories interleaved in one thread: does the floor kernel gain throughput?

Usage::

    python benchmarks/bench_interleave.py [--repeat 9] [--inline]

``../shared/notes/speed-limit.md`` names "several trajectories interleaved per thread"
as an untried next step for campaigns: if the plant's step were bound by the latency
of its dependency chains (state -> Mach -> polynomial -> forces -> rates, stage after
stage), two independent runs advanced in lockstep would let the out-of-order core
overlap one run's chain with the other's.  This compiles, from the floor kernel's own
generated helpers (``benchmarks/floor_kernel.py``: the same fold, polynomial and
derivative functions), a loop that advances two runs in lockstep -- both controllers,
both folds, then each RK4 stage of run A followed by the same stage of run B -- and
times it against the two runs one after the other, CPU time of this thread, in
alternation.  Both trajectories are checked equal, bit for bit, to the single runs'
(the interleaving changes no arithmetic).  ``--inline`` builds the variant whose
helpers are inlined into the loop (one function body: the compiler itself may then
interleave the two runs' instructions).

Prints the median times and their ratio (> 1: interleaving is faster).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import floor_kernel as fk  # noqa: E402

#: the floor's ``_run`` for two states in lockstep (same operations per run, in order; the
#: feedback and actuator sample as one inlined helper, called for each state)
_PAIR_SOURCE = """
@njit(inline="always")
def _feedback(x, de, da, dr, g, u0, alpha_cmd, step_max):
    z0 = x[6] - alpha_cmd
    z1, z2, z3, z4, z5 = x[7], x[8], x[9], x[10], x[11]
    g00, g01, g02, g03, g04, g05, g10, g11, g12, g13, g14, g15, g20, g21, g22, g23, g24, g25 = g
    ue = u0[0] + g00 * z0 + g01 * z1 + g02 * z2 + g03 * z3 + g04 * z4 + g05 * z5
    ua = u0[1] + g10 * z0 + g11 * z1 + g12 * z2 + g13 * z3 + g14 * z4 + g15 * z5
    ur = u0[2] + g20 * z0 + g21 * z1 + g22 * z2 + g23 * z3 + g24 * z4 + g25 * z5
    de = _clip(de + _clip(_clip(ue, -LIMIT, LIMIT) - de, -step_max, step_max), -LIMIT, LIMIT)
    da = _clip(da + _clip(_clip(ua, -LIMIT, LIMIT) - da, -step_max, step_max), -LIMIT, LIMIT)
    dr = _clip(dr + _clip(_clip(ur, -LIMIT, LIMIT) - dr, -step_max, step_max), -LIMIT, LIMIT)
    return de, da, dr


def run_pair(x0, y0, u0, G, alpha_cmd, n_steps, outa, outb):
    WA = np.empty(N_MONO * N_COL)
    WB = np.empty(N_MONO * N_COL)
    for k in range(N_MONO * N_COL):
        WA[k] = W0[k]
        WB[k] = W0[k]
    wa = _handle(WA)
    wb = _handle(WB)
    x = (x0[0], x0[1], x0[2], x0[3], x0[4], x0[5], x0[6], x0[7], x0[8], x0[9], x0[10], x0[11])
    y = (y0[0], y0[1], y0[2], y0[3], y0[4], y0[5], y0[6], y0[7], y0[8], y0[9], y0[10], y0[11])
    de, da, dr = x0[12], x0[13], x0[14]
    ee, ea, er = y0[12], y0[13], y0[14]
    g = (G[0, 0], G[0, 1], G[0, 2], G[0, 3], G[0, 4], G[0, 5],
         G[1, 0], G[1, 1], G[1, 2], G[1, 3], G[1, 4], G[1, 5],
         G[2, 0], G[2, 1], G[2, 2], G[2, 3], G[2, 4], G[2, 5])
    u = (u0[0], u0[1], u0[2])
    half = 0.5 * DT
    h6 = DT / 6.0
    step_max = RATE * DT
    for k in range(n_steps + 1):
        de, da, dr = _feedback(x, de, da, dr, g, u, alpha_cmd, step_max)
        ee, ea, er = _feedback(y, ee, ea, er, g, u, alpha_cmd, step_max)
        for j in range(12):
            outa[k, j] = x[j]
            outb[k, j] = y[j]
        outa[k, 12] = de
        outa[k, 13] = da
        outa[k, 14] = dr
        outb[k, 12] = ee
        outb[k, 13] = ea
        outb[k, 14] = er
        if k == n_steps:
            break
        _fold(wa, de, da, dr)
        _fold(wb, ee, ea, er)
        ka = _derivative(x, wa, de, da, dr)
        kb = _derivative(y, wb, ee, ea, er)
        acca = ka
        accb = kb
        ka = _derivative(_axpy(x, half, ka), wa, de, da, dr)
        kb = _derivative(_axpy(y, half, kb), wb, ee, ea, er)
        acca = _axpy(acca, 2.0, ka)
        accb = _axpy(accb, 2.0, kb)
        ka = _derivative(_axpy(x, half, ka), wa, de, da, dr)
        kb = _derivative(_axpy(y, half, kb), wb, ee, ea, er)
        acca = _axpy(acca, 2.0, ka)
        accb = _axpy(accb, 2.0, kb)
        ka = _derivative(_axpy(x, DT, ka), wa, de, da, dr)
        kb = _derivative(_axpy(y, DT, kb), wb, ee, ea, er)
        acca = _add(acca, ka)
        accb = _add(accb, kb)
        x = _axpy(x, h6, acca)
        y = _axpy(y, h6, accb)
    WA[0] = WA[0]  # keeps the arrays alive until here (bare pointers into them)
    WB[0] = WB[0]
    return 0
"""


def build_pair(inline: bool = False) -> tuple[object, object]:
    """The floor kernel (one variant) and its two-run lockstep loop, compiled alike."""
    kernel = fk.build(inline=inline)
    scope = dict(vars(fk))
    scope.update(_handle=fk._address, _fold=kernel.fold, _derivative=kernel.derivative)
    # the loop's source is the constant above, never user input; its helper is a global of it
    exec(compile(_PAIR_SOURCE, "<bench_interleave run_pair>", "exec"), scope)  # noqa: S102
    with fk._slp_vectorize(True):
        pair = fk.njit(scope["run_pair"])
    return kernel, pair


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--inline", action="store_true", help="the inlined-helpers variant")
    args = ap.parse_args()
    kernel, pair = build_pair(args.inline)
    x0, u0, G = fk.setup()
    y0 = x0.copy()
    y0[6] += 1e-4  # another trajectory of the same cost
    n = fk.N_STEPS
    ra, rb, oa, ob = (np.empty((n + 1, 15)) for _ in range(4))

    def singles() -> None:
        kernel.run(x0, u0, G, x0[6], n, ra)
        kernel.run(y0, u0, G, x0[6], n, rb)

    def paired() -> None:
        pair(x0, y0, u0, G, x0[6], n, oa, ob)

    singles()
    paired()
    if not (np.array_equal(oa, ra) and np.array_equal(ob, rb)):
        raise SystemExit("the interleaved trajectories differ from the single runs")
    t_single, t_pair = [], []
    for _ in range(args.repeat):
        for fn, acc in ((singles, t_single), (paired, t_pair)):
            t = time.thread_time()
            fn()
            acc.append(time.thread_time() - t)
    s, p = statistics.median(t_single), statistics.median(t_pair)
    print(f"floor kernel{' (inlined helpers)' if args.inline else ''}, two 100 s runs, "
          f"CPU time, median of {args.repeat}:")  # fmt: skip
    print(f"  one after the other : {1e3 * s:8.2f} ms (best {1e3 * min(t_single):.2f})")
    print(f"  interleaved         : {1e3 * p:8.2f} ms (best {1e3 * min(t_pair):.2f})")
    print(
        f"  throughput ratio    : {s / p:8.3f} (> 1: interleaving is faster); "
        "trajectories identical"
    )


if __name__ == "__main__":
    main()
