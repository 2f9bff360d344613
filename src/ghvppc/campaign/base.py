"""The executor interface: what every place batches run in offers (no executor imports).

:mod:`ghvppc.campaign.executors` implements it in-process, on a process pool and on
Dask, :mod:`ghvppc.campaign.threads` on worker threads and :mod:`ghvppc.campaign.prange`
on numba ``prange`` threads; all import this module, and
``executors.make_executor`` picks one (so the implementations never import each other
back).
"""

from __future__ import annotations

import os
import sys
from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator
from contextlib import contextmanager

from ghvppc.campaign.worker import BatchOutput, BatchTask

__all__ = ["Executor", "Outcome", "cpu_count", "short_switch_interval"]

Outcome = tuple[BatchTask, BatchOutput | BaseException]


def cpu_count() -> int:
    """Cores available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def short_switch_interval(seconds: float) -> Iterator[None]:
    """Lower the interpreter's GIL switch interval to at most ``seconds`` inside the block.

    The in-process executors (threads, prange) run it while runs are in flight: a
    thread returning from a GIL-free compiled loop otherwise waits up to Python's
    default 5 ms for the GIL while another thread runs Python (docs/campaign.md,
    Session 6).  The previous interval is restored on exit, also when a generator
    holding the block is closed early.
    """
    previous = sys.getswitchinterval()
    sys.setswitchinterval(min(previous, seconds))
    try:
        yield
    finally:
        sys.setswitchinterval(previous)


class Executor(ABC):
    """Runs batch tasks somewhere; a context manager."""

    #: number of parallel workers
    n_workers: int = 1
    #: short description for the progress line and the benchmark
    name: str = "executor"

    def __enter__(self) -> Executor:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:  # noqa: B027 - optional hook
        """Acquire resources (pool, cluster)."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release resources; cancel work not yet started."""

    @abstractmethod
    def imap_unordered(
        self, tasks: Iterable[BatchTask], max_in_flight: int | None = None
    ) -> Iterator[Outcome]:
        """Run ``tasks``; yield ``(task, output or worker exception)`` as each finishes.

        At most ``max_in_flight`` tasks (default ``2 x workers``) run or wait at once.
        """
