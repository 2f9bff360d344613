"""Run every scenario with its controllers and write results, metrics, figures and report.

Output layout (``out``)::

    <scenario>/<controller>/timeseries.nc, metrics.json
    <scenario>/<controller>/shock_<amp>MNm/...        (sweep scenarios)
    <scenario>/<controller>/nominal/...               (reentry: nominal-plant trajectory)
    figures/<scenario>/*.png                         (+ .pdf, .svg with figure_formats)
    metrics.csv                                       (one row per scenario, controller, channel)
    report.md                                         (claims table)
    claims.csv                                        (one row per claim and reading)

Everything is written into a hidden staging folder next to ``out`` and moved
into place only when all of it succeeded (:mod:`ghvppc.reproduce.staging`).
Jobs run in a process pool (``workers``); each job is deterministic and
independent, so the results do not depend on the pool.  The figures are drawn in
the same pool: a scenario's figure tasks are queued as soon as its runs are done,
after the runs still waiting (:func:`run_jobs_and_figures`), so no worker idles
between the two stages.
"""

from __future__ import annotations

import json
import logging
import logging.handlers
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, as_completed, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from ghvppc.reproduce.jobs import Job, Outcome, execute, plan
from ghvppc.reproduce.pool import forwarded_logs as forwarded_logs
from ghvppc.reproduce.pool import pool_context as pool_context
from ghvppc.reproduce.staging import check_output_dir, staged_output
from ghvppc.scenarios.config import Scenario
from ghvppc.simulate.engine import check_memory, run_memory

__all__ = [
    "ReproduceSummary",
    "StageReporter",
    "check_jobs_memory",
    "reproduce",
    "resolve_scenarios",
    "run_jobs",
    "run_jobs_and_figures",
]

log = logging.getLogger(__name__)

ProgressCallback = Callable[[Outcome, int, int], None]


class StageReporter(Protocol):
    """Receives the stages of a reproduction (e.g. :class:`ghvppc._progress.Reporter`)."""

    def stage(self, name: str, total: int | None = None, unit: str = "", done: int = 0) -> None:
        """A stage begins: ``total`` steps of ``unit``."""

    def advance(self, n: int = 1, detail: str = "", completed: int | None = None) -> None:
        """``n`` more steps of the stage are done; ``detail`` names the last one."""

    def end(self, summary: str = "") -> None:
        """The stage ended."""


@dataclass(frozen=True)
class ReproduceSummary:
    """What :func:`reproduce` did.

    Attributes
    ----------
    out : Path
        The output folder.
    outcomes : list of Outcome
        One per job, in plan order.
    claims : list
        The evaluated claims (:class:`ghvppc.reproduce.claims.Claim`).
    elapsed : float
        Wall time, s.
    figures : list of Path
        Figure files written (relative to the folder of ``report.md``).
    tuned_claims : list
        With ``tuned=``: the claims of the benchmarked scenario with tuned baselines.
    tuned_outcomes : list of Outcome
        With ``tuned=``: the runs with tuned baselines (variant ``tuned``).
    """

    out: Path
    outcomes: list[Outcome]
    claims: list[Any] = field(default_factory=list)
    elapsed: float = 0.0
    figures: list[Path] = field(default_factory=list)
    tuned_claims: list[Any] = field(default_factory=list)
    tuned_outcomes: list[Outcome] = field(default_factory=list)


def resolve_scenarios(
    names: Sequence[str | Path] | None = None,
    overrides: Mapping[str, Any] | Iterable[str] | None = None,
) -> list[Scenario]:
    """Packaged scenarios (all, or ``names``; names or TOML paths) with overrides applied."""
    from ghvppc.scenarios.loader import load_scenario
    from ghvppc.scenarios.registry import scenario_names

    refs: Sequence[str | Path] = list(names) if names else scenario_names()
    ov = overrides if isinstance(overrides, Mapping) else list(overrides or [])
    return [load_scenario(r, ov or None) for r in refs]


