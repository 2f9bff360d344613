"""The ``ghvppc`` command line (typer + rich).

Commands: ``reproduce`` (every scenario with its controllers: results, metrics,
figures, report), ``run`` (one scenario), ``list`` (scenarios and
controllers), ``show`` (a scenario's TOML, or the resolved scenario as JSON).

Bad input (unknown scenario, controller or key, ill-typed or out-of-range
value) exits with code 2 and one line on stderr naming the problem and, for
names, the closest valid one; nothing is written to ``--out`` then.

Conventions shared by every command: ``-h/--help``; ``-j/--jobs N`` is the
number of worker processes (``--workers`` is the same option); controllers are
given as ``-c nppc,pid`` or ``-c nppc -c pid``; progress goes to stderr as a
bar on a terminal and as plain timestamped lines otherwise
(:mod:`ghvppc._progress`); tables are never truncated when not on a terminal.
"""

from __future__ import annotations

import gc
import json
import logging
import sys
import time
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from rich.table import Table

from ghvppc._clicompat import click_context, click_exceptions, folder_path, split_names
from ghvppc._progress import (
    Reporter,
    configure_logging,
    plural,
    reset_logging,
    stderr_console,
    stdout_console,
)

__all__ = ["app", "main"]

log = logging.getLogger("ghvppc.cli")

app = typer.Typer(
    name="ghvppc",
    help="Prescribed-performance attitude control of the winged-cone hypersonic vehicle.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version_callback(value: bool) -> None:
    if value:
        from ghvppc import __version__

        typer.echo(f"ghvppc {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            "-V",
            help="Print the version and exit.",
            callback=_version_callback,
            is_eager=True,
        ),
    ] = False,
) -> None:
    """Prescribed-performance attitude control of the winged-cone hypersonic vehicle."""
    ctx = click_context()
    if ctx is not None:
        ctx.call_on_close(reset_logging)  # leave no handler behind (in-process callers, tests)


def _register_extensions() -> None:
    """Add the commands other sub-packages provide (``campaign``, ``tolerance``)."""
    from ghvppc.campaign.cli import register

    register(app)
    from ghvppc.cli.analysis import register as register_analysis

    register_analysis(app)
    from ghvppc.tuning.cli import register as register_tuning

    register_tuning(app)


_register_extensions()

_out = stdout_console()  # both follow sys.stdout/sys.stderr; full width when not a terminal
_err = stderr_console()

DEFAULT_OUT = Path("ghvppc-results")
EXIT_USAGE = 2


class InputError(Exception):
    """Bad user input: reported as one line, exit code 2."""


def _fail(message: str) -> NoReturn:
    raise InputError(message)


_click_exceptions = click_exceptions


def _input_errors() -> tuple[type[BaseException], ...]:
    from ghvppc.scenarios.controllers import ControllerError
    from ghvppc.scenarios.loader import ScenarioError

    return (ScenarioError, ControllerError)


def _setup_logging(verbose: bool) -> None:
    configure_logging(_err, verbose)


SetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        "-s",
        help="Override one scenario value: dotted.key=value (repeatable), e.g. duration=20.",
        metavar="KEY=VALUE",
    ),
]
OutOption = Annotated[
    Path,
    typer.Option("--out", "-o", help="Output folder.", parser=folder_path, metavar="<dir>"),
]
JobsOption = Annotated[
    int,
    typer.Option(
        "--jobs", "-j", "--workers", min=1, max=64, help="Worker processes (--workers: same)."
    ),
]
VerboseOption = Annotated[
    bool, typer.Option("--verbose", "-v", help="More detail: every finished run, every figure.")
]


def _summary_table(outcomes: list[Any], title: str) -> Table:
    import math

    table = Table(title=title, show_lines=False)
    cols = ("run", "termination", "tracked", "max |e| alpha/beta/mu (deg)", "PCR resets")
    for col in (*cols, "wall (s)"):
        table.add_column(col)
    for o in outcomes:
        m = o.metrics
        errs = []
        for ch in ("alpha", "beta", "mu"):
            v = m.get(f"{ch}.max_abs")
            errs.append("n/a" if v is None else f"{math.degrees(v):.3g}")
        resets = [m.get(f"{c}.pcr_resets") for c in ("alpha", "beta", "mu")]
        n_res = "-" if all(r is None for r in resets) else str(sum(int(r or 0) for r in resets))
        term = o.termination
        if term != "completed":
            term = f"[red]{term} at {o.termination_time:.2f} s[/red]"
        tracked = "[green]yes[/green]" if m.get("tracked") else "[red]no[/red]"
        if not m.get("tracked") and o.termination == "completed" and m.get("tracked_reason"):
            tracked += f" ({m['tracked_reason']})"
        table.add_row(o.label, term, tracked, " / ".join(errs), n_res, f"{o.elapsed:.2f}")
    return table


