"""``ghvppc campaign`` and ``ghvppc tolerance`` (typer commands; wire with :func:`register`).

Importing this module is cheap (typer and rich only); everything else loads
when a command runs.  Bad input raises click's ``UsageError`` (one line, exit
code 2); an interrupted campaign (Ctrl-C) raises a ``ClickException`` with exit
code 130 whose message tells how to resume.
"""

from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from rich.console import Console
from rich.table import Table

from ghvppc._clicompat import click_exceptions, folder_path, split_names
from ghvppc._progress import Reporter, configure_logging, plural, stderr_console, stdout_console

__all__ = ["PlainProgress", "RichProgress", "campaign_command", "register", "tolerance_command"]

_out = stdout_console()
_err = stderr_console()


def _consoles(verbose: bool = False) -> None:
    """Route logging to stderr: above the bar on a terminal, plain timestamped lines otherwise."""
    configure_logging(_err, verbose)


EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


def register(app: typer.Typer) -> None:
    """Add the ``campaign`` and ``tolerance`` commands to ``app``."""
    app.command("campaign")(campaign_command)
    app.command("tolerance")(tolerance_command)


_click_exceptions = click_exceptions


def _fail(message: str) -> NoReturn:
    """Bad input: a click ``UsageError`` (one line on stderr, exit code 2)."""
    raise _click_exceptions().UsageError(message)


def _stop(message: str, code: int) -> NoReturn:
    """End the command with ``message`` and exit ``code`` (a ``ClickException``)."""
    exc = _click_exceptions().ClickException(message)
    exc.exit_code = code
    raise exc


def _input_errors() -> tuple[type[BaseException], ...]:
    from ghvppc.campaign.dispersions import DispersionError
    from ghvppc.campaign.storage import CampaignError
    from ghvppc.scenarios.controllers import ControllerError
    from ghvppc.scenarios.loader import ScenarioError

    return (DispersionError, CampaignError, ScenarioError, ControllerError)


class RichProgress:
    """A rich progress bar: runs done / total, failed simulations, elapsed, time left."""

    def __init__(self, label: str, console: Console | None = None) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._p = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("runs"),
            TextColumn("{task.fields[failed]} failed"),
            TimeElapsedColumn(),
            TextColumn("left"),
            TimeRemainingColumn(),
            console=console or _err,
            transient=False,
        )
        self._label = label
        self._task: Any = None
        self._failed = 0

    def start(self, total: int, done: int, failed: int) -> None:
        """Show the bar (``done`` runs already stored)."""
        self._failed = failed
        self._p.start()
        self._task = self._p.add_task(self._label, total=total, completed=done, failed=failed)

    def advance(self, runs: int, failed: int) -> None:
        """Count finished runs."""
        self._failed += failed
        self._p.update(self._task, advance=runs, failed=self._failed)

    def stop(self) -> None:
        """Remove the live display (the last state stays printed)."""
        self._p.stop()


class PlainProgress:
    """Campaign progress as plain timestamped lines (stderr not a terminal).

    One line when the runs start, at most one every few seconds while they run
    (:class:`ghvppc._progress.Reporter`), one when they end.
    """

    def __init__(self, label: str, console: Console | None = None, **kw: Any) -> None:
        self._r = Reporter(console or _err, interactive=False, **kw)
        self._label = label
        self._failed = 0

    def start(self, total: int, done: int, failed: int) -> None:
        """Log the start (``done`` runs already stored)."""
        self._failed = failed
        self._r.stage(f"{self._label}: runs", total, "run", done=done)

    def advance(self, runs: int, failed: int) -> None:
        """Count finished runs (a line at most every few seconds)."""
        self._failed += failed
        self._r.advance(runs, detail=f"{plural(self._failed, 'failed simulation')}")

    def stop(self) -> None:
        """Log the end of the runs."""
        self._r.end(f"{plural(self._failed, 'failed simulation')}; writing table and summary")
        self._r.close()


def _progress_for(label: str) -> RichProgress | PlainProgress:
    return RichProgress(label) if _err.is_terminal else PlainProgress(label)


def _split_controllers(values: list[str] | None) -> tuple[str, ...] | None:
    names = split_names(values)
    if names is None:
        return None
    if not names:
        _fail("--controllers needs at least one name (comma-separated, e.g. nppc,pid)")
    return tuple(names)