def check_jobs_memory(jobs: Sequence[Job], workers: int) -> None:
    """Refuse a plan whose concurrently running jobs cannot fit in memory (one line).

    Each run's own estimate is checked when its :class:`~ghvppc.simulate.engine.RunSpec`
    is validated; with ``workers`` processes up to ``min(workers, len(jobs))`` runs hold
    their series at once, so the largest that many estimates must fit together.
    """
    if not jobs:
        return
    concurrent = max(1, min(workers, len(jobs)))
    sizes = sorted((run_memory(j.spec.n_steps, j.spec.decimation) for j in jobs), reverse=True)
    check_memory(
        sum(sizes[:concurrent]),
        f"{concurrent} concurrent run{'s' if concurrent > 1 else ''} (the largest of "
        f"{len(jobs)} planned)",
        "lower --jobs, raise dt or output_decimation, or shorten duration",
    )


def run_jobs(
    jobs: Sequence[Job],
    root: Path,
    workers: int = 2,
    progress: ProgressCallback | None = None,
    output: Any = None,
) -> list[Outcome]:
    """Execute ``jobs`` (longest first) writing under ``root``; outcomes in plan order.

    ``output`` (:class:`ghvppc.results.netcdf.NetcdfOptions`) says how series are stored.

    ``progress(outcome, n_done, n_total)`` is called in this process after each
    job; log records of the pool's workers are handled by this process's handlers.
    """
    order = sorted(jobs, key=lambda j: (-j.cost, j.order))
    outcomes: dict[int, Outcome] = {}
    total = len(jobs)
    if workers <= 1 or total <= 1:
        for job in order:
            oc = execute(job, root, output)
            outcomes[job.order] = oc
            if progress is not None:
                progress(oc, len(outcomes), total)
    else:
        ctx = pool_context()
        with (
            forwarded_logs(ctx) as logging_kw,
            ProcessPoolExecutor(max_workers=workers, mp_context=ctx, **logging_kw) as pool,
        ):
            futures = [pool.submit(execute, job, root, output) for job in order]
            for fut in as_completed(futures):
                oc = fut.result()
                outcomes[oc.job_order] = oc
                if progress is not None:
                    progress(oc, len(outcomes), total)
    return [outcomes[j.order] for j in sorted(jobs, key=lambda j: j.order)]


class _Stages:
    """Progress of :func:`run_jobs_and_figures`: the runs, then the figures (per scenario)."""

    def __init__(self, reporter: StageReporter | None, n_scenarios: int) -> None:
        self.reporter = reporter
        self.n_scenarios = n_scenarios
        self.figures_started = False
        self.figures_done = 0

    def figures(self, scenario: str, done: int, total: int, n_files: int) -> None:
        self.figures_done = done
        log.debug("figures of %s: %d files", scenario, n_files)
        if self.figures_started and self.reporter is not None:
            self.reporter.advance(completed=done, detail=scenario)

    def start_figures(self) -> None:
        self.figures_started = True
        if self.reporter is not None:
            self.reporter.stage("figures", self.n_scenarios, "scenario", done=self.figures_done)


