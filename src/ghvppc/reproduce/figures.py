"""Figures of a reproduction: the plotting package applied to each scenario's saved runs.

The figures of a scenario are split into independent tasks (:class:`FigureTask`: one
figure, or one controller's shock study), so that a pool spreads them over its
workers and can start them while other scenarios still run
(:func:`ghvppc.reproduce.runner.run_jobs_and_figures`).  A task reads only the series
it draws from the saved ``timeseries.nc`` files (:class:`SavedRun`, h5py), not the
whole file through xarray (about 20x less time per file).

By default only PNG files are written (:data:`FORMATS`); PDF and SVG are written on
request (``ghvppc reproduce --figure-formats png,pdf``): a PDF costs about 2.5x the
time of the PNG of the same figure, most of it embedding the fonts.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from collections.abc import Set as AbcSet
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ghvppc.reproduce.jobs import NOMINAL, Job, open_dataset
from ghvppc.scenarios.config import Scenario

__all__ = [
    "FORMATS",
    "KNOWN_FORMATS",
    "FigureTask",
    "SavedRun",
    "check_formats",
    "draw_figures",
    "draw_scenario_figures",
    "draw_task",
    "figure_tasks",
]

log = logging.getLogger(__name__)

#: figure formats of a reproduction unless asked otherwise
FORMATS: tuple[str, ...] = ("png",)
#: formats that can be asked for
KNOWN_FORMATS: tuple[str, ...] = ("png", "pdf", "svg")


def check_formats(formats: Sequence[str], name: str = "figure_formats") -> tuple[str, ...]:
    """``formats`` lower-cased, without repeats.

    Raises
    ------
    ValueError
        One line starting with ``name``: no format, or one not in :data:`KNOWN_FORMATS`.
    """
    if isinstance(formats, str):
        formats = [formats]
    out = tuple(dict.fromkeys(str(f).strip().lower().lstrip(".") for f in formats))
    known = ", ".join(KNOWN_FORMATS)
    if not out or "" in out:
        raise ValueError(f"{name}: give one or more of {known} (comma-separated)")
    for f in out:
        if f not in KNOWN_FORMATS:
            raise ValueError(f"{name}: unknown figure format {f!r}; allowed: {known}")
    return out


# =========================================================================== reading
class _Variable:
    """One variable of a :class:`SavedRun`: ``.values`` is its array."""

    __slots__ = ("values",)

    def __init__(self, values: np.ndarray) -> None:
        self.values = values


def _attr(value: Any) -> Any:
    """An HDF5 attribute as xarray's netCDF reader gives it (1-element arrays as scalars)."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.ndarray) and value.size == 1 and value.dtype.kind != "O":
        return value.reshape(-1)[0]
    return value


class _Names(AbcSet[str]):
    """The names of a :class:`SavedRun`'s variables: each link's object type read on first ask.

    ``name in names`` opens one object header (not all 67 of a file, as listing the
    set does).
    """

    def __init__(self, run: SavedRun, links: frozenset[str]) -> None:
        self._run = run
        self._links = links
        self._known: dict[str, bool] = {}

    def __contains__(self, name: object) -> bool:
        if name not in self._links:
            return False
        assert isinstance(name, str)
        known = self._known.get(name)
        if known is None:
            known = self._known[name] = self._run._is_dataset(name)
        return known

    def _all(self) -> frozenset[str]:
        return frozenset(k for k in self._links if k in self)

    def __iter__(self) -> Iterator[str]:
        return iter(self._all())

    def __len__(self) -> int:
        return len(self._all())