def _tracking_note() -> str:
    from ghvppc.metrics import tracking_criterion

    return f"completed = reached the final time; {tracking_criterion()} (docs/metrics.md)"


def _claims_table(claims: list[Any]) -> Table:
    table = Table(title="Claims (report.md has the rules and numbers)")
    for col in ("scenario", "claim", "verdict"):
        table.add_column(col)
    colour = {"holds": "green", "does not hold": "red"}
    for c in claims:
        col = colour.get(c.verdict, "yellow")
        claim = f"{c.claim} ({c.reading})" if getattr(c, "reading", "") else c.claim
        table.add_row(c.scenario, claim, f"[{col}]{c.verdict}[/{col}]")
    return table


DecimateOption = Annotated[
    int,
    typer.Option(
        "--decimate", min=1, max=1_000_000, metavar="N",
        help="Store every N-th sample in timeseries.nc (metrics use every sample).",
    ),
]  # fmt: skip
Float32Option = Annotated[
    bool, typer.Option("--float32", help="Store the series as float32 (lossy, ~half the size).")
]
NoCompressOption = Annotated[
    bool, typer.Option("--no-compress", help="Write uncompressed netCDF (default: zlib+shuffle).")
]
FigureFormatsOption = Annotated[
    list[str] | None,
    typer.Option(
        "--figure-formats", metavar="FMT,...",
        help="Figure file formats, comma-separated: png (default), pdf, svg.",
    ),
]  # fmt: skip


def _figure_formats(values: list[str] | None) -> tuple[str, ...]:
    from ghvppc.reproduce.figures import FORMATS, check_formats

    if values is None:
        return FORMATS
    try:
        return check_formats(split_names(values) or [], name="--figure-formats")
    except ValueError as exc:
        _fail(str(exc))


def _output(decimate: int, float32: bool, no_compress: bool) -> Any:
    from ghvppc.results.netcdf import NetcdfOptions

    return NetcdfOptions(compress=not no_compress, decimate=decimate, float32=float32)


def _command_line() -> str:
    import shlex

    return "ghvppc " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def _run_with_progress(
    scenarios: list[Any], out: Path, jobs: int, figures: bool, label: str, subdir: str | None,
    tuned: Any = None, output: Any = None, provenance: dict[str, Any] | None = None,
    figure_formats: tuple[str, ...] = ("png",),
) -> Any:  # fmt: skip
    from ghvppc.reproduce.jobs import plan
    from ghvppc.reproduce.runner import reproduce

    planned = plan(scenarios)  # every input error surfaces here, before any output
    with Reporter(_err) as reporter:
        summary = reproduce(
            out,
            scenarios,
            workers=jobs,
            figures=figures,
            jobs=planned,
            subdir=subdir,
            reporter=reporter,
            tuned=tuned,
            output=output,
            provenance=provenance,
            figure_formats=figure_formats,
        )
    return summary


@app.command("reproduce")
def reproduce_cmd(
    out: OutOption = DEFAULT_OUT,
    scenario: Annotated[
        list[str] | None,
        typer.Option(
            "--scenario",
            help="Only these packaged scenarios (repeatable or comma-separated).",
        ),
    ] = None,
    set_: SetOption = None,
    jobs: JobsOption = 2,
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Skip the figures.")] = False,
    tuned: Annotated[
        Path | None,
        typer.Option("--tuned", help="A 'ghvppc benchmark' folder: also run tuned baselines."),
    ] = None,
    decimate: DecimateOption = 1,
    float32: Float32Option = False,
    no_compress: NoCompressOption = False,
    figure_formats: FigureFormatsOption = None,
    verbose: VerboseOption = False,
) -> None:
    """Run every scenario with its controllers; write results, metrics.csv, figures, report.md."""
    from ghvppc.reproduce.runner import resolve_scenarios

    _setup_logging(verbose)
    fmts = _figure_formats(figure_formats)
    names = split_names(scenario)
    if scenario is not None and not names:  # --scenario "" is not "every scenario"
        _fail("--scenario needs at least one name (comma-separated, e.g. paper-pitch-step)")
    scs = resolve_scenarios(names or None, set_ or None)
    doc = _read_tuned(tuned, scs) if tuned is not None else None
    prov = {"command": "ghvppc reproduce", "command_line": _command_line(),
            "overrides": list(set_ or [])}  # fmt: skip
    summary = _run_with_progress(scs, out, jobs, not no_figures, "reproduce", None, doc,
                                 _output(decimate, float32, no_compress), prov,
                                 fmts)  # fmt: skip
    _out.print(_summary_table(summary.outcomes, plural(len(summary.outcomes), "run")))
    _out.print(_tracking_note())
    _out.print(_claims_table(summary.claims))
    if summary.tuned_claims:
        _out.print("With the tuned baselines of --tuned (report.md: both verdicts side by side):")
        _out.print(_claims_table(summary.tuned_claims))
    _out.print(f"Results in {out} ({summary.elapsed:.1f} s); report: {out / 'report.md'}")