def run_jobs_and_figures(
    jobs: Sequence[Job],
    root: Path,
    scenarios: Sequence[Scenario],
    fig_root: Path | None,
    *,
    workers: int = 2,
    progress: ProgressCallback | None = None,
    output: Any = None,
    formats: Sequence[str] | None = None,
    reporter: StageReporter | None = None,
    after_runs: Callable[[list[Outcome]], None] | None = None,
) -> tuple[list[Outcome], list[Path]]:
    """Execute ``jobs`` and draw the figures of ``scenarios`` in one pool of ``workers``.

    The runs go first (longest first); the figure tasks of a scenario
    (:func:`ghvppc.reproduce.figures.figure_tasks`, longest first) are queued as soon
    as its last run is done, so the figures of finished scenarios fill the workers
    while the last runs end.  While runs wait, at most ``workers + 1`` tasks are in the
    pool, so a waiting run starts before any figure task.  Only the jobs of
    ``scenarios`` without a variant other than ``nominal`` are drawn (the runs of
    ``--tuned`` are not); ``fig_root=None`` draws nothing.

    ``reporter`` sees the stage ``runs`` (one step per run) and then ``figures`` (one
    step per scenario, starting at the scenarios already drawn); ``after_runs(outcomes)``
    is called in this process once every run is done (while figures may still be
    drawn).  Returns the outcomes in plan order and the figure files (scenario by
    scenario, in plotting order).
    """
    from ghvppc.reproduce.figures import FORMATS, FigureBook, draw_task, figure_tasks
    from ghvppc.reproduce.jobs import NOMINAL

    fmts = tuple(formats) if formats is not None else FORMATS
    names = {sc.name for sc in scenarios}
    drawn = [j for j in jobs if fig_root is not None and j.scenario in names
             and j.variant in ("", NOMINAL)]  # fmt: skip
    runs_left = {sc.name: sum(j.scenario == sc.name for j in drawn) for sc in scenarios}
    stages = _Stages(reporter, len(scenarios))
    book = FigureBook({}, stages.figures)
    if fig_root is not None:
        tasks = {sc.name: figure_tasks(sc, drawn, root, fig_root, fmts) for sc in scenarios}
        book = FigureBook(tasks, stages.figures)
    total = len(jobs)
    outcomes: dict[int, Outcome] = {}
    run_queue = sorted(jobs, key=lambda j: (-j.cost, j.order))
    fig_queue: list[Any] = []

    def ready(scenario: str) -> None:
        if fig_root is not None:
            fig_queue.extend(tasks[scenario])
            fig_queue.sort(key=lambda t: t.cost)  # pop() takes the longest

    for sc in scenarios:
        if fig_root is not None and runs_left[sc.name] == 0:
            ready(sc.name)

    def ran(oc: Outcome) -> None:
        outcomes[oc.job_order] = oc
        if progress is not None:
            progress(oc, len(outcomes), total)
        if oc.scenario in runs_left and (oc.variant in ("", NOMINAL)):
            runs_left[oc.scenario] -= 1
            if runs_left[oc.scenario] == 0:
                ready(oc.scenario)
        if len(outcomes) == total:
            every = [outcomes[j.order] for j in sorted(jobs, key=lambda j: j.order)]
            if reporter is not None:
                n_bad = sum(o.termination != "completed" for o in every)
                reporter.end(f"{n_bad} stopped early" if n_bad else "all completed")
            if fig_root is not None:
                stages.start_figures()
            if after_runs is not None:  # while the workers draw
                after_runs(every)

    if reporter is not None:
        reporter.stage("runs", total, "run")
    if total == 0:
        ran_none: list[Outcome] = []
        if reporter is not None:
            reporter.end("all completed")
        if fig_root is not None:
            stages.start_figures()
        if after_runs is not None:
            after_runs(ran_none)
    if workers <= 1 or total + len(book.tasks) <= 1:
        for job in run_queue:
            ran(execute(job, root, output))
        while fig_queue:
            t = fig_queue.pop()
            book.done(t, draw_task(t))
    else:
        ctx = pool_context()
        with (
            forwarded_logs(ctx) as logging_kw,
            ProcessPoolExecutor(max_workers=workers, mp_context=ctx, **logging_kw) as pool,
        ):
            pending: dict[Future[Any], Any] = {}
            try:
                while run_queue or fig_queue or pending:
                    # while runs wait, keep one spare task per pool (a run starts before a
                    # figure); once every run is queued, queue every figure (longest first)
                    while (
                        fig_queue
                        and not run_queue
                        or (len(pending) < workers + 1 and (run_queue or fig_queue))
                    ):
                        if run_queue:
                            job = run_queue.pop(0)
                            pending[pool.submit(execute, job, root, output)] = job
                        else:
                            t = fig_queue.pop()
                            pending[pool.submit(draw_task, t)] = t
                    finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        item = pending.pop(fut)
                        if isinstance(item, Job):
                            ran(fut.result())
                        else:
                            book.done(item, fut.result())
            except BaseException:
                pool.shutdown(wait=True, cancel_futures=True)
                raise
    if fig_root is not None and reporter is not None:
        reporter.end(f"{len(book.files())} files")
    return [outcomes[j.order] for j in sorted(jobs, key=lambda j: j.order)], book.files()


