"""Campaign throughput: per-run overhead by stage, executors, and the 1,000-run command.

Usage::

    python benchmarks/bench_campaign.py [--runs 200] [--stage-runs 10] [--cli 1000]
                                        [--scenario faithful-reentry] [--controller nppc]
                                        [--workers 2] [--skip dask,pool1] [--repeat 1]

Prints (every figure measured in this invocation, so they compare with each other):

1. **Per run, by stage**, in this process with a warm JIT cache, as CPU time of
   this thread (``time.thread_time``: what the stage costs, not what other
   processes on a shared machine took from it): draw
   (SeedSequence + variates), spec build, the compiled kernel (``run_loop`` alone,
   timed by wrapping it), the rest of the simulation call (argument packing, result
   views), flags + metrics, series extraction, row assembly, and the driver's share:
   Parquet part + netCDF series file per batch, the final ``runs.parquet``; divided
   per run.  The same metrics through the xarray path
   (``ScenarioResult.metrics()``) are timed too, as the before/after of the
   compiled metrics.
2. **Executors**: the same campaign (``paper-reentry`` dispersions, series every
   0.1 s, no summary/plots) at ``--runs`` and ``--runs // 4`` runs with each
   executor; the two walls give a start-up and a per-run cost, and the
   extrapolated 1,000-run wall.  Every executor must produce the identical table.
3. ``--cli N``: the command the speed goal is about, ``ghvppc campaign SCENARIO
   --controllers CONTROLLER --runs N`` (default executor, summary and plots
   included), as a subprocess, wall time; with ``--cli-executors`` also each
   ``--executor``.

Ratios: the kernel-only wall (``N x kernel / cores``), the reference floor of
``../shared/notes/speed-limit.md`` (1,000 runs in 4.6 s, prange x2) and the 10 s bar.
On a shared machine compare figures of the same invocation only (the load average
is printed).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

#: ../shared/notes/speed-limit.md: 1,000 runs of the reference kernel, prange, 2 threads
FLOOR_1000_S = 4.6
#: issue #9: 1,000 runs on 2 cores, default executor
BAR_1000_S = 10.0


def _spec(
    scenario: str, controller: str, runs: int, batch_size: int | None = None, record: str = ""
) -> Any:
    """The campaign; ``record="full"``: its runs record every group (as before the summary
    record: the same table)."""
    from ghvppc.campaign.cases import ScenarioCase
    from ghvppc.campaign.dispersions import load_dispersions
    from ghvppc.campaign.runner import CampaignSpec
    from ghvppc.campaign.worker import SeriesSpec
    from ghvppc.scenarios.loader import load_scenario

    class FullRecordCase(ScenarioCase):
        record = "full"

    disp = load_dispersions("paper-reentry")
    kind = FullRecordCase if record == "full" else ScenarioCase
    case = kind(load_scenario(scenario), disp)
    return CampaignSpec(case, (controller,), runs, 2024, disp, series=SeriesSpec(every=0.1),
                        batch_size=batch_size)  # fmt: skip


def stage_costs(spec: Any, n: int = 10, batch: int | None = None) -> dict[str, float]:
    """Seconds per run of each stage (warm; the first run is discarded)."""
    import ghvppc.simulate.engine as engine
    from ghvppc.campaign.draws import draw_run
    from ghvppc.campaign.runner import build_manifest, default_batch_size
    from ghvppc.campaign.storage import CampaignStore
    from ghvppc.campaign.worker import (
        BatchOutput,
        _base_row,
        _series_of,
        case_record,
        evaluate_result,
        series_grid,
        simulate_view,
    )
    from ghvppc.simulate.api import ScenarioResult

    batch = batch or default_batch_size(1000, 2)
    case, ctrl = spec.case, spec.controllers[0]
    grid = series_grid(*case.timing(), spec.series.every)
    kernel = [0.0]
    kernel_full = [0.0]
    real_loop = engine.compiled_loop

    def timed_loop(controller: Any) -> Any:
        loop = real_loop(controller)

        def timed(*args: Any) -> Any:
            t = time.thread_time()
            out = loop(*args)
            kernel[0] += time.thread_time() - t
            return out

        return timed

    acc: dict[str, float] = {}

    def tick(key: str, t0: float) -> float:
        t1 = time.thread_time()
        acc[key] = acc.get(key, 0.0) + t1 - t0
        return t1

    rows, series = [], []
    engine.compiled_loop = timed_loop
    try:
        for i in range(n + 1):
            if i == 1:  # the first run warms caches
                acc.clear()
                kernel[0] = 0.0
                kernel_full[0] = 0.0
                rows.clear()
                series.clear()
            t = time.thread_time()
            d = draw_run(spec.dispersions, spec.seed, i)
            t = tick("draw", t)
            s = case.build(ctrl, d, i)
            t = tick("spec build", t)
            k_before = kernel[0]
            r = simulate_view(s, "full")  # the full record, for comparison (same row)
            kernel_full[0] += kernel[0] - k_before
            kernel[0] = k_before
            t = time.thread_time()
            ev_full = evaluate_result(case, r, s)
            t = tick("(full record: flags + metrics)", t)
            r = simulate_view(s, case_record(case))
            t = tick("simulate call", t)
            ev = evaluate_result(case, r, s)
            t = tick("flags + metrics", t)
            assert ev == ev_full or str(ev) == str(ev_full)  # NaN != NaN
            ser = _series_of(r, s, spec.series.variables, grid)
            t = tick("series extraction", t)
            rows.append({**_base_row(i, ctrl, d), **ev})
            series.append(ser)
            t = tick("row assembly", t)
            k_before = kernel[0]
            full = engine.run(s)  # an ordinary result (copies, Mach), for the old metrics path
            kernel[0] = k_before
            t = time.thread_time()
            info = json.loads(s.attrs.get("scenario_info", "{}"))
            ScenarioResult.wrap(full, info).metrics()
            tick("(before: xarray metrics)", t)
    finally:
        engine.compiled_loop = real_loop
    out = {k: v / n for k, v in acc.items()}
    out["kernel (run_loop)"] = kernel[0] / n
    out["(full record: kernel)"] = kernel_full[0] / n
    out["simulate call"] -= out["kernel (run_loop)"]
    # the driver's writes: a batch of `batch` rows (the measured rows repeated)
    import numpy as np

    big = [dict(rows[i % n], run=i) for i in range(batch)]
    arrs = {v: np.stack([series[i % n][v] for i in range(batch)])[:, None, :] for v in series[0]}
    with tempfile.TemporaryDirectory(prefix="ghvppc-bench-") as tmp:
        store = CampaignStore(Path(tmp) / "c")
        store.root.mkdir()
        manifest = build_manifest(spec, batch)
        store.write_manifest(manifest)
        store.bind(manifest)
        out_b = BatchOutput(0, tuple(range(batch)), big, arrs, grid)
        t = time.thread_time()
        reps = 3
        for _ in range(reps):
            store.write_batch(out_b, spec.controllers, range(batch))
        out["part + series write (driver)"] = (time.thread_time() - t) / reps / batch
        n_parts = 8
        for b in range(1, n_parts):
            store.write_batch(BatchOutput(b, tuple(range(b * batch, (b + 1) * batch)),
                                          [dict(r, run=r["run"] + b * batch) for r in big],
                                          arrs, grid), spec.controllers,
                              range(b * batch, (b + 1) * batch))  # fmt: skip
        t = time.thread_time()
        table = store.read_table(spec.controllers, batches=range(n_parts))
        store.write_table(table)
        out["final runs.parquet (driver)"] = (time.thread_time() - t) / (n_parts * batch)
    return out


def _campaign(spec: Any, executor: Any) -> tuple[float, float, Any]:
    """Wall, CPU of this process (all its threads; a pool's workers not included), table."""
    from ghvppc.campaign.runner import run_campaign

    with tempfile.TemporaryDirectory(prefix="ghvppc-bench-") as tmp:
        c = time.process_time()
        t = time.perf_counter()
        res = run_campaign(spec, Path(tmp) / "c", executor, summary=False, plots=False)
        return time.perf_counter() - t, time.process_time() - c, res.table


def _cli(scenario: str, controller: str, runs: int, extra: list[str]) -> tuple[float, float]:
    """Wall and CPU (user + system of the command and its children) of the CLI command."""
    with tempfile.TemporaryDirectory(prefix="ghvppc-bench-") as tmp:
        cmd = [sys.executable, "-m", "ghvppc.cli.main", "campaign", scenario,
               "--controllers", controller, "--runs", str(runs), "--seed", "1",
               "--out", str(Path(tmp) / "c"), "--quiet", *extra]  # fmt: skip
        before = os.times()
        t = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t
        after = os.times()
        cpu = (after.children_user - before.children_user) + (
            after.children_system - before.children_system
        )
        return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--stage-runs", type=int, default=10)
    ap.add_argument("--cli", type=int, default=0, help="also time the N-run CLI command")
    ap.add_argument("--cli-executors", nargs="?", const="processes", default="",
                    help="--cli also with each --executor of this comma list "
                         "(default: processes); rounds alternate (--repeat)")  # fmt: skip
    ap.add_argument("--scenario", default="faithful-reentry")
    ap.add_argument("--controller", default="nppc")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument(
        "--skip",
        default="",
        help="skip some of: serial,pool1,pool,dask,prange,threads,threads-full",
    )
    ap.add_argument("--repeat", type=int, default=1, help="interleaved rounds (best is kept)")
    args = ap.parse_args()

    import pandas as pd

    from ghvppc.campaign.executors import (
        DaskExecutor,
        ProcessExecutor,
        SerialExecutor,
        cpu_count,
        make_executor,
    )
    from ghvppc.campaign.prange import PrangeExecutor
    from ghvppc.campaign.threads import ThreadExecutor
    from ghvppc.campaign.worker import case_record

    k = args.workers or cpu_count()
    print(f"machine: {cpu_count()} cores, load average {os.getloadavg()[0]:.2f} "
          f"(other processes share the cores)")  # fmt: skip
    spec = _spec(args.scenario, args.controller, args.runs)
    st = stage_costs(spec, args.stage_runs)
    kern = st.pop("kernel (run_loop)")
    before = st.pop("(before: xarray metrics)")
    kern_full = st.pop("(full record: kernel)")
    metrics_full = st.pop("(full record: flags + metrics)")
    worker_keys = ["draw", "spec build", "simulate call", "flags + metrics",
                   "series extraction", "row assembly"]  # fmt: skip
    driver_keys = ["part + series write (driver)", "final runs.parquet (driver)"]
    over = sum(st[x] for x in worker_keys + driver_keys)
    print(f"\nper run, {args.scenario} / {args.controller}, warm, this process "
          f"(mean of {args.stage_runs}):")  # fmt: skip
    print(f"  {'kernel (run_loop)':32s} {kern * 1e3:8.3f} ms")
    for key in worker_keys + driver_keys:
        print(f"  {key:32s} {st[key] * 1e3:8.3f} ms   {st[key] / kern:6.1%} of the kernel")
    print(f"  {'overhead outside the kernel':32s} {over * 1e3:8.3f} ms   {over / kern:6.1%}")
    print(f"  (metrics through xarray, as before: {before * 1e3:.2f} ms; compiled: "
          f"{st['flags + metrics'] * 1e3:.2f} ms incl. flags)")  # fmt: skip
    print(f"  (the runs record {case_record(spec.case)!r}; the same runs with the full record, "
          f"interleaved: kernel {kern_full * 1e3:.3f} ms, flags + metrics "
          f"{metrics_full * 1e3:.3f} ms)")  # fmt: skip
    ideal = 1000 * kern / k
    print(f"  kernel-only wall for 1,000 runs on {k} cores: {ideal:.2f} s "
          f"({ideal / FLOOR_1000_S:.2f}x the 4.6 s floor)")  # fmt: skip

    configs = [
        ("serial", "serial (in-process)", lambda: SerialExecutor()),
        ("pool1", "process pool, 1 worker", lambda: ProcessExecutor(1)),
        ("pool", f"process pool, {k} workers", lambda: ProcessExecutor(k)),
        ("prange", f"numba prange, {k} threads", lambda: PrangeExecutor(k)),
        ("threads", f"worker threads, {k}", lambda: ThreadExecutor(k)),
        ("threads-full", f"worker threads, {k}, full record", lambda: ThreadExecutor(k)),
        ("dask", f"dask LocalCluster, {k} workers", lambda: DaskExecutor("local", n_workers=k)),
    ]
    skip = {s.strip() for s in args.skip.split(",") if s.strip()}
    from ghvppc.campaign.draws import draw_run
    from ghvppc.campaign.prange import run_specs_parallel

    run_specs_parallel([spec.case.build(args.controller, draw_run(spec.dispersions, 1, 0), 0)])
    small_n = max(1, args.runs // 4)
    small = _spec(args.scenario, args.controller, small_n)
    full_specs = (_spec(args.scenario, args.controller, args.runs, record="full"),
                  _spec(args.scenario, args.controller, small_n, record="full"))  # fmt: skip
    best: dict[str, tuple[float, float]] = {}
    ref: dict[int, Any] = {}
    print(f"\nexecutors: {args.runs} and {small_n} runs, series every 0.1 s, no summary/plots, "
          f"wall incl. start-up, best of {args.repeat}:")  # fmt: skip
    for _ in range(args.repeat):
        for key, label, make in configs:
            if key in skip:
                continue
            walls, cpus = [], []
            for sp in full_specs if key.endswith("-full") else (spec, small):
                wall, cpu, table = _campaign(sp, make())
                walls.append(wall)
                cpus.append(cpu)
                if sp.runs not in ref:
                    ref[sp.runs] = table
                else:  # every executor must give the very same table
                    pd.testing.assert_frame_equal(ref[sp.runs], table, check_exact=True)
            if args.repeat > 1:
                pr = (walls[0] - walls[1]) / (args.runs - small_n)
                pc = (cpus[0] - cpus[1]) / (args.runs - small_n)
                print(f"    round: {label:30s} {walls[0]:7.2f} s / {walls[1]:6.2f} s, "
                      f"{pr * 1e3:6.2f} ms/run wall, {pc * 1e3:6.2f} ms/run CPU (this "
                      f"process), load {os.getloadavg()[0]:.2f}")  # fmt: skip
            old = best.get(label, (float("inf"), float("inf")))
            best[label] = (min(old[0], walls[0]), min(old[1], walls[1]))
    default = make_executor(k)
    for label, (w_big, w_small) in best.items():
        per_run = (w_big - w_small) / (args.runs - small_n)
        start = w_big - per_run * args.runs
        w1000 = start + 1000 * per_run
        default_like = label.startswith(_label_prefix(default)) and "full record" not in label
        mark = "  <- default" if default_like else ""
        print(f"  {label:30s} {w_big:7.2f} s / {w_small:6.2f} s: start-up {start:5.2f} s, "
              f"{per_run * 1e3:6.2f} ms/run ({per_run * k / kern:4.2f}x kernel/{k}), "
              f"1,000 runs ~{w1000:5.1f} s{mark}")  # fmt: skip
    print("  (every executor produced the identical run table)")
    print(f"  load average now {os.getloadavg()[0]:.2f}")

    if args.cli:
        runs_cli = args.cli
        variants: list[tuple[str, list[str]]] = [(f"default ({default.name})", [])]
        for kind in (x.strip() for x in args.cli_executors.split(",")):
            if kind:  # compare other executors with the default, rounds alternating
                variants.append((f"--executor {kind}", ["--executor", kind]))
        print(f"\nghvppc campaign {args.scenario} --controllers {args.controller} "
              f"--runs {runs_cli} (subprocess: import, summary and plots included; "
              f"wall, and CPU of the command's processes):")  # fmt: skip
        scale = runs_cli / 1000
        for _ in range(args.repeat):
            for label, extra in variants:
                wall, cpu = _cli(args.scenario, args.controller, runs_cli, extra)
                load = os.getloadavg()[0]
                print(f"  {label:22s} {wall:6.2f} s ({cpu:6.2f} s CPU) = "
                      f"{wall / (FLOOR_1000_S * scale):4.2f}x the floor, "
                      f"{wall / (BAR_1000_S * scale):4.2f}x the 10 s bar, "
                      f"{wall / (ideal * scale):4.2f}x kernel-only; load {load:.2f}")  # fmt: skip


def _label_prefix(ex: Any) -> str:
    return {
        "processes": "process pool,",
        "prange": "numba prange",
        "serial": "serial",
        "threads": "worker threads",
    }.get(ex.name, ex.name)


if __name__ == "__main__":
    main()