def _read_tuned(path: Path, scs: list[Any]) -> Any:
    from ghvppc.reproduce.tuned import TunedFileError, read_tuned_file, tuned_scenarios

    try:
        doc = read_tuned_file(path)
        if not tuned_scenarios(scs, doc):
            _fail(
                f"--tuned: the benchmark's scenario {doc['scenario']!r} is not among the "
                "scenarios to reproduce"
            )
    except TunedFileError as exc:
        _fail(str(exc))
    return doc


@app.command("run")
def run_cmd(
    scenario: Annotated[
        str | None, typer.Argument(help="Packaged scenario name or TOML file.")
    ] = None,
    controller: Annotated[
        list[str] | None,
        typer.Option(
            "--controllers",
            "--controller",
            "-c",
            help="Controllers, comma-separated or repeated (default: the scenario's).",
        ),
    ] = None,
    config: Annotated[
        Path | None,
        typer.Option("--config", help="Scenario TOML file (instead of SCENARIO).", dir_okay=False),
    ] = None,
    set_: SetOption = None,
    out: OutOption = DEFAULT_OUT,
    jobs: JobsOption = 2,
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Skip the figures.")] = False,
    decimate: DecimateOption = 1,
    float32: Float32Option = False,
    no_compress: NoCompressOption = False,
    figure_formats: FigureFormatsOption = None,
    verbose: VerboseOption = False,
) -> None:
    """Run one scenario into OUT/<scenario>/ (runs, metrics.csv, figures, report.md)."""
    from ghvppc.scenarios.loader import load_scenario

    _setup_logging(verbose)
    fmts = _figure_formats(figure_formats)
    if scenario is not None and config is not None:
        _fail("give either SCENARIO or --config FILE, not both")
    ref: str | Path | None = config if config is not None else scenario
    if ref is None:
        _fail("missing SCENARIO (a packaged name, see 'ghvppc list') or --config FILE")
    ov = list(set_ or [])
    names = split_names(controller)
    if controller is not None and not names:
        _fail("--controllers needs at least one name (comma-separated, e.g. nppc,pid)")
    if names:
        ov.append("controllers=" + json.dumps(names))
    sc = load_scenario(ref, ov or None)
    prov = {
        "command": "ghvppc run",
        "command_line": _command_line(),
        "source": f"--config {config}" if config is not None else f"packaged scenario {scenario}",
        "config": str(config) if config is not None else None,
        "overrides": list(set_ or []),
        "controllers": names,
        "resolved": sc.model_dump(mode="json"),
    }
    summary = _run_with_progress([sc], out, jobs, not no_figures, sc.name, sc.name, None,
                                 _output(decimate, float32, no_compress), prov,
                                 fmts)  # fmt: skip
    _out.print(_summary_table(summary.outcomes, sc.name))
    _out.print(_tracking_note())
    _out.print(f"Results in {out / sc.name}; report: {out / sc.name / 'report.md'}")


@app.command("list")
def list_cmd() -> None:
    """List the packaged scenarios and the controllers, with one-line descriptions."""
    from ghvppc.scenarios.controllers import available_controllers
    from ghvppc.scenarios.registry import load_all

    table = Table(title="Scenarios")
    for col in ("name", "controllers", "description"):
        table.add_column(col)
    for sc in load_all():
        sweep = f" x {len(sc.shock.amplitudes)} shocks" if sc.shock is not None else ""
        table.add_row(sc.name, ", ".join(sc.controllers) + sweep, sc.description)
    _out.print(table)
    table = Table(title="Controllers")
    table.add_column("name")
    table.add_column("description")
    for name, desc in available_controllers().items():
        table.add_row(name, desc)
    _out.print(table)


