"""Issue #9: warm `ghvppc reproduce` against the 10 s bar, and where its time goes.

Usage::

    python benchmarks/bench_reproduce.py [--repeat 3] [--baseline CHECKOUT] [--profile]

Prints:

* **total**: ``ghvppc reproduce --out TMP`` as a fresh process (what a user waits for:
  start-up, imports, kernels loaded from the cache, 41 runs, figures, report), after one
  warm-up run; wall and CPU (user + sys of the process and its workers), best and range
  of ``--repeat``, and the ratio to the 10 s bar.  With ``--baseline CHECKOUT`` (a
  checkout of another version, e.g. ``git worktree add /tmp/base main``) the same command
  runs from ``CHECKOUT/src`` alternately with this one, so both see the same load; the
  ratio baseline / this is printed.  ``--figure-formats png,pdf`` is timed once as well
  (what PDFs cost).
* **stages** (in this process, :func:`ghvppc.reproduce.reproduce` with a recording
  reporter): runs, figures after the last run (the figures drawn while the last runs end
  are inside "runs"), claims and report.
* with ``--timeline``: one more ``ghvppc reproduce`` as a fresh process with every pool
  task stamped (start, end, CPU, worker): when the first task starts (the serial
  start-up), when the last run ends, what each worker does in the last seconds, when
  the process ends; the critical path of the run.
* with ``--profile``: one process, serially: per run, the simulation, result assembly
  (``to_xarray``), metrics and the netCDF write, summed over the 41 runs; reading the
  saved runs (xarray vs :class:`~ghvppc.reproduce.figures.SavedRun`); per figure family,
  CPU seconds to draw and save as PNG, PDF and SVG.

The machine's load average is printed before and after: the VM has 2 cores, shared.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle BLAS threads spin otherwise

BAR_S = 10.0
CLI = "import sys; from ghvppc.cli.main import entry; sys.exit(entry())"  # the console script


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def timed_child(argv: list[str], src: Path | None, what: str) -> tuple[float, float, str]:
    """Wall s, CPU s (the child + its workers) and stderr of ``python argv`` (``src`` first
    on its path); exits with the child's stderr tail if it fails."""
    env = dict(os.environ, GHVPPC_PROGRESS_EVERY="1000")
    if src is not None:
        env["PYTHONPATH"] = str(src)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, *argv], capture_output=True, text=True, env=env,
                          check=False)  # fmt: skip
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"{what} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc.stderr


def run_cli(out: Path, src: Path | None, *extra: str) -> tuple[float, float, str]:
    """Wall s, CPU s (process + workers) and stderr of one ``ghvppc reproduce``."""
    argv = ["-c", CLI, "reproduce", "--out", str(out), *extra]
    return timed_child(argv, src, "ghvppc reproduce")


def span(xs: list[float]) -> str:
    return f"best {min(xs):6.2f} s  (median {statistics.median(xs):.2f}, max {max(xs):.2f})"


def totals(args: argparse.Namespace, tmp: Path) -> None:
    base = Path(args.baseline).resolve() / "src" if args.baseline else None
    who: list[tuple[str, Path | None]] = [("this checkout", None)]
    if base is not None:
        who.append((f"baseline {args.baseline}", base))
    for name, src in who:
        w, c, _ = run_cli(tmp / "warm", src)
        print(f"warm-up ({name}): {w:.2f} s wall, {c:.2f} s CPU")
    walls: dict[str, list[float]] = {n: [] for n, _ in who}
    cpus: dict[str, list[float]] = {n: [] for n, _ in who}
    for k in range(args.repeat):
        for name, src in who:
            w, c, _ = run_cli(tmp / f"out-{k}-{len(walls[name])}", src)
            walls[name].append(w)
            cpus[name].append(c)
    print(f"\nghvppc reproduce, warm cache, {args.repeat} runs each (load {load()}):")
    for name, _ in who:
        print(f"  {name:32s} wall {span(walls[name])}  ratio to the {BAR_S:.0f} s bar "
              f"{min(walls[name]) / BAR_S:.2f}")  # fmt: skip
        print(f"  {'':32s} CPU  {span(cpus[name])}")
    if base is not None:
        b, m = who[1][0], who[0][0]
        print(f"  baseline / this: wall {min(walls[b]) / min(walls[m]):.2f}x, "
              f"CPU {min(cpus[b]) / min(cpus[m]):.2f}x")  # fmt: skip
    w, c, _ = run_cli(tmp / "pdf", None, "--figure-formats", "png,pdf")
    print(f"  this checkout, --figure-formats png,pdf: wall {w:.2f} s, CPU {c:.2f} s")


