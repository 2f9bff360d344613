"""The exceptions module of the click that typer runs on (typer >= 0.20 vendors one)."""

from __future__ import annotations

import importlib
from collections.abc import Iterable
from pathlib import Path
from typing import Any


def click_exceptions() -> Any:
    """Return ``typer._click.exceptions`` or ``click.exceptions``, whichever typer uses."""
    for name in ("typer._click.exceptions", "click.exceptions"):
        try:
            return importlib.import_module(name)
        except ImportError:
            continue
    raise ImportError("neither typer._click nor click is importable")  # pragma: no cover


def split_names(values: Iterable[str] | str | None) -> list[str] | None:
    """Names from a repeatable option whose values may also be comma lists.

    ``-c nppc,pid -c dsmc`` and ``-c nppc -c pid -c dsmc`` both give
    ``["nppc", "pid", "dsmc"]``; blanks and repeats are dropped, the order is kept.
    ``None`` (option not given) stays ``None``.
    """
    if values is None:
        return None
    if isinstance(values, str):
        values = [values]
    names = [n.strip() for v in values for n in v.split(",") if n.strip()]
    return list(dict.fromkeys(names))


def click_context() -> Any:
    """The current click context (``None`` outside a command)."""
    for name in ("typer._click.globals", "click.globals"):
        try:
            mod = importlib.import_module(name)
        except ImportError:
            continue
        return mod.get_current_context(silent=True)
    return None  # pragma: no cover


def folder_path(value: str | Path) -> Path:
    """Parser of the ``--out`` options: an empty or blank string is refused.

    ``Path("")`` is the current folder, so ``--out ""`` (an unset shell variable)
    would write into it silently; ``--out .`` says so.  A ``Path`` (the default) is
    returned as it is.
    """
    if isinstance(value, Path):
        return value
    if not value.strip():
        raise click_exceptions().BadParameter(
            "must be a folder name, got an empty string (give . for the current folder)"
        )
    return Path(value)
