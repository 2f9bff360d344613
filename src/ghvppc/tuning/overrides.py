"""Scenario files with tuned controller parameters (``ghvppc run --config`` reads them).

:func:`tuned_scenario` puts tuned parameters into a scenario's
``controller_params``; :func:`scenario_toml` writes a whole scenario as TOML (a
small writer for the plain data of ``Scenario.model_dump(mode="json")``: tables,
arrays, inline tables inside arrays, strings, numbers, booleans; ``None`` fields
are left out, which restores their defaults).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

from ghvppc._validation import merge_nested
from ghvppc.scenarios.config import Scenario

__all__ = ["dumps_toml", "merge_params", "scenario_toml", "tuned_scenario"]


#: ``base`` updated recursively with ``over`` (the package's one nested merge)
merge_params = merge_nested


def tuned_scenario(
    scenario: Scenario,
    params: Mapping[str, Mapping[str, Any]],
    *,
    controllers: Sequence[str] | None = None,
    name: str | None = None,
    description: str | None = None,
    notes: str | None = None,
) -> Scenario:
    """``scenario`` with ``params[controller]`` merged into its ``controller_params``.

    The result is validated again (a bad parameter raises ``ScenarioError``).
    """
    from ghvppc.scenarios.loader import scenario_from_dict

    data = scenario.model_dump(mode="json")
    cp = dict(data.get("controller_params") or {})
    for ctrl, over in params.items():
        cp[ctrl] = merge_params(cp.get(ctrl, {}), over)
    data["controller_params"] = cp
    if controllers is not None:
        data["controllers"] = list(controllers)
    if name is not None:
        data["name"] = name
    if description is not None:
        data["description"] = description
    if notes is not None:
        data["notes"] = notes
    return scenario_from_dict(data, repr(data["name"]))


def _key(k: str) -> str:
    bare = k.replace("_", "").replace("-", "").isalnum() and k.isascii()
    return k if bare else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, Mapping):
        items = [f"{_key(str(k))} = {_value(x)}" for k, x in v.items() if x is not None]
        return "{ " + ", ".join(items) + " }" if items else "{}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v if x is not None) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def _table(data: Mapping[str, Any], prefix: str, lines: list[str]) -> None:
    subs = []
    for k, v in data.items():
        if v is None:
            continue
        if isinstance(v, Mapping):
            subs.append((k, v))
        else:
            lines.append(f"{_key(str(k))} = {_value(v)}")
    for k, v in subs:
        name = f"{prefix}.{_key(str(k))}" if prefix else _key(str(k))
        lines.append("")
        lines.append(f"[{name}]")
        _table(v, name, lines)


def dumps_toml(data: Mapping[str, Any], header: str = "") -> str:
    """TOML text of plain data (``tomllib.loads`` gives ``data`` back, ``None`` dropped)."""
    lines = [f"# {ln}" if ln else "#" for ln in header.splitlines()]
    _table(data, "", lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def scenario_toml(scenario: Scenario, header: str = "") -> str:
    """The whole scenario as a TOML file (loads back to an equal :class:`Scenario`)."""
    return dumps_toml(scenario.model_dump(mode="json"), header)
