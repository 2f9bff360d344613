"""Issue #9 figures in one process, each as a ratio to the floor measured in the same run.

Usage: ``python benchmarks/bench_speed.py [--repeat 7] [--compile] [--campaign N]``

The floor is ``benchmarks/floor_kernel.py``: the reference kernel of
``../shared/notes/speed-limit.md`` rebuilt (same plant, RK4 at 0.005 s, 100 s, fixed
LQR feedback; its trajectory equals ghvppc's plant-only run to round-off).  It is
compiled and timed here, interleaved with ghvppc's runs (round ``i`` times the floor,
the plant-only run and the NPPC run one after the other; best of ``--repeat`` rounds),
so a busy machine slows all of them alike (``--clock cpu`` times the thread's CPU
time instead of wall time: descheduling on a loaded machine is then not counted).
Printed:

* the floor's 100 s run, and the note's quoted 8.6 ms (a sanity line: on an idle VM
  the two agree; if the same-process floor is much slower, the machine is busy);
* the 100 s (20,000-step RK4) plant-only run of ``bench_plant.py`` (fixed LQR
  feedback at the trim: the same work as the floor);
* the 100 s ``faithful-reentry`` NPPC run through :func:`ghvppc.simulate`
  (goal: <= 2 x floor);
* the compiled plant derivative, ns per call, against the floor's derivative;
* ``--compile``: the first ``ghvppc.simulate("faithful-pitch-step", "nppc")`` with an
  empty cache, import included (subprocess), against the floor's compile from
  nothing (goal: <= 5 x);
* ``--campaign N``: ``ghvppc campaign faithful-reentry --controllers nppc --runs N``
  (default executor, warm cache, wall time of the CLI) against N floor runs under
  ``prange`` on 2 threads (goal for N = 1000: <= 10 s).  ``--campaign-rounds R``
  (default 3) alternates the two R times, floor first and last, and gives each
  campaign's ratio against the mean of the floor runs just before and after it: this
  VM has slow phases of seconds in which everything runs up to ~2x slower (even in
  thread CPU time; docs/speed.md, session 10), so a ratio against a floor measured
  minutes apart can be off by that much.  The median round is the figure (the best one is
  biased low when a phase slows a floor run); all are shown.

Run it against another checkout with ``PYTHONPATH=<checkout>/src python
benchmarks/bench_speed.py`` for before/after (the floor does not depend on ghvppc's
source except for the trim and the gains).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle BLAS threads spin otherwise


sys.path.insert(0, str(Path(__file__).resolve().parent))

#: the note's quoted floor on this VM (median of 8.3-8.9 ms), printed as a sanity line
NOTE_FLOOR_RUN_S = 8.6e-3


def _timed(fn) -> tuple[float, float]:
    """``(wall, cpu)`` seconds of ``fn()`` (cpu: this thread's CPU time)."""
    t, c = time.perf_counter(), time.thread_time()
    fn()
    return time.perf_counter() - t, time.thread_time() - c


def _first_simulate_seconds() -> float:
    """Wall seconds of ``import ghvppc; ghvppc.simulate(faithful-pitch-step, nppc)``, cold."""
    code = (
        "import time; t = time.perf_counter(); import ghvppc; "
        "ghvppc.simulate('faithful-pitch-step', 'nppc'); print(time.perf_counter() - t)"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, GHVPPC_CACHE_DIR=cache)
        res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True)  # fmt: skip
    return float(res.stdout.strip().splitlines()[-1])


