"""The work unit of a campaign: one batch of runs, every controller, in one process.

:func:`run_batch` is what executors send to a worker (a local process, a Dask
worker or the calling process).  It never raises for a failing *run*: a run
whose build or simulation raises is recorded with ``termination = "error"`` and
the exception text, a run that diverges with its termination reason.  Only an
infrastructure failure (the worker process dies) loses a batch; the runner then
retries it (see :mod:`ghvppc.campaign.runner`).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from contextlib import nullcontext
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "ALPHA_RANGE_TOLERANCE_DEG",
    "DEFAULT_SERIES_VARIABLES",
    "SERIES_VARIABLES",
    "BatchAssembly",
    "BatchOutput",
    "BatchTask",
    "SeriesSpec",
    "evaluate_result",
    "in_database_range",
    "run_batch",
    "run_one",
    "series_grid",
]

#: variables that can be stored as decimated time series, with their units
SERIES_VARIABLES: dict[str, str] = {
    "e_alpha": "rad",
    "e_beta": "rad",
    "e_mu": "rad",
    "alpha": "rad",
    "beta": "rad",
    "mu": "rad",
    "p": "rad/s",
    "q": "rad/s",
    "r": "rad/s",
    "delta_e": "rad",
    "delta_a": "rad",
    "delta_r": "rad",
    "rho_lower_alpha": "rad",
    "rho_upper_alpha": "rad",
    "rho_lower_beta": "rad",
    "rho_upper_beta": "rad",
    "rho_lower_mu": "rad",
    "rho_upper_mu": "rad",
    "h": "m",
    "V": "m/s",
}
DEFAULT_SERIES_VARIABLES: tuple[str, ...] = (
    "e_alpha", "e_beta", "e_mu", "delta_e", "delta_a", "delta_r",
)  # fmt: skip
_STATE_INDEX = {"V": 0, "h": 3, "alpha": 6, "beta": 7, "mu": 8, "p": 9, "q": 10, "r": 11,
                "delta_e": 12, "delta_a": 13, "delta_r": 14}  # fmt: skip


@dataclass(frozen=True)
class SeriesSpec:
    """Which decimated time series to keep.

    Attributes
    ----------
    every : float
        Sample spacing of the stored series, s (rounded to a multiple of the
        result's sample spacing).
    variables : tuple of str
        Names from :data:`SERIES_VARIABLES`.
    """

    every: float = 0.1
    variables: tuple[str, ...] = DEFAULT_SERIES_VARIABLES

    def __post_init__(self) -> None:
        if not (math.isfinite(self.every) and self.every > 0.0):
            raise ValueError(f"series spacing must be > 0 s, got {self.every}")
        bad = [v for v in self.variables if v not in SERIES_VARIABLES]
        if bad:
            raise ValueError(
                f"unknown series variable(s) {bad} (allowed: {', '.join(SERIES_VARIABLES)})"
            )


@dataclass(frozen=True)
class BatchTask:
    """One batch: consecutive runs, every controller.

    Attributes
    ----------
    batch : int
        Batch index (names the checkpoint files).
    runs : tuple of int
        Run indices (a subset of the batch when it is retried run by run).
    draws : tuple of dict
        The draw of each run, ``{parameter name: value}``.
    case : Case
        What to simulate (:mod:`ghvppc.campaign.cases`).
    controllers : tuple of str
        Controllers; each sees the same draw.
    series : SeriesSpec, optional
        Time series to keep (``None``: none).
    time : ndarray, optional
        The campaign's series time grid, s (with ``series``).
    attempt : int
        How many times this work was already lost to a worker failure.
    """

    batch: int
    runs: tuple[int, ...]
    draws: tuple[Mapping[str, float], ...]
    case: Any
    controllers: tuple[str, ...]
    series: SeriesSpec | None = None
    time: NDArray[np.float64] | None = None
    attempt: int = 0

    def split(self) -> list[BatchTask]:
        """One task per run (used to isolate a run that kills its worker)."""
        return [
            BatchTask(
                self.batch,
                (r,),
                (d,),
                self.case,
                self.controllers,
                self.series,
                self.time,
                self.attempt,
            )  # fmt: skip
            for r, d in zip(self.runs, self.draws, strict=True)
        ]


@dataclass
class BatchOutput:
    """What a worker returns for one task.

    Attributes
    ----------
    batch : int
        Batch index.
    runs : tuple of int
        Run indices, in task order.
    rows : list of dict
        One row per (run, controller), run-major.
    series : dict of ndarray, optional
        ``{variable: (n_runs, n_controllers, n_time) float32}``.
    time : ndarray, optional
        The series time grid, s.
    wall_time : float
        Seconds spent by the worker (not part of the results).
    """

    batch: int
    runs: tuple[int, ...]
    rows: list[dict[str, Any]] = field(default_factory=list)
    series: dict[str, NDArray[np.float32]] | None = None
    time: NDArray[np.float64] | None = None
    wall_time: float = 0.0


def _one_line(exc: BaseException, limit: int = 300) -> str:
    text = " ".join(str(exc).split())
    msg = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return msg if len(msg) <= limit else msg[: limit - 3] + "..."


def series_grid(
    t0: float, dt: float, n_steps: int, decimation: int, every: float
) -> NDArray[np.float64]:
    """Stored-series time grid: every ``k``-th recorded sample, ``k = round(every / dt_s)``.

    ``dt_s = dt * decimation`` is the spacing of the recorded samples.
    """
    k = max(1, int(round(every / (dt * decimation))))
    return np.asarray(t0 + np.arange(0, n_steps + 1, k * decimation) * dt, dtype=np.float64)


def _grid_rows(t: NDArray[np.float64], t0: float, dt: float, decimation: int,
               want: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:  # fmt: skip
    """The recorded rows at the integration steps ``want`` and which of them exist.

    ``(rows, ok)``: ``ok[j]`` whether step ``want[j]`` was recorded, ``rows`` the rows
    of those that were (``rows.size == ok.sum()``).  The recorded times increase, so a
    step is recorded at most once.  The loop records step ``i * decimation`` in row
    ``i`` (then possibly a last, failing step): the rows are guessed from that and the
    guess verified on the guessed rows alone; only a result the guess does not fit is
    searched (every recorded time converted to its step, a search per wanted step).
    Both give the same rows.
    """
    n = t.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(want.size, dtype=bool)
    d = max(int(decimation), 1)
    guess = want // d
    ok = guess < n
    rows = guess[ok]
    if (
        np.all(want % d == 0)
        and np.array_equal(np.rint((t[rows] - t0) / dt).astype(np.int64), want[ok])
        and (ok.all() or np.all(want[~ok] > np.rint((t[-1] - t0) / dt)))
    ):  # each guessed row holds its step; the steps not guessed are past the last row
        return rows, ok
    step_idx = np.rint((t - t0) / dt).astype(np.int64)
    pos = np.minimum(np.searchsorted(step_idx, want), n - 1)
    ok = step_idx[pos] == want
    return pos[ok], ok


def _as_slice(rows: NDArray[np.int64]) -> NDArray[np.int64] | slice:
    """``rows`` as the equivalent slice when they are evenly spaced and increasing."""
    m = rows.size
    if m == 0:
        return rows
    step = int(rows[1] - rows[0]) if m > 1 else 1
    first = int(rows[0])
    if step < 1 or not np.array_equal(rows, np.arange(first, first + m * step, step)):
        return rows
    return slice(first, first + (m - 1) * step + 1, step)


def _series_of(
    result: Any, spec: Any, variables: tuple[str, ...], t_grid: NDArray[np.float64]
) -> dict[str, NDArray[np.float32]]:
    """The result sampled at the integration steps of ``t_grid`` (NaN where absent)."""
    from ghvppc.simulate.loop import diag_offsets
    from ghvppc.vehicle.layout import S_ALPHA

    n = t_grid.size
    t = np.asarray(result.t, dtype=np.float64)
    want = np.rint((t_grid - spec.t0) / spec.dt).astype(np.int64)
    rows, ok = _grid_rows(t, spec.t0, spec.dt, spec.decimation, want)
    full = rows.size == n  # every grid step recorded (a completed run): no NaN to fill
    idx = _as_slice(rows)  # evenly spaced rows (the usual grid): views, no gather
    rho_l, rho_u, _, _ = diag_offsets(result.diag.shape[1]) if spec.is_ppc else (0, 0, 0, 0)
    out: dict[str, NDArray[np.float32]] = {}
    for name in variables:
        if name.startswith("rho_") and not spec.is_ppc:
            out[name] = np.full(n, np.nan, dtype=np.float32)
            continue
        if name.startswith("e_"):
            ch = ("alpha", "beta", "mu").index(name[2:])
            col = result.x[idx, S_ALPHA + ch] - result.cmd[idx, ch]
        elif name.startswith("rho_"):
            ch = ("alpha", "beta", "mu").index(name.rsplit("_", 1)[1])
            off = rho_l if name.startswith("rho_lower") else rho_u
            col = result.diag[idx, off + ch]
        else:
            col = result.x[idx, _STATE_INDEX[name]]
        if full:
            out[name] = col.astype(np.float32)
        else:
            v = np.full(n, np.nan, dtype=np.float32)
            v[ok] = col.astype(np.float32)
            out[name] = v
    return out


#: tolerance of the aero-database range check on alpha, deg (see :func:`in_database_range`)
ALPHA_RANGE_TOLERANCE_DEG = 0.05


def in_database_range(result: Any, spec: Any) -> bool:
    """Whether every recorded sample is inside the aero database's fit range.

    Mach within the health vector's Mach range (4-24) and the polynomials' alpha
    argument within its range (0-12) widened by ``ALPHA_RANGE_TOLERANCE_DEG`` of
    angle of attack (a hair-thin dip below alpha = 0 while tracking a zero
    command is not an excursion).  Non-finite samples count as outside.  Mach is
    that of the nominal atmosphere at each sample's altitude: the result's recorded
    ``mach`` when it has one per sample, else computed in compiled code (the same
    numbers).
    """
    from ghvppc.campaign.fastmetrics import in_database_range as compiled
    from ghvppc.simulate.health import default_health

    H = spec.health if spec.health is not None else default_health()
    scale = float(spec.plant.alpha_factor)
    tol = scale * math.radians(ALPHA_RANGE_TOLERANCE_DEG)
    return compiled(result.x, H, scale, tol, getattr(result, "mach", None))


def evaluate_result(case: Any, result: Any, spec: Any) -> dict[str, Any]:
    """Success flags and metrics of one finished simulation.

    Flags (see ``docs/campaign.md``):

    * ``finished`` -- termination ``completed`` (no divergence, no non-finite value);
    * ``in_range`` -- every recorded sample inside the aero database's Mach and
      alpha range (:func:`in_database_range`);
    * ``in_bounds`` -- PPC controllers only: the tracking error never at or
      outside its performance bounds (``None`` for the others);
    * ``success`` -- ``finished and in_range``.
    """
    from ghvppc.campaign.fastmetrics import ever_outside

    finished = result.termination == "completed"
    in_range = in_database_range(result, spec)
    in_bounds: bool | None = None
    if spec.is_ppc:
        in_bounds = bool(finished and not ever_outside(result.diag))
    row: dict[str, Any] = {
        "termination": str(result.termination),
        "termination_time": float(result.termination_time),
        "error": "",
        "finished": bool(finished),
        "in_range": in_range,
        "in_bounds": in_bounds,
        "success": bool(finished and in_range),
    }
    try:
        metrics = case.metrics(result, spec)
    except Exception as exc:  # a metric bug must not lose the run
        row["error"] = "metrics failed: " + _one_line(exc)
        metrics = {}
    for k, v in metrics.items():
        if k in row or k == "termination":
            continue
        row[str(k)] = v
    return row


def _base_row(run: int, controller: str, draw: Mapping[str, float]) -> dict[str, Any]:
    base: dict[str, Any] = {"run": int(run), "controller": controller}
    base.update({f"draw.{k}": float(v) for k, v in draw.items()})
    return base


def error_row(base: Mapping[str, Any], exc: BaseException) -> dict[str, Any]:
    """The row of a run whose build or simulation raised."""
    return {
        **base,
        "termination": "error",
        "termination_time": math.nan,
        "error": _one_line(exc),
        "finished": False,
        "in_range": False,
        "in_bounds": None,
        "success": False,
    }


def result_row(
    case: Any,
    base: Mapping[str, Any],
    spec: Any,
    result: Any,
    sspec: SeriesSpec | None,
    t_grid: NDArray[np.float64] | None,
) -> tuple[dict[str, Any], dict[str, NDArray[np.float32]] | None]:
    """Row and series of a simulated run."""
    try:
        row = {**base, **evaluate_result(case, result, spec)}
        series = None
        if sspec is not None and t_grid is not None:
            series = _series_of(result, spec, sspec.variables, t_grid)
    except Exception as exc:  # post-processing bug: keep the campaign going
        return error_row(base, exc), None
    return row, series


_LOCAL = threading.local()


def loop_buffers(capacity: int, record: str = "full") -> Any:
    """This thread's reusable loop buffers of ``record``, grown to ``capacity`` samples if needed.

    The memory is checked before a (re)allocation (:func:`~ghvppc.simulate.engine.
    check_memory`: a one-line :class:`~ghvppc.simulate.engine.MemoryLimitError`, which
    a campaign records as the run's error).
    """
    from ghvppc.simulate.engine import LoopBuffers, check_memory, record_sample_bytes

    sets = getattr(_LOCAL, "buffers", None)
    if sets is None:
        _LOCAL.buffers = sets = {}
    buf = sets.get(record)
    if buf is None or buf.capacity < capacity:
        sets[record] = buf = None  # the old set is freed before the new one is counted
        check_memory(capacity * record_sample_bytes(record),
                     f"loop buffers for {capacity} samples",
                     "raise dt or output_decimation, or shorten duration")  # fmt: skip
        buf = LoopBuffers.allocate(capacity, record=record)
        sets[record] = buf
    return buf


def case_record(case: Any) -> str:
    """The loop record a campaign run of ``case`` needs (``case.record``; default ``"full"``).

    The built-in cases (:class:`~ghvppc.campaign.cases.ScenarioCase`,
    :class:`~ghvppc.campaign.cases.FixedGainCase`) compute the compiled metrics,
    which read only what the summary record keeps (:data:`ghvppc.simulate.engine.
    LOOP_OUTPUTS`), as do the flags and series here; another case's ``metrics`` may
    read anything of the result, so it gets the full record unless it says otherwise.
    """
    return str(getattr(case, "record", "full"))


def simulate_view(spec: Any, record: str = "full") -> Any:
    """Run ``spec`` into this thread's buffers; the result *views* them (valid until the next run).

    No per-run allocation or copy of the trajectory (Mach and dynamic pressure
    are views of what the loop recorded, read by the range check): the result is
    consumed (metrics, flags, series) before the buffers are used again.
    ``record="summary"``: the loop records only what the campaign's flags, metrics
    and series read (:func:`~ghvppc.simulate.engine.result_from`: ``cmd_dot`` and
    ``u`` empty, ``diag`` the summary columns), 288 instead of 528 bytes a sample.
    """
    from ghvppc.simulate.engine import result_from, run_into, samples_needed

    buf = loop_buffers(samples_needed(spec), record)
    saved, code, t_end = run_into(spec, buf)
    return result_from(spec, buf, saved, code, t_end, views=True, air_data=True)


def run_one(
    case: Any,
    controller: str,
    run: int,
    draw: Mapping[str, float],
    sspec: SeriesSpec | None = None,
    t_grid: NDArray[np.float64] | None = None,
    build_lock: Any = None,
) -> tuple[dict[str, Any], dict[str, NDArray[np.float32]] | None]:
    """One (run, controller): its row and (optionally) its decimated series.

    ``build_lock``: held while the spec is built (threads sharing ``case``: a case
    caches its base specs; the simulation and the post-processing run outside it).
    """
    base = _base_row(run, controller, draw)
    try:
        with build_lock or nullcontext():
            spec = case.build(controller, draw, run)
        result = simulate_view(spec, case_record(case))
    except Exception as exc:
        return error_row(base, exc), None
    return result_row(case, base, spec, result, sspec, t_grid)


class BatchAssembly:
    """A batch being assembled run by run, in any order: rows and series by slot.

    Slot ``i * n_controllers + j`` is run ``task.runs[i]`` of controller ``j`` (the
    order of :func:`run_batch`), so the output does not depend on which run finished
    first.
    """

    def __init__(self, task: BatchTask) -> None:
        self.task = task
        self.t_start = time.perf_counter()
        n_r, n_c = len(task.runs), len(task.controllers)
        self.rows: list[dict[str, Any] | None] = [None] * (n_r * n_c)
        self.series: dict[str, NDArray[np.float32]] | None = None
        if task.series is not None and task.time is not None:
            shape = (n_r, n_c, task.time.size)
            self.series = {v: np.full(shape, np.nan, np.float32) for v in task.series.variables}
        self.pending = n_r * n_c

    def put(
        self, slot: int, row: dict[str, Any], s: Mapping[str, NDArray[np.float32]] | None
    ) -> None:
        """Store the row (and series) of one run."""
        n_c = len(self.task.controllers)
        self.rows[slot] = row
        if s is not None and self.series is not None:
            for v, arr in s.items():
                self.series[v][slot // n_c, slot % n_c, :] = arr
        self.pending -= 1

    def output(self) -> BatchOutput:
        """The batch's output (rows in slot order)."""
        t = self.task
        rows = [r for r in self.rows if r is not None]
        return BatchOutput(t.batch, t.runs, rows, self.series, t.time,
                           time.perf_counter() - self.t_start)  # fmt: skip


def run_batch(task: BatchTask) -> BatchOutput:
    """Run every (run, controller) of ``task``; failures become rows, never exceptions."""
    t_start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    series: dict[str, NDArray[np.float32]] | None = None
    if task.series is not None and task.time is not None:
        shape = (len(task.runs), len(task.controllers), task.time.size)
        series = {v: np.full(shape, np.nan, np.float32) for v in task.series.variables}
    for i, (run, draw) in enumerate(zip(task.runs, task.draws, strict=True)):
        for j, ctrl in enumerate(task.controllers):
            row, s = run_one(task.case, ctrl, run, draw, task.series, task.time)
            rows.append(row)
            if s is not None and series is not None:
                for v, arr in s.items():
                    series[v][i, j, :] = arr
    return BatchOutput(
        task.batch, task.runs, rows, series, task.time, time.perf_counter() - t_start
    )