def write_metrics_csv(outcomes: Sequence[Outcome], path: Path) -> None:
    """``metrics.csv``: one row per (scenario, controller, sweep point, variant, channel)."""
    from ghvppc.metrics import metrics_table, with_units
    from ghvppc.results.io import write_atomic

    rows = [
        {
            "scenario": o.scenario,
            "controller": o.controller,
            "sweep_value": o.sweep_value,
            "variant": o.variant,
            "metrics": o.metrics,
        }
        for o in outcomes
    ]
    table = with_units(metrics_table(rows))  # every column named with its unit
    write_atomic(path, lambda p: table.to_csv(p, index=False, float_format="%.10g"))


def write_claims_csv(claims: Sequence[Any], path: Path) -> None:
    """``claims.csv``: one row per evaluated claim and reading, with its rule and quantity."""
    import pandas as pd

    from ghvppc.results.io import write_atomic

    cols = ["scenario", "family", "claim", "reading", "figure", "quantity", "rule", "measured"]
    table = pd.DataFrame.from_records(
        [{**{k: getattr(c, k) for k in cols}, "verdict": c.verdict} for c in claims],
        columns=[*cols, "verdict"],
    )
    write_atomic(path, lambda p: table.to_csv(p, index=False))


def foreign_entries(stage: Path, out: Path, subdir: str | None = None) -> list[str]:
    """Entries of ``out`` (two levels deep) that the staged run does not write."""
    base_out = out / subdir if subdir else out
    base_stage = stage / subdir if subdir else stage
    found: list[str] = []
    if not base_out.is_dir():
        return found
    for entry in sorted(base_out.iterdir(), key=lambda p: p.name):
        mine = base_stage / entry.name
        if not (mine.exists() or mine.is_symlink()):
            found.append(entry.name + ("/" if entry.is_dir() else ""))
        elif entry.is_dir() and mine.is_dir():
            for child in sorted(entry.iterdir(), key=lambda p: p.name):
                if not (mine / child.name).exists():
                    found.append(f"{entry.name}/{child.name}" + ("/" if child.is_dir() else ""))
    return found


def _note_foreign_entries(report: Path, stage: Path, out: Path, subdir: str | None) -> None:
    """Append to the report which entries of the output folder it does not cover."""
    from ghvppc.results.io import write_text_atomic

    found = foreign_entries(stage, out, subdir)
    if not found:
        return
    lines = ["", "## Not from this run", "",
             "These entries of the output folder were not written by this run (earlier "
             "results or other files, left untouched); nothing above covers them:", ""]  # fmt: skip
    lines += [f"- `{name}`" for name in found]
    write_text_atomic(report, report.read_text(encoding="utf-8") + "\n".join(lines) + "\n")


