"""Threaded executor (the default): numba ``prange`` over runs, the loop compiled per controller.

One process: the specs of a chunk of runs are built in Python, packed into
stacked arrays, simulated in parallel threads by one ``njit(parallel=True)``
kernel per controller (a copy of :func:`_run_many` calling that controller's
loop, :func:`ghvppc.simulate.loop.controller_loop`; disk-cached for the built-ins
like the loop), and post-processed (flags, compiled metrics, series) in the
calling thread with exactly the code of :func:`~ghvppc.campaign.worker.run_batch`,
so the rows are identical.

The simulation runs in numba threads with the GIL released, in a background
thread, while the calling thread builds and packs the next chunks, post-processes
the oldest one and writes finished batches: a pipeline across batch boundaries,
two chunks queued ahead.  Results view rotating sets of stacked buffers (no
per-run allocation or copy).  Measured figures: ``docs/campaign.md``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np

from ghvppc._jit import prange
from ghvppc.campaign.base import Executor, Outcome, cpu_count, short_switch_interval
from ghvppc.campaign.worker import (
    BatchAssembly,
    BatchTask,
    _base_row,
    case_record,
    error_row,
    result_row,
)
from ghvppc.simulate.engine import samples_needed
from ghvppc.simulate.loop import controller_loop, kernels_cacheable, specialise

__all__ = ["Packed", "PrangeExecutor", "StackedBuffers", "run_specs_parallel", "simulate_stacked"]


#: the controller's compiled loop, bound per controller in each copy of :func:`_run_many`
run_loop: Any = None


def _run_many(
    x0s, t0s, dts, nsteps, Ps, Ds, A, b, c, cts, cvs, taus, CPs, CSs, MPs, Hs, decims,
    out_t, out_x, out_cmd, out_cmd_dot, out_u, out_diag, out_flag, out_mach, out_summary_diag,
    saved, codes, t_ends,
):  # fmt: skip
    """Template: ``run_loop`` (one controller's) over the stacked runs, in parallel."""
    for i in prange(x0s.shape[0]):
        s, code, te = run_loop(
            x0s[i], t0s[i], dts[i], nsteps[i], Ps[i], Ds[i], A, b, c, cts[i], cvs[i], taus[i],
            CPs[i], CSs[i], MPs[i], Hs[i], decims[i],
            out_t[i], out_x[i], out_cmd[i], out_cmd_dot[i], out_u[i], out_diag[i], out_flag[i],
            out_mach[i], out_summary_diag[i],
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


class StackedBuffers:
    """The loop's output arrays for ``k`` runs of up to ``m`` samples, reused chunk after chunk.

    The executor keeps ``sets`` of them (queued or simulating, one being read);
    the memory of all is checked against the available memory before the first is
    allocated.  ``record``: the loop's record (:data:`ghvppc.simulate.engine.RECORDS`).
    """

    def __init__(self, k: int, m: int, sets: int = 2, record: str = "full") -> None:
        from ghvppc.simulate.engine import LoopBuffers, check_memory, record_sample_bytes

        check_memory(sets * k * m * record_sample_bytes(record),
                     f"prange buffers for {sets} x {k} runs of {m} samples",
                     "use --executor processes or fewer --jobs")  # fmt: skip
        self.k, self.m, self.record = int(k), int(m), record
        self.out = LoopBuffers.allocate(m, runs=k, record=record)

    def fits(self, k: int, m: int, record: str = "full") -> bool:
        """Whether ``k`` runs of ``m`` samples of ``record`` fit."""
        return k <= self.k and m <= self.m and record == self.record


def _group_key(spec: Any) -> Any:
    """The compiled loop a spec runs in (specs of one chunk must share it)."""
    from ghvppc.simulate.engine import compiled_kernels, python_part

    if python_part(spec) is not None:
        raise ValueError(
            "the prange executor runs compiled controllers only "
            "(a Python controller: use --executor processes)"
        )
    k = compiled_kernels(spec.controller)
    return (k.reset, k.step)


def _check_specs(specs: list[Any]) -> None:
    if len({s.integrator for s in specs}) != 1:
        raise ValueError("the prange executor needs one integrator for a chunk of runs")
    if len({_group_key(s) for s in specs}) != 1:
        raise ValueError("a prange chunk runs one controller's compiled loop")


class Packed:
    """The stacked inputs of one chunk of specs, the loop to run them and where results go.

    The runs record what ``buf`` records (:attr:`StackedBuffers.record`; without
    ``buf``: the full record, results equal to :func:`~ghvppc.simulate.engine.run`'s).
    """

    def __init__(self, specs: list[Any], buf: StackedBuffers | None = None) -> None:
        from ghvppc.integrate.tableaus import get_tableau
        from ghvppc.simulate.engine import compiled_kernels
        from ghvppc.simulate.loop import default_health

        _check_specs(specs)
        tab = get_tableau(specs[0].integrator)
        k = len(specs)
        m = int(max(samples_needed(s) for s in specs))
        record = buf.record if buf is not None else "full"  # the record of the buffers given
        if buf is None or not buf.fits(k, m, record):
            buf = StackedBuffers(k, m, record=record)
        self.specs, self.buf = specs, buf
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
        cvs = _pad_rows([np.asarray(s.cmd_values, dtype=np.float64) for s in specs],
                        fill_last=True)  # fmt: skip
        taus = np.array([s.tau_prefilter for s in specs], dtype=np.float64)
        CPs = _pad_rows([np.asarray(s.controller_params, dtype=np.float64) for s in specs])
        CSs = np.zeros((k, max(max(int(s.controller_state_size), 1) for s in specs)))
        packed: dict[int, np.ndarray] = {}  # the draws of one base share its model plant object
        for s in specs:
            if s.model_plant is not None and id(s.model_plant) not in packed:
                packed[id(s.model_plant)] = s.model_plant.pack()
        MPs = np.stack([packed[id(s.model_plant)] if s.model_plant is not None
                        else s.plant.nominal().pack() for s in specs])  # fmt: skip
        Hs = np.stack([s.health if s.health is not None else default_health() for s in specs])
        decims = np.array([s.decimation for s in specs], dtype=np.int64)
        self.saved = np.zeros(k, dtype=np.int64)
        self.codes = np.zeros(k, dtype=np.int64)
        self.t_ends = np.zeros(k)
        self.many = parallel_loop(compiled_kernels(specs[0].controller))
        self.args = (x0s, t0s, dts, nsteps, Ps, Ds, tab.A, tab.b, tab.c, cts, cvs, taus, CPs,
                     CSs, MPs, Hs, decims, *buf.out.first(k).arrays(), self.saved, self.codes,
                     self.t_ends)  # fmt: skip

    def run(self) -> None:
        """Simulate the chunk (numba threads, the GIL released)."""
        self.many(*self.args)

    def results(self, *, views: bool = True, air_data: bool = False) -> list[Any]:
        """One result per spec (:func:`ghvppc.simulate.engine.result_from`), after :meth:`run`."""
        from ghvppc.simulate.engine import result_from

        out = self.buf.out
        runs = zip(self.specs, self.saved, self.codes, self.t_ends, strict=True)
        return [result_from(s, out.run(i), int(n), int(c), float(te), views=views,
                            air_data=air_data)
                for i, (s, n, c, te) in enumerate(runs)]  # fmt: skip


def simulate_stacked(
    specs: list[Any],
    buf: StackedBuffers | None = None,
    *,
    views: bool = True,
    air_data: bool = False,
) -> list[Any]:
    """Simulate ``specs`` in parallel threads; by default results that *view* ``buf``.

    Each result is :func:`ghvppc.simulate.engine.result_from` of its run: with the
    defaults it equals :func:`ghvppc.simulate.engine.run` of its spec except that
    ``mach``/``qbar`` are empty (as :func:`ghvppc.campaign.worker.simulate_view`)
    and the views are valid until ``buf`` is used again; ``views=False,
    air_data=True`` gives results with their own arrays, equal to ``run``'s.
    """
    if not specs:
        return []
    chunk = Packed(specs, buf)
    chunk.run()
    return chunk.results(views=views, air_data=air_data)


def run_specs_parallel(specs: list[Any]) -> list[Any]:
    """Simulate ``specs`` (same integrator, compiled controllers) in parallel threads.

    Returns one :class:`~ghvppc.results.result.SimulationResult` per spec,
    equal to :func:`ghvppc.simulate.engine.run` of it (own arrays, Mach and
    dynamic pressure included).  Specs of several controllers run as one parallel
    call per controller (each its own compiled code).
    """
    groups: dict[Any, list[int]] = {}
    for i, s in enumerate(specs):
        groups.setdefault(_group_key(s), []).append(i)
    if len(groups) > 1:
        res: list[Any] = [None] * len(specs)
        for idx in groups.values():
            for i, r in zip(idx, run_specs_parallel([specs[i] for i in idx]), strict=True):
                res[i] = r
        return res
    return simulate_stacked(specs, views=False, air_data=True)


def _run_packed(chunk: Packed, threads: int) -> None:
    """:meth:`Packed.run` with ``threads`` numba threads (set per calling thread)."""
    import numba

    numba.set_num_threads(threads)
    chunk.run()


class PrangeExecutor(Executor):
    """All cores of this process as numba threads (``prange`` over runs).

    The calling thread builds and packs the next chunks of runs (:class:`Packed`),
    post-processes the oldest simulated one (metrics, flags, series) and writes
    finished batches while one background thread runs the queued chunks in
    ``threads`` numba threads with the GIL released: a pipeline across batch
    boundaries with :attr:`DEPTH` chunks queued, so the kernels do not wait for a
    post or a Parquet write.  ``DEPTH + 1`` sets of output buffers rotate.

    Parameters
    ----------
    threads : int, optional
        numba threads (default: all cores).
    chunk : int, optional
        Simulations per parallel call (default ``2 x threads``); bounds memory.
    """

    name = "prange"
    #: chunks queued for the simulation thread while the calling thread post-processes
    #: the oldest (so a batch write or a slow post does not leave the cores idle)
    DEPTH = 2
    #: the interpreter's GIL switch interval while the pipeline runs, s (Python's default:
    #: 5 ms).  When a parallel call returns, the simulation thread needs the GIL to start
    #: the next chunk; while the calling thread runs Python it gets it only after this
    #: interval, and the kernel threads idle meanwhile (docs/campaign.md, Session 6)
    SWITCH_INTERVAL = 0.0005

    def __init__(self, threads: int | None = None, chunk: int | None = None) -> None:
        self.n_workers = int(threads) if threads else cpu_count()
        self.chunk = int(chunk) if chunk else 2 * self.n_workers
        self._sim: Any = None
        self._threads = self.n_workers
        self._bufs: list[StackedBuffers | None] = [None] * (self.DEPTH + 1)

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
        """Stop the simulation thread; release the buffers."""
        sim, self._sim = self._sim, None
        if sim is not None:
            sim.shutdown(wait=True, cancel_futures=True)
        self._bufs = [None] * (self.DEPTH + 1)

    def _chunks(self, tasks: Iterable[BatchTask], done: list[Outcome]) -> Iterator[list[Any]]:
        """Chunks of ``(batch, slot, base row, spec)``; builds specs lazily, in order.

        A batch whose every run failed to build is complete at once: it goes to ``done``.
        """
        parts: dict[Any, list[Any]] = {}  # one open chunk per controller loop
        for task in tasks:
            ob = BatchAssembly(task)
            n_c = len(task.controllers)
            try:
                for i, (run, draw) in enumerate(zip(task.runs, task.draws, strict=True)):
                    for j, ctrl in enumerate(task.controllers):
                        base = _base_row(run, ctrl, draw)
                        try:
                            spec = task.case.build(ctrl, draw, run)
                            key = _group_key(spec)
                        except Exception as exc:
                            ob.put(i * n_c + j, error_row(base, exc), None)
                            continue
                        part = parts.setdefault(key, [])
                        part.append((ob, i * n_c + j, base, spec))
                        if len(part) == self.chunk:
                            yield parts.pop(key)
            except Exception as exc:  # a malformed task: the batch is lost, not the campaign
                done.append((task, exc))
                continue
            if ob.pending == 0:
                done.append((task, ob.output()))
        yield from parts.values()

    def imap_unordered(
        self, tasks: Iterable[BatchTask], max_in_flight: int | None = None
    ) -> Iterator[Outcome]:
        """Run the batches through the pipeline; yield each as soon as it is complete."""
        self.start()
        with short_switch_interval(self.SWITCH_INTERVAL):
            yield from self._pipeline(tasks)

    def _pipeline(self, tasks: Iterable[BatchTask]) -> Iterator[Outcome]:
        done: list[Outcome] = []
        queued: deque[tuple[list[Any], Packed | None, Any]] = deque()
        flip = 0
        for part in self._chunks(tasks, done):
            m = max(samples_needed(p[3]) for p in part)
            # the summary record when every run's case reads no more (worker.case_record)
            summary = all(case_record(p[0].task.case) == "summary" for p in part)
            record = "summary" if summary else "full"
            buf = self._bufs[flip]
            if buf is None or not buf.fits(len(part), m, record):
                buf = StackedBuffers(max(self.chunk, len(part)), m, sets=len(self._bufs),
                                     record=record)  # fmt: skip
                self._bufs[flip] = buf
            flip = (flip + 1) % len(self._bufs)
            try:  # packed here, so the simulation thread needs the GIL only to start the call
                chunk: Packed | None = Packed([p[3] for p in part], buf)
                fut: Any = self._sim.submit(_run_packed, chunk, self._threads)
            except Exception as exc:
                chunk, fut = None, exc
            queued.append((part, chunk, fut))
            if len(queued) > self.DEPTH:
                self._post(*queued.popleft(), done)
            while done:
                yield done.pop(0)
        while queued:
            self._post(*queued.popleft(), done)
            while done:
                yield done.pop(0)

    @staticmethod
    def _post(part: list[Any], chunk: Packed | None, fut: Any, done: list[Outcome]) -> None:
        """Rows and series of a simulated chunk; completed batches go to ``done``."""
        try:
            if isinstance(fut, BaseException):
                raise fut
            fut.result()
            assert chunk is not None
            results: list[Any] = chunk.results(air_data=True)  # views: the range check reads Mach
        except Exception as exc:
            results = [exc] * len(part)
        for (ob, slot, base, spec), res in zip(part, results, strict=True):
            if isinstance(res, Exception):
                ob.put(slot, error_row(base, res), None)
            else:
                row, s = result_row(ob.task.case, base, spec, res, ob.task.series, ob.task.time)
                ob.put(slot, row, s)
            if ob.pending == 0:
                done.append((ob.task, ob.output()))
