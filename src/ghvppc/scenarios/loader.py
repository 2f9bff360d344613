"""Load scenarios from packaged or user TOML files, with dotted ``key=value`` overrides.

Overrides are applied to the raw TOML data *before* validation, so a bad key
or value is reported by the same strict validation as a bad file: one line,
naming the field, the allowed range and, for an unknown key, the closest valid
one.  Values given as strings (``--set duration=20``) are parsed as TOML values
(numbers, booleans, arrays, inline tables, quoted strings); anything that does
not parse as TOML is kept as a bare string and left to the model's coercion.
"""

from __future__ import annotations

import copy
import json
import os
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ghvppc._validation import closest as closest  # re-exported (callers import it here)
from ghvppc._validation import format_validation_error, merge_nested
from ghvppc.scenarios.config import Scenario
from ghvppc.scenarios.errors import ScenarioError as ScenarioError

__all__ = [
    "ScenarioError",
    "apply_overrides",
    "load_scenario",
    "parse_assignments",
    "parse_value",
    "scenario_from_dict",
    "tuned_scenario",
]


#: largest scenario file read, bytes (a scenario is a few kB)
MAX_FILE_BYTES = 4 * 1024 * 1024
#: deepest nesting of arrays/tables accepted in a file or a --set value
MAX_DEPTH = 32
#: bracket nesting of raw text refused before parsing (brackets in strings count too)
MAX_RAW_DEPTH = 200


def _depth(obj: Any, limit: int = MAX_DEPTH) -> int:
    """Nesting depth of parsed TOML data (stops counting past ``limit``)."""
    stack = [(obj, 1)]
    deepest = 0
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        if d > limit:
            return d
        if isinstance(node, dict):
            stack.extend((v, d + 1) for v in node.values())
        elif isinstance(node, list):
            stack.extend((v, d + 1) for v in node)
    return deepest


def _raw_depth(text: str) -> int:
    """Largest bracket nesting in TOML text (a cheap guard before parsing)."""
    depth = deepest = 0
    for ch in text:
        if ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth = max(0, depth - 1)
    return deepest


def parse_value(text: str) -> Any:
    """Parse one override value as a TOML value; fall back to the bare string."""
    if _raw_depth(text) > MAX_RAW_DEPTH:
        raise ScenarioError(f"--set value nests deeper than {MAX_DEPTH} levels")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        return text
    if _depth(value) > MAX_DEPTH:
        raise ScenarioError(f"--set value nests deeper than {MAX_DEPTH} levels")
    return value


