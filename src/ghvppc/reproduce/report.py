"""``report.md``: the claims table, the reentry trajectory beside the paper's, per-run numbers."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ghvppc.reproduce.claims import (
    PAPER_DROP_M,
    PAPER_LATERAL_M,
    Claim,
    claims_summary,
)
from ghvppc.reproduce.jobs import Outcome
from ghvppc.scenarios.config import Scenario, sweep_label

__all__ = ["feasibility_section", "render_report", "write_report"]

_FAMILY_TITLE = {
    "paper": "Paper-compatible aero (alpha enters the polynomials as 5 alpha[rad])",
    "faithful": "Faithful aero (the database as published)",
    "user": "User scenarios",
}


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _deg(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{math.degrees(float(v)):.3g}"


def _num(v: Any, fmt: str = ".3g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:{fmt}}"


def _bold(verdict: str) -> str:
    return {"holds": "**holds**", "does not hold": "**does not hold**"}.get(verdict, verdict)


def _claims_table(claims: Sequence[Claim]) -> list[str]:
    lines = [
        "| Scenario | Claim | Reading | Figure | Measured | Rule | Verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in claims:
        reading = _cell(f"{c.reading}; {c.quantity}") if c.reading else "-"
        lines.append(
            f"| `{c.scenario}` | {_cell(c.claim)} | {reading} | {c.figure} | "
            f"{_cell(c.measured)} | {_cell(c.rule)} | {_bold(c.verdict)} |"
        )
    return lines


def _readings_table(claims: Sequence[Claim]) -> list[str]:
    """Claims evaluated on two readings, the two verdicts side by side."""
    from ghvppc.reproduce.claims import READINGS

    names = list(READINGS)
    rows: dict[tuple[str, str], dict[str, Claim]] = {}
    for c in claims:
        if c.reading:
            rows.setdefault((c.scenario, c.claim), {})[c.reading] = c
    if not rows:
        return []
    head = " | ".join(f"{r} reading: {READINGS[r][1]}" for r in names)
    lines = [
        f"| Scenario | Claim | {head} |",
        "|---|---|" + "---|" * len(names),
    ]
    for (scenario, claim), by in rows.items():
        cells = " | ".join(
            f"{_cell(by[r].measured)}: {_bold(by[r].verdict)}" if r in by else "n/a" for r in names
        )
        lines.append(f"| `{scenario}` | {_cell(claim)} | {cells} |")
    return lines


def _trajectory_table(scenarios: Sequence[Scenario], outcomes: Sequence[Outcome]) -> list[str]:
    lines = [
        "| Scenario | Run | Altitude drop (km) | Lateral movement (km) | Paper |",
        "|---|---|---|---|---|",
    ]
    for sc in scenarios:
        if sc.kind != "reentry":
            continue
        for o in outcomes:
            if o.scenario != sc.name:
                continue
            run = f"{o.controller}" + (f" ({o.variant})" if o.variant else "")
            if o.termination != "completed":
                run += f", {o.termination} at {o.termination_time:.1f} s"
            drop = o.metrics.get("traj.altitude_drop_m")
            lat = o.metrics.get("traj.lateral_m")
            lines.append(
                f"| `{sc.name}` | {run} | {_num(None if drop is None else drop / 1000)} | "
                f"{_num(None if lat is None else lat / 1000)} | "
                f"{PAPER_DROP_M / 1000:g} km / {PAPER_LATERAL_M / 1000:g} km |"
            )
    return lines


def _runs_table(sc: Scenario, outcomes: Sequence[Outcome]) -> list[str]:
    steps = sc.commands.steps()
    ch = steps[0][0] if steps else "alpha"
    lines = [
        "| Run | Termination | Tracked | max abs e alpha / beta / mu (deg) | IAE alpha (deg s) | "
        f"overshoot {ch} (%) | settling {ch} (s) | PCR resets | time outside bounds (s) | "
        "max abs deflection (deg) | at amplitude limit (%) | outside aero fit (s) | wall (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for o in outcomes:
        if o.scenario != sc.name:
            continue
        m = o.metrics
        run = "/".join(p for p in (o.controller, sweep_label(o.sweep_value), o.variant) if p)
        term = o.termination if o.termination == "completed" else (
            f"{o.termination} at {o.termination_time:.2f} s"
        )  # fmt: skip
        errs = " / ".join(_deg(m.get(f"{c}.max_abs")) for c in ("alpha", "beta", "mu"))
        resets = [m.get(f"{c}.pcr_resets") for c in ("alpha", "beta", "mu")]
        outside = [m.get(f"{c}.time_outside") for c in ("alpha", "beta", "mu")]
        dmax = max((m.get(f"{s}.max_abs") or 0.0) for s in ("delta_e", "delta_a", "delta_r"))
        amp = max((m.get(f"{s}.frac_amp_limit") or 0.0) for s in ("delta_e", "delta_a", "delta_r"))
        iae = m.get("alpha.iae")
        tracked = "yes" if m.get("tracked") else "no"
        if not m.get("tracked") and o.termination == "completed" and m.get("tracked_reason"):
            tracked += f" ({m['tracked_reason']})"
        lines.append(
            f"| {run} | {term} | {_cell(tracked)} | {errs} | {_deg(iae)} | "
            f"{_num(m.get(f'{ch}.overshoot_pct'), '.2f')} | "
            f"{_num(m.get(f'{ch}.settling_time'), '.2f')} | "
            f"{'-' if all(r is None for r in resets) else sum(int(r or 0) for r in resets)} | "
            f"{'-' if all(v is None for v in outside) else _num(sum(v or 0.0 for v in outside))}"
            f" | {_deg(dmax)} | {100 * amp:.1f} | {_num(m.get('aero.time_any_out'))} | "
            f"{o.elapsed:.2f} |"
        )
    return lines


def _pct(v: Any) -> str:
    if v is None:
        return "0"
    if v == "inf":
        return "inf"
    return "100" if float(v) >= 1.0 else f"{100 * float(v):.1f}"


def feasibility_section(doc: dict[str, Any], figure: str | None) -> list[str]:
    """Markdown lines of a ``ghvppc feasibility`` result (its ``feasibility.json``)."""
    ctrls = [str(c) for c in doc["controllers"]]
    rows = {(str(r["controller"]), float(r["limit_deg"])): r for r in doc["rows"]}
    out = [
        f"## Feasibility map of `{_cell(str(doc['scenario']))}` (eq. 28 amplitude x surface limit)",
        "",
        "Largest eq. (28) amplitude, in % of the paper's 0.1 per sine, at which the run is "
        "feasible, per surface amplitude limit; bisection per row with the tolerance machinery "
        f"(`ghvppc feasibility`, stop at {100 * float(doc['tol']):g} % of the value).  Each cell: "
        "**within bounds / completes**.  Within bounds = " + _cell(str(doc["criterion"])) + "  "
        "Completes = completed and inside the aero fit range.  The paper's point is 20 deg, "
        "100 %.",
        "",
        "| surface limit (deg) | " + " | ".join(ctrls) + " |",
        "|" + "---|" * (1 + len(ctrls)),
    ]
    for lim in sorted(float(x) for x in doc["limits_deg"]):
        cells = []
        for c in ctrls:
            r = rows.get((c, lim))
            cells.append("-" if r is None else f"{_pct(r['boundary'])} / {_pct(r['completes'])}")
        out.append(f"| {lim:g} | " + " | ".join(cells) + " |")
    full = doc.get("full_amplitude_limit_deg") or {}
    if full:
        parts = []
        for c in ctrls:
            d = full.get(c, {})
            b = (d.get("bounds") or {}).get("hi")
            k = (d.get("completes") or {}).get("hi")
            parts.append(f"{c} {_num(b, '.2f')} / {_num(k, '.2f')} deg")
        out += ["", "Smallest surface limit that flies the paper's full amplitude "
                "(within bounds / completes): " + ", ".join(parts) + "."]  # fmt: skip
    if figure:
        out += ["", f"![feasible region per controller]({figure})"]
    out.append("")
    return out


def render_report(
    scenarios: Sequence[Scenario],
    outcomes: Sequence[Outcome],
    claims: Sequence[Claim],
    figures: Sequence[Path],
    *,
    elapsed: float | None = None,
    feasibility: tuple[dict[str, Any], str | None] | None = None,
    provenance: Mapping[str, Any] | None = None,
) -> str:
    """The report as Markdown text.

    ``provenance`` says what produced it: ``command`` (``"ghvppc run"`` or
    ``"ghvppc reproduce"``, the default), ``command_line``, ``source``, ``config``,
    ``overrides`` (the ``--set`` items), ``controllers`` (``-c``), ``storage``.
    """
    from ghvppc import __version__
    from ghvppc.metrics import tracking_criterion

    prov = dict(provenance or {})
    command = str(prov.get("command") or "ghvppc reproduce")
    counts = claims_summary(claims)
    title = "# Reproduction of the paper's experiments (§4)"
    if command == "ghvppc run":
        title = f"# Run: {', '.join(f'`{s.name}`' for s in scenarios)}"
    out: list[str] = [
        title,
        "",
        f"Generated by `{command}` (ghvppc {__version__})"
        + (f" in {elapsed:.1f} s wall time" if elapsed is not None else "")
        + f"; {plural(len(outcomes), 'run')}, {plural(len(claims), 'claim')}: "
        f"{counts['holds']} hold, "
        f"{counts['does not hold']} do not hold, {counts['not evaluated']} not evaluated.",
        "",
        *_provenance_lines(prov),
        "Common set-up (paper §4): trim at V0 = 4590 m/s, h0 = 33 km, alpha0 = beta0 = mu0 = 0, "
        "p = q = r = 0; fixed-step RK4 at 0.005 s; elevons and rudder limited to +-20 deg and "
        "10 rad/s; raw commands through a 0.3 s first-order prefilter; flat Earth.  Each "
        "scenario file records its own choices (see `ghvppc show <scenario>`).",
        "",
        "Every verdict below follows from the computed metrics by the rule printed beside it; "
        "the rules and thresholds are fixed in `ghvppc.reproduce.claims` and are the same for "
        "both aero variants.  Metric definitions: `docs/metrics.md`.",
        "",
    ]
    families = [f for f in ("paper", "faithful", "user") if any(s.family == f for s in scenarios)]
    for fam in families:
        rows = [c for c in claims if c.family == fam]
        if not rows:
            continue
        out += [f"## Claims: {_FAMILY_TITLE[fam]}", ""]
        both = _readings_table(rows)
        if both:
            out += [
                'The paper judges these step claims "from the two figures" (Fig 6 plots '
                "alpha, Fig 7 the control error against the prefiltered command); each is "
                "evaluated on both, side by side (rules in the table below):",
                "",
                *both,
                "",
            ]
        out += _claims_table(rows)
        out.append("")
    if any(s.kind == "reentry" for s in scenarios):
        out += [
            "## Reentry trajectory beside the paper's (Fig 12b: 8 km drop, 1 km lateral)",
            "",
        ]
        out += _trajectory_table(scenarios, outcomes)
        out.append("")
    if feasibility is not None:
        try:
            out += feasibility_section(*feasibility)
        except (KeyError, TypeError, ValueError) as exc:  # a foreign or damaged file
            out += [
                "## Feasibility map",
                "",
                f"Not shown: unreadable feasibility.json ({exc}).",
                "",
            ]
    stopped = [o for o in outcomes if o.termination != "completed"]
    out += ["## Runs that stopped early", ""]
    if stopped:
        out += [
            f"* `{o.label}`: {o.termination} at t = {o.termination_time:.2f} s" for o in stopped
        ]
    else:
        out.append("None: every run reached its final time.")
    out += [
        "",
        "A run stops when the state leaves its scenario's health limits (default "
        "|alpha| > 60 deg, |beta| > 30 deg, a body rate above 5 rad/s, ...); everything "
        "before is kept and evaluated.  "
        "'outside aero fit' is the time the state spent outside the database's validity "
        "range (Mach 4-24, polynomial alpha 0-12).",
        "",
        f"'Completed' means the integrator reached the final time; 'Tracked': "
        f"{tracking_criterion()} (`docs/metrics.md`).",
        "",
    ]
    out += ["## Runs", ""]
    for sc in scenarios:
        out += [f"### `{sc.name}`: {sc.description}", ""]
        if sc.paper_figures:
            out += [f"Paper: {sc.paper_figures}.", ""]
        if sc.notes.strip():
            out += [_notes_line(sc, prov), ""]
        out += _runs_table(sc, outcomes)
        figs = [f for f in figures if sc.name in f.parts[:-1]]
        pngs = [f for f in figs if f.suffix == ".png"]
        if pngs:
            out += ["", "Figures: " + ", ".join(f"[{f.stem}]({f.as_posix()})" for f in pngs)]
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def write_report(
    path: Path,
    scenarios: Sequence[Scenario],
    outcomes: Sequence[Outcome],
    claims: Sequence[Claim],
    figures: Sequence[Path],
    *,
    elapsed: float | None = None,
    feasibility: tuple[dict[str, Any], str | None] | None = None,
    provenance: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``report.md`` atomically (``provenance``: see :func:`render_report`)."""
    from ghvppc.results.io import write_text_atomic

    text = render_report(scenarios, outcomes, claims, figures, elapsed=elapsed,
                         feasibility=feasibility, provenance=provenance)  # fmt: skip
    return write_text_atomic(path, text)