TIMELINE_CHILD = r"""
import json, os, sys, time
T0 = time.time()
log = sys.argv[2]

def rec(**kw):
    with open(log, "a") as fh:
        fh.write(json.dumps(kw) + "\n")

import ghvppc.reproduce.figures as figures
import ghvppc.reproduce.runner as runner

_execute, _draw = runner.execute, figures.draw_task

def timed_execute(job, root, output=None):
    a, c = time.time(), time.process_time()
    out = _execute(job, root, output)
    rec(pid=os.getpid(), kind="run", name=job.label, t0=a - T0, t1=time.time() - T0,
        cpu=time.process_time() - c)
    return out

def timed_draw(task):
    a, c = time.time(), time.process_time()
    out = _draw(task)
    name = task.scenario + ":" + (task.only[0] if task.only else task.runs[0][0])
    rec(pid=os.getpid(), kind="fig", name=name, t0=a - T0, t1=time.time() - T0,
        cpu=time.process_time() - c)
    return out

runner.execute, figures.draw_task = timed_execute, timed_draw  # forked workers see these
rec(pid=os.getpid(), kind="imported", t1=time.time() - T0, cpu=time.process_time())
from ghvppc.cli.main import main
rc = main(["reproduce", "--out", sys.argv[1]])
rec(pid=os.getpid(), kind="end", t1=time.time() - T0, cpu=time.process_time())
sys.exit(rc)
"""


def timeline(tmp: Path, src: Path | None) -> None:
    """One stamped ``ghvppc reproduce``: the pool's tasks per worker, the critical path."""
    import json

    log = tmp / "timeline.jsonl"
    argv = ["-c", TIMELINE_CHILD, str(tmp / "timeline"), str(log)]
    wall, cpu, _ = timed_child(argv, src, "timeline run")
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    tasks = sorted((r for r in rows if r["kind"] in ("run", "fig")), key=lambda r: r["t0"])
    pids = sorted({r["pid"] for r in tasks}, key=lambda p: min(r["t0"] for r in tasks
                                                                if r["pid"] == p))  # fmt: skip
    parent = {r["kind"]: r for r in rows if r["kind"] in ("imported", "end")}
    print(f"\ntimeline of one warm ghvppc reproduce (load {load()}): {wall:.2f} s wall, "
          f"{cpu:.2f} s CPU")  # fmt: skip
    print(f"  parent: imports done {parent['imported']['t1']:.2f} s; first task starts "
          f"{tasks[0]['t0']:.2f} s; last run ends "
          f"{max(r['t1'] for r in tasks if r['kind'] == 'run'):.2f} s; last task ends "
          f"{max(r['t1'] for r in tasks):.2f} s; process ends {parent['end']['t1']:.2f} s "
          f"(parent CPU {parent['end']['cpu']:.2f} s)")  # fmt: skip
    for w, pid in enumerate(pids):
        mine = [r for r in tasks if r["pid"] == pid]
        busy = sum(r["t1"] - r["t0"] for r in mine)
        span_w = mine[-1]["t1"] - mine[0]["t0"]
        cpu_k = {k: sum(r["cpu"] for r in mine if r["kind"] == k) for k in ("run", "fig")}
        print(f"  worker {w}: {len(mine)} tasks, busy {busy:.2f} of {span_w:.2f} s, CPU runs "
              f"{cpu_k['run']:.2f} s, figures {cpu_k['fig']:.2f} s; first run CPU "
              f"{next((r['cpu'] for r in mine if r['kind'] == 'run'), 0.0):.2f} s")  # fmt: skip
    end = max(r["t1"] for r in tasks)
    print("  the last 3 s (worker, kind, start, end, CPU, task):")
    for r in tasks:
        if r["t1"] >= end - 3.0:
            print(f"    w{pids.index(r['pid'])} {r['kind']:3s} {r['t0']:7.2f} {r['t1']:7.2f} "
                  f"{r['cpu']:5.2f}  {r['name']}")  # fmt: skip


class Recorder:
    """A StageReporter that stamps each stage's start and end."""

    def __init__(self) -> None:
        self.t: dict[str, list[float]] = {}
        self.current = ""

    def stage(self, name: str, total: int | None = None, unit: str = "", done: int = 0) -> None:
        self.current = name
        self.t[name] = [time.perf_counter()]

    def advance(self, n: int = 1, detail: str = "", completed: int | None = None) -> None:
        pass

    def end(self, summary: str = "") -> None:
        self.t[self.current].append(time.perf_counter())


