"""First-run compile time, cached start and import time, in fresh processes (prints; not a test).

Usage: ``python benchmarks/bench_compile.py [--repeat 2] [--controller nppc]
[--scenario faithful-pitch-step] [--functions 15] [--src OTHER/src ...]``

Each figure is one fresh Python process (``sys.executable``), timed inside it from
before ``import ghvppc`` to the end of ``ghvppc.simulate(scenario, controller)``:

* **cold**: the kernel cache empty (``GHVPPC_CACHE_DIR`` points at a new empty folder,
  ``NUMBA_CACHE_DIR`` unset), import included: what a user's first run costs;
* **cached**: a second process on the same folder (the kernels load from disk);
* **import**: ``import ghvppc`` alone (cache warm).

Wall and CPU time (user + system) of the process are both printed: on a shared machine
the CPU time is the steadier figure (numba compiles in one thread).  Python's bytecode
caches are on, in a folder of this run (``PYTHONPYCACHEPREFIX``; an inherited
``PYTHONDONTWRITEBYTECODE`` is dropped for the children): the cold run writes them, the
cached start reads them, as for an installed package (without them, compiling the
package's sources adds ~0.15 s to every start).  A cold start may
compile the plant's step in a helper process (:mod:`ghvppc.simulate.precompile`): its
CPU time is printed separately (the wall time includes it, running alongside).  The ratio is to the
floor kernel's compile from nothing (``benchmarks/floor_kernel.py``, a fresh process per
repeat, measured in this run between the checkouts' runs; ``--no-floor``: to the
reference's 2.0-2.5 s of issue #9 instead): the bar is <= 5x, the aim 3x.

``--functions N`` prints the N largest compile units of the first cold run (exclusive
CPU time per compiled function, from numba's ``numba:compile`` events, and how often each
was compiled).  ``--src DIR`` (repeatable) times another checkout's ``src`` folder in the
same run, interleaved (``PYTHONPATH=DIR``), e.g. the code before a change.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

ROOT = Path(__file__).resolve().parents[1]
REFERENCE_S = (2.0, 2.5)
#: bytecode caches of this run's children, one folder per checkout (see the module doc)
_PYCACHE: dict[str | None, str] = {}

CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
c0 = time.process_time()
rows = []
if {events}:
    from numba.core import event

    class _Listener(event.Listener):
        def __init__(self):
            self.stack = []

        def on_start(self, ev):
            self.stack.append([time.process_time(), 0.0])

        def on_end(self, ev):
            ts, child = self.stack.pop()
            incl = time.process_time() - ts
            if self.stack:
                self.stack[-1][1] += incl
            disp = (ev.data or {{}}).get("dispatcher")
            py = getattr(disp, "py_func", None)
            name = f"{{getattr(py, '__module__', '?')}}.{{getattr(py, '__qualname__', disp)}}"
            rows.append((name, incl - child))

    event.register("numba:compile", _Listener())
import ghvppc
t1 = time.perf_counter()
if {simulate}:
    res = ghvppc.simulate({scenario!r}, {controller!r})
    assert res.termination == "completed", res.termination
t2 = time.perf_counter()
kids = resource.getrusage(resource.RUSAGE_CHILDREN)
pre = sys.modules.get("ghvppc.simulate.precompile")
helper = None if pre is None or pre.state.get("popen") is None else pre.state.get("hit")
print(json.dumps({{"import_s": t1 - t0, "total_s": t2 - t0, "cpu_s": time.process_time() - c0,
                  "child_cpu_s": kids.ru_utime + kids.ru_stime, "helper": helper,
                  "ghvppc": ghvppc.__file__, "functions": rows}}))
"""