def _check_controllers(
    case: Any, controllers: tuple[str, ...], executor_kind: str | None = None
) -> bool:
    """Build each controller on the base scenario, so that a bad name fails before any run.

    Returns whether every controller runs compiled (``--executor auto`` then uses threads).
    """
    from ghvppc.simulate.engine import python_part

    compiled = True
    for c in controllers:
        spec = case.base_spec(c)  # cached: the runs' builds reuse it
        if python_part(spec) is not None:
            compiled = False
            if executor_kind == "prange":
                _fail(
                    f"--executor prange runs compiled controllers only; {c!r} is a Python "
                    "controller (use --executor processes)"
                )
    return compiled


#: metrics ``--metric`` accepts (a ``*.max_abs`` of a channel or surface, or the check window's)
TOLERANCE_METRICS: tuple[str, ...] = (
    "alpha.max_abs", "beta.max_abs", "mu.max_abs",
    "delta_e.max_abs", "delta_a.max_abs", "delta_r.max_abs", "peak_error_deg",
)  # fmt: skip


def _check_metric(metric: str) -> None:
    if metric not in TOLERANCE_METRICS:
        from ghvppc.scenarios.loader import closest

        _fail(f"unknown --metric {metric!r}{closest(metric, TOLERANCE_METRICS)} "
              f"(allowed: {', '.join(TOLERANCE_METRICS)})")  # fmt: skip


#: seconds to wait for a Dask scheduler before giving up
DASK_CONNECT_TIMEOUT = 5.0


def start_dask(executor: Any, address: str) -> None:
    """Connect the Dask executor now; an unreachable scheduler is one line (exit 2)."""
    try:
        executor.start(timeout=DASK_CONNECT_TIMEOUT)
    except Exception as exc:  # connection refused, timeout, bad address, no dask
        with contextlib.suppress(Exception):
            executor.close()
        reason = " ".join(str(exc).split())[:200] or type(exc).__name__
        _fail(f"cannot use the Dask scheduler {address!r}: {reason}")


def _rates_table(summary: dict[str, Any], title: str) -> Table:
    table = Table(title=title)
    for col in ("controller", "flag", "k / n", "rate", "95 % CI (Wilson)"):
        table.add_column(col)
    for r in summary.get("rates", []):
        table.add_row(
            r["controller"], r["flag"], f"{r['k']} / {r['n']}", f"{r['rate']:.3f}",
            f"[{r['ci_low']:.3f}, {r['ci_high']:.3f}]",
        )  # fmt: skip
    return table


SetOption = Annotated[
    list[str] | None,
    typer.Option("--set", "-s", metavar="KEY=VALUE",
                 help="Override one scenario value (repeatable), e.g. duration=20."),
]  # fmt: skip
ControllersOption = Annotated[
    list[str] | None,
    typer.Option("--controllers", "--controller", "-c",
                 help="Controllers, comma-separated or repeated (default: the scenario's), "
                      "e.g. -c nppc,ppc or -c nppc -c ppc."),
]  # fmt: skip
VerboseOption = Annotated[
    bool, typer.Option("--verbose", "-v", help="More detail in the log lines.")
]