def stages(tmp: Path, workers: int) -> None:
    from ghvppc.reproduce.jobs import plan
    from ghvppc.reproduce.runner import reproduce, resolve_scenarios

    t0 = time.perf_counter()
    scs = resolve_scenarios()
    jobs = plan(scs)
    t_plan = time.perf_counter() - t0
    reproduce(tmp / "stages-warm", scs, jobs=jobs, workers=workers)  # kernels, fonts: warm
    rec = Recorder()
    t0 = time.perf_counter()
    reproduce(tmp / "stages", scs, jobs=jobs, workers=workers, reporter=rec)
    total = time.perf_counter() - t0
    print(f"\nstages in one process ({workers} workers, load {load()}):")
    print(f"  resolve scenarios + plan {len(jobs)} runs: {t_plan:6.2f} s")
    for name, (a, b) in rec.t.items():
        print(f"  {name:40s} {b - a:6.2f} s")
    print(f"  {'reproduce() in all':40s} {total:6.2f} s")


def profile(tmp: Path) -> None:
    import numpy as np

    from ghvppc.reproduce.figures import SavedRun, draw_task, figure_tasks
    from ghvppc.reproduce.jobs import job_metrics, open_dataset, plan, save_dataset
    from ghvppc.reproduce.runner import resolve_scenarios
    from ghvppc.simulate.api import run_spec

    scs = resolve_scenarios()
    jobs = plan(scs)
    root = tmp / "profile"
    run_spec(jobs[0].spec)  # kernels loaded
    cost = dict.fromkeys(("simulation", "to_xarray", "metrics", "netCDF write"), 0.0)
    for j in jobs:
        t = [time.process_time()]
        res = run_spec(j.spec)
        t.append(time.process_time())
        ds = res.to_xarray()
        t.append(time.process_time())
        job_metrics(ds, j.info)
        t.append(time.process_time())
        (root / j.reldir).mkdir(parents=True, exist_ok=True)
        save_dataset(ds, root / j.reldir / "timeseries.nc")
        t.append(time.process_time())
        for key, a, b in zip(cost, t, t[1:], strict=False):
            cost[key] += b - a
    print(f"\nper-run work, summed over {len(jobs)} runs, one process (CPU s; load {load()}):")
    for key, v in cost.items():
        print(f"  {key:14s} {v:6.2f} s")
    files = [root / j.reldir / "timeseries.nc" for j in jobs]
    t = time.process_time()
    for f in files:
        open_dataset(f)
    t_xr = time.process_time() - t
    t = time.process_time()
    for f in files:
        r = SavedRun(f)
        for name in ("time", "alpha", "e_alpha", "delta_e", "eps_alpha"):
            if name in r:
                np.asarray(r[name].values)
    t_lazy = time.process_time() - t
    print(f"reading the {len(files)} runs: xarray (whole file) {t_xr:.2f} s, SavedRun (5 series) "
          f"{t_lazy:.2f} s CPU")  # fmt: skip
    draw_task(figure_tasks(scs[0], jobs, root, tmp / "warmfig")[0])  # matplotlib warm
    print("figures, serially, CPU s per family and format (draw + save):")
    print(f"  {'scenario':28s} {'tasks':>5s} {'png':>7s} {'pdf':>7s} {'svg':>7s}")
    sums = dict.fromkeys(("png", "pdf", "svg"), 0.0)
    for sc in scs:
        row = []
        for fmt in sums:
            tasks = figure_tasks(sc, jobs, root, tmp / f"fig-{fmt}", (fmt,))
            t = time.process_time()
            for task in tasks:
                draw_task(task)
            dt = time.process_time() - t
            sums[fmt] += dt
            row.append(dt)
        print(f"  {sc.name:28s} {len(tasks):5d} " + " ".join(f"{x:7.2f}" for x in row))
    print(f"  {'all':28s} {'':5s} " + " ".join(f"{x:7.2f}" for x in sums.values()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline", help="another checkout to time alternately (its src/)")
    ap.add_argument("--profile", action="store_true", help="per-run and per-figure costs")
    ap.add_argument("--timeline", action="store_true", help="one stamped run: the critical path")
    ap.add_argument("--no-stages", action="store_true", help="skip the in-process stages")
    ap.add_argument("--no-total", action="store_true", help="skip the CLI runs")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    args = ap.parse_args()
    print(f"load average at start: {load()} ({os.cpu_count()} CPUs)")
    with tempfile.TemporaryDirectory(prefix="bench-reproduce-") as d:
        tmp = Path(d)
        if not args.no_total:
            totals(args, tmp)
        if args.timeline:
            timeline(tmp, None)
        if not args.no_stages:
            stages(tmp, args.jobs)
        if args.profile:
            profile(tmp)
    print(f"load average at end: {load()}")


if __name__ == "__main__":
    main()