def reproduce(
    out: str | Path = "ghvppc-results",
    scenarios: Sequence[Scenario] | None = None,
    *,
    workers: int = 2,
    figures: bool = True,
    progress: ProgressCallback | None = None,
    jobs: Sequence[Job] | None = None,
    subdir: str | None = None,
    reporter: StageReporter | None = None,
    tuned: Mapping[str, Any] | None = None,
    output: Any = None,
    provenance: Mapping[str, Any] | None = None,
    figure_formats: Sequence[str] = ("png",),
) -> ReproduceSummary:
    """Run the paper's experiments and write everything into ``out``.

    Parameters
    ----------
    out : str or Path
        Output folder (created; same-named entries are replaced at the end).
    scenarios : sequence of Scenario, optional
        Default: every packaged scenario.
    workers : int
        Processes for the runs (1 = in this process).
    figures : bool
        Draw the figures (:mod:`ghvppc.plotting`), in the pool of the runs.
    figure_formats : sequence of str
        Their file formats, of ``png``, ``pdf``, ``svg`` (default PNG only: a PDF
        costs about 2.5x its PNG).
    progress : callable, optional
        ``progress(outcome, n_done, n_total)`` after each run.
    jobs : sequence of Job, optional
        The planned runs (:func:`ghvppc.reproduce.jobs.plan` of ``scenarios``), if
        already built.
    subdir : str, optional
        Put ``metrics.csv``, ``report.md`` and ``figures/`` into ``out/subdir``
        instead of ``out`` (``ghvppc run``: only ``out/<scenario>`` is replaced).
    reporter : StageReporter, optional
        Told about each stage: ``runs`` (one step per run), ``figures`` (one step
        per scenario) and ``report``.
    output : NetcdfOptions, optional
        How each run's ``timeseries.nc`` is stored (default: zlib + shuffle
        compressed, every sample, float64; :mod:`ghvppc.results.netcdf`).
    provenance : mapping, optional
        What produced the output (command line, scenario source, ``--set``
        overrides, ``resolved`` scenario as JSON data), recorded in ``report.md``
        (:func:`ghvppc.reproduce.report.render_report`); ``resolved`` is also
        written to ``scenario.json``.
    tuned : mapping, optional
        A benchmark's ``benchmark.json`` (:func:`ghvppc.reproduce.tuned.read_tuned_file`):
        its scenario also runs with the tuned baselines (variant ``tuned``) and
        ``report.md`` gets both claim verdicts side by side.

    Returns
    -------
    ReproduceSummary
    """
    from ghvppc.reproduce.claims import evaluate_claims
    from ghvppc.reproduce.figures import FORMATS, check_formats
    from ghvppc.reproduce.report import write_report

    t0 = time.perf_counter()
    figure_formats = check_formats(figure_formats or FORMATS)
    scs = list(scenarios) if scenarios is not None else resolve_scenarios()
    planned = list(jobs) if jobs is not None else plan(scs)
    tuned_jobs = _tuned_jobs(scs, tuned, len(planned)) if tuned else []

    def on_run(outcome: Outcome, done: int, total: int) -> None:
        if reporter is not None:
            reporter.advance(completed=done, detail=f"{outcome.label} ({outcome.termination})")
        log.debug("run %s: %s, %.2f s", outcome.label, outcome.termination, outcome.elapsed)
        if progress is not None:
            progress(outcome, done, total)

    check_jobs_memory([*planned, *tuned_jobs], workers)
    check_output_dir(out)
    with staged_output(out) as stage:
        log.info(
            "%d run%s of %d scenario%s on %d worker%s -> %s",
            len(planned), "" if len(planned) == 1 else "s",
            len(scs), "" if len(scs) == 1 else "s",
            workers, "" if workers == 1 else "s", out,
        )  # fmt: skip
        base = stage / subdir if subdir else stage
        base.mkdir(parents=True, exist_ok=True)
        every, drawn = run_jobs_and_figures(
            [*planned, *tuned_jobs], stage, scs, base / "figures" if figures else None,
            workers=workers, progress=on_run, output=output, formats=figure_formats,
            reporter=reporter,
            after_runs=lambda done: write_metrics_csv(done, base / "metrics.csv"),
        )  # fmt: skip
        outcomes = every[: len(planned)]
        tuned_outcomes = every[len(planned) :]
        figs = [p.resolve().relative_to(base.resolve()) for p in drawn]
        if reporter is not None:
            reporter.stage("claims and report")
        claims = evaluate_claims(scs, outcomes)
        write_claims_csv(claims, base / "claims.csv")
        elapsed = time.perf_counter() - t0
        feas = _feasibility(Path(out) / (subdir or ""), base, scs)
        prov = _provenance(provenance, output)
        if prov.get("resolved") is not None:
            from ghvppc.results.io import write_text_atomic

            write_text_atomic(base / "scenario.json", json.dumps(prov["resolved"], indent=2) + "\n")
        write_report(base / "report.md", scs, outcomes, claims, figs, elapsed=elapsed,
                     feasibility=feas, provenance=prov)  # fmt: skip
        tuned_claims = _tuned_claims(base / "report.md", scs, tuned, tuned_outcomes, claims)
        _note_foreign_entries(base / "report.md", stage, Path(out), subdir)
        if reporter is not None:
            reporter.end(f"{len(claims)} claims")
    return ReproduceSummary(
        out=Path(out), outcomes=outcomes, claims=claims, elapsed=elapsed, figures=figs,
        tuned_claims=tuned_claims, tuned_outcomes=tuned_outcomes,
    )  # fmt: skip


