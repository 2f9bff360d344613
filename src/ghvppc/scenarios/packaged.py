"""Names and files of the packaged scenarios (TOML files shipped next to this module).

Lookup only: loading them is :mod:`ghvppc.scenarios.registry` (which imports the
loader; the loader resolves a packaged name through this module).
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path

from ghvppc._validation import closest
from ghvppc.scenarios.errors import ScenarioError

__all__ = ["PAPER_ORDER", "packaged_path", "scenario_names"]

#: presentation order of the packaged scenarios (others follow alphabetically)
PAPER_ORDER: tuple[str, ...] = (
    "paper-pitch-step",
    "paper-pitch-shock",
    "paper-reentry",
    "faithful-pitch-step",
    "faithful-pitch-shock",
    "faithful-reentry",
    "faithful-pitch-step-5deg",
)


@cache
def _package_dir() -> Path:
    # where this package is does not change while it runs (resources.files builds
    # reader objects each call: ~10 % of a simulate() call's Python time)
    return Path(str(resources.files("ghvppc.scenarios")))


def scenario_names() -> list[str]:
    """Names of the packaged scenarios, in presentation order."""
    found = {p.stem for p in _package_dir().glob("*.toml")}
    ordered = [n for n in PAPER_ORDER if n in found]
    return ordered + sorted(found - set(ordered))


def packaged_path(name: str) -> Path:
    """Path of a packaged scenario file; unknown names raise with the closest one."""
    path = _package_dir() / f"{name}.toml"
    if not path.is_file():
        names = scenario_names()
        raise ScenarioError(
            f"unknown scenario {name!r}{closest(name, names)} (available: {', '.join(names)})"
        )
    return path