def parse_assignments(items: Iterable[str]) -> dict[str, Any]:
    """Parse ``key=value`` strings (``--set`` options) into ``{dotted key: value}``."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"--set expects key=value, got {item!r}")
        if any(not part for part in key.split(".")):
            raise ScenarioError(f"--set key {key!r} has an empty path component")
        out[key] = parse_value(value.strip())
    return out


def _set_path(data: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            node = _list_item(node, part, where)
            continue
        if not isinstance(node, dict):
            raise ScenarioError(f"cannot set {key!r}: {'.'.join(parts[:i])!r} is not a table")
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        node = nxt
    last = parts[-1]
    if isinstance(node, list):
        idx = _index(last, len(node), key)
        node[idx] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ScenarioError(f"cannot set {key!r}: {'.'.join(parts[:-1])!r} is not a table")


def _index(part: str, n: int, where: str) -> int:
    try:
        idx = int(part)
    except ValueError:
        raise ScenarioError(f"{where!r}: {part!r} is not a list index") from None
    if not -n <= idx < n:
        raise ScenarioError(f"{where!r}: index {idx} out of range (list has {n} items)")
    return idx


def _list_item(node: list[Any], part: str, where: str) -> Any:
    return node[_index(part, len(node), where)]


def apply_overrides(
    data: Mapping[str, Any],
    overrides: Mapping[str, Any],
    *,
    share: bool = False,
    parse: bool = True,
) -> dict[str, Any]:
    """Return a deep copy of ``data`` with the dotted-key ``overrides`` applied.

    ``overrides`` keys are dotted paths (``plant.uncertainty.mass.constant``);
    string values are parsed as TOML values unless ``parse`` is false (values that
    :func:`parse_assignments` parsed already: ``description='2024'`` is the string
    ``"2024"``, a second parse made it a number).  Intermediate tables are created.
    With ``share`` only the tables and lists on the overridden paths are copied,
    the rest is shared with ``data`` (the same values, for a caller that only
    reads the result, e.g. validates it: a campaign's per-run plant).
    """
    out = dict(data) if share else copy.deepcopy(dict(data))
    copied = {id(out)}
    for key, value in overrides.items():
        if not isinstance(key, str) or not key or any(not p for p in key.split(".")):
            raise ScenarioError(f"invalid override key {key!r}")
        if share:
            _copy_path(out, key, copied)
        _set_path(out, key, parse_value(value) if parse and isinstance(value, str) else value)
    return out


def _copy_path(data: dict[str, Any], key: str, copied: set[int]) -> None:
    """Replace the tables and lists along ``key`` (but its last part) by copies, once each."""
    parts = key.split(".")
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            at: Any = _index(part, len(node), ".".join(parts[: i + 1]))
        elif isinstance(node, dict):
            at = part
            if node.get(part) is None:
                return  # created by _set_path (a new table)
        else:
            return  # _set_path reports it
        child = node[at]
        if isinstance(child, (dict, list)) and id(child) not in copied:
            child = dict(child) if isinstance(child, dict) else list(child)
            node[at] = child
            copied.add(id(child))
        node = child


def scenario_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Scenario:
    """Validate raw data into a :class:`Scenario`; errors become one-line :class:`ScenarioError`."""
    try:
        return Scenario.model_validate(dict(data))
    except ValidationError as exc:
        raise ScenarioError(f"invalid scenario {source}: {_format(exc)}") from None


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

    Each controller's overrides are merged recursively
    (:func:`ghvppc._validation.merge_nested`) into the scenario's own parameters
    for it; ``controllers``, ``name``, ``description`` and ``notes`` replace the
    scenario's when given.  The result is validated again: a parameter the
    controller does not accept raises :class:`ScenarioError` (one line).  Used by
    ``ghvppc tune`` / ``benchmark`` (the scenario files they write) and
    ``ghvppc reproduce --tuned`` (the tuned baselines).
    """
    data = scenario.model_dump(mode="json")
    cp = dict(data.get("controller_params") or {})
    for ctrl, over in params.items():
        cp[ctrl] = merge_nested(cp.get(ctrl, {}), over)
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


def _format(exc: ValidationError) -> str:
    """One line; whole-model errors show their message only (not the whole input)."""
    root = [e for e in exc.errors() if not e.get("loc")]
    if root:
        return "; ".join(str(e.get("msg", "invalid")).replace("Value error, ", "") for e in root)
    return format_validation_error(exc, Scenario).replace("Value error, ", "")


def read_text(path: Path, what: str = "scenario file") -> str:
    """The UTF-8 text of a data file, within the size and nesting limits.

    A file larger than :data:`MAX_FILE_BYTES`, not a regular file (a FIFO would
    block), UTF-16, with NUL bytes, not UTF-8 or with brackets nested deeper than
    :data:`MAX_RAW_DEPTH` is a one-line :class:`ScenarioError` naming ``what``.  A UTF-8
    byte-order mark at the start is dropped.
    """
    import stat

    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            raise ScenarioError(f"{what} {str(path)!r} is not a regular file")
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ScenarioError(f"cannot read {what} {str(path)!r}: {reason}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError(
            f"{what} {str(path)!r} is larger than {MAX_FILE_BYTES // 1024 // 1024} MiB"
        )
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise ScenarioError(f"{what} {str(path)!r} is UTF-16 text; save it as UTF-8")
    if b"\x00" in raw:
        raise ScenarioError(f"{what} {str(path)!r} is not text (it contains NUL bytes)")
    try:
        # a leading byte-order mark (Windows editors write one) is not part of the text:
        # TOML and JSON parsers would report it as an invalid first statement
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{what} {str(path)!r} is not UTF-8 text (byte {exc.start}); save it as UTF-8"
        ) from None
    if _raw_depth(text) > MAX_RAW_DEPTH:
        raise ScenarioError(f"{what} {str(path)!r} nests deeper than {MAX_DEPTH} levels")
    return text


