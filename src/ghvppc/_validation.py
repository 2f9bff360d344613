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


def _admits_bool(ann: Any) -> bool:
    """Whether an annotation accepts a ``bool`` as such (``bool``, ``Any``, a union with it)."""
    import typing

    if ann is bool or ann is Any or ann is object:
        return True
    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return _admits_bool(typing.get_args(ann)[0])
    if origin is typing.Literal:
        return any(isinstance(a, bool) for a in typing.get_args(ann))
    if origin in (typing.Union, types.UnionType):
        return any(_admits_bool(a) for a in typing.get_args(ann))
    return False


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
    """A ``bool`` given where ``ann`` wants a number (also inside tuples/lists of numbers)."""
    if not isinstance(value, bool | list | tuple):
        return False
    return _bool_in(value, _numeric(ann) and not _admits_bool(ann), _item_annotation(ann), depth)


def _bool_in(value: Any, rejects: bool, item: Any, depth: int = 0) -> bool:
    """:func:`_bool_where_number` with what depends on the annotation alone given:
    ``rejects`` (a bool is not admitted where a number is) and ``item`` (the element
    annotation of a sequence, or None)."""
    if isinstance(value, bool):
        return rejects
    if depth < 4 and item is not None and isinstance(value, list | tuple):
        return any(_bool_where_number(item, v, depth + 1) for v in value)
    return False


#: per model class, what :func:`reject_bools_for_numbers` checks of each field: ``(name,
#: alias, whether a bool is rejected, the element annotation of a sequence or None)``,
#: derived from the annotations once (a class's fields are fixed at its creation)
_BOOL_CHECKS: weakref.WeakKeyDictionary[type, tuple[tuple[str, Any, bool, Any], ...]] = (
    weakref.WeakKeyDictionary()
)


def _bool_checks(cls: type[BaseModel]) -> tuple[tuple[str, Any, bool, Any], ...]:
    """The fields of ``cls`` :func:`reject_bools_for_numbers` checks (cached per class)."""
    checks = _BOOL_CHECKS.get(cls)
    if checks is None:
        found = []
        for name, field in cls.model_fields.items():
            ann = field.annotation
            rejects = _numeric(ann) and not _admits_bool(ann)
            item = _item_annotation(ann)
            if rejects or item is not None:  # the others never reject a value
                found.append((name, field.alias, rejects, item))
        checks = _BOOL_CHECKS[cls] = tuple(found)
    return checks


def reject_bools_for_numbers(cls: type[BaseModel], data: Any) -> Any:
    """``model_validator(mode="before")`` body: a boolean is not a number.

    ``true`` given for an ``int``/``float`` field (or inside a tuple of numbers)
    is an error instead of 1; ``bool`` fields are untouched.  The test of
    :func:`_bool_where_number` on every field (:func:`_bool_in`), with what depends on
    the annotation alone derived once per class (:func:`_bool_checks`).
    """
    if isinstance(data, dict):
        for name, alias, rejects, item in _bool_checks(cls):
            key = name if name in data else alias
            if key not in data:
                continue
            value = data[key]
            if _bool_in(value, rejects, item):
                raise ValueError(f"{name}: a boolean is not a number (got {value!r})")
    return data


def _admits_str(ann: Any) -> bool:
    """Whether an annotation accepts a ``str`` as such (``str``, ``Any``, a union with it)."""
    import typing

    if ann is str or ann is Any or ann is object:
        return True
    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return _admits_str(typing.get_args(ann)[0])
    if origin is typing.Literal:
        return any(isinstance(a, str) for a in typing.get_args(ann))
    if origin in (typing.Union, types.UnionType):
        return any(_admits_str(a) for a in typing.get_args(ann))
    return isinstance(ann, type) and issubclass(ann, str)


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
        return "a string" if _int_only(ann) or (_numeric(ann) and not _admits_str(ann)) else None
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


#: per model class, the fields :func:`reject_text_for_numbers` checks: ``(name, alias,
#: annotation)`` of the fields that hold numbers (directly or in a sequence)
_TEXT_CHECKS: weakref.WeakKeyDictionary[type, tuple[tuple[str, Any, Any], ...]] = (
    weakref.WeakKeyDictionary()
)


def reject_text_for_numbers(cls: type[BaseModel], data: Any) -> Any:
    """``model_validator(mode="before")`` body: a string is not a number.

    ``"10"`` given for a float or int field (or inside a tuple of numbers) is an error
    instead of 10 (config files are data: lax validation would parse the text), and so
    is a float for an ``int`` field (``seed = 1e3``, ``output_decimation = 2.0``).
    """
    if not isinstance(data, dict):
        return data
    checks = _TEXT_CHECKS.get(cls)
    if checks is None:
        checks = _TEXT_CHECKS[cls] = tuple(
            (name, f.alias, f.annotation)
            for name, f in cls.model_fields.items()
            if (_numeric(f.annotation) and not _admits_str(f.annotation))
            or _int_only(f.annotation)
            or _item_annotation(f.annotation) is not None
        )
    for name, alias, ann in checks:
        key = name if name in data else alias
        if key not in data:
            continue
        value = data[key]
        wrong = _text_where_number(ann, value)
        if wrong == "a float":
            raise ValueError(f"{name}: must be an integer, got a float (got {value!r})")
        if wrong is not None:
            raise ValueError(f"{name}: {wrong} is not a number (got {value!r})")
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
    def _no_bools_for_numbers(cls, data: Any) -> Any:
        return reject_bools_for_numbers(cls, data)

    @model_validator(mode="before")
    @classmethod
    def _no_text_for_numbers(cls, data: Any) -> Any:
        return reject_text_for_numbers(cls, data)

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