def campaign_command(
    scenario: Annotated[str, typer.Argument(help="Packaged scenario name or TOML file.")],
    runs: Annotated[int, typer.Option("--runs", "-n", min=1, help="Number of runs N.")],
    controllers: ControllersOption = None,
    seed: Annotated[
        int | None,
        typer.Option("--seed", min=0, help="Campaign seed S (default: fresh entropy, recorded)."),
    ] = None,
    dispersions: Annotated[
        str,
        typer.Option(
            "--dispersions",
            "-d",
            help="Packaged dispersion set (paper-reentry, harsh, shock) or TOML file.",
        ),
    ] = "paper-reentry",  # fmt: skip
    workers: Annotated[
        int | None,
        typer.Option(
            "--jobs",
            "-j",
            "--workers",
            min=1,
            max=64,
            help="Local workers: prange threads or pool processes (default: all cores).",
        ),
    ] = None,  # fmt: skip
    dask: Annotated[
        str | None,
        typer.Option(
            "--dask",
            metavar="ADDRESS|local",
            help="Run on a dask.distributed scheduler, or 'local' for a LocalCluster.",
        ),
    ] = None,  # fmt: skip
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            parser=folder_path,
            metavar="<dir>",
            help="Campaign folder (default ./campaign-<scenario>).",
        ),
    ] = None,  # fmt: skip
    executor_kind: Annotated[
        str,
        typer.Option(
            "--executor",
            metavar="auto|threads|prange|processes",
            help="Local executor: worker threads in this process, numba prange threads, a "
            "process pool, or auto (threads unless a controller is Python code; the fastest, "
            "docs/campaign.md).",
        ),
    ] = "auto",
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the campaign in --out (same options).")
    ] = False,
    set_: SetOption = None,
    sweep_value: Annotated[
        float | None,
        typer.Option(
            "--sweep-value",
            min=-1e10,
            max=1e10,
            help="Shock amplitude of a sweep scenario (default: first), |A| <= 1e10.",
        ),
    ] = None,
    series_every: Annotated[
        float, typer.Option("--series-every", min=0.0, help="Stored series spacing, s.")
    ] = 0.1,
    no_series: Annotated[
        bool, typer.Option("--no-series", help="Store no time series (table only).")
    ] = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the plots.")] = False,
    batch_size: Annotated[
        int | None, typer.Option("--batch-size", min=1, help="Runs per batch (default: auto).")
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    verbose: VerboseOption = False,
) -> None:
    """Monte Carlo campaign: N dispersed runs of SCENARIO for each controller.

    Run i draws from SeedSequence(S).spawn(N)[i]; every controller sees the same
    draw.  Writes DIR/runs.parquet, DIR/series/*.nc, DIR/summary.md and plots;
    checkpoints every batch, so --resume continues an interrupted campaign.
    """
    from ghvppc.campaign.cases import ScenarioCase
    from ghvppc.campaign.dispersions import load_dispersions
    from ghvppc.campaign.draws import fresh_seed
    from ghvppc.campaign.executors import make_executor
    from ghvppc.campaign.runner import CampaignSpec, check_folder, run_campaign
    from ghvppc.campaign.storage import CampaignStore
    from ghvppc.campaign.worker import SeriesSpec
    from ghvppc.results.staging import check_output_dir

    _consoles(verbose)
    if sweep_value is not None and not math.isfinite(sweep_value):
        _fail(f"--sweep-value must be finite with |A| <= 1e10, got {sweep_value}")
    if workers is not None and dask is not None and dask != "local":
        _fail("--jobs/--workers applies to the local pool or --dask local, not to a remote one")
    try:
        from ghvppc.scenarios.loader import load_scenario

        sc = load_scenario(scenario, set_ or None)
        disp = load_dispersions(dispersions)
        case = ScenarioCase(sc, disp, sweep_value)
        ctrls = _split_controllers(controllers) or tuple(case.controllers_default)
        compiled = _check_controllers(case, ctrls, executor_kind)
        folder = out or Path(f"campaign-{sc.name}")
        stored = CampaignStore(folder).read_manifest() if resume else None
        if seed is None:
            seed = int(stored["seed"]) if stored and "seed" in stored else fresh_seed()
        series = None if no_series or series_every <= 0 else SeriesSpec(every=series_every)
        spec = CampaignSpec(case, ctrls, runs, int(seed), disp, series, batch_size)
        check_output_dir(folder)
        check_folder(spec, folder, resume)
        executor = make_executor(workers, dask, executor_kind, compiled=compiled)
        if dask is not None:
            start_dask(executor, dask)  # fail fast, before the folder is touched
        progress = None if quiet else _progress_for(f"{sc.name} x {len(ctrls)}")
        _err.print(
            f"campaign {sc.name}: {plural(runs, 'run')} x {', '.join(ctrls)}, seed {seed}, "
            f"dispersions {disp.name}, {executor.name} "
            f"({plural(executor.n_workers, 'worker')}) -> {folder}",
            markup=False,
        )
        result = run_campaign(spec, folder, executor, resume=resume, progress=progress,
                              plots=not no_plots)  # fmt: skip
    except _input_errors() as exc:
        _fail(str(exc))
    except ValueError as exc:
        _fail(str(exc))
    except KeyboardInterrupt:
        _interrupted(locals().get("folder"), runs)
    if result.rejected:
        _err.print(
            f"{len(result.rejected)} file(s) in {folder} did not belong to this campaign "
            f"(moved to {folder / 'rejected'}); their batches were recomputed",
            markup=False,
        )
    _out.print(_rates_table(result.summary, f"{sc.name}: {plural(runs, 'run')}"))
    _out.print(
        f"{_simulated_line(result.simulated, len(ctrls), runs)} in {result.elapsed:.1f} s; "
        f"table {result.path / 'runs.parquet'}, summary {result.path / 'summary.md'}"
    )


