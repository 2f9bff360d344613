"""Where batches run: in-process, a local process pool, or a Dask cluster.

Every executor offers :meth:`Executor.imap_unordered`: it takes batch tasks
lazily, keeps a bounded number in flight (``2 x workers``, so an interrupt or a
lost worker affects little work), and yields ``(task, output)`` as they finish,
where ``output`` is a :class:`~ghvppc.campaign.worker.BatchOutput` or -- when
the *worker* failed (process killed, pickling error) -- the exception.  A
failing *run* never surfaces here: :func:`~ghvppc.campaign.worker.run_batch`
records it.

* :class:`SerialExecutor` -- the calling process (``--workers 1``).
* :class:`ProcessExecutor` -- a ``concurrent.futures`` process pool (all
  cores; the default for Python controllers, else the worker threads of
  :mod:`ghvppc.campaign.threads`; :mod:`ghvppc.campaign.prange` is the numba
  ``prange`` one).  Workers are forked from a ``forkserver`` that
  has imported and warmed the compiled kernels once, so starting ``K`` workers
  costs little.  A pool broken by a dead worker is replaced transparently.
* :class:`DaskExecutor` -- a running ``dask.distributed`` scheduler
  (``address``) or a :class:`~distributed.LocalCluster` started for the command
  (``"local"``: processes, one thread each, one worker per core, on 127.0.0.1).

Results do not depend on the executor or the number of workers: each run is a
pure function of (case, controller, run index, draw).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from typing import Any

from ghvppc.campaign.base import Executor as Executor
from ghvppc.campaign.base import Outcome as Outcome
from ghvppc.campaign.base import cpu_count as cpu_count
from ghvppc.campaign.worker import BatchTask, run_batch

__all__ = [
    "DaskExecutor",
    "Executor",
    "ProcessExecutor",
    "SerialExecutor",
    "cpu_count",
    "make_executor",
]


class SerialExecutor(Executor):
    """Runs every batch in the calling process, in order."""

    name = "serial"

    def __init__(self) -> None:
        self.n_workers = 1

    def imap_unordered(
        self, tasks: Iterable[BatchTask], max_in_flight: int | None = None
    ) -> Iterator[Outcome]:
        """Run the tasks one after the other."""
        for task in tasks:
            try:
                yield task, run_batch(task)
            except Exception as exc:  # run_batch records run failures; this is a bug
                yield task, exc


# ----------------------------------------------------------------------------- processes
def _worker_init(owner: int | None = None) -> None:
    """Worker start-up: leave Ctrl-C to the parent (it stops the pool); die with the driver."""
    from ghvppc._procs import die_with_parent

    die_with_parent(owner, ignore_sigint=True)


class ProcessExecutor(Executor):
    """A local process pool.

    Parameters
    ----------
    workers : int, optional
        Number of processes (default: all cores).
    start_method : str
        ``forkserver`` (default; the server preloads and warms the kernels),
        ``spawn`` or ``fork``.
    """

    name = "processes"

    def __init__(self, workers: int | None = None, start_method: str = "forkserver") -> None:
        self.n_workers = int(workers) if workers else cpu_count()
        if self.n_workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.start_method = start_method
        self._pool: Any = None

    def _new_pool(self) -> Any:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        ctx = mp.get_context(self.start_method)
        if self.start_method == "forkserver":
            from multiprocessing import forkserver

            ctx.set_forkserver_preload(["ghvppc.campaign._preload"])
            forkserver.ensure_running()  # the server imports and warms while we go on
        return ProcessPoolExecutor(
            max_workers=self.n_workers, mp_context=ctx, initializer=_worker_init,
            initargs=(os.getpid(),),
        )  # fmt: skip

    def start(self) -> None:
        """Create the pool."""
        if self._pool is None:
            self._pool = self._new_pool()

    def close(self) -> None:
        """Shut the pool down, cancelling queued work and stopping the processes."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)

    def imap_unordered(
        self, tasks: Iterable[BatchTask], max_in_flight: int | None = None
    ) -> Iterator[Outcome]:
        """Submit lazily (at most ``2 x workers`` in flight); replace a broken pool."""
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        self.start()
        it = iter(tasks)
        pending: dict[Any, BatchTask] = {}
        limit = max_in_flight or 2 * self.n_workers
        exhausted = False
        while True:
            while not exhausted and len(pending) < limit:
                try:
                    task = next(it)
                except StopIteration:
                    exhausted = True
                    break
                try:
                    fut = self._pool.submit(run_batch, task)
                except BrokenProcessPool as exc:
                    yield task, exc
                    self._replace_pool()
                    continue
                pending[fut] = task
            if not pending:
                return
            done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            broken = False
            for fut in done:
                task = pending.pop(fut)
                err = fut.exception()
                if err is None:
                    yield task, fut.result()
                else:
                    broken = broken or isinstance(err, BrokenProcessPool)
                    yield task, err
            if broken:
                # every other in-flight future of a broken pool fails as well
                for fut, task in list(pending.items()):
                    err = fut.exception()
                    yield task, (err if err is not None else fut.result())
                pending.clear()
                self._replace_pool()

    def _replace_pool(self) -> None:
        self.close()
        self._pool = self._new_pool()


