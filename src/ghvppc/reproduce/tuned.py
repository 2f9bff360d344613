"""Tuned baselines for ``ghvppc reproduce --tuned DIR`` (a ``ghvppc benchmark`` folder).

A benchmark writes ``benchmark.json`` (:data:`TUNED_FILE`): the scenario it tuned
on, the controllers and their tuned parameter overrides.  ``reproduce --tuned``
runs that scenario a second time with the tuned parameters for the *baselines*
(every tuned controller except NPPC, the paper's own controller, which keeps
its shipped defaults) and reports the claims of both runs side by side.  The
file is data: read as JSON and validated, never executed.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ghvppc.scenarios.config import Scenario

__all__ = [
    "PAPER_CONTROLLER",
    "claim_key",
    "claim_reading",
    "TUNED_FILE",
    "TUNED_VARIANT",
    "TunedFileError",
    "read_tuned_file",
    "side_by_side_markdown",
    "tuned_scenarios",
    "write_tuned_file",
]

TUNED_FILE = "benchmark.json"
#: job variant (output sub-folder) of the runs with tuned baselines
TUNED_VARIANT = "tuned"
#: the controller that keeps its defaults under --tuned (the others are the baselines)
PAPER_CONTROLLER = "nppc"
_FORMAT = "ghvppc-benchmark/1"


class TunedFileError(ValueError):
    """``--tuned`` does not name a readable benchmark (one line)."""


def write_tuned_file(path: str | Path, doc: Mapping[str, Any]) -> Path:
    """Write ``benchmark.json`` atomically (adds the format tag)."""
    from ghvppc.results.io import write_text_atomic

    data = {"format": _FORMAT, **doc}
    return write_text_atomic(path, json.dumps(data, indent=1, allow_nan=False) + "\n")


def read_tuned_file(path: str | Path) -> dict[str, Any]:
    """Read and check a benchmark's ``benchmark.json`` (a folder or the file itself)."""
    from ghvppc.scenarios.loader import ScenarioError, read_json

    p = Path(path)
    if p.is_dir():
        p = p / TUNED_FILE
    if not (p.exists() or p.is_symlink()):
        raise TunedFileError(
            f"--tuned: {str(p)!r} does not exist (give a 'ghvppc benchmark' output folder)"
        )
    try:  # the data-file reader: size, encoding, nesting, duplicate keys, NaN; one line
        doc = read_json(p, "benchmark file")
    except ScenarioError as exc:
        raise TunedFileError(f"--tuned: {exc}") from None
    ok = (
        isinstance(doc, dict)
        and doc.get("format") == _FORMAT
        and isinstance(doc.get("scenario"), str)
        and isinstance(doc.get("params"), dict)
        and all(isinstance(k, str) and isinstance(v, dict) for k, v in doc["params"].items())
    )
    if not ok:
        raise TunedFileError(f"--tuned: {str(p)!r} is not a ghvppc benchmark file ({_FORMAT})")
    return dict(doc)


def tuned_scenarios(scenarios: Sequence[Scenario], doc: Mapping[str, Any]) -> list[Scenario]:
    """The benchmark's scenario among ``scenarios`` with tuned baselines (empty if absent).

    Raises
    ------
    TunedFileError
        Tuned parameters the scenario does not accept (an unknown controller;
        a built-in controller's parameter values are checked when its run is built).
    """
    from ghvppc.scenarios.loader import ScenarioError, tuned_scenario

    params = {c: p for c, p in doc["params"].items() if c != PAPER_CONTROLLER}
    try:
        return [tuned_scenario(sc, params) for sc in scenarios if sc.name == doc["scenario"]]
    except ScenarioError as exc:
        raise TunedFileError(f"--tuned: {exc}") from None


def _key(c: Any) -> tuple[str, str, str, str]:
    return (c.scenario, c.claim, c.figure, str(getattr(c, "reading", "")))


def _reading(c: Any) -> str:
    """The claim's reading (``Fig 7: error``), ``-`` for a claim with one reading."""
    return str(getattr(c, "reading", "") or "") or "-"


def side_by_side_markdown(
    default_claims: Sequence[Any], tuned_claims: Sequence[Any], doc: Mapping[str, Any]
) -> str:
    """Report section: each claim of the tuned scenario, default and tuned-baseline verdicts."""
    tuned_names = ", ".join(c for c in doc["params"] if c != PAPER_CONTROLLER) or "none"
    lines = [
        "## Claims with equally tuned baselines",
        "",
        f"Baselines ({tuned_names}) with the parameters of the benchmark "
        f"`{doc.get('command', '')}` ({doc.get('trials', '?')} trials each, objective "
        f"`{doc.get('objective', '?')}`, seed {doc.get('seed', '?')}); NPPC keeps its shipped "
        f"defaults. Only `{doc['scenario']}` (the benchmarked scenario) is re-run; the rules "
        "are the same as above.",
        "",
        "| scenario | claim | figure | reading | shipped baselines | tuned baselines "
        "| measured (tuned) |",
        "|---|---|---|---|---|---|---|",
    ]
    dmap = {_key(c): c for c in default_claims}
    for c in tuned_claims:
        d = dmap.get(_key(c))
        lines.append(
            f"| {c.scenario} | {c.claim} | {c.figure} | {_reading(c)} | "
            f"{d.verdict if d else 'n/a'} | {c.verdict} | {c.measured} |"
        )
    return "\n".join(lines) + "\n"


claim_key = _key
claim_reading = _reading