def _simulated_line(runs_done: int, n_controllers: int, runs_total: int) -> str:
    """``"2,000 simulations (1,000 runs x 2 controllers)"``, plus what was stored already."""
    sims = runs_done * n_controllers
    text = (
        f"{plural(sims, 'simulation')} ({plural(runs_done, 'run')} x "
        f"{plural(n_controllers, 'controller')})"
    )
    if runs_done < runs_total:
        text += f"; {plural(runs_total - runs_done, 'run')} were stored already"
    return text


def _interrupted(folder: Any, runs: int) -> NoReturn:
    done = 0
    if folder is not None:
        from ghvppc.campaign.storage import CampaignStore

        try:
            done = len(CampaignStore(folder).read_table())
        except Exception:  # reporting only
            done = 0
    _stop(
        f"interrupted: {done} (run, controller) rows are stored in {folder}; "
        "continue with the same command plus --resume",
        EXIT_INTERRUPTED,
    )


def tolerance_command(
    scenario: Annotated[str, typer.Argument(help="Packaged scenario name or TOML file.")],
    disturbance: Annotated[
        str,
        typer.Option(
            "--disturbance",
            "-d",
            help="shock (the swept shock), a channel (M_y), an index into "
            "plant.disturbances, or a dotted key.",
        ),
    ],  # fmt: skip
    controllers: ControllersOption = None,
    set_: SetOption = None,
    rel_tol: Annotated[
        float, typer.Option("--rel-tol", min=1e-4, max=0.5, help="Relative bisection tolerance.")
    ] = 0.02,
    band_deg: Annotated[
        float, typer.Option("--band", min=1e-6, help="Recovery band on |e|, deg.")
    ] = 0.5,
    recovery: Annotated[
        float,
        typer.Option("--recovery", min=0.0, help="Time after the disturbance ends to be back, s."),
    ] = 3.0,
    start: Annotated[
        float | None,
        typer.Option("--start", help="First amplitude tried (default: the scenario's)."),
    ] = None,
    metric: Annotated[
        str, typer.Option("--metric", help="Metric plotted against the amplitude.")
    ] = "alpha.max_abs",
    workers: Annotated[
        int | None,
        typer.Option(
            "--jobs",
            "-j",
            "--workers",
            min=1,
            max=64,
            help="Worker processes: controllers searched in parallel (--workers: same).",
        ),
    ] = None,  # fmt: skip
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            parser=folder_path,
            metavar="<dir>",
            help="Output folder (default ./tolerance-<scenario>).",
        ),
    ] = None,  # fmt: skip
    verbose: VerboseOption = False,
) -> None:
    """Largest disturbance amplitude each controller survives (bracketing + bisection)."""
    from ghvppc.campaign.executors import cpu_count
    from ghvppc.campaign.tolerance import Criterion, resolve_target, run_tolerance, tolerance_case
    from ghvppc.results.staging import check_output_dir

    _consoles(verbose)
    try:
        from ghvppc.scenarios.loader import load_scenario

        sc = load_scenario(scenario, set_ or None)
        target = resolve_target(sc, disturbance)
        case = tolerance_case(sc, target)
        ctrls = _split_controllers(controllers) or tuple(sc.controllers)
        _check_controllers(case, ctrls)
        a0 = float(start) if start is not None else target.start
        if a0 == 0.0 or not math.isfinite(a0):
            _fail(f"the scenario's amplitude of {disturbance!r} is {a0}; give --start")
        check_from = target.t_end + recovery
        if check_from >= sc.duration:
            _fail(
                f"recovery check starts at {check_from:g} s, after the run ends "
                f"({sc.duration:g} s): lower --recovery or raise duration with --set"
            )
        crit = Criterion(band_deg=band_deg, check_from=check_from)
        _check_metric(metric)
        folder = out or Path(f"tolerance-{sc.name}")
        check_output_dir(folder)
    except _input_errors() as exc:
        _fail(str(exc))
    except ValueError as exc:
        _fail(str(exc))
    _err.print(crit.describe(), markup=False)
    n_workers = workers or min(cpu_count(), len(ctrls))
    try:
        with Reporter(_err) as reporter:
            reporter.stage(f"tolerance of {disturbance}: searches", len(ctrls), "controller")

            def on_result(r: Any, done: int, total: int) -> None:
                reporter.advance(
                    completed=done,
                    detail=f"{r.controller} {r.status} after {plural(len(r.evaluations), 'run')}",
                )

            results = run_tolerance(case, ctrls, crit, a0, rel_tol=rel_tol, metric=metric,
                                    workers=n_workers, on_result=on_result)  # fmt: skip
            reporter.end(plural(sum(len(r.evaluations) for r in results), "simulation"))
    except KeyboardInterrupt:
        _stop("interrupted; nothing was written", EXIT_INTERRUPTED)
    write_tolerance(folder, sc.name, target, crit, rel_tol, metric, results)
    table = Table(title=f"{sc.name}: tolerance of {disturbance} [{target.unit}]")
    for col in ("controller", "tolerance", "bracket (survived, failed)", "status", "runs"):
        table.add_column(col)
    sign = -1.0 if a0 < 0 else 1.0
    for r in results:
        table.add_row(r.controller, f"{sign * r.tolerance:.5g}", f"[{r.lo:.5g}, {r.hi:.5g}]",
                      r.status, str(len(r.evaluations)))  # fmt: skip
    _out.print(table)
    _out.print(crit.describe())
    _out.print(f"table {folder / 'tolerance.md'}, plot {folder / 'tolerance.png'}")


