"""Is this machine steady enough to time?  The same run, over and over, window by window.

Usage::

    python benchmarks/bench_vm_phases.py [--seconds 30] [--window 1.0] [--clock cpu]

Runs the floor kernel's 100 s run (``benchmarks/floor_kernel.py``: fixed work, no ghvppc
code but the trim) back to back for ``--seconds`` and prints, for each window of
``--window`` seconds, how many runs finished and their median and fastest time, then
the slowest window's median against the fastest's.  ``--clock cpu`` (the default)
times this thread's CPU time, so other work on the machine that takes the core away is
not counted.

Session 10 found phases of a second to several seconds in which the same compiled run
takes up to ~2x its usual CPU time, with this process the only load
(``docs/speed.md``, "Session 10"): the host shares the cores with other guests, and the
guest's CPU clock does not see it.  A ratio is trustworthy when its two sides were
measured in the same phase: alternate them, or check here first (a spread above ~1.1
means wait, or take the median of alternated rounds, as ``bench_speed.py --campaign``
does).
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--window", type=float, default=1.0)
    ap.add_argument("--clock", choices=["wall", "cpu"], default="cpu")
    args = ap.parse_args()
    clock = time.thread_time if args.clock == "cpu" else time.perf_counter
    k = fk.floor()
    x0, u0, G = fk.setup()
    out = np.zeros((fk.N_STEPS + 1, 15))

    def run() -> None:
        k.run(x0, u0, G, x0[6], fk.N_STEPS, out)

    run()  # compile (or load) and warm
    windows: list[list[float]] = []
    start = time.perf_counter()
    edge = start + args.window
    current: list[float] = []
    while True:
        c = clock()
        run()
        current.append(clock() - c)
        now = time.perf_counter()
        if now >= edge:
            windows.append(current)
            current = []
            edge = now + args.window
            if now - start >= args.seconds:
                break
    medians = []
    for k, w in enumerate(windows):
        med = statistics.median(w)
        medians.append(med)
        print(f"window {k + 1:3d}: {len(w):4d} runs, median {med * 1e3:7.2f} ms, "
              f"fastest {min(w) * 1e3:7.2f} ms")  # fmt: skip
    print(f"slowest window's median / fastest window's: {max(medians) / min(medians):.2f} "
          f"({args.clock} time; above ~1.1 the machine's speed changes)")  # fmt: skip


if __name__ == "__main__":
    main()
