"""Scenario files with tuned controller parameters (``ghvppc run --config`` reads them).

:func:`scenario_toml` writes a whole scenario as TOML (a small writer for the
plain data of ``Scenario.model_dump(mode="json")``: tables, arrays, inline tables
inside arrays, strings, numbers, booleans; ``None`` fields are left out, which
restores their defaults).  The tuned scenario itself is built by
:func:`ghvppc.scenarios.loader.tuned_scenario`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

from ghvppc.scenarios.config import Scenario

__all__ = ["dumps_toml", "scenario_toml"]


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