def read_toml(path: Path) -> dict[str, Any]:
    """Read a TOML file; a syntax error becomes a one-line :class:`ScenarioError`."""
    text = read_text(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(
            f"invalid TOML in {str(path)!r}: {' '.join(str(exc).split())}"
        ) from None
    except RecursionError:
        raise ScenarioError(f"scenario file {str(path)!r} nests too deeply") from None
    if _depth(data) > MAX_DEPTH:
        raise ScenarioError(f"scenario file {str(path)!r} nests deeper than {MAX_DEPTH} levels")
    return data


def read_json(path: Path, what: str) -> Any:
    """Read a JSON data file with :func:`read_text`'s limits; duplicate keys, NaN and
    Infinity (not JSON, Python's reader takes them) and integers too long to convert are
    one-line :class:`ScenarioError` naming ``what``."""
    text = read_text(path, what)

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in items:
            if k in out:
                raise ValueError(f"duplicate key {k!r}")
            out[k] = v
        return out

    def constant(name: str) -> Any:
        raise ValueError(f"{name} is not a JSON number")

    try:
        data = json.loads(text, object_pairs_hook=pairs, parse_constant=constant)
    except RecursionError:
        raise ScenarioError(f"{what} {str(path)!r} nests too deeply") from None
    except ValueError as exc:  # JSONDecodeError, the hooks', an integer of 5000 digits
        raise ScenarioError(f"invalid JSON in {what} {str(path)!r}: {_one_line(exc)}") from None
    if _depth(data) > MAX_DEPTH:
        raise ScenarioError(f"{what} {str(path)!r} nests deeper than {MAX_DEPTH} levels")
    return data


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:200]


def _looks_like_path(ref: str) -> bool:
    return ref.endswith(".toml") or "/" in ref or "\\" in ref


#: validated packaged scenarios, keyed on (name, file identity): a Scenario is frozen,
#: so the same object can be handed out again (parsing and validating a packaged TOML
#: cost ~2 ms, a tenth of a whole 100 s compiled run)
_PACKAGED: dict[tuple[str, str, int, int], Scenario] = {}


def _packaged_scenario(name: str, path: Path) -> Scenario:
    st = path.stat()
    key = (name, str(path), st.st_mtime_ns, st.st_size)
    hit = _PACKAGED.get(key)
    if hit is None:
        hit = scenario_from_dict(read_toml(path), repr(name))
        _PACKAGED[key] = hit
    return hit


def load_scenario(
    ref: str | Path | Scenario | Mapping[str, Any],
    overrides: Mapping[str, Any] | Iterable[str] | None = None,
) -> Scenario:
    """Load a scenario by packaged name, file path, raw mapping or object, with overrides.

    Parameters
    ----------
    ref : str, Path, Scenario or mapping
        A packaged scenario name (``paper-pitch-step``), a TOML file path, a
        raw dict, or an existing :class:`Scenario` (overrides re-validate it).
    overrides : mapping or iterable of str, optional
        ``{dotted.key: value}`` or ``["dotted.key=value", ...]``.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Unknown scenario name (with the closest one), unreadable file, invalid
        TOML, unknown key (with a close match) or out-of-range value.
    """
    parsed = False  # key=value strings are parsed here, once
    if overrides is None:
        ov: dict[str, Any] = {}
    elif isinstance(overrides, Mapping):
        ov = dict(overrides)
    else:
        ov, parsed = parse_assignments(overrides), True
    if isinstance(ref, Scenario):
        if not ov:
            return ref
        data: dict[str, Any] = ref.model_dump(mode="json")
        source = f"{ref.name!r}"
    elif isinstance(ref, Mapping):
        data = dict(ref)
        source = f"{data.get('name', '<dict>')!r}"
    else:
        path = Path(ref)
        if isinstance(ref, Path) or _looks_like_path(str(ref)) or path.is_file():
            if not path.is_file():
                if path.exists():
                    raise ScenarioError(f"scenario file {str(path)!r} is not a regular file")
                raise ScenarioError(f"scenario file {str(path)!r} does not exist")
            data = read_toml(path)
            source = repr(str(path))
        else:
            from ghvppc.scenarios.packaged import packaged_path

            ppath = packaged_path(str(ref))
            if not ov:
                return _packaged_scenario(str(ref), ppath)
            data = read_toml(ppath)
            source = repr(str(ref))
    if ov:
        data = apply_overrides(data, ov, parse=not parsed)
    return scenario_from_dict(data, source)
