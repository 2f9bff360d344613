"""Issue #9 figures in one process: plant-only run, NPPC reentry run, derivative cost.

Usage: ``python benchmarks/bench_speed.py [--repeat 7]``

Prints, best of ``--repeat`` after a warm-up (cached JIT):

* the 100 s (20,000-step RK4) plant-only run of ``bench_plant.py`` (fixed LQR
  feedback at the trim);
* the 100 s ``faithful-reentry`` NPPC run through :func:`ghvppc.simulate`;
* the compiled plant derivative in ns per call;

as ratios to the plant-only run of this process and to the reference floor of
``../shared/notes/speed-limit.md`` (8.3-8.9 ms, 111 ns per derivative, measured on
this project's VM; the floor kernel itself is not rebuilt here, so that ratio uses
the note's figure, not a same-process run).  Run it against another checkout with
``PYTHONPATH=<checkout>/src python benchmarks/bench_speed.py`` for before/after.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle BLAS threads spin otherwise


sys.path.insert(0, str(Path(__file__).resolve().parent))

#: the note's reference floor on this VM (median of 8.3-8.9 ms; 111 ns/derivative)
FLOOR_RUN_S = 8.6e-3
FLOOR_DERIV_S = 111e-9


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()

    from bench_plant import _best, _setup, _spec, derivative_seconds

    import ghvppc
    from ghvppc.simulate.engine import run

    print(f"ghvppc from {Path(ghvppc.__file__).parent}")
    plant, x0, CP = _setup()
    spec = _spec(plant, x0, CP)
    run(spec)
    plant_s = _best(lambda: run(spec), args.repeat)

    ghvppc.simulate("faithful-reentry", "nppc")
    nppc_s = _best(lambda: ghvppc.simulate("faithful-reentry", "nppc"), args.repeat)

    d_s = derivative_seconds(plant, x0, 500_000)

    print(f"plant-only 100 s run : {plant_s * 1e3:7.2f} ms = 1.00 x plant-only "
          f"= {plant_s / FLOOR_RUN_S:4.2f} x floor")  # fmt: skip
    print(f"NPPC faithful-reentry: {nppc_s * 1e3:7.2f} ms = {nppc_s / plant_s:4.2f} x plant-only "
          f"= {nppc_s / FLOOR_RUN_S:4.2f} x floor (goal <= 2 x floor)")  # fmt: skip
    share = 4 * spec.n_steps * d_s / plant_s
    print(f"plant derivative     : {d_s * 1e9:7.0f} ns = {d_s / FLOOR_DERIV_S:4.2f} x floor; "
          f"4 x {spec.n_steps} calls = {share:.0%} of the plant run")  # fmt: skip


if __name__ == "__main__":
    main()
