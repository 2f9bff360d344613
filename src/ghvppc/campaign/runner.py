"""Run a Monte Carlo campaign: draw, dispatch batches, checkpoint, resume, summarise.

Run ``i`` (``0 <= i < runs``) draws its dispersed parameters from
``default_rng(SeedSequence(seed).spawn(runs)[i])``; every controller sees that
same draw.  Runs are grouped into batches of consecutive indices; each finished
batch is written at once (a Parquet part and a netCDF series file, both
atomic), so an interrupted campaign restarted with ``resume=True`` does only
the missing batches and ends with exactly the same table.

Worker failures are contained: a batch lost with its worker process is retried
run by run, and a run lost again is retried alone; a run that kills its worker
twice in isolation is recorded as ``termination = "worker_lost"``.  A run that
raises or diverges is recorded by the worker itself (:mod:`ghvppc.campaign.worker`).
"""

from __future__ import annotations

import datetime as _dt
import math
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ghvppc.campaign.dispersions import DispersionSet
from ghvppc.campaign.draws import draw_run
from ghvppc.campaign.executors import Executor, SerialExecutor
from ghvppc.campaign.storage import FORMAT, CampaignError, CampaignStore
from ghvppc.campaign.worker import BatchOutput, BatchTask, SeriesSpec, series_grid

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = [
    "CampaignResult",
    "CampaignSpec",
    "Progress",
    "build_manifest",
    "check_folder",
    "default_batch_size",
    "run_campaign",
]


