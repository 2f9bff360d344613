"""Worker pools of a reproduction: start method and log forwarding to the parent.

Used by the run stage (:mod:`ghvppc.reproduce.runner`) and the figure stage
(:mod:`ghvppc.reproduce.figures`); it imports neither.
"""

from __future__ import annotations

import contextlib
import logging
import logging.handlers
import multiprocessing
import os
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ["forwarded_logs", "pool_context"]


def _worker_logging(queue: Any, owner: int | None = None) -> None:
    """Pool initializer: send every log record of the worker to the parent's ``queue``.

    The worker also dies with its parent (:func:`ghvppc._procs.die_with_parent`), and
    moves what it inherited from the parent (about 80,000 objects after ``plan``: numba,
    the kernels, the jobs) out of the garbage collector's view (:func:`gc.freeze`): its
    collections then traverse only its own objects (measured on 12 runs and 12 figure
    tasks in one process: 0.47 -> 0.28 CPU s of collection).
    """
    import gc

    from ghvppc._procs import die_with_parent

    gc.freeze()
    die_with_parent(owner)
    root = logging.getLogger()
    for h in list(root.handlers):
        root.removeHandler(h)
    root.addHandler(logging.handlers.QueueHandler(queue))


@contextlib.contextmanager
def forwarded_logs(ctx: Any) -> Iterator[dict[str, Any]]:
    """Pool keyword arguments that route workers' log records through this process's handlers.

    A worker's warning (e.g. a run that stopped early) is then printed by the
    parent's handler (above a live progress bar, or as a plain line), never
    written over the bar from another process.
    """
    queue = ctx.Queue()

    def pump() -> None:
        while True:
            record = queue.get()
            if record is None:
                return
            logging.getLogger(record.name).handle(record)

    thread = threading.Thread(target=pump, name="ghvppc-log-forward", daemon=True)
    thread.start()
    try:
        yield {"initializer": _worker_logging, "initargs": (queue, os.getpid())}
    finally:
        queue.put(None)
        thread.join()
        queue.close()
        queue.join_thread()


def pool_context() -> Any:
    """Process start method of the pools: fork where available, else spawn."""
    methods = multiprocessing.get_all_start_methods()
    # fork inherits the parent's compiled kernels (no re-import, no JIT cache load)
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")
