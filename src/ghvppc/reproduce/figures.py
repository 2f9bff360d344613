"""Figures of a reproduction: the plotting package applied to each scenario's saved runs."""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ghvppc.reproduce.jobs import NOMINAL, Job, open_dataset
from ghvppc.scenarios.config import Scenario

__all__ = ["draw_figures", "draw_scenario_figures"]

log = logging.getLogger(__name__)


def _open(path: Path) -> Any:
    return open_dataset(path)


def draw_scenario_figures(
    scenario: Scenario, jobs: Sequence[Job], root: Path, fig_root: Path
) -> list[Path]:
    """Draw the figures of one scenario from its runs under ``root``.

    Files go to ``fig_root/<scenario>/``; returns their paths.
    """
    import ghvppc.plotting as plotting

    mine = [j for j in jobs if j.scenario == scenario.name]
    out_dir = fig_root / scenario.name
    title = scenario.description
    prefix = scenario.name
    written: list[Path]
    if scenario.shock is not None:
        sweeps: dict[str, dict[float, Any]] = {}
        for j in mine:
            if j.sweep_value is not None:
                sweeps.setdefault(j.controller, {})[j.sweep_value] = _open(
                    root / j.reldir / "timeseries.nc"
                )
        written = plotting.plot_shock_study(
            sweeps, out_dir, prefix=prefix, title=title, shock_time=scenario.shock.t0
        )
    elif scenario.kind == "reentry":
        runs = {
            j.controller: _open(root / j.reldir / "timeseries.nc") for j in mine if not j.variant
        }
        nominal = next(
            (_open(root / j.reldir / "timeseries.nc") for j in mine if j.variant == NOMINAL), None
        )
        written = plotting.plot_reentry(
            runs,
            nominal,
            out_dir,
            prefix=prefix,
            title=title,
            amplitude_limit=scenario.plant.actuators.limit,
        )
    else:
        runs = {j.controller: _open(root / j.reldir / "timeseries.nc") for j in mine}
        steps = scenario.commands.steps()
        channel = steps[0][0] if steps else "alpha"
        written = plotting.plot_step_family(
            runs, out_dir, prefix=prefix, title=title, channel=channel
        )
    return [Path(p) for p in written]


def draw_figures(
    scenarios: Sequence[Scenario],
    jobs: Sequence[Job],
    root: Path,
    fig_root: Path,
    workers: int = 1,
    progress: Callable[[str, int, int, int], None] | None = None,
) -> list[Path]:
    """Figures of every scenario, one scenario per task (``workers`` processes).

    ``progress(scenario, n_done, n_total, n_files)`` is called in this process
    as each scenario's figures are written.
    """
    total = len(scenarios)
    done: dict[str, list[Path]] = {}

    def finished(name: str, files: list[Path]) -> None:
        done[name] = files
        if progress is not None:
            progress(name, len(done), total, len(files))

    if workers <= 1 or total <= 1:
        for sc in scenarios:
            finished(sc.name, draw_scenario_figures(sc, jobs, root, fig_root))
        return [p for sc in scenarios for p in done[sc.name]]
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from ghvppc.reproduce.pool import forwarded_logs, pool_context

    # the figure count grows with the runs of a scenario: biggest first
    order = sorted(scenarios, key=lambda sc: -sum(j.scenario == sc.name for j in jobs))
    ctx = pool_context()
    with (
        forwarded_logs(ctx) as logging_kw,
        ProcessPoolExecutor(max_workers=workers, mp_context=ctx, **logging_kw) as pool,
    ):
        futures = {
            pool.submit(draw_scenario_figures, sc, jobs, root, fig_root): sc.name for sc in order
        }
        for fut in as_completed(futures):
            finished(futures[fut], fut.result())
    return [p for sc in scenarios for p in done[sc.name]]
