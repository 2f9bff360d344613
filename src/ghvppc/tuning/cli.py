"""``ghvppc tune`` and ``ghvppc benchmark`` (typer commands; wire with :func:`register`).

Importing this module is cheap (typer and rich only); Optuna and the simulation
load when a command runs.  Bad input raises click's ``UsageError`` (one line,
exit code 2, nothing written).
"""

from __future__ import annotations

import math
import shlex
import sys
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from rich.console import Console
from rich.table import Table

from ghvppc._clicompat import click_exceptions, folder_path

__all__ = ["benchmark_command", "register", "tune_command"]

_out = Console()
_err = Console(stderr=True, highlight=False, soft_wrap=True)


def register(app: typer.Typer) -> None:
    """Add the ``tune`` and ``benchmark`` commands to ``app``."""
    app.command("tune")(tune_command)
    app.command("benchmark")(benchmark_command)


def _fail(message: str) -> NoReturn:
    raise click_exceptions().UsageError(message)


def _input_errors() -> tuple[type[BaseException], ...]:
    from ghvppc.scenarios.controllers import ControllerError
    from ghvppc.scenarios.loader import ScenarioError
    from ghvppc.tuning.study import TuneError

    return (ScenarioError, ControllerError, TuneError)


def _split(text: str, what: str) -> list[str]:
    items = [c.strip() for c in text.split(",") if c.strip()]
    if not items:
        _fail(f"{what} needs at least one name (comma-separated)")
    if len(set(items)) != len(items):
        _fail(f"{what} names must be distinct, got {text!r}")
    return items


def _scenarios(text: str, set_: list[str] | None) -> list[Any]:
    from ghvppc.scenarios.loader import load_scenario

    return [load_scenario(s, list(set_ or []) or None) for s in _split(text, "SCENARIO")]


class _Progress:
    """A rich bar on a terminal, a plain line per 10 % of the trials when piped."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.tty = _err.is_terminal
        self._p: Any = None
        self._task: Any = None
        self._last = -1

    def __enter__(self) -> _Progress:
        if self.tty:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
            )

            self._p = Progress(
                TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                TextColumn("best {task.fields[best]}"), TimeElapsedColumn(), console=_err,
            )  # fmt: skip
            self._p.start()
        return self

    def __call__(self, done: int, total: int, best: float) -> None:
        if self._p is not None:
            if self._task is None:
                self._task = self._p.add_task(self.label, total=total, best="")
            self._p.update(self._task, completed=done, best=f"{best:.4g}")
            return
        step = max(1, total // 10)
        if done // step != self._last or done == total:
            self._last = done // step
            _err.print(f"{self.label}: {done}/{total} trials, best {best:.4g}", markup=False)

    def __exit__(self, *exc: object) -> None:
        if self._p is not None:
            self._p.stop()


def _guard(fn: Any) -> Any:
    """Turn the library's input errors into click usage errors (exit 2, one line)."""
    try:
        return fn()
    except _input_errors() as exc:
        _fail(str(exc).splitlines()[0])