# ----------------------------------------------------------------------------- dask
class DaskExecutor(Executor):
    """A ``dask.distributed`` cluster.

    Parameters
    ----------
    address : str
        Scheduler address (``tcp://host:8786``) or ``"local"`` for a
        :class:`~distributed.LocalCluster` started (and stopped) here.
    n_workers : int, optional
        Workers of the local cluster (default: all cores).
    """

    name = "dask"

    def __init__(self, address: str = "local", n_workers: int | None = None) -> None:
        self.address = address
        self._local_workers = int(n_workers) if n_workers else cpu_count()
        self.n_workers = self._local_workers
        self._cluster: Any = None
        self._client: Any = None

    def start(self, timeout: float | None = None) -> None:
        """Connect (and start the local cluster); ``timeout`` s to reach a scheduler."""
        if self._client is not None:
            return
        try:
            from distributed import Client, LocalCluster
        except ImportError:  # optional dependency
            raise ValueError(
                "the Dask executor needs dask[distributed]: pip install 'ghvppc[dask]'"
            ) from None
        if self.address == "local":
            self._cluster = LocalCluster(
                n_workers=self._local_workers, threads_per_worker=1, processes=True,
                host="127.0.0.1", dashboard_address=None, silence_logs=40,
            )  # fmt: skip
            self._client = Client(self._cluster)
        else:
            kw = {} if timeout is None else {"timeout": timeout}
            self._client = Client(self.address, **kw)
            info = self._client.scheduler_info()
            self.n_workers = max(
                1, sum(int(w.get("nthreads", 1)) for w in info.get("workers", {}).values())
            )

    def close(self) -> None:
        """Disconnect (and stop the local cluster)."""
        client, self._client = self._client, None
        cluster, self._cluster = self._cluster, None
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()

    def imap_unordered(
        self, tasks: Iterable[BatchTask], max_in_flight: int | None = None
    ) -> Iterator[Outcome]:
        """Submit lazily (at most ``2 x workers`` in flight), yield as completed."""
        from distributed import as_completed

        self.start()
        it = iter(tasks)
        inflight: dict[str, tuple[Any, BatchTask]] = {}
        limit = max_in_flight or 2 * max(self.n_workers, 1)

        def submit_next() -> Any | None:
            try:
                task = next(it)
            except StopIteration:
                return None
            fut = self._client.submit(run_batch, task, pure=False)
            inflight[fut.key] = (fut, task)
            return fut

        first = []
        while len(inflight) < limit:
            f = submit_next()
            if f is None:
                break
            first.append(f)
        if not first:
            return
        ac = as_completed(first)
        try:
            for fut in ac:
                _, task = inflight.pop(fut.key)
                if fut.status == "finished":
                    yield task, fut.result()
                else:
                    try:
                        exc: BaseException = fut.exception()
                    except BaseException as e:  # a cancelled future raises here
                        exc = e
                    yield task, exc
                fut.release()
                while len(inflight) < limit:
                    nf = submit_next()
                    if nf is None:
                        break
                    ac.add(nf)
        finally:
            for f, _ in inflight.values():
                f.cancel()
            inflight.clear()


#: local executor kinds of ``make_executor`` (the first is the default)
LOCAL_KINDS: tuple[str, ...] = ("auto", "threads", "prange", "processes")


def make_executor(
    workers: int | None = None,
    dask: str | None = None,
    kind: str = LOCAL_KINDS[0],
    compiled: bool = True,
) -> Executor:
    """The executor for the CLI options ``--workers K``, ``--dask ADDRESS|local``, ``--executor``.

    ``kind`` selects the local executor: ``threads`` (worker threads in this
    process, each simulating whole runs), ``prange`` (numba ``prange`` over chunks
    of runs), ``processes`` (process pool) or ``auto`` (the default): ``threads``
    when every controller runs compiled (``compiled``), else ``processes`` (a
    Python controller holds the GIL: it needs a process per worker).  ``threads``
    is the fastest (``docs/campaign.md``: no worker start-up, no transfer of rows
    and series between processes, no barrier between runs, no parallel kernel to
    load or compile).  One worker runs in-process.
    """
    if kind not in LOCAL_KINDS:
        from ghvppc._validation import closest

        raise ValueError(
            f"unknown executor {kind!r}{closest(kind, LOCAL_KINDS)} "
            f"(allowed: {', '.join(LOCAL_KINDS)})"
        )
    if dask:
        if kind != "auto":  # it was silently ignored
            raise ValueError(
                f"--executor {kind} chooses a local executor; with --dask the scheduler "
                "runs the batches (drop --executor or --dask)"
            )
        return DaskExecutor(dask, n_workers=workers)
    n = int(workers) if workers else cpu_count()
    if n == 1:
        return SerialExecutor()
    if kind == "auto":
        kind = "threads" if compiled else "processes"
    if kind == "threads":
        from ghvppc.campaign.threads import ThreadExecutor

        return ThreadExecutor(n)
    if kind == "prange":
        from ghvppc.campaign.prange import PrangeExecutor

        return PrangeExecutor(n)
    return ProcessExecutor(n)
