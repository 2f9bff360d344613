"""The packaged scenarios (TOML files shipped next to this module)."""

from __future__ import annotations

import functools

from ghvppc.scenarios.config import Scenario
from ghvppc.scenarios.packaged import PAPER_ORDER as PAPER_ORDER
from ghvppc.scenarios.packaged import packaged_path as packaged_path
from ghvppc.scenarios.packaged import scenario_names as scenario_names

__all__ = ["PAPER_ORDER", "load_all", "packaged_path", "scenario_names", "describe"]


@functools.cache
def _load(name: str) -> Scenario:
    from ghvppc.scenarios.loader import load_scenario

    return load_scenario(packaged_path(name))


def load_all() -> list[Scenario]:
    """Every packaged scenario, validated, in presentation order."""
    return [_load(n) for n in scenario_names()]


def describe() -> dict[str, str]:
    """``{name: one-line description}`` of the packaged scenarios."""
    return {s.name: s.description for s in load_all()}
