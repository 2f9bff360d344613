"""Frozen, strictly validated parameter objects (unknown keys get a close-match hint).

Every parameter and configuration object of the package derives from
:class:`StrictModel`.  Validation errors are turned into one readable line by
:func:`format_validation_error`.
"""

from __future__ import annotations

import difflib
import types
import weakref
from collections.abc import Iterable, Mapping
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError, model_validator


def _admits(ann: Any, kind: type) -> bool:
    """Whether an annotation accepts a value of type ``kind`` (``bool``, ``str``) as such:
    ``kind`` or a subclass, ``Any``, a union with it, a ``Literal`` of such a value."""
    import typing

    if ann is kind or ann is Any or ann is object:
        return True
    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return _admits(typing.get_args(ann)[0], kind)
    if origin is typing.Literal:
        return any(isinstance(a, kind) for a in typing.get_args(ann))
    if origin in (typing.Union, types.UnionType):
        return any(_admits(a, kind) for a in typing.get_args(ann))
    return isinstance(ann, type) and issubclass(ann, kind)


def _item_annotation(ann: Any) -> Any | None:
    """Element annotation of ``tuple[X, ...]``/``list[X]``/``tuple[X, Y]`` (first), else None."""
    import typing

    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return _item_annotation(typing.get_args(ann)[0])
    if origin in (typing.Union, types.UnionType):
        for a in typing.get_args(ann):
            found = _item_annotation(a)
            if found is not None:
                return found
        return None
    if origin in (tuple, list, set, frozenset):
        args = [a for a in typing.get_args(ann) if a is not Ellipsis]
        return args[0] if args else Any
    return None


def _numeric(ann: Any) -> bool:
    import typing

    if ann in (int, float):
        return True
    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return _numeric(typing.get_args(ann)[0])
    if origin in (typing.Union, types.UnionType):
        return any(_numeric(a) for a in typing.get_args(ann))
    return False


def _bool_where_number(ann: Any, value: Any, depth: int = 0) -> bool:
    """A ``bool`` given where ``ann`` wants a number (also inside tuples/lists of numbers).

    The test read from the annotation at every call; :func:`reject_non_numbers` applies
    it (with :func:`_text_where_number`'s) from kinds derived once per class.
    """
    if isinstance(value, bool):
        return _numeric(ann) and not _admits(ann, bool)
    if depth < 4 and isinstance(value, list | tuple):
        item = _item_annotation(ann)
        if item is not None:
            return any(_bool_where_number(item, v, depth + 1) for v in value)
    return False


def _int_literal(ann: Any) -> bool:
    """``Literal[0, 1, 2]``: integers only (lax validation takes ``"1"`` and ``1.0`` for 1)."""
    import typing

    if typing.get_origin(ann) is not typing.Literal:
        return False
    args = typing.get_args(ann)
    return bool(args) and all(type(a) is int for a in args)


def _int_only(ann: Any) -> bool:
    """An ``int`` field that takes no float (``int``, ``Annotated[int, ...]``, ``int | None``,
    ``Literal[0, 1]``)."""
    import typing

    if ann is int or _int_literal(ann):
        return True
    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return _int_only(typing.get_args(ann)[0])
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(ann) if a is not type(None)]
        return bool(args) and all(_int_only(a) for a in args)
    return False


def _text_where_number(ann: Any, value: Any, depth: int = 0) -> str | None:
    """What is wrong with ``value`` where ``ann`` wants a number: ``"a string"`` (``"10"``
    for a float: lax validation would parse it), ``"a float"`` (``3.0`` for an int), or
    None; inside tuples/lists of numbers too."""
    if isinstance(value, str):
        return "a string" if _int_only(ann) or (_numeric(ann) and not _admits(ann, str)) else None
    if isinstance(value, float):
        return "a float" if _int_only(ann) else None
    if depth < 4 and isinstance(value, list | tuple):
        item = _item_annotation(ann)
        if item is not None:
            for v in value:
                found = _text_where_number(item, v, depth + 1)
                if found is not None:
                    return found
    return None


#: what a field's annotation rejects: ``(a bool, a string, a float, the kind of a
#: sequence's elements or None)``; None for a field that rejects nothing
_Kind = tuple[bool, bool, bool, "_Kind | None"]

#: per model class, ``(name, alias, kind)`` of each field :func:`reject_non_numbers`
#: checks, derived from the annotations once (a class's fields are fixed at its creation)
_NUMBER_CHECKS: weakref.WeakKeyDictionary[type, tuple[tuple[str, Any, _Kind], ...]] = (
    weakref.WeakKeyDictionary()
)


def _kind(ann: Any, depth: int = 0) -> _Kind | None:
    """What :func:`_bool_where_number` and :func:`_text_where_number` reject for ``ann``."""
    item = _item_annotation(ann) if depth < 4 else None
    item_kind = _kind(item, depth + 1) if item is not None else None
    int_only = _int_only(ann)
    numeric = _numeric(ann)
    kind = (
        numeric and not _admits(ann, bool),
        int_only or (numeric and not _admits(ann, str)),
        int_only,
        item_kind,
    )
    return kind if any(kind) else None