@app.command("show")
def show_cmd(
    scenario: Annotated[str, typer.Argument(help="Packaged scenario name or TOML file.")],
    set_: SetOption = None,
) -> None:
    """Print a scenario: the packaged TOML file (copy it to edit), or with --set the JSON."""
    from ghvppc.scenarios.loader import load_scenario
    from ghvppc.scenarios.registry import packaged_path

    sc = load_scenario(scenario, set_ or None)
    if set_ or Path(scenario).suffix == ".toml":
        typer.echo(json.dumps(sc.model_dump(mode="json"), indent=2))
    else:
        typer.echo(packaged_path(sc.name).read_text(encoding="utf-8"), nl=False)


EXIT_FAILURE = 1


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _report_failure(exc: Exception) -> int:
    """One stderr line for an error outside click: bad input (2) or a failed run (1).

    ``GHVPPC_TRACEBACK=1`` re-raises instead (for debugging).
    """
    import os

    if os.environ.get("GHVPPC_TRACEBACK") == "1":
        raise exc
    if isinstance(exc, ValueError):  # bad input the library rejected (OutputError, memory...)
        _err.print(f"error: {_one_line(exc)}", markup=False)
        return EXIT_USAGE
    if isinstance(exc, OSError):
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        reason = exc.strerror or _one_line(exc)
        _err.print(f"error: cannot write the results{where}: {reason}; no partial file was "
                   "left (a campaign keeps its finished batches for --resume)",
                   markup=False)  # fmt: skip
        return EXIT_FAILURE
    if isinstance(exc, MemoryError):
        _err.print("error: out of memory; reduce the request (duration/dt, runs)", markup=False)
        return EXIT_FAILURE
    _err.print(f"error: {type(exc).__name__}: {_one_line(exc)[:300]} (unexpected; set "
               "GHVPPC_TRACEBACK=1 to see where)", markup=False)  # fmt: skip
    return EXIT_FAILURE


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point; returns the exit code (2 for bad input)."""
    args = list(sys.argv[1:] if argv is None else argv)
    command = typer.main.get_command(app)
    t0 = time.perf_counter()
    ce = _click_exceptions()
    try:
        rc = command.main(args=args, prog_name="ghvppc", standalone_mode=False)
    except ce.UsageError as exc:
        no_args = getattr(ce, "NoArgsIsHelpError", ())
        if no_args and isinstance(exc, no_args) and exc.ctx is not None:
            typer.echo(exc.ctx.get_help())
            return 0
        _err.print(f"error: {exc.format_message()}", markup=False)
        return EXIT_USAGE
    except InputError as exc:
        _err.print(f"error: {exc}", markup=False)
        return EXIT_USAGE
    except _input_errors() as exc:
        _err.print(f"error: {exc}", markup=False)
        return EXIT_USAGE
    except ce.ClickException as exc:
        _err.print(f"error: {exc.format_message()}", markup=False)
        return int(getattr(exc, "exit_code", 1))
    except typer.Exit as exc:
        return int(getattr(exc, "exit_code", 0) or 0)
    except (typer.Abort, KeyboardInterrupt):
        _err.print("interrupted; nothing was written to the output folder")
        return 130
    except Exception as exc:  # noqa: BLE001 - no input ends in a traceback
        return _report_failure(exc)
    log.debug("done in %.2f s", time.perf_counter() - t0)
    # with standalone_mode=False click returns a command's typer.Exit code instead of raising
    if isinstance(rc, int):
        return rc
    return int(getattr(rc, "exit_code", 0) or 0)


def entry() -> int:
    """The ``ghvppc`` console script: :func:`main`, then a short interpreter exit.

    After the command, every file it wrote is closed (written atomically) and the
    streams are flushed; what is left is the interpreter's teardown, whose garbage
    collections over the objects of numpy, pandas, matplotlib and numba took
    0.26-0.34 s of every command (a 40-run campaign: 0.34 s from the command's return
    to the process's exit, 0.09 s with the heap frozen; docs/speed.md).  The heap is
    frozen (:func:`gc.freeze`) and the collector disabled, so the teardown frees what
    reference counting frees and skips the collections; no object with a pending
    write is left to a collection.  Only the console script does this: :func:`main`,
    called by a user's process (or the tests), changes no interpreter setting.
    """
    rc = main()
    sys.stdout.flush()
    sys.stderr.flush()
    gc.disable()
    gc.freeze()
    return rc


if __name__ == "__main__":  # pragma: no cover
    sys.exit(entry())
