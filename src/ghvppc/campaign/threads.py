"""Worker-thread executor: each thread takes the next run, simulates it and post-processes it.

One process, ``workers`` Python threads.  Each thread takes the next (run,
controller) of the open batches, builds its spec, runs it through the
controller's single-run compiled loop (:func:`ghvppc.simulate.loop.controller_loop`,
compiled ``nogil``: the GIL is released for the whole run) into its own reused
loop buffers, and post-processes it itself (flags, compiled metrics -- also
``nogil`` -- and series) with exactly the code of
:func:`~ghvppc.campaign.worker.run_batch` (:func:`~ghvppc.campaign.worker.run_one`),
so the rows are identical.  The calling thread only opens batches and writes the
finished ones.

Unlike the ``prange`` executor (chunks of runs, a barrier at the end of every
parallel call) no thread ever waits for another: a thread the OS preempts delays
its own run only.  No parallel kernel is compiled (a campaign's first run needs
only the loop :func:`ghvppc.simulate` uses).  Measured figures:
``docs/campaign.md``.
"""

from __future__ import annotations

import queue
import threading
from collections import deque
from collections.abc import Iterable, Iterator
from typing import Any

from ghvppc.campaign.base import Executor, Outcome, cpu_count, short_switch_interval
from ghvppc.campaign.worker import BatchAssembly, BatchTask, run_one

__all__ = ["ThreadExecutor"]


class _Open:
    """A batch being assembled by the workers (:class:`BatchAssembly`) and where it goes."""

    def __init__(self, task: BatchTask, results: queue.SimpleQueue[Outcome]) -> None:
        self.task = task
        self.batch = BatchAssembly(task)
        self.results = results
        self.failed = False

    def put(self, slot: int, row: dict[str, Any], series: Any, lock: threading.Lock) -> None:
        """Store a finished run; the last one sends the batch to ``results``."""
        with lock:
            if self.failed:
                return
            self.batch.put(slot, row, series)
            complete = self.batch.pending == 0
        if complete:
            self.results.put((self.task, self.batch.output()))

    def fail(self, exc: BaseException, lock: threading.Lock) -> None:
        """The batch is lost (a bug outside the per-run error handling)."""
        with lock:
            if self.failed:
                return
            self.failed = True
        self.results.put((self.task, exc))


class ThreadExecutor(Executor):
    """``workers`` threads in this process, each simulating and post-processing whole runs.

    The calling thread keeps at most ``max_in_flight`` batches (default ``2 x
    workers``) open and yields each as soon as its last run is done; the workers
    take the runs of the open batches in order (run-major, then controller), so
    batches finish one after the other and their writes overlap the simulation.

    A run whose build or simulation raises becomes an error row (as in every
    executor).  ``Ctrl-C`` in the calling thread: the runs not started are
    dropped, each worker finishes the run it is simulating (the loop cannot be
    interrupted) and stops; :meth:`close` waits for that.

    Parameters
    ----------
    workers : int, optional
        Worker threads (default: all cores).
    """

    name = "threads"
    #: the interpreter's GIL switch interval while runs are in flight, s (Python's
    #: default: 5 ms).  A worker returning from its GIL-free loop needs the GIL for the
    #: run's Python (result, metrics call, row); while another thread runs Python it gets
    #: it only after this interval (docs/campaign.md, Session 6: the prange hand-off)
    SWITCH_INTERVAL = 0.0005

    def __init__(self, workers: int | None = None) -> None:
        self.n_workers = int(workers) if workers else cpu_count()
        if self.n_workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self._threads: list[threading.Thread] = []
        self._cv = threading.Condition()
        self._work: deque[tuple[_Open, int, int, Any, str]] = deque()
        self._stop = False
        self._lock = threading.Lock()  # the open batches' assembly
        self._build = threading.Lock()  # spec builds (cases cache their base specs)

    def start(self) -> None:
        """Start the worker threads."""
        if self._threads:
            return
        self._stop = False
        self._threads = [
            threading.Thread(target=self._worker, name=f"ghvppc-run-{i}", daemon=True)
            for i in range(self.n_workers)
        ]
        for t in self._threads:
            t.start()

    def close(self) -> None:
        """Drop the runs not started; wait for the workers to finish their current run."""
        with self._cv:
            self._stop = True
            self._work.clear()
            self._cv.notify_all()
        for t in self._threads:
            t.join()
        self._threads = []

    def _worker(self) -> None:
        """Take the next run, simulate and post-process it (its loop buffers: this thread's)."""
        while True:
            with self._cv:
                while not self._work and not self._stop:
                    self._cv.wait()
                if self._stop:
                    return
                ob, slot, run, draw, ctrl = self._work.popleft()
            task = ob.task
            try:
                row, series = run_one(task.case, ctrl, run, draw, task.series, task.time,
                                      build_lock=self._build)  # fmt: skip
                ob.put(slot, row, series, self._lock)
            except BaseException as exc:  # noqa: BLE001 - a bug here must not hang the caller
                ob.fail(exc, self._lock)

    def imap_unordered(
        self, tasks: Iterable[BatchTask], max_in_flight: int | None = None
    ) -> Iterator[Outcome]:
        """Open up to ``max_in_flight`` batches for the workers; yield each when complete."""
        self.start()
        with short_switch_interval(self.SWITCH_INTERVAL):
            try:
                yield from self._feed(tasks, max_in_flight or 2 * self.n_workers)
            finally:
                with self._cv:  # an abandoned call (Ctrl-C, an error): drop what did not start
                    self._work.clear()

    def _feed(self, tasks: Iterable[BatchTask], limit: int) -> Iterator[Outcome]:
        results: queue.SimpleQueue[Outcome] = queue.SimpleQueue()
        it = iter(tasks)
        open_ = 0
        exhausted = False
        while True:
            while not exhausted and open_ < limit:
                try:
                    task = next(it)
                except StopIteration:
                    exhausted = True
                    break
                try:
                    items = [(run, draw, ctrl)
                             for run, draw in zip(task.runs, task.draws, strict=True)
                             for ctrl in task.controllers]  # fmt: skip
                except Exception as exc:  # a malformed task: the batch is lost, not the campaign
                    yield task, exc
                    continue
                if not items:
                    yield task, BatchAssembly(task).output()
                    continue
                ob = _Open(task, results)
                with self._cv:
                    self._work.extend((ob, slot, *item) for slot, item in enumerate(items))
                    self._cv.notify(min(len(items), self.n_workers))
                open_ += 1
            if open_ == 0:
                return
            outcome = results.get()
            open_ -= 1
            yield outcome