def _child(src: str | None, cache: str, simulate: bool, args: argparse.Namespace,
           events: bool = False) -> dict:  # fmt: skip
    env = dict(os.environ)
    env["GHVPPC_CACHE_DIR"] = cache
    env.pop("NUMBA_CACHE_DIR", None)  # ghvppc's own cache placement (the default)
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # bytecode cached as for an installed package
    if src not in _PYCACHE:
        _PYCACHE[src] = tempfile.mkdtemp(prefix="ghvppc-bench-pyc-")
    env["PYTHONPYCACHEPREFIX"] = _PYCACHE[src]
    if src is not None:
        env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    code = CHILD.format(events=events, simulate=simulate, scenario=args.scenario,
                        controller=args.controller)  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=False, cwd=tempfile.gettempdir())  # fmt: skip
    if out.returncode != 0:
        raise SystemExit(f"child failed ({src or 'this checkout'}):\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _ratio(seconds: float, floor: tuple[float, float]) -> str:
    lo, hi = floor
    return f"{seconds / hi:.1f}-{seconds / lo:.1f}x"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="cold/cached pairs per checkout")
    ap.add_argument("--controller", default="nppc")
    ap.add_argument("--scenario", default="faithful-pitch-step")
    ap.add_argument("--functions", type=int, default=15, help="compile units listed (0: none)")
    ap.add_argument("--src", action="append", default=[], help="another checkout's src folder")
    ap.add_argument("--no-floor", action="store_true",
                    help="ratios to the 2.0-2.5 s of #9, not the floor compiled here")  # fmt: skip
    args = ap.parse_args()
    floor_s: list[float] = []

    checkouts: list[str | None] = [None, *args.src]
    cold: dict[str | None, list[dict]] = {c: [] for c in checkouts}
    warm: dict[str | None, list[dict]] = {c: [] for c in checkouts}
    imp: dict[str | None, list[dict]] = {c: [] for c in checkouts}
    first: dict[str | None, dict] = {}
    for rep in range(args.repeat):
        for src in checkouts:  # interleaved, so load changes hit every checkout alike
            with tempfile.TemporaryDirectory(prefix="ghvppc-bench-compile-") as cache:
                events = rep == 0 and args.functions > 0
                run = _child(src, cache, True, args, events=events)
                cold[src].append(run)
                if events:
                    first[src] = run
                warm[src].append(_child(src, cache, True, args))
                imp[src].append(_child(src, cache, False, args))
        if not args.no_floor:
            import floor_kernel

            floor_s.append(floor_kernel.floor_compile_seconds())

    if floor_s:
        floor = (min(floor_s), max(floor_s))
        what = f"the floor kernel's compile in this run ({floor[0]:.2f}-{floor[1]:.2f} s wall)"
    else:
        floor = REFERENCE_S
        what = f"the reference kernel's {floor[0]}-{floor[1]} s compile"
    print(f"{args.controller} on {args.scenario}, fresh processes, best/worst of {args.repeat}; "
          f"ratio to {what}")  # fmt: skip
    for src in checkouts:
        where = first.get(src, cold[src][0])["ghvppc"]
        print(f"\n{where}")
        for label, runs in (("cold (empty cache)", cold[src]), ("cached start", warm[src])):
            w = sorted(r["total_s"] for r in runs)
            c = sorted(r["cpu_s"] for r in runs)
            extra = (
                f"  = {_ratio(w[0], floor)} (wall), {_ratio(c[0], floor)} (CPU)"
                if runs is cold[src]
                else ""
            )
            print(f"  {label:19s} wall {w[0]:6.2f}-{w[-1]:6.2f} s  CPU {c[0]:6.2f}-{c[-1]:6.2f} s"
                  f"{extra}")  # fmt: skip
            k = sorted(r.get("child_cpu_s", 0.0) for r in runs)
            if k[-1] > 0.05:
                used = [r.get("helper") for r in runs]
                print(f"  {'':19s} + CPU of the compile helper process {k[0]:.2f}-{k[-1]:.2f} s "
                      f"(its step used: {used})")  # fmt: skip
        i = sorted(r["import_s"] for r in imp[src])
        print(f"  {'import ghvppc':19s} wall {i[0]:6.3f}-{i[-1]:6.3f} s")
        rows = first.get(src, {}).get("functions", [])
        if rows:
            agg: dict[str, list[float]] = {}
            for name, t in rows:
                a = agg.setdefault(name, [0.0, 0])
                a[0] += t
                a[1] += 1
            total = sum(a[0] for a in agg.values())
            print(f"  compile units of the first cold run (exclusive CPU s; {total:.2f} s in "
                  f"{len(rows)} compilations):")  # fmt: skip
            for name, (t, n) in sorted(agg.items(), key=lambda kv: -kv[1][0])[: args.functions]:
                print(f"    {t:6.2f}  x{n}  {name.replace('ghvppc.', '')}")


if __name__ == "__main__":
    main()
