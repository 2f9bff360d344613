"""Equal-budget benchmark: tune every controller alike, compare them, judge the paper's claims.

:func:`benchmark` tunes each controller on one scenario with the same number of
trials, the same objective and the same seeded sampler
(:func:`ghvppc.tuning.study.tune`), then runs the scenario with the shipped
defaults and with the tuned parameters through the reproduction machinery
(:func:`ghvppc.reproduce.jobs.plan` / :func:`~ghvppc.reproduce.runner.run_jobs`,
so the metrics are the ones ``reproduce`` computes) and evaluates the paper's
claims on both sets with :func:`ghvppc.reproduce.claims.evaluate_claims` (the
same rules as ``ghvppc reproduce``).

Output folder::

    <controller>/study.db, best.toml, best.json, trials.parquet, history.png
    runs/default/..., runs/tuned/...     (timeseries.nc, metrics.json per run)
    tuned.toml                            (the scenario with every tuned controller)
    benchmark.json                        (what ``ghvppc reproduce --tuned`` reads)
    benchmark.md, pareto.png
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ghvppc.scenarios.config import Scenario
from ghvppc.tuning.study import STUDY_FILE, TuneError, TuneResult, TuneSpec, tune

__all__ = ["BenchmarkResult", "benchmark"]

ProgressFn = Callable[[int, int, float], None]


@dataclass(frozen=True)
class BenchmarkResult:
    """What :func:`benchmark` did (``rows``: the summary table as strings)."""

    out: Path
    tuned: dict[str, TuneResult]
    claims_default: list[Any]
    claims_tuned: list[Any]
    elapsed: float
    rows: list[tuple[str, ...]] = field(default_factory=list)


def _score(sc: Scenario, ctrl: str, objective: str) -> dict[str, Any]:
    """Objective terms of one run of ``sc`` with ``ctrl`` (its parameters as in ``sc``)."""
    from ghvppc.simulate.api import build_run_spec, run_spec
    from ghvppc.tuning.objectives import score_run

    res = run_spec(build_run_spec(sc, ctrl))
    s = score_run(res.to_xarray(), res.info, objective)
    return {**s.terms, "value": s.value}


def _fmt(v: Any, fmt: str = ".3g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, str):
        return v
    return f"{v:{fmt}}"


def _top_spread(res: TuneResult, top: int) -> dict[str, tuple[float, float]]:
    import pandas as pd

    frame = pd.read_parquet(res.files["trials"])
    f = frame[(frame["state"] == "COMPLETE") & (frame["attr.termination"] == "completed")]
    f = f.sort_values("value").head(top)
    out: dict[str, tuple[float, float]] = {"n": (float(len(f)), float(len(f)))}
    for k in ("value", "attr.err_overshoot_pct", "attr.err_settling_time", "attr.itae"):
        if k in f and len(f):
            col = f[k].dropna().astype(float)
            if len(col):
                out[k] = (float(col.min()), float(col.max()))
    return out


def benchmark(
    scenario: Scenario,
    controllers: Sequence[str],
    *,
    trials: int,
    seed: int,
    out: str | Path,
    objective: str = "step-error",
    top: int = 5,
    resume: bool = False,
    progress: ProgressFn | None = None,
    command: str = "",
) -> BenchmarkResult:
    """Tune ``controllers`` on ``scenario`` with one budget; write ``benchmark.md`` and more.

    Parameters
    ----------
    scenario : Scenario
        A single-run scenario with a command step.
    controllers : sequence of str
        Controllers to tune (each with its declared search space).
    trials, seed, objective
        The same budget, sampler seed and objective for every controller.
    out : str or Path
        Output folder (layout in the module docstring).
    top : int
        Number of best trials per controller whose spread is reported.
    resume : bool
        Continue existing studies in ``out`` to ``trials``.
    progress : callable, optional
        ``progress(finished trials, total trials, best value of the current study)``.
    command : str
        The command line (recorded).
    """
    from ghvppc.reproduce.claims import evaluate_claims
    from ghvppc.reproduce.jobs import plan
    from ghvppc.reproduce.runner import run_jobs
    from ghvppc.reproduce.tuned import TUNED_FILE, write_tuned_file
    from ghvppc.results.io import write_text_atomic
    from ghvppc.scenarios.loader import tuned_scenario
    from ghvppc.tuning.overrides import scenario_toml
    from ghvppc.tuning.plots import pareto_figure

    t0 = time.perf_counter()
    out = Path(out)
    names = list(controllers)
    if trials < 1:
        raise TuneError(f"--trials must be >= 1, got {trials}")
    specs = {c: TuneSpec((scenario,), c, objective, seed) for c in names}
    for c in names:
        db = out / c / STUDY_FILE
        if db.exists() and not resume:
            raise TuneError(f"{db} already exists; add --resume or choose another --out")
        if resume and not db.exists():
            raise TuneError(f"--resume: {db} does not exist")
    total = trials * len(names)
    tuned: dict[str, TuneResult] = {}
    for i, c in enumerate(names):

        def prog(done: int, _tot: int, best: float, _i: int = i) -> None:
            if progress is not None:
                progress(_i * trials + done, total, best)

        tuned[c] = tune(specs[c], trials, out / c, resume=resume, progress=prog, command=command)
    params = {c: r.best_overrides for c, r in tuned.items()}
    base = tuned_scenario(scenario, {}, controllers=names)
    tsc = tuned_scenario(
        scenario, params, controllers=names,
        description=f"{scenario.description[:140]} [benchmark-tuned]",
    )  # fmt: skip
    default_jobs = plan([base])
    tuned_jobs = plan([tsc])
    default_out = run_jobs(default_jobs, out / "runs" / "default", workers=1)
    tuned_out = run_jobs(tuned_jobs, out / "runs" / "tuned", workers=1)
    claims_default = evaluate_claims([base], default_out)
    claims_tuned = evaluate_claims([tsc], tuned_out)
    terms_default = {c: _score(base, c, objective) for c in names}
    terms_tuned = {c: _score(tsc, c, objective) for c in names}
    spreads = {c: _top_spread(r, top) for c, r in tuned.items()}

    frames = {}
    import pandas as pd

    for c, r in tuned.items():
        frames[c] = pd.read_parquet(r.files["trials"])
    pareto_figure(
        frames, terms_tuned, out / "pareto.png", title=f"{scenario.name}, {trials} trials"
    )
    write_text_atomic(
        out / "tuned.toml",
        scenario_toml(
            tsc,
            f"{scenario.name} with every controller's benchmark-tuned parameters; made by:\n"
            f"  {command}\nrun it with: ghvppc run --config <this file>",
        ),
    )
    elapsed = time.perf_counter() - t0
    doc = {
        "scenario": scenario.name,
        "scenario_data": scenario.model_dump(mode="json"),
        "controllers": names,
        "trials": trials,
        "seed": seed,
        "objective": objective,
        "command": command,
        "elapsed_s": elapsed,
        "params": params,
        "best": {
            c: {"trial": r.best_number, "value": r.best_value, "params": r.best_params}
            for c, r in tuned.items()
        },
    }
    write_tuned_file(out / TUNED_FILE, doc)
    rows: list[tuple[str, ...]] = []
    for c in names:
        t = terms_tuned[c]
        rows.append(
            (
                c, _fmt(t.get("value"), ".4g"), _fmt(t.get("err_overshoot_pct"), ".2f"),
                _fmt(t.get("err_settling_time"), ".3f"), _fmt(t.get("itae"), ".4f"),
                _fmt(t.get("total_variation_deg"), ".3g"),
            )
        )  # fmt: skip
    md = _markdown(
        scenario, names, trials, seed, objective, command, elapsed, tuned,
        {o.controller: o for o in default_out if not o.variant},
        {o.controller: o for o in tuned_out if not o.variant},
        terms_default, terms_tuned, spreads, top, claims_default, claims_tuned,
    )  # fmt: skip
    write_text_atomic(out / "benchmark.md", md)
    return BenchmarkResult(out, tuned, claims_default, claims_tuned, elapsed, rows)


def _markdown(
    sc: Scenario, names: Sequence[str], trials: int, seed: int, objective: str, command: str,
    elapsed: float, tuned: dict[str, TuneResult], default_o: dict[str, Any],
    tuned_o: dict[str, Any], terms_d: dict[str, Any], terms_t: dict[str, Any],
    spreads: dict[str, Any], top: int, claims_d: list[Any], claims_t: list[Any],
) -> str:  # fmt: skip
    from ghvppc.reproduce.tuned import claim_key, claim_reading
    from ghvppc.scenarios.controllers import search_space
    from ghvppc.tuning.objectives import OBJECTIVES
    from ghvppc.tuning.study import N_STARTUP_TRIALS

    step = sc.commands.steps()
    ch = step[0][0] if step else "alpha"
    L: list[str] = [
        f"# Equal-budget benchmark on `{sc.name}`",
        "",
        f"Command: `{command}`  ",
        f"Every controller: {trials} trials, objective `{objective}` ({OBJECTIVES[objective]}), "
        f"seeded TPE sampler (seed {seed}, {N_STARTUP_TRIALS} random start-up trials, "
        "multivariate), one worker (reproducible). Wall time "
        f"{elapsed:.0f} s. Objective and search spaces: `docs/tuning.md`.",
        "",
        "Errors are the control errors against the prefiltered command (Fig. 7's quantity); "
        "'alpha overshoot' is alpha against its final value (the old reading).",
        "",
        "## Tuned parameters",
        "",
        "| controller | best trial | objective | parameters |",
        "|---|---|---|---|",
    ]
    for c in names:
        r = tuned[c]
        units = {d.name: d.unit for d in search_space(c)}
        ps = ", ".join(
            f"{k} = {v:.4g} {units.get(k, '')}".strip() for k, v in r.best_params.items()
        )
        L.append(f"| {c} | {r.best_number} | {r.best_value:.4g} | {ps} |")
    L += [
        "",
        "## Metrics: shipped defaults vs tuned",
        "",
        f"| controller | parameters | termination | objective | error overshoot (% step) | "
        f"error 2 % settling (s) | peak abs error (% step) | ITAE (norm.) | {ch} overshoot vs "
        f"final (%) | {ch} settling (s) | rise 10-90 (s) | time at a limit (s) | "
        "surface total variation (deg) |",
        "|" + "---|" * 13,
    ]
    for c in names:
        for label, oc, t in (
            ("default", default_o.get(c), terms_d[c]),
            ("tuned", tuned_o.get(c), terms_t[c]),
        ):  # noqa: E501
            m = oc.metrics if oc is not None else {}
            L.append(
                f"| {c} | {label} | {t.get('termination')} | {_fmt(t.get('value'), '.4g')} | "
                f"{_fmt(t.get('err_overshoot_pct'), '.2f')} | {_fmt(t.get('err_settling_time'), '.3f')} | "  # noqa: E501
                f"{_fmt(t.get('err_peak_abs_pct'), '.1f')} | {_fmt(t.get('itae'), '.4f')} | "
                f"{_fmt(m.get(f'{ch}.overshoot_pct'), '.2f')} | "
                f"{_fmt(m.get(f'{ch}.settling_time'), '.3f')} | "
                f"{_fmt(m.get(f'{ch}.rise_time'), '.3f')} | {_fmt(t.get('sat_time_s'), '.3f')} | "
                f"{_fmt(t.get('total_variation_deg'), '.3g')} |"
            )
    L += [
        "",
        f"## Spread of the best {top} trials (min - max)",
        "",
        "| controller | trials | objective | error overshoot (%) | error settling (s) | ITAE |",
        "|---|---|---|---|---|---|",
    ]
    for c in names:
        s = spreads[c]

        def rng(k: str, fmt: str, _s: dict[str, Any] = s) -> str:
            if k not in _s:
                return "n/a"
            lo, hi = _s[k]
            return f"{lo:{fmt}} - {hi:{fmt}}"

        L.append(
            f"| {c} | {int(s['n'][0])} | {rng('value', '.4g')} | "
            f"{rng('attr.err_overshoot_pct', '.2f')} | {rng('attr.err_settling_time', '.3f')} | "
            f"{rng('attr.itae', '.4f')} |"
        )
    L += [
        "",
        "![Pareto view](pareto.png)",
        "",
        "`pareto.png`: every completed trial (error overshoot vs error settling time, colour "
        "= surface total variation; right: overshoot vs total variation), the "
        "non-dominated front per controller, the tuned points ringed.",
        "",
        "## The paper's claims: shipped defaults vs equally tuned controllers",
        "",
        "Rules: `ghvppc.reproduce.claims` (the same as `ghvppc reproduce`); a claim the text "
        "leaves ambiguous is judged on both figures it cites (reading 'Fig 6: alpha': alpha "
        "against its final value; 'Fig 7: error': the error against the prefiltered command).",
        "",
        "| claim | figure | reading | defaults | tuned | measured (tuned) | rule |",
        "|---|---|---|---|---|---|---|",
    ]
    dmap = {claim_key(c): c for c in claims_d}
    for c in claims_t:
        d = dmap.get(claim_key(c))
        L.append(
            f"| {c.claim} | {c.figure} | {claim_reading(c)} | {d.verdict if d else 'n/a'} | "
            f"{c.verdict} | {c.measured} | {c.rule} |"
        )
    L.append("")
    return "\n".join(L)