class Progress(Protocol):
    """Receives progress of a campaign (e.g. a rich progress bar)."""

    def start(self, total: int, done: int, failed: int) -> None:
        """``total`` runs, ``done`` already finished (resume), ``failed`` simulations."""

    def advance(self, runs: int, failed: int) -> None:
        """``runs`` more runs finished, ``failed`` of their simulations did not finish."""

    def stop(self) -> None:
        """The campaign ended (or was interrupted)."""


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign runs.

    Attributes
    ----------
    case : Case
        The base case (:mod:`ghvppc.campaign.cases`).
    controllers : tuple of str
        Controllers; each sees the same draw of each run.
    runs : int
        Number of runs ``N``.
    seed : int
        Campaign seed ``S``.
    dispersions : DispersionSet
        What is drawn per run (must be the case's own dispersions).
    series : SeriesSpec, optional
        Decimated time series to store (``None``: none).
    batch_size : int, optional
        Runs per batch (default :func:`default_batch_size`; a resumed campaign
        keeps its stored value).
    """

    case: Any
    controllers: tuple[str, ...]
    runs: int
    seed: int
    dispersions: DispersionSet
    series: SeriesSpec | None = field(default_factory=SeriesSpec)
    batch_size: int | None = None

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise ValueError(f"runs must be >= 1, got {self.runs}")
        if not self.controllers:
            raise ValueError("at least one controller is needed")
        if len(set(self.controllers)) != len(self.controllers):
            raise ValueError(f"controllers must be distinct, got {list(self.controllers)}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        if self.batch_size is not None and self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}")


@dataclass
class CampaignResult:
    """Outcome of :func:`run_campaign`.

    Attributes
    ----------
    path : Path
        The campaign folder.
    table : pandas.DataFrame
        Every (run, controller) row.
    simulated : int
        Runs executed by this call (fewer than ``runs`` after a resume).
    elapsed : float
        Wall time of this call, s.
    summary : dict
        :func:`ghvppc.campaign.summary.summarise` of the table (if requested).
    """

    path: Path
    table: pd.DataFrame
    simulated: int
    elapsed: float
    summary: dict[str, Any] = field(default_factory=dict)
    #: files found in the folder that did not belong (moved to ``DIR/rejected/``) and why
    rejected: list[tuple[Path, str]] = field(default_factory=list)


#: memory of one (run, controller) row of the run table while it is assembled
#: (about 100 float64 columns, held up to three times by pandas), bytes
ROW_BYTES = 100 * 8 * 3


def check_campaign_memory(spec: CampaignSpec) -> None:
    """Refuse a campaign whose final run table cannot fit in memory (one line)."""
    from ghvppc.simulate.engine import check_memory

    rows = spec.runs * len(spec.controllers)
    check_memory(
        rows * ROW_BYTES,
        f"the run table of {spec.runs} runs x {len(spec.controllers)} controllers ({rows} rows)",
        "lower --runs (or split the campaign into several folders with different seeds)",
    )


def batch_runs(batch: int, runs: int, batch_size: int) -> range:
    """The run indices of batch ``batch``."""
    return range(batch * batch_size, min(runs, (batch + 1) * batch_size))


#: most memory the envelope figure's series may take when kept from the batches (else
#: the summary reads them from the series files), bytes: ~21,000 runs x 1 controller
#: of a 100 s scenario at the default 0.1 s spacing
SERIES_MEMORY_BYTES = 256 * 2**20

#: largest default batch, runs (bounds the work an interrupt or a lost worker costs)
MAX_DEFAULT_BATCH = 256


def default_batch_size(runs: int, workers: int) -> int:
    """About four batches per worker, between 1 and :data:`MAX_DEFAULT_BATCH` runs each.

    Every batch costs the driver a Parquet part and a series file (~20-40 ms of
    pandas, pyarrow and netCDF work whatever its size), so few large batches
    keep that off the critical path; four per worker still balance a process
    pool and bound what an interrupt loses (``docs/campaign.md``).
    """
    return int(min(MAX_DEFAULT_BATCH, max(1, math.ceil(runs / (4 * max(1, workers))))))


def build_manifest(spec: CampaignSpec, batch_size: int) -> dict[str, Any]:
    """The manifest of a campaign (what ``--resume`` compares)."""
    from ghvppc import __version__

    series = None
    if spec.series is not None:
        series = {"every": spec.series.every, "variables": list(spec.series.variables)}
    return {
        "format": FORMAT,
        "package_version": __version__,
        "scenario": getattr(spec.case, "label", ""),
        "case": spec.case.describe(),
        "controllers": list(spec.controllers),
        "runs": int(spec.runs),
        "seed": int(spec.seed),
        "seed_rule": "run i draws from numpy.random.default_rng(SeedSequence(seed).spawn(runs)[i])",
        "dispersions": spec.dispersions.model_dump(mode="json"),
        "series": series,
        "batch_size": int(batch_size),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


def _lost_output(task: BatchTask, exc: BaseException) -> BatchOutput:
    text = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]
    rows = []
    for run, draw in zip(task.runs, task.draws, strict=True):
        for ctrl in task.controllers:
            row: dict[str, Any] = {"run": run, "controller": ctrl}
            row.update({f"draw.{k}": float(v) for k, v in draw.items()})
            row.update(termination="worker_lost", termination_time=math.nan, error=text,
                       finished=False, in_range=False, in_bounds=None, success=False)  # fmt: skip
            rows.append(row)
    series = None
    if task.series is not None and task.time is not None:
        shape = (len(task.runs), len(task.controllers), task.time.size)
        series = {v: np.full(shape, np.nan, np.float32) for v in task.series.variables}
    return BatchOutput(task.batch, task.runs, rows, series, task.time, 0.0)


def _merge(outputs: list[BatchOutput]) -> BatchOutput:
    """One output from the pieces of a batch retried run by run (sorted by run)."""
    if len(outputs) == 1:
        return outputs[0]
    outputs = sorted(outputs, key=lambda o: min(o.runs))
    runs = tuple(r for o in outputs for r in o.runs)
    rows = [row for o in outputs for row in o.rows]
    series = None
    first = outputs[0]
    if all(o.series is not None for o in outputs) and first.series is not None:
        series = {
            v: np.concatenate([o.series[v] for o in outputs if o.series is not None], axis=0)
            for v in first.series
        }
    wall = sum(o.wall_time for o in outputs)
    return BatchOutput(first.batch, runs, rows, series, first.time, wall)


def preload(*work: Callable[[], None]) -> Any:
    """Run ``work`` (functions) in a daemon thread, started here; returns the thread.

    The campaign's first batch write and its summary import and initialise
    pandas, pyarrow, xarray's netCDF backend and matplotlib (~1.5 s): in the
    calling thread, during the runs, that is time in which it feeds no kernel
    (prange) and, at the end, time a core idles.  In the background while the
    first chunks simulate, it costs its CPU where the CPU is shared.  Failures are
    ignored (what failed fails again where it is used).  Join the thread before
    forking.
    """

    def run() -> None:
        for w in work:
            try:
                w()
            except Exception:  # noqa: S112 - reported where it is used
                continue

    thread = threading.Thread(target=run, name="ghvppc-preload", daemon=True)
    thread.start()
    return thread


def _n_failed(rows: Iterable[Mapping[str, Any]]) -> int:
    return sum(1 for r in rows if not r.get("finished", False))


def execute_tasks(
    executor: Executor,
    tasks: Iterable[BatchTask],
    on_output: Callable[[BatchOutput], None],
) -> None:
    """Run ``tasks`` (consumed lazily); retry work lost to dead workers.

    A lost batch is split run by run; a lost single run is retried in
    isolation (alone in flight, so that a run that kills its worker takes no
    bystander with it), and recorded as ``worker_lost`` if it fails there twice.
    """
    queue: Iterable[BatchTask] = tasks
    first = True
    while True:
        retry: list[BatchTask] = []
        if first:
            groups: list[tuple[Iterable[BatchTask], int | None]] = [(queue, None)]
        else:
            items = list(queue)
            if not items:
                return
            groups = [([t for t in items if t.attempt == 0], None),
                      ([t for t in items if t.attempt > 0], 1)]  # fmt: skip
        first = False
        for group, limit in groups:
            for task, out in executor.imap_unordered(group, max_in_flight=limit):
                if isinstance(out, BatchOutput):
                    on_output(out)
                elif len(task.runs) > 1:
                    retry.extend(task.split())
                elif task.attempt < 2:
                    retry.append(replace(task, attempt=task.attempt + 1))
                else:
                    on_output(_lost_output(task, out))
        queue = retry


def run_campaign(
    spec: CampaignSpec,
    out_dir: str | Path,
    executor: Executor | None = None,
    *,
    resume: bool = False,
    progress: Progress | None = None,
    summary: bool = True,
    plots: bool = True,
) -> CampaignResult:
    """Run (or resume) a campaign into ``out_dir``.

    Parameters
    ----------
    spec : CampaignSpec
        Case, controllers, runs, seed, dispersions, series settings.
    out_dir : str or Path
        Campaign folder (see :mod:`ghvppc.campaign.storage`).
    executor : Executor, optional
        Where the batches run (default: in this process).  Started and closed here.
    resume : bool
        Continue the campaign in ``out_dir``: its manifest must match ``spec``
        (else :class:`CampaignError`); only missing batches are run.
    progress : Progress, optional
        Progress receiver.
    summary, plots : bool
        Write ``summary.md``/``summary.json`` (and the plots) at the end.

    Returns
    -------
    CampaignResult

    Raises
    ------
    CampaignError
        ``out_dir`` already holds a campaign and ``resume`` is false, or the
        stored manifest does not match.
    KeyboardInterrupt
        Propagated after the executor is shut down; finished batches are kept.
    """
    t_start = time.perf_counter()
    executor = executor or SerialExecutor()
    store = CampaignStore(out_dir)
    existed = store.root.exists()
    try:
        with store.locked():
            return _run(spec, store, executor, resume, progress, summary, plots, t_start)
    except BaseException:
        if not existed:
            _remove_if_unused(store)
        raise
    finally:
        executor.close()


def _remove_if_unused(store: CampaignStore) -> None:
    """Remove a folder this call created when it failed before finishing any batch."""
    import contextlib

    if store.done_batches():
        return  # checkpoints worth resuming
    for name in (".lock", "manifest.json"):
        with contextlib.suppress(OSError):
            (store.root / name).unlink()
    store.clean_temporaries()
    for folder in (store.parts, store.series, store.root):
        with contextlib.suppress(OSError):
            folder.rmdir()  # only if empty: never anything this call did not write


def check_folder(spec: CampaignSpec, out_dir: str | Path, resume: bool) -> dict[str, Any] | None:
    """Check that ``out_dir`` can take (or continue) the campaign; return its manifest.

    Raises
    ------
    CampaignError
        The folder holds a campaign and ``resume`` is false, or its manifest
        does not match ``spec``.
    """
    store = CampaignStore(out_dir)
    if store.root.exists() and not store.root.is_dir():
        raise CampaignError(f"--out {str(store.root)!r} exists and is not a folder")
    check_campaign_memory(spec)
    stored = store.read_manifest()
    if stored is None:
        found = store.foreign_entries()
        if found:
            raise CampaignError(
                f"{str(store.root)!r} holds campaign files ({', '.join(found)}) but no "
                "manifest.json, so nothing proves what they are; use another --out"
            )
        return None
    if not resume:
        raise CampaignError(
            f"{str(store.root)!r} already holds a campaign; pass --resume to continue it "
            "or choose another --out"
        )
    batch_size = int(stored.get("batch_size", 0)) or default_batch_size(spec.runs, 1)
    store.check_manifest(stored, build_manifest(spec, batch_size))
    return stored


def _run(
    spec: CampaignSpec,
    store: CampaignStore,
    executor: Executor,
    resume: bool,
    progress: Progress | None,
    summary: bool,
    plots: bool,
    t_start: float,
) -> CampaignResult:
    stored = check_folder(spec, store.root, resume)
    if stored is not None:
        batch_size = int(stored.get("batch_size", 0)) or default_batch_size(spec.runs, 1)
        manifest = build_manifest(spec, batch_size)
        manifest["created"] = stored.get("created", manifest["created"])
    else:
        if spec.batch_size is None:
            executor.start()  # a remote Dask cluster tells its size only once connected
        batch_size = spec.batch_size or default_batch_size(spec.runs, executor.n_workers)
        manifest = build_manifest(spec, batch_size)
    store.clean_temporaries()
    store.write_manifest(manifest)
    store.bind(manifest)
    if summary and plots and spec.series is not None:
        from ghvppc.campaign.summary import ENVELOPE_VARIABLES

        store.keep_series(ENVELOPE_VARIABLES, SERIES_MEMORY_BYTES)

    n_batches = -(-spec.runs // batch_size)
    rejected: list[tuple[Path, str]] = []
    done, rejected = store.audit(spec.runs, batch_size, len(spec.controllers),
                                 spec.series is not None)  # fmt: skip
    t_grid = None
    if spec.series is not None:
        t0, dt, n_steps, decim = spec.case.timing()
        t_grid = series_grid(t0, dt, n_steps, decim, spec.series.every)

    def runs_of(b: int) -> range:
        return batch_runs(b, spec.runs, batch_size)

    def make_tasks() -> Iterable[BatchTask]:
        """Tasks of the missing batches, built lazily (draws from the SeedSequence rule)."""
        for b in range(n_batches):
            if b in done:
                continue
            rr = runs_of(b)
            yield BatchTask(
                batch=b,
                runs=tuple(rr),
                draws=tuple(draw_run(spec.dispersions, spec.seed, i) for i in rr),
                case=spec.case,
                controllers=tuple(spec.controllers),
                series=spec.series,
                time=t_grid,
            )  # fmt: skip

    n_done = sum(len(runs_of(b)) for b in done)
    todo = n_done < spec.runs
    if todo:
        executor.start()  # before the progress thread (no thread when the pool starts)
    warm = None
    write_ready = threading.Event()  # the write path is warm (the plots may still warm up)
    if todo:
        from ghvppc.campaign.storage import warm_write_path
        from ghvppc.campaign.summary import warm_plotting

        warm = preload(warm_write_path, write_ready.set,
                       *([warm_plotting] if summary and plots else []))  # fmt: skip
    if progress is not None:
        failed0 = _n_failed(store.read_table(batches=done).to_dict("records")) if done else 0
        progress.start(spec.runs, n_done, failed0)

    partial: dict[int, list[BatchOutput]] = {}
    simulated = 0
    #: finished batches not written yet: held while the preload thread imports what a
    #: write needs (a write now would wait for those imports, the cores idle meanwhile)
    held: list[tuple[BatchOutput, range]] = []

    def record() -> None:
        nonlocal simulated
        while held:
            merged, rr = held.pop(0)
            store.write_batch(merged, spec.controllers, rr)
            done.add(merged.batch)
            simulated += len(merged.runs)
            if progress is not None:
                progress.advance(len(merged.runs), _n_failed(merged.rows))

    def on_output(out: BatchOutput) -> None:
        pieces = partial.setdefault(out.batch, [])
        pieces.append(out)
        got = {r for o in pieces for r in o.runs}
        rr = runs_of(out.batch)
        if got != set(rr):
            return
        held.append((_merge(partial.pop(out.batch)), rr))
        if warm is None or write_ready.is_set():
            record()

    try:
        if todo:
            execute_tasks(executor, make_tasks(), on_output)
        record()
    except BaseException:
        # what finished is kept, also on KeyboardInterrupt: batches held for the warm-up
        # are written now (each write is atomic; a second interrupt stops the writing)
        record()
        raise
    finally:
        if progress is not None:
            progress.stop()
    executor.close()
    if warm is not None:
        warm.join()  # before the summary forks its render child

    missing = n_batches - len(done)
    if missing:  # pragma: no cover - execute_tasks records every batch
        raise CampaignError(f"{missing} batches were not recorded; rerun with --resume")
    table = store.read_table(spec.controllers, batches=range(n_batches))
    store.write_table(table)
    summ: dict[str, Any] = {}
    if summary:
        from ghvppc.campaign.summary import write_summary

        series = None
        if plots and t_grid is not None:
            series = store.memory_series(range(n_batches), spec.controllers, t_grid)
        summ = write_summary(store.root, table, manifest, plots=plots, series=series)
    return CampaignResult(store.root, table, simulated, time.perf_counter() - t_start, summ,
                          rejected)  # fmt: skip
