"""glibc's pow/exp cores (``ghvppc._libm``) against numba's ``**`` / ``math.exp``, in one
process (prints figures; not a test).

Usage: ``python benchmarks/bench_libm.py [--repeat 30] [--n 50000]``

numba binds ``pow``/``exp`` to its helper library's trampolines, which jump to glibc's
SVID-compatible wrappers (``pow@GLIBC_2.2.5``); ``ghvppc._libm`` binds the cores the
wrappers call.  Timed here, interleaved, best of ``--repeat`` CPU-time measurements of a
compiled loop over ``--n`` altitudes, ns per call:

* the US76 evaluation (``density_and_sound_speed_inline``'s body, as the plant calls it
  at every RK stage) in gradient layers (``pow``) and in the 11-20 km isothermal layer
  (``exp``), with the package's bound cores and with numba's own functions (the same
  source, ``**`` and ``math.exp``);
* ``exp_decay`` (the controller's funnel decay, ``x >= ln 2``: the ``exp`` branch).

Each pair's results are checked bit for bit.  Which binding applies is printed
(``ghvppc._libm.BOUND``: ``numba`` on a libc without the cores; both columns then time the
same functions).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from numba import njit

from ghvppc import _libm
from ghvppc.atmosphere import us76
from ghvppc.ppc.performance import exp_decay

_LN2 = math.log(2.0)


@njit(cache=False, inline="always")
def _numba_core(h):
    """``us76._atmosphere_core`` with numba's ``**`` / ``math.exp`` (main before ``_libm``)."""
    i, lapse, t_base, dh, t = us76._layer_temperature(h)
    expo = us76._EXPO_A[i]
    ratio = math.exp(-expo * dh) if lapse == 0.0 else (t_base / t) ** expo
    p = us76._PB_A[i] * ratio
    return p / (us76.R_AIR * t), us76._sound_speed_of(t)


@njit(cache=False)
def _loop_ours(hs):
    s = 0.0
    for j in range(hs.size):
        rho, a = us76.density_and_sound_speed_inline(hs[j])
        s += rho * a
    return s


@njit(cache=False)
def _loop_numba(hs):
    s = 0.0
    for j in range(hs.size):
        rho, a = _numba_core(hs[j])
        s += rho * a
    return s


@njit(cache=False)
def _decay_ours(xs):
    s = 0.0
    for j in range(xs.size):
        d, r = exp_decay(xs[j])
        s += d - r
    return s


@njit(cache=False)
def _decay_numba(xs):
    s = 0.0
    for j in range(xs.size):
        d = math.exp(-xs[j])  # exp_decay's branch for x >= ln 2, with numba's exp
        s += d - (1.0 - d)
    return s


def _best_ns(fns, arg, repeat):
    best = [math.inf] * len(fns)
    for _ in range(repeat):
        for k, fn in enumerate(fns):
            t = time.thread_time()
            fn(arg)
            best[k] = min(best[k], time.thread_time() - t)
    return [b / arg.size * 1e9 for b in best]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--n", type=int, default=50_000)
    args = ap.parse_args()
    rng = np.random.default_rng(7)
    grad = rng.uniform(21000.0, 80000.0, 4 * args.n)
    grad = grad[(grad < 32000.0) | (grad > 51000.0)][: args.n]  # gradient layers: pow
    iso = rng.uniform(11500.0, 19500.0, args.n)  # isothermal: exp
    xs = rng.uniform(_LN2, 30.0, args.n)
    print(f"bound: {_libm.BOUND}")
    cases = (("US76, gradient layers (pow)", _loop_ours, _loop_numba, grad),
             ("US76, isothermal layer (exp)", _loop_ours, _loop_numba, iso),
             ("exp_decay, x >= ln 2 (exp)", _decay_ours, _decay_numba, xs))  # fmt: skip
    for name, ours, theirs, arg in cases:
        same = ours(arg).hex() == theirs(arg).hex()
        t_ours, t_numba = _best_ns((ours, theirs), arg, args.repeat)
        print(f"{name:30s}: numba {t_numba:6.2f} ns, bound cores {t_ours:6.2f} ns "
              f"({t_ours - t_numba:+.2f} ns, {t_ours / t_numba:.3f} x; "
              f"bit for bit: {same})")  # fmt: skip


if __name__ == "__main__":
    main()