def plural(n: int, word: str) -> str:
    """``1 run``, ``2 runs``."""
    return f"{n} {word}{'' if n == 1 else 's'}"


def _changes(prov: Mapping[str, Any]) -> list[str]:
    """What the command changed relative to the packaged scenario (``--set``, ``-c``)."""
    items = [f"`--set {o}`" for o in prov.get("overrides") or []]
    if prov.get("controllers"):
        items.append(f"`-c {','.join(prov['controllers'])}`")
    return items


def _provenance_lines(prov: Mapping[str, Any]) -> list[str]:
    """The "What was run" section: command line, source, every override, storage."""
    if not prov:
        return []
    lines = ["## What was run", ""]
    if prov.get("command_line"):
        lines += [f"* command: `{_cell(str(prov['command_line']))}`"]
    if prov.get("source"):
        lines += [f"* scenario: {prov['source']}"]
    if prov.get("config"):
        lines += [f"* `--config` file: `{prov['config']}`"]
    changes = _changes(prov)
    lines += [f"* overrides: {', '.join(changes) if changes else 'none'}"]
    if prov.get("storage"):
        lines += [f"* time series stored: {prov['storage']}"]
    if prov.get("resolved") is not None:
        lines += [
            "* the resolved scenario (every value this run used, overrides applied) is in "
            "`scenario.json` beside this report",
        ]
    return [*lines, ""]


def _notes_line(sc: Scenario, prov: Mapping[str, Any]) -> str:
    """The scenario's notes, marked as notes about the packaged scenario (or the file)."""
    text = " ".join(sc.notes.split())
    if prov.get("config"):
        head = f"Notes from the scenario file `{prov['config']}`"
    else:
        head = f"Notes about the packaged scenario `{sc.name}`"
    changes = _changes(prov)
    if changes:
        head += (
            f" (written for its own settings; this run changed {', '.join(changes)}, "
            "so they may not describe this run)"
        )
    return f"> **{head}:** {text}"