class _Attrs(Mapping[str, Any]):
    """The file attributes of a :class:`SavedRun` (``_NC*`` left out), each read on first use."""

    def __init__(self, run: SavedRun, names: tuple[str, ...]) -> None:
        self._run = run
        self._names = names
        self._values: dict[str, Any] = {}

    def __getitem__(self, key: str) -> Any:
        if key not in self._values:
            if key not in self._names:
                raise KeyError(key)
            self._values[key] = _attr(self._run._file_handle().attrs[key])
        return self._values[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


class SavedRun:
    """The series of a saved run (``timeseries.nc``), each read from the file on first use.

    Duck-types the part of :class:`xarray.Dataset` that :mod:`ghvppc.plotting` uses:
    ``name in run.variables``, ``run[name].values`` and ``run.attrs``.  Only the
    drawn variables and the attributes asked for are read (h5py), so a figure of 3
    series out of 67 reads 3.  The values are those
    :func:`ghvppc.reproduce.jobs.open_dataset` gives: a variable with a non-NaN
    ``_FillValue``, ``scale_factor`` or ``add_offset`` (which xarray would decode) is
    read through xarray instead.

    The file stays open (read-only) from the first read until :meth:`close` (or the
    end of a ``with`` block); a read after that opens it again.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._cache: dict[str, _Variable] = {}
        self._xr: Any = None
        self._file: Any = None
        f = self._file_handle()
        self.variables: AbcSet[str] = _Names(self, frozenset(f))
        self.attrs: Mapping[str, Any] = _Attrs(
            self, tuple(k for k in f.attrs if not k.startswith("_NC"))
        )

    def _file_handle(self) -> Any:
        import h5py

        if self._file is None or not self._file.id.valid:
            self._file = h5py.File(self.path, "r")
        return self._file

    def _is_dataset(self, name: str) -> bool:
        import h5py

        # the object type from the object header, without opening the object
        f = self._file_handle()
        return bool(h5py.h5o.get_info(f.id, name.encode()).type == h5py.h5o.TYPE_DATASET)

    def close(self) -> None:
        """Close the file (values already read stay available)."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> SavedRun:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __contains__(self, name: str) -> bool:
        return name in self.variables

    def __getitem__(self, name: str) -> _Variable:
        if name not in self.variables:
            raise KeyError(name)
        if name not in self._cache:
            self._cache[name] = _Variable(self._read(name))
        return self._cache[name]

    def _read(self, name: str) -> np.ndarray:
        var = self._file_handle()[name]
        fill = var.attrs.get("_FillValue")
        plain = not ({"scale_factor", "add_offset"} & set(var.attrs)) and (
            fill is None or (var.dtype.kind == "f" and all(map(math.isnan, np.ravel(fill))))
        )
        if plain:
            return np.asarray(var[()])
        if self._xr is None:  # an encoding xarray decodes: let xarray read the file
            self._xr = open_dataset(self.path)
        return np.asarray(self._xr[name].values)


# =========================================================================== tasks
@dataclass(frozen=True)
class FigureTask:
    """Figures of one scenario that one call of the plotting package draws.

    Attributes
    ----------
    scenario : str
        Scenario name (the figures go to ``out_dir``).
    family : {"step", "shock", "reentry"}
        Which plotting function.
    runs : tuple
        ``(controller, sweep value or None, variant, path of timeseries.nc)`` per run.
    out_dir : Path
        Folder of the files.
    prefix, title : str
        File-name prefix and title suffix.
    only : tuple of str or None
        The figures to draw (``only=`` of the plotting function); ``None``: all.
    options : tuple
        Further keyword arguments of the plotting function, as ``(name, value)`` pairs.
    formats : tuple of str
        File formats.
    cost : float
        Relative drawing time (for scheduling the longest first).
    """

    scenario: str
    family: str
    runs: tuple[tuple[str, float | None, str, Path], ...]
    out_dir: Path
    prefix: str
    title: str
    only: tuple[str, ...] | None
    options: tuple[tuple[str, Any], ...]
    formats: tuple[str, ...]
    cost: float


def _runs(jobs: Sequence[Job], root: Path) -> tuple[tuple[str, float | None, str, Path], ...]:
    return tuple((j.controller, j.sweep_value, j.variant, root / j.reldir / "timeseries.nc")
                 for j in jobs)  # fmt: skip


def figure_tasks(
    scenario: Scenario,
    jobs: Sequence[Job],
    root: Path,
    fig_root: Path,
    formats: Sequence[str] = FORMATS,
) -> list[FigureTask]:
    """The figure tasks of one scenario (its runs saved under ``root``).

    Step scenarios: one task per figure (Figs 6-9); shock sweeps: one per controller
    (Figs 10-11); reentry: one per figure (Figs 12-17).  The union of the tasks
    writes the same files as one call of the plotting function.
    """
    from ghvppc.plotting.figures import STEP_FIGURES
    from ghvppc.plotting.reentry import REENTRY_FIGURES

    mine = [j for j in jobs if j.scenario == scenario.name]
    fmts = check_formats(formats)

    def task(family: str, js: Sequence[Job], only: str | None, options: tuple[tuple[str, Any], ...],
             cost: float) -> FigureTask:  # fmt: skip
        return FigureTask(scenario.name, family, _runs(js, root), fig_root / scenario.name,
                          scenario.name, scenario.description, (only,) if only else None,
                          options, fmts, cost)  # fmt: skip

    # cost: relative time to draw (panels for the layout, samples for the lines), measured
    size = 1.0 + sum(j.spec.n_steps for j in mine) / 2e5
    if scenario.shock is not None:
        by_ctrl: dict[str, list[Job]] = {}
        for j in mine:
            if j.sweep_value is not None:
                by_ctrl.setdefault(j.controller, []).append(j)
        shock = (("shock_time", scenario.shock.t0),)
        return [task("shock", js, None, shock, 2.0 * len(js)) for js in by_ctrl.values()]
    if scenario.kind == "reentry":
        drawn = [j for j in mine if not j.variant or j.variant == NOMINAL]
        limit = (("amplitude_limit", scenario.plant.actuators.limit),)
        panels = {"fig12a_commands": 3, "fig12b_trajectory": 2, "fig16_virtual_errors": 3,
                  "fig17_deflections": 3}  # fmt: skip
        return [task("reentry", drawn, name, limit, panels.get(name, 1) * size)
                for name in REENTRY_FIGURES]  # fmt: skip
    cmd_steps = scenario.commands.steps()
    channel = (("channel", cmd_steps[0][0] if cmd_steps else "alpha"),)
    return [task("step", mine, name, channel, (2 if name == "fig08_elevons" else 1) * size)
            for name in STEP_FIGURES]  # fmt: skip


def draw_task(task: FigureTask) -> list[Path]:
    """Draw one :class:`FigureTask`; returns the written files."""
    import contextlib

    import ghvppc.plotting as plotting

    kw: dict[str, Any] = dict(task.options)
    common: dict[str, Any] = {"prefix": task.prefix, "title": task.title, "formats": task.formats}
    written: list[Path]
    with contextlib.ExitStack() as files:

        def saved(path: Path) -> SavedRun:
            return files.enter_context(SavedRun(path))

        if task.family == "shock":
            sweeps: dict[str, dict[float, Any]] = {}
            for ctrl, value, _variant, path in task.runs:
                if value is not None:
                    sweeps.setdefault(ctrl, {})[value] = saved(path)
            written = plotting.plot_shock_study(sweeps, task.out_dir, **common, **kw)
        elif task.family == "reentry":
            runs = {c: saved(p) for c, _v, variant, p in task.runs if not variant}
            nominal = next((saved(p) for _c, _v, variant, p in task.runs if variant == NOMINAL),
                           None)  # fmt: skip
            written = plotting.plot_reentry(runs, nominal, task.out_dir, only=task.only,
                                            **common, **kw)  # fmt: skip
        else:
            runs = {c: saved(p) for c, _v, _variant, p in task.runs}
            written = plotting.plot_step_family(runs, task.out_dir, only=task.only, **common,
                                                **kw)  # fmt: skip
    return [Path(p) for p in written]


def draw_scenario_figures(
    scenario: Scenario,
    jobs: Sequence[Job],
    root: Path,
    fig_root: Path,
    formats: Sequence[str] = FORMATS,
) -> list[Path]:
    """Draw the figures of one scenario from its runs under ``root``.

    Files go to ``fig_root/<scenario>/``; returns their paths.
    """
    return [p for t in figure_tasks(scenario, jobs, root, fig_root, formats)
            for p in draw_task(t)]  # fmt: skip


def draw_figures(
    scenarios: Sequence[Scenario],
    jobs: Sequence[Job],
    root: Path,
    fig_root: Path,
    workers: int = 1,
    progress: Callable[[str, int, int, int], None] | None = None,
    formats: Sequence[str] = FORMATS,
) -> list[Path]:
    """Figures of every scenario (``workers`` processes, one figure task at a time each).

    ``progress(scenario, n_done, n_total, n_files)`` is called in this process
    as each scenario's figures are all written.  (:func:`ghvppc.reproduce.runner.reproduce`
    draws them in the pool of its runs instead, as soon as a scenario's runs are done.)
    """
    book = FigureBook({sc.name: figure_tasks(sc, jobs, root, fig_root, formats)
                       for sc in scenarios}, progress)  # fmt: skip
    order = sorted(book.tasks, key=lambda t: -t.cost)
    if workers <= 1 or len(order) <= 1:
        for t in order:
            book.done(t, draw_task(t))
    else:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        from ghvppc.reproduce.pool import forwarded_logs, pool_context

        ctx = pool_context()
        with (
            forwarded_logs(ctx) as logging_kw,
            ProcessPoolExecutor(max_workers=workers, mp_context=ctx, **logging_kw) as pool,
        ):
            futures = {pool.submit(draw_task, t): t for t in order}
            for fut in as_completed(futures):
                book.done(futures[fut], fut.result())
    return book.files()


class FigureBook:
    """Which figure tasks of each scenario are done; their files in plotting order.

    ``progress(scenario, n_done, n_total, n_files)`` is called when the last task of
    a scenario is done (at once for a scenario without figures).
    """

    def __init__(
        self,
        tasks: dict[str, list[FigureTask]],
        progress: Callable[[str, int, int, int], None] | None = None,
    ) -> None:
        self._by_scenario = tasks
        self._written: dict[FigureTask, list[Path]] = {}
        self._progress = progress
        self.finished: list[str] = []
        for name, ts in tasks.items():
            if not ts:
                self._finish(name)

    @property
    def tasks(self) -> list[FigureTask]:
        """Every task, scenario by scenario."""
        return [t for ts in self._by_scenario.values() for t in ts]

    def _finish(self, name: str) -> None:
        self.finished.append(name)
        if self._progress is not None:
            n = sum(len(self._written[t]) for t in self._by_scenario[name])
            self._progress(name, len(self.finished), len(self._by_scenario), n)

    def done(self, task: FigureTask, written: list[Path]) -> None:
        """``task`` wrote ``written``."""
        self._written[task] = written
        if all(t in self._written for t in self._by_scenario[task.scenario]):
            self._finish(task.scenario)

    def files(self) -> list[Path]:
        """The written files: scenario by scenario, each in the plotting function's order."""
        return [p for t in self.tasks for p in self._written.get(t, [])]
