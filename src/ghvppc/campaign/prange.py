"""Threaded executor: numba ``prange`` over runs, calling the loop compiled per controller.

The alternative to the process pool that the benchmark compares
(``benchmarks/bench_campaign.py``): one process; the specs of a chunk of runs
are built in Python, packed into stacked arrays, simulated in parallel threads
by one ``njit(parallel=True)`` kernel per controller (a copy of :func:`_run_many`
calling that controller's loop, :func:`ghvppc.simulate.loop.controller_loop`; disk-cached
for the built-ins like the loop), and post-processed (result, metrics,
series) in the calling thread with exactly the code of
:func:`~ghvppc.campaign.worker.run_batch`, so the rows are identical.

The simulation part runs in numba threads with the GIL released, in a
background thread, while the calling thread post-processes the previous chunk
(a two-stage pipeline), so the serial Python part overlaps the parallel part.
Measured figures: ``docs/campaign.md``.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np

from ghvppc._jit import prange
from ghvppc.campaign.base import Executor, Outcome, cpu_count
from ghvppc.campaign.worker import (
    BatchOutput,
    BatchTask,
    _base_row,
    error_row,
    result_row,
)
from ghvppc.simulate.loop import controller_loop, kernels_cacheable, specialise

__all__ = ["PrangeExecutor", "run_specs_parallel"]


#: the controller's compiled loop, bound per controller in each copy of :func:`_run_many`
run_loop: Any = None


def _run_many(
    x0s, t0s, dts, nsteps, Ps, Ds, A, b, c, cts, cvs, taus, CPs, CSs, MPs, Hs, decims,
    out_t, out_x, out_cmd, out_cmd_dot, out_u, out_diag, out_flag, saved, codes, t_ends,
):  # fmt: skip
    """Template: ``run_loop`` (one controller's) over the stacked runs, in parallel."""
    for i in prange(x0s.shape[0]):
        s, code, te = run_loop(
            x0s[i], t0s[i], dts[i], nsteps[i], Ps[i], Ds[i], A, b, c, cts[i], cvs[i], taus[i],
            CPs[i], CSs[i], MPs[i], Hs[i], decims[i],
            out_t[i], out_x[i], out_cmd[i], out_cmd_dot[i], out_u[i], out_diag[i], out_flag[i],
        )  # fmt: skip
        saved[i] = s
        codes[i] = code
        t_ends[i] = te


#: parallel kernels, one per controller loop (and per process)
_MANY: dict[Any, Any] = {}


def parallel_loop(kernels: Any) -> Any:
    """:func:`_run_many` compiled for one controller (``parallel=True``, ``nogil``).

    ``kernels`` holds the compiled ``reset``/``step`` (a built-in's class, a plugin's
    object).  Disk-cached when the controller's loop is (the built-ins).
    """
    loop = controller_loop(kernels)
    many = _MANY.get(loop)
    if many is None:
        many = specialise(
            _run_many, "_run_many", {"run_loop": loop}, loop.py_func.__qualname__,
            parallel=True, nogil=True, cache=kernels_cacheable(kernels.reset, kernels.step),
        )  # fmt: skip
        _MANY[loop] = many
    return many


def _pad_rows(arrays: list[np.ndarray], fill_last: bool = False) -> np.ndarray:
    """Stack 1-D/2-D arrays, padding the first axis (zeros, or repeated last row)."""
    n = max(a.shape[0] for a in arrays)
    tail = arrays[0].shape[1:]
    out = np.zeros((len(arrays), max(n, 1), *tail))
    for i, a in enumerate(arrays):
        out[i, : a.shape[0]] = a
        if fill_last and a.shape[0] < n:
            out[i, a.shape[0] :] = a[-1]
    return out


def run_specs_parallel(specs: list[Any]) -> list[Any]:
    """Simulate ``specs`` (same integrator, compiled controllers) in parallel threads.

    Returns one :class:`~ghvppc.results.result.SimulationResult` per spec,
    equal to :func:`ghvppc.simulate.engine.run` of it.  Specs of several controllers
    run as one parallel call per controller (each its own compiled code).
    """
    from ghvppc.simulate.engine import compiled_kernels, python_part

    if any(python_part(s) is not None for s in specs):
        raise ValueError(
            "the prange executor runs compiled controllers only "
            "(a Python controller: use --executor processes)"
        )
    groups: dict[Any, list[int]] = {}
    for i, s in enumerate(specs):
        k = compiled_kernels(s.controller)
        groups.setdefault((k.reset, k.step), []).append(i)
    if len(groups) > 1:
        out: list[Any] = [None] * len(specs)
        for idx in groups.values():
            for i, res in zip(idx, run_specs_parallel([specs[i] for i in idx]), strict=True):
                out[i] = res
        return out
    return _run_group(specs)


def _run_group(specs: list[Any]) -> list[Any]:
    """:func:`run_specs_parallel` of specs that share one controller."""
    from ghvppc.control.diagnostics import N_DIAG
    from ghvppc.integrate.tableaus import get_tableau
    from ghvppc.results.result import SimulationResult, step_time
    from ghvppc.simulate.engine import _recompute_air_data as air_data
    from ghvppc.simulate.engine import compiled_kernels
    from ghvppc.simulate.loop import TERMINATION_REASONS, default_health
    from ghvppc.vehicle.layout import N_STATE

    if not specs:
        return []
    integrators = {s.integrator for s in specs}
    if len(integrators) != 1:
        raise ValueError("the prange executor needs one integrator for a chunk of runs")
    tab = get_tableau(specs[0].integrator)
    k = len(specs)
    x0s = np.stack([np.ascontiguousarray(s.x0, dtype=np.float64) for s in specs])
    t0s = np.array([s.t0 for s in specs], dtype=np.float64)
    dts = np.array([s.dt for s in specs], dtype=np.float64)
    nsteps = np.array([s.n_steps for s in specs], dtype=np.int64)
    Ps = np.stack([s.plant.pack() for s in specs])
    Ds = _pad_rows([s.plant.disturbance_table() for s in specs])
    cts = _pad_rows([np.asarray(s.cmd_times, dtype=np.float64) for s in specs])
    for i, s in enumerate(specs):  # padded times continue increasing; values hold
        n0 = len(s.cmd_times)
        if n0 < cts.shape[1]:
            cts[i, n0:] = cts[i, n0 - 1] + 1.0 + np.arange(cts.shape[1] - n0)
    cvs = _pad_rows([np.asarray(s.cmd_values, dtype=np.float64) for s in specs], fill_last=True)
    taus = np.array([s.tau_prefilter for s in specs], dtype=np.float64)
    CPs = _pad_rows([np.asarray(s.controller_params, dtype=np.float64) for s in specs])
    CSs = np.zeros((k, max(max(int(s.controller_state_size), 1) for s in specs)))
    MPs = np.stack([(s.model_plant or s.plant.nominal()).pack() for s in specs])
    Hs = np.stack([s.health if s.health is not None else default_health() for s in specs])
    decims = np.array([s.decimation for s in specs], dtype=np.int64)
    m = int(max(s.n_steps // s.decimation + 3 for s in specs))
    out_t = np.zeros((k, m))
    out_x = np.zeros((k, m, N_STATE))
    out_cmd = np.zeros((k, m, 3))
    out_cmd_dot = np.zeros((k, m, 3))
    out_u = np.zeros((k, m, 3))
    out_diag = np.zeros((k, m, N_DIAG))
    out_flag = np.zeros((k, m), dtype=np.int64)
    saved = np.zeros(k, dtype=np.int64)
    codes = np.zeros(k, dtype=np.int64)
    t_ends = np.zeros(k)
    many = parallel_loop(compiled_kernels(specs[0].controller))
    many(x0s, t0s, dts, nsteps, Ps, Ds, tab.A, tab.b, tab.c, cts, cvs, taus, CPs,
         CSs, MPs, Hs, decims, out_t, out_x, out_cmd, out_cmd_dot, out_u, out_diag,
         out_flag, saved, codes, t_ends)  # fmt: skip
    results = []
    for i, s in enumerate(specs):
        sl = slice(0, int(saved[i]))
        x = out_x[i, sl].copy()
        mach, qbar = air_data(x)
        results.append(
            SimulationResult(
                t=out_t[i, sl].copy(),
                x=x,
                cmd=out_cmd[i, sl].copy(),
                cmd_dot=out_cmd_dot[i, sl].copy(),
                u=out_u[i, sl].copy(),
                diag=out_diag[i, sl].copy(),
                flags=out_flag[i, sl].copy(),
                mach=mach,
                qbar=qbar,
                termination=TERMINATION_REASONS[int(codes[i])],
                termination_time=step_time(s.t0, s.dt, _step_of(t_ends[i], s.t0, s.dt)),
                termination_step=_step_of(t_ends[i], s.t0, s.dt),
                dt=s.dt,
                is_ppc=s.is_ppc,
                attrs=dict(s.attrs),
            )  # fmt: skip
        )
    return results


def _step_of(t_end: float, t0: float, dt: float) -> int:
    return int(round((float(t_end) - t0) / dt))


def _simulate(specs: list[Any], threads: int) -> list[Any]:
    """:func:`run_specs_parallel` with ``threads`` numba threads (set per calling thread)."""
    import numba

    numba.set_num_threads(threads)
    return run_specs_parallel(specs)


class PrangeExecutor(Executor):
    """All cores of this process as numba threads (``prange`` over runs).

    Parameters
    ----------
    threads : int, optional
        numba threads (default: all cores).
    chunk : int, optional
        Simulations per parallel call (default ``2 x threads``); bounds memory.
    """

    name = "prange"

    def __init__(self, threads: int | None = None, chunk: int | None = None) -> None:
        self.n_workers = int(threads) if threads else cpu_count()
        self.chunk = int(chunk) if chunk else 2 * self.n_workers
        self._sim: Any = None
        self._threads = self.n_workers

    def start(self) -> None:
        """Set the numba thread count; start the simulation thread."""
        from concurrent.futures import ThreadPoolExecutor

        import numba

        if self._sim is None:
            self._sim = ThreadPoolExecutor(1, thread_name_prefix="ghvppc-prange")

        limit = int(getattr(numba.config, "NUMBA_NUM_THREADS", self.n_workers))
        self._threads = max(1, min(self.n_workers, limit))
        numba.set_num_threads(self._threads)

    def close(self) -> None:
        """Stop the simulation thread."""
        sim, self._sim = self._sim, None
        if sim is not None:
            sim.shutdown(wait=True, cancel_futures=True)

    def imap_unordered(
        self, tasks: Iterable[BatchTask], max_in_flight: int | None = None
    ) -> Iterator[Outcome]:
        """Run each batch: build specs, simulate them in threads, post-process."""
        self.start()
        for task in tasks:
            try:
                yield task, self._batch(task)
            except Exception as exc:
                yield task, exc

    def _batch(self, task: BatchTask) -> BatchOutput:
        t_start = time.perf_counter()
        n_r, n_c = len(task.runs), len(task.controllers)
        rows: list[dict[str, Any] | None] = [None] * (n_r * n_c)
        series = None
        if task.series is not None and task.time is not None:
            shape = (n_r, n_c, task.time.size)
            series = {v: np.full(shape, np.nan, np.float32) for v in task.series.variables}
        todo: list[tuple[int, dict[str, Any], Any]] = []
        for i, (run, draw) in enumerate(zip(task.runs, task.draws, strict=True)):
            for j, ctrl in enumerate(task.controllers):
                base = _base_row(run, ctrl, draw)
                try:
                    todo.append((i * n_c + j, base, task.case.build(ctrl, draw, run)))
                except Exception as exc:
                    rows[i * n_c + j] = error_row(base, exc)
        # one controller per chunk where possible: each controller has its own compiled
        # parallel kernel (rows go back to their slots, so the order is free)
        todo.sort(key=lambda item: item[0] % n_c)
        chunks = [todo[k : k + self.chunk] for k in range(0, len(todo), self.chunk)]

        def post(part: list[tuple[int, dict[str, Any], Any]], fut: Any) -> None:
            try:
                results = fut.result()
            except Exception as exc:
                for slot, base, _ in part:
                    rows[slot] = error_row(base, exc)
                return
            for (slot, base, spec), res in zip(part, results, strict=True):
                row, s = result_row(task.case, base, spec, res, task.series, task.time)
                rows[slot] = row
                if s is not None and series is not None:
                    for v, arr in s.items():
                        series[v][slot // n_c, slot % n_c, :] = arr

        # pipeline: chunk k+1 simulates (numba threads, GIL released) while this
        # thread post-processes chunk k, so no core idles during the Python part
        prev: tuple[list[Any], Any] | None = None
        for part in chunks:
            fut = self._sim.submit(_simulate, [p[2] for p in part], self._threads)
            if prev is not None:
                post(*prev)
            prev = (part, fut)
        if prev is not None:
            post(*prev)
        out_rows = [r for r in rows if r is not None]
        return BatchOutput(task.batch, task.runs, out_rows, series, task.time,
                           time.perf_counter() - t_start)  # fmt: skip