def _feasibility(final: Path, base: Path, scs: Sequence[Scenario]) -> Any:
    """A ``ghvppc feasibility`` result for the report, copied into ``base/feasibility``.

    Looked up (first found) in ``final/feasibility/`` (the output folder, e.g. from
    ``ghvppc feasibility --out OUT/feasibility``) and ``./docs/feasibility/`` (a checkout
    of the repository, where the committed map lives); only for a run that includes
    the map's scenario.  ``None`` when absent or unreadable (the report then has no
    such section).
    """
    import json
    import shutil

    for folder in (final / "feasibility", Path("docs") / "feasibility"):
        src = folder / "feasibility.json"
        if not src.is_file():
            continue
        try:
            doc = json.loads(src.read_text())
            if not isinstance(doc, dict) or not any(s.name == doc.get("scenario") for s in scs):
                return None
            dest = base / "feasibility"
            dest.mkdir(parents=True, exist_ok=True)
            for name in (
                "feasibility.json",
                "feasibility.csv",
                "feasibility.md",
                "feasibility.png",
            ):
                if (folder / name).is_file():
                    shutil.copyfile(folder / name, dest / name)
            fig = "feasibility/feasibility.png" if (folder / "feasibility.png").is_file() else None
            return doc, fig
        except (OSError, ValueError) as exc:
            log.warning("feasibility map %s not used: %s", src, exc)
            return None
    return None


def _provenance(provenance: Mapping[str, Any] | None, output: Any) -> dict[str, Any]:
    from ghvppc.results.netcdf import NetcdfOptions

    prov = dict(provenance or {})
    prov.setdefault("storage", (output or NetcdfOptions()).describe())
    return prov


_TUNED_VARIANTS = {"": "tuned", "nominal": "tuned-nominal"}


def _tuned_jobs(scs: Sequence[Scenario], tuned: Mapping[str, Any], start: int) -> list[Job]:
    """The benchmarked scenario's jobs with tuned baselines (variants ``tuned*``)."""
    import dataclasses

    from ghvppc.reproduce.tuned import tuned_scenarios

    jobs = plan(tuned_scenarios(scs, tuned))
    return [
        dataclasses.replace(
            j, variant=_TUNED_VARIANTS.get(j.variant, f"tuned-{j.variant}"), order=start + k
        )
        for k, j in enumerate(jobs)
    ]


def _tuned_claims(
    report: Path, scs: Sequence[Scenario], tuned: Mapping[str, Any] | None,
    tuned_outcomes: Sequence[Outcome], claims: Sequence[Any],
) -> list[Any]:  # fmt: skip
    """Evaluate the claims on the tuned runs and append them, side by side, to ``report``."""
    import dataclasses

    from ghvppc.reproduce.claims import evaluate_claims
    from ghvppc.reproduce.tuned import side_by_side_markdown, tuned_scenarios
    from ghvppc.results.io import write_text_atomic

    if not tuned:
        return []
    back = {v: k for k, v in _TUNED_VARIANTS.items()}
    runs = [dataclasses.replace(o, variant=back.get(o.variant, o.variant)) for o in tuned_outcomes]
    tscs = tuned_scenarios(scs, tuned)
    tclaims = evaluate_claims(tscs, runs)
    names = {sc.name for sc in tscs}
    section = side_by_side_markdown([c for c in claims if c.scenario in names], tclaims, tuned)
    text = report.read_text(encoding="utf-8")
    write_text_atomic(report, text.rstrip("\n") + "\n\n" + section)
    return list(tclaims)