def _rejected(value: Any, kind: _Kind) -> str | None:
    """Why ``value`` is not admitted by a field of ``kind`` (None: it is)."""
    rejects_bool, rejects_str, rejects_float, item = kind
    if isinstance(value, bool):  # before the numbers: a bool is an int
        return "a boolean is not a number" if rejects_bool else None
    if isinstance(value, float):
        return "must be an integer, got a float" if rejects_float else None
    if isinstance(value, str):
        return "a string is not a number" if rejects_str else None
    if item is not None and isinstance(value, list | tuple):
        for v in value:
            why = _rejected(v, item)
            if why is not None:
                return why
    return None


def _number_checks(cls: type[BaseModel]) -> tuple[tuple[str, Any, _Kind], ...]:
    """The fields of ``cls`` :func:`reject_non_numbers` checks (cached per class)."""
    checks = _NUMBER_CHECKS.get(cls)
    if checks is None:
        found = []
        for name, field in cls.model_fields.items():
            kind = _kind(field.annotation)
            if kind is not None:  # the others never reject a value
                found.append((name, field.alias, kind))
        checks = _NUMBER_CHECKS[cls] = tuple(found)
    return checks


def reject_non_numbers(cls: type[BaseModel], data: Any) -> Any:
    """``model_validator(mode="before")`` body: only numbers where numbers go.

    A boolean is not a number (``true`` for an ``int``/``float`` field is an error
    instead of 1; ``bool`` fields are untouched), nor is a string (``"10"``: config
    files are data, lax validation would parse the text), and an ``int`` field takes no
    float (``seed = 1e3``, ``output_decimation = 2.0``); inside tuples and lists of
    numbers too.  One pass over the fields with what depends on the annotations derived
    once per class (:func:`_number_checks`); the same verdicts as
    :func:`_bool_where_number` and :func:`_text_where_number` read from the annotation.
    """
    if isinstance(data, dict):
        for name, alias, kind in _number_checks(cls):
            key = name if name in data else alias
            if key not in data:
                continue
            value = data[key]
            why = _rejected(value, kind)
            if why is not None:
                raise ValueError(f"{name}: {why} (got {value!r})")
    return data


class StrictModel(BaseModel):
    """Base for frozen parameter objects.

    Unknown keys are errors, non-finite floats (NaN, +-inf) are errors, a boolean is
    not a number (``true`` for a float or int field is an error, not 1), nor is a
    string (``"10"``), and an int field takes no float (``3.0``).
    """

    model_config = ConfigDict(
        frozen=True, extra="forbid", validate_default=True, allow_inf_nan=False
    )

    @model_validator(mode="before")
    @classmethod
    def _only_numbers_for_numbers(cls, data: Any) -> Any:
        return reject_non_numbers(cls, data)

    @classmethod
    def field_names(cls) -> list[str]:
        """Names of the model's fields."""
        return list(cls.model_fields)


def _unwrap(ann: Any) -> type[BaseModel] | None:
    """The model type behind an annotation (``Model``, ``tuple[Model, ...]``, ``list[Model]``)."""
    import typing

    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for arg in typing.get_args(ann):
        if arg is Ellipsis:
            continue
        found = _unwrap(arg)
        if found is not None:
            return found
    return None


def _model_at(model: type[BaseModel], loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """Follow ``loc`` through nested model fields; return the model owning the last key.

    Integer entries (positions in tuples or lists of models) are skipped.
    """
    current: type[BaseModel] | None = model
    for key in loc[:-1]:
        if isinstance(key, int):
            continue
        if current is None or not isinstance(key, str) or key not in current.model_fields:
            return None
        current = _unwrap(current.model_fields[key].annotation)
    return current


def format_validation_error(exc: ValidationError, model: type[BaseModel] | None = None) -> str:
    """One line per problem, naming the field, the allowed range and a close match."""
    lines = []
    for err in exc.errors():
        loc = tuple(err.get("loc", ()))
        where = ".".join(str(p) for p in loc) or "<root>"
        if err.get("type") == "extra_forbidden" and model is not None:
            owner = _model_at(model, loc)
            hint = ""
            if owner is not None and loc and isinstance(loc[-1], str):
                close = difflib.get_close_matches(loc[-1], list(owner.model_fields), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                allowed = ", ".join(owner.model_fields)
                hint += f" (allowed: {allowed})"
            lines.append(f"unknown key {where!r}{hint}")
        else:
            msg = err.get("msg", "invalid value")
            if err.get("type") == "missing":
                lines.append(f"{where}: {msg}")
                continue
            if "(got " in msg:  # the validator already quoted the value
                lines.append(f"{where}: {msg}")
                continue
            got = repr(err.get("input"))
            if len(got) > 60:
                got = got[:57] + "..."
            lines.append(f"{where}: {msg} (got {got})")
    return "; ".join(lines)


def closest(name: str, candidates: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest candidate, or an empty string."""
    match = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.5)
    return f"; did you mean {match[0]!r}?" if match else ""


def merge_nested(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated recursively with ``over`` (a new dict; leaves of ``over`` win).

    Where both sides hold a mapping under the same key the two are merged; anything
    else in ``over`` replaces what ``base`` has. Neither argument is modified.
    """
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge_nested(out[k], v)
        else:
            out[k] = v
    return out