def write_tolerance(
    folder: Path,
    scenario: str,
    target: Any,
    crit: Any,
    rel_tol: float,
    metric: str,
    results: list[Any],
) -> None:
    """Write ``tolerance.md``, ``tolerance.json``, ``evaluations.csv`` and ``tolerance.png``.

    All four are staged and merged into ``folder`` together (all or none).
    """
    from ghvppc.results.staging import staged_output

    with staged_output(folder) as stage:
        _write_tolerance_files(stage, scenario, target, crit, rel_tol, metric, results)


def _write_tolerance_files(
    folder: Path,
    scenario: str,
    target: Any,
    crit: Any,
    rel_tol: float,
    metric: str,
    results: list[Any],
) -> None:
    import pandas as pd

    from ghvppc.campaign.tolerance import evaluations_table, plot_tolerance, results_table
    from ghvppc.results.io import write_text_atomic

    sign = -1.0 if target.start < 0 else 1.0
    rows = results_table(results, sign)
    doc = {
        "scenario": scenario,
        "disturbance": target.name,
        "key": target.key,
        "unit": target.unit,
        "criterion": crit.describe(),
        "band_deg": crit.band_deg,
        "check_from": crit.check_from,
        "rel_tol": rel_tol,
        "results": rows,
        "evaluations": evaluations_table(results),
    }
    write_text_atomic(folder / "tolerance.json", json.dumps(doc, indent=2, default=str) + "\n")
    from ghvppc.metrics import with_units

    evals = pd.DataFrame(doc["evaluations"]).rename(
        columns={"amplitude": f"amplitude [{target.unit}]" if target.unit else "amplitude"}
    )
    write_text_atomic(folder / "evaluations.csv", with_units(evals).to_csv(index=False))
    lines = [
        f"# Disturbance tolerance: {scenario}, {target.name} ({target.key})",
        "",
        f"{crit.describe()}.  Bisection to a relative tolerance of {rel_tol:g}.",
        "",
        f"| controller | tolerance [{target.unit}] | survived | failed | status | runs |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['controller']} | {r['tolerance']:.5g} | {r['lo']:.5g} | {r['hi']:.5g} | "
            f"{r['status']} | {r['evaluations']} |"
        )
    write_text_atomic(folder / "tolerance.md", "\n".join(lines) + "\n")
    plot_tolerance(results, metric, folder / "tolerance.png", target.unit)