def _campaign_seconds(n_runs: int) -> float:
    """Wall seconds of the NPPC ``faithful-reentry`` campaign CLI (default executor)."""

    def cmd(runs: int, out: Path) -> list[str]:
        return [sys.executable, "-m", "ghvppc.cli.main", "campaign", "faithful-reentry",
                "--controllers", "nppc", "--runs", str(runs), "--seed", "1",
                "--out", str(out), "--quiet"]  # fmt: skip

    with tempfile.TemporaryDirectory() as tmp:
        # warm the cache with a tiny campaign first (the figure is for a warm cache)
        subprocess.run(cmd(2, Path(tmp) / "warm"), check=True, capture_output=True)
        t = time.perf_counter()
        subprocess.run(cmd(n_runs, Path(tmp) / "c"), check=True, capture_output=True)
        return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--clock", choices=["wall", "cpu"], default="wall",
                    help="cpu: the thread's CPU time (a busy machine's descheduling not "
                    "counted) for the three runs")  # fmt: skip
    ap.add_argument("--compile", action="store_true", help="also the cold first-run figure")
    ap.add_argument("--campaign", type=int, default=0, metavar="N",
                    help="also the N-run campaign vs N floor runs under prange")  # fmt: skip
    ap.add_argument("--campaign-rounds", type=int, default=3, metavar="R",
                    help="campaigns alternated with floor runs (each ratio against its "
                    "neighbours)")  # fmt: skip
    ap.add_argument("--controllers", default="ppc,dsmc,pid,lqr", metavar="A,B",
                    help="the other controllers timed on faithful-reentry in the same rounds "
                    "(comma list; '' for none)")  # fmt: skip
    args = ap.parse_args()

    import floor_kernel as fk
    import numpy as np
    from bench_plant import _setup, _spec, derivative_seconds

    import ghvppc
    from ghvppc.simulate.engine import run

    print(f"ghvppc from {Path(ghvppc.__file__).parent}")
    plant, x0, CP = _setup()
    spec = _spec(plant, x0, CP)
    floor = fk.floor()
    fx0, fu0, fG = fk.setup()
    fout = np.zeros((fk.N_STEPS + 1, 15))

    def floor_run() -> None:
        floor.run(fx0, fu0, fG, fx0[6], fk.N_STEPS, fout)

    def nppc_run() -> None:
        ghvppc.simulate("faithful-reentry", "nppc")

    others = [c for c in args.controllers.split(",") if c]

    def other_run(name: str):
        return lambda: ghvppc.simulate("faithful-reentry", name)

    floor_run()
    run(spec)
    nppc_run()
    for c in others:
        other_run(c)()
    col = 1 if args.clock == "cpu" else 0
    w_floor, w_plant, w_nppc = [], [], []
    w_other: dict[str, list[tuple[float, float]]] = {c: [] for c in others}
    for _ in range(args.repeat):
        w_floor.append(_timed(floor_run))
        w_plant.append(_timed(lambda: run(spec)))
        w_nppc.append(_timed(nppc_run))
        for c in others:
            w_other[c].append(_timed(other_run(c)))
    t_floor = [t[col] for t in w_floor]
    floor_s = min(t_floor)
    plant_s = min(t[col] for t in w_plant)
    nppc_s = min(t[col] for t in w_nppc)
    plant_wall = min(t[0] for t in w_plant)

    fd_s = fk.floor_derivative_seconds(500_000)
    d_s = derivative_seconds(plant, x0, 500_000)

    print(f"floor 100 s run      : {floor_s * 1e3:7.2f} ms = 1.00 x floor "
          f"(median {np.median(t_floor) * 1e3:.2f} ms of {args.repeat}; {args.clock} "
          "time)")  # fmt: skip
    print(f"  sanity: the note's quoted floor is {NOTE_FLOOR_RUN_S * 1e3:.1f} ms; this "
          f"process measured {floor_s / NOTE_FLOOR_RUN_S:4.2f} x that")  # fmt: skip
    print(f"plant-only 100 s run : {plant_s * 1e3:7.2f} ms = {plant_s / floor_s:4.2f} x floor "
          "(same work as the floor)")  # fmt: skip
    print(f"NPPC faithful-reentry: {nppc_s * 1e3:7.2f} ms = {nppc_s / floor_s:4.2f} x floor "
          f"= {nppc_s / plant_s:4.2f} x plant-only (goal <= 2 x floor)")  # fmt: skip
    for c in others:
        c_s = min(t[col] for t in w_other[c])
        print(f"{c.upper():4s} faithful-reentry: {c_s * 1e3:7.2f} ms = "
              f"{c_s / floor_s:4.2f} x floor = {c_s / plant_s:4.2f} x plant-only")  # fmt: skip
    share = 4 * spec.n_steps * d_s / plant_wall
    print(f"plant derivative     : {d_s * 1e9:7.0f} ns = {d_s / fd_s:4.2f} x the floor's "
          f"{fd_s * 1e9:.0f} ns (wall); 4 x {spec.n_steps} calls = {share:.0%} of the plant "
          "run")  # fmt: skip

    if args.compile:
        f_c = fk.floor_compile_seconds()
        g_c = _first_simulate_seconds()
        print(f"first simulate, empty cache (import incl.): {g_c:6.2f} s = {g_c / f_c:4.2f} x "
              f"the floor's compile from nothing ({f_c:.2f} s) (goal <= 5 x)")  # fmt: skip
    if args.campaign:
        n = args.campaign
        rounds = max(1, args.campaign_rounds)
        floors = [fk.floor_prange_seconds(n)]
        campaigns: list[float] = []
        for _ in range(rounds):
            campaigns.append(_campaign_seconds(n))
            floors.append(fk.floor_prange_seconds(n))
        ratios = [g / (0.5 * (floors[i] + floors[i + 1])) for i, g in enumerate(campaigns)]
        for i, (g, r) in enumerate(zip(campaigns, ratios, strict=True)):
            print(
                f"  round {i + 1}: prange floor {floors[i]:.2f} s, campaign {g:.2f} s = "
                f"{r:4.2f} x the floor runs around it, floor after {floors[i + 1]:.2f} s"
            )
        # the median round: the VM's phases move the floor and the campaign apart, so the
        # lowest ratio is biased low (a floor measured in a slow phase), the highest high
        mid = sorted(range(rounds), key=ratios.__getitem__)[rounds // 2]
        print(f"campaign NPPC faithful-reentry, {n} runs (CLI wall, warm): "
              f"{campaigns[mid]:6.2f} s = {ratios[mid]:4.2f} x {n} floor runs under prange, "
              f"2 threads ({0.5 * (floors[mid] + floors[mid + 1]):.2f} s; the median of "
              f"{rounds} rounds, {min(ratios):.2f}-{max(ratios):.2f}x; fastest campaign "
              f"{min(campaigns):.2f} s)")  # fmt: skip


if __name__ == "__main__":
    main()