def _command_line() -> str:
    return "ghvppc " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def tune_command(
    scenario: Annotated[
        str, typer.Argument(help="Scenario name or TOML file (comma list: summed objective).")
    ],
    controller: Annotated[str, typer.Option("--controller", "-c", help="Controller to tune.")],
    out: Annotated[
        Path,
        typer.Option("--out", "-o", help="Output folder.", parser=folder_path, metavar="<dir>"),
    ],
    trials: Annotated[int, typer.Option("--trials", "-n", help="Total finished trials.")] = 50,
    seed: Annotated[int, typer.Option("--seed", help="Sampler seed.")] = 0,
    workers: Annotated[
        int,
        typer.Option(
            "--workers",
            "--jobs",
            "-j",
            "-w",
            help="Processes on the same storage (> 1: not reproducible; --jobs: same).",
        ),
    ] = 1,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the study in --out.")] = False,
    storage: Annotated[
        str | None, typer.Option("--storage", help="Optuna RDB URL (default sqlite DIR/study.db).")
    ] = None,
    objective: Annotated[
        str, typer.Option("--objective", help="step-error (default), itae or legacy-alpha.")
    ] = "step-error",
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set", "-s", help="Scenario override key=value (repeatable).", metavar="KEY=VALUE"
        ),
    ] = None,
) -> None:
    """Tune one controller's declared parameters on SCENARIO with a seeded Optuna study."""
    from ghvppc.tuning.study import TuneSpec, tune

    if trials < 1 or trials > 100_000:
        _fail(f"--trials must be in [1, 100000], got {trials}")
    if not 1 <= workers <= 64:
        _fail(f"--workers must be in [1, 64], got {workers}")
    scs = _guard(lambda: _scenarios(scenario, set_))
    spec = _guard(lambda: TuneSpec(tuple(scs), controller, objective, seed))
    with _Progress(f"tune {controller}") as prog:
        res = _guard(
            lambda: tune(
                spec, trials, out, workers=workers, resume=resume, storage=storage,
                progress=prog, command=_command_line(),
            )
        )  # fmt: skip
    table = Table(
        title=f"{res.study_name}: best of {res.n_trials} trials (trial {res.best_number})"
    )
    table.add_column("parameter")
    table.add_column("value")
    for k, v in res.best_params.items():
        table.add_row(k, f"{v:.6g}")
    table.add_row("objective", f"{res.best_value:.6g}")
    for k in ("err_overshoot_pct", "err_settling_time", "itae", "sat_time_s", "termination"):
        if k in res.best_terms:
            v = res.best_terms[k]
            table.add_row(k, f"{v:.4g}" if isinstance(v, float) and math.isfinite(v) else str(v))
    _out.print(table)
    _out.print(
        f"{res.new_trials} new trials in {res.elapsed:.1f} s; best parameters: "
        f"{res.files['best_toml']} (ghvppc run --config {res.files['best_toml']})"
    )


def benchmark_command(
    scenario: Annotated[str, typer.Argument(help="Scenario name or TOML file.")],
    controllers: Annotated[
        list[str] | None,
        typer.Option(
            "--controllers",
            "--controller",
            "-c",
            help="Controllers, comma-separated or repeated (default: nppc,ppc,dsmc,pid).",
        ),
    ] = None,  # fmt: skip
    trials: Annotated[
        int, typer.Option("--trials", "-n", help="Trials per controller (docs/tuning.md: 300).")
    ] = 300,
    seed: Annotated[int, typer.Option("--seed", help="Sampler seed (the same for all).")] = 0,
    out: Annotated[
        Path,
        typer.Option("--out", "-o", help="Output folder.", parser=folder_path, metavar="<dir>"),
    ] = Path("ghvppc-benchmark"),
    objective: Annotated[str, typer.Option("--objective", help="Tuning objective.")] = "step-error",
    top: Annotated[int, typer.Option("--top", help="Best trials re-run to show the spread.")] = 5,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the studies in --out.")
    ] = False,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set", "-s", help="Scenario override key=value (repeatable).", metavar="KEY=VALUE"
        ),
    ] = None,
) -> None:
    """Tune every controller with the same budget, objective and sampler; compare; judge claims."""
    from ghvppc.tuning.benchmark import benchmark

    if trials < 1 or trials > 100_000:
        _fail(f"--trials must be in [1, 100000], got {trials}")
    if not 1 <= top <= 50:
        _fail(f"--top must be in [1, 50], got {top}")
    names = _split(",".join(controllers or ["nppc,ppc,dsmc,pid"]), "--controllers")
    scs = _guard(lambda: _scenarios(scenario, set_))
    if len(scs) != 1:
        _fail("benchmark takes one SCENARIO")
    with _Progress("benchmark") as prog:
        res = _guard(
            lambda: benchmark(
                scs[0], names, trials=trials, seed=seed, out=out, objective=objective, top=top,
                resume=resume, progress=prog, command=_command_line(),
            )
        )  # fmt: skip
    table = Table(title=f"{scs[0].name}: tuned with {trials} trials each ({objective})")
    for col in ("controller", "objective", "err overshoot %", "err settling s", "ITAE", "TV deg"):
        table.add_column(col)
    for row in res.rows:
        table.add_row(*row)
    _out.print(table)
    _out.print(f"Benchmark in {out} ({res.elapsed:.1f} s); report: {out / 'benchmark.md'}")
