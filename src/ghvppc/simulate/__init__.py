"""Simulation: the run engine, the compiled loop and the public ``simulate()`` API.

``ghvppc.simulate`` is both this package and the function
:func:`ghvppc.simulate.api.simulate`: the package module is callable, so
``ghvppc.simulate("paper-pitch-step", "nppc")`` works whether or not a
sub-module (``ghvppc.simulate.engine``, ...) has been imported already, and
``help(ghvppc.simulate)`` / ``inspect.signature(ghvppc.simulate)`` describe the
function (its docstring is the package's ``__doc__``).  Sub-modules load lazily.
"""

from __future__ import annotations

import sys
import types
from typing import Any

__all__ = ["ScenarioResult", "build_run_spec", "simulate"]

_PACKAGE_DOC = __doc__


def __getattr__(name: str) -> Any:
    if name in ("simulate", "build_run_spec", "ScenarioResult"):
        from ghvppc.simulate import api

        return getattr(api, name)
    raise AttributeError(f"module 'ghvppc.simulate' has no attribute {name!r}")


def _function() -> Any:
    from ghvppc.simulate.api import simulate

    return simulate


class _CallableModule(types.ModuleType):
    """The package module, callable as :func:`ghvppc.simulate.api.simulate`."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return _function()(*args, **kwargs)

    @property
    def __doc__(self) -> str:  # type: ignore[override]  # the function's doc, then the package's
        import inspect

        fn = _function()
        head = "The package ``ghvppc.simulate``"
        return f"{inspect.cleandoc(fn.__doc__ or '')}\n\n{head}\n{'-' * len(head)}\n{_PACKAGE_DOC}"

    @property
    def __wrapped__(self) -> Any:  # inspect.signature(ghvppc.simulate) -> the function's
        return _function()


sys.modules[__name__].__class__ = _CallableModule
