"""The registry of controllers, and the one path that loads them, built-in or not.

:data:`BUILTIN` is the single list of the built-in controllers: ``name ->
"module:Name"``, exactly the form a third-party controller is given in
(``-c package.module:Name``, an entry point).  Every controller -- built-in, a
``path/to/file.py:Name`` or ``package.module:Name`` spec, a ``ghvppc.controllers``
entry point (``[project.entry-points."ghvppc.controllers"] name = "package.module:Name"``)
or an object given in Python -- is loaded by :func:`load_controller` /
:func:`from_object` into a :class:`LoadedController`, and runs in a loop compiled for
it (:func:`ghvppc.simulate.loop.controller_loop`).

``Name`` may be a class (called with the scenario's ``controller_params`` as keyword
arguments) or an instance.  What it provides is in :mod:`ghvppc.control.protocol`:

* **compiled** (:class:`~ghvppc.control.protocol.CompiledController`): ``reset`` and
  ``step`` numba-compiled with the signatures ``reset(t, x, cmd, dt, CP, CS, MP)``,
  ``step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)``, ``pack()`` returning the
  float64 parameter array ``CP`` and ``state_size`` (length of its state ``CS``);
* **Python** (:class:`~ghvppc.control.protocol.Controller`): ``reset(t, x, cmd)`` and
  ``step(t, x, cmd, cmd_dot) -> (u, diag)``; it runs through the per-step Python loop.

Optional: ``name`` (display name: result folders, legends; default the class name in
lower case), ``description``, ``settings()``, ``is_ppc``, ``style``,
``plant_defaults(model)``, ``search_space()``.

Loading a spec runs the module's code, as ``pytest -p`` or ``uvicorn`` do: a spec is an
explicit request to use that code.  Nothing is compiled until the first run.

>>> from ghvppc.control.registry import get_controller, load_controller
>>> get_controller("nppc").state_size > 0
True
>>> load_controller("nppc", {"outer": {"k1": [1.0, 1.0, 1.0]}}).name
'nppc'
>>> get_controller("nppx")  # doctest: +IGNORE_EXCEPTION_DETAIL
Traceback (most recent call last):
ControllerError: unknown controller 'nppx'; did you mean 'nppc'? ...
"""

from __future__ import annotations

import importlib
import importlib.util
import re
import sys
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ghvppc._validation import closest
from ghvppc.control.errors import ControllerError

__all__ = [
    "BUILTIN",
    "ENTRY_POINT_GROUP",
    "LoadedController",
    "describe",
    "entry_point_names",
    "from_object",
    "get_controller",
    "is_spec",
    "load_controller",
    "load_object",
    "names",
    "style_of",
]

#: the built-in controllers: registry name -> ``module:Name`` (the same form as a plugin)
BUILTIN: dict[str, str] = {
    "nppc": "ghvppc.control.builtin.nppc:NPPC",
    "ppc": "ghvppc.control.builtin.ppc:PPC",
    "dsmc": "ghvppc.control.builtin.dsmc:DSMC",
    "pid": "ghvppc.control.builtin.pid:PID",
}

ENTRY_POINT_GROUP = "ghvppc.controllers"
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")
_FILE_MODULES: dict[Path, Any] = {}


def is_spec(ref: str) -> bool:
    """Whether ``ref`` is a ``file.py:Name`` / ``module:Name`` spec (not a registry name)."""
    return ":" in ref


_EP_CACHE: dict[tuple[str, ...], tuple[Any, ...]] = {}


def _entry_points() -> tuple[Any, ...]:
    """The group's entry points (scanning the installed distributions costs ~5 ms, so it
    is done once per ``sys.path``; a path added later is scanned again)."""
    key = tuple(sys.path)
    found = _EP_CACHE.get(key)
    if found is None:
        found = tuple(entry_points(group=ENTRY_POINT_GROUP))
        _EP_CACHE[key] = found
    return found


def entry_point_names() -> list[str]:
    """Names of the installed ``ghvppc.controllers`` entry points."""
    return sorted({ep.name for ep in _entry_points()})


def _is_jitted(fn: Any) -> bool:
    from numba.extending import is_jitted

    return bool(is_jitted(fn))


@dataclass(frozen=True, eq=False)
class LoadedController:
    """A controller ready to run: a built-in or a third-party one, loaded the same way.

    Attributes
    ----------
    name : str
        Display name (result folders, legends, ``attrs["controller"]``).
    obj : object
        The controller instance (:class:`~ghvppc.control.protocol.CompiledController`
        or :class:`~ghvppc.control.protocol.Controller`).
    compiled : bool
        True when ``reset``/``step`` are numba-compiled (runs in the compiled loop).
    ref : str or None
        The registry name, spec or entry point it was loaded from (a worker process
        re-loads it from this); None for an instance given in Python.
    options : dict
        Keyword arguments its class was called with.
    """

    name: str
    obj: Any
    compiled: bool
    ref: str | None = None
    #: constructor keyword arguments it was built with (a scenario's ``controller_params``)
    options: dict[str, Any] = field(default_factory=dict)

    def __reduce__(self) -> Any:
        if self.ref is not None:
            return (load_controller, (self.ref, dict(self.options)))
        return (LoadedController, (self.name, self.obj, self.compiled, None, dict(self.options)))

    @property
    def description(self) -> str:
        """One line (the object's ``description``, else the first docstring line)."""
        return _describe(self.obj)

    @property
    def is_ppc(self) -> bool:
        """Whether its diagnostics hold performance bounds and virtual errors."""
        return bool(getattr(self.obj, "is_ppc", False))

    @property
    def style(self) -> dict[str, Any]:
        """Plot line properties it declares (may be empty)."""
        return dict(getattr(self.obj, "style", None) or {})

    def params(self) -> NDArray[np.float64]:
        """The packed parameters ``CP`` (compiled) or a placeholder (Python)."""
        if not self.compiled:
            return np.zeros(1)
        cp = np.ascontiguousarray(self.obj.pack(), dtype=np.float64)
        if cp.ndim != 1 or cp.size < 1 or not np.all(np.isfinite(cp)):
            raise ControllerError(
                f"controller {self.name!r}: pack() must return a non-empty finite 1-D array"
            )
        return cp

    @property
    def state_size(self) -> int:
        """Length of the controller state ``CS`` (at least 1)."""
        return max(1, int(getattr(self.obj, "state_size", 1))) if self.compiled else 1

    def settings(self) -> dict[str, Any]:
        """JSON-compatible parameters for the result (``settings()`` if the object has it)."""
        fn = getattr(self.obj, "settings", None)
        return dict(fn()) if callable(fn) else {}


def from_object(
    obj: Any, ref: str | None = None, options: Mapping[str, Any] | None = None
) -> LoadedController:
    """Check that ``obj`` (class or instance) is a controller and wrap it.

    ``options`` are keyword arguments for the class (a scenario's ``controller_params``).

    Raises
    ------
    ControllerError
        One line: what is missing.
    """
    what = ref or repr(obj)
    opts = dict(options or {})
    if isinstance(obj, type):
        try:
            obj = obj(**opts)
        except ControllerError:
            raise
        except Exception as exc:  # the user's constructor: report, do not crash
            raise ControllerError(f"controller {what}: constructing it failed: {exc}") from None
    elif opts:
        raise ControllerError(
            f"controller {what} is an instance: parameters ({', '.join(opts)}) need a class"
        )
    reset = getattr(obj, "reset", None)
    step = getattr(obj, "step", None)
    if not (callable(reset) and callable(step)):
        raise ControllerError(
            f"{what} is not a controller: it needs reset() and step() (see docs/extending.md)"
        )
    compiled = _is_jitted(step)
    if compiled != _is_jitted(reset):
        raise ControllerError(f"controller {what}: reset and step must both be compiled or neither")
    if compiled:
        at_point = getattr(obj, "step_at_point", None)
        if at_point is not None and not _is_jitted(at_point):
            raise ControllerError(
                f"controller {what}: step_at_point must be compiled like step (or absent)"
            )
        if not callable(getattr(obj, "pack", None)):
            raise ControllerError(f"controller {what}: a compiled controller needs pack() -> CP")
        size = getattr(obj, "state_size", None)
        if isinstance(size, bool) or not isinstance(size, int) or not 0 <= size <= 10**6:
            raise ControllerError(
                f"controller {what}: state_size must be an int in [0, 1e6], got {size!r}"
            )
    name = str(getattr(obj, "name", None) or type(obj).__name__.lower())
    if not _NAME_RE.match(name):
        raise ControllerError(
            f"controller {what}: name {name!r} must be letters, digits and _ . + - "
            "(it names result folders)"
        )
    style = getattr(obj, "style", None)
    if isinstance(style, Mapping) and style and name not in BUILTIN:
        _STYLES[name] = dict(style)
    return LoadedController(name=name, obj=obj, compiled=compiled, ref=ref, options=opts)


def _load_file(path_text: str) -> Any:
    path = Path(path_text).expanduser()
    if not path.is_file():
        raise ControllerError(f"controller file {path_text!r} not found")
    key = path.resolve()
    if key in _FILE_MODULES:
        return _FILE_MODULES[key]
    stem = re.sub(r"[^A-Za-z0-9_]", "_", key.stem)
    mod_name = f"ghvppc_plugin_{zlib.crc32(str(key).encode()):08x}_{stem}"
    spec = importlib.util.spec_from_file_location(mod_name, key)
    if spec is None or spec.loader is None:
        raise ControllerError(f"controller file {path_text!r} cannot be loaded as Python")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[mod_name]
        raise ControllerError(
            f"controller file {path_text!r} failed to load: {type(exc).__name__}: {exc}"
        ) from None
    _FILE_MODULES[key] = module
    return module


def _load_module(name: str) -> Any:
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise ControllerError(f"controller module {name!r} cannot be imported: {exc}") from None
    except Exception as exc:
        raise ControllerError(
            f"controller module {name!r} failed to load: {type(exc).__name__}: {exc}"
        ) from None


def load_object(ref: str) -> Any:
    """The object (class or instance) a registry name, spec or entry point names.

    Raises
    ------
    ControllerError
        Unknown name (with the closest), missing file or module, missing attribute.
    """
    if ref in BUILTIN:
        return load_object(BUILTIN[ref])
    if not is_spec(ref):
        eps = [ep for ep in _entry_points() if ep.name == ref]
        if not eps:
            known = [*BUILTIN, *entry_point_names()]
            raise ControllerError(
                f"unknown controller {ref!r}{closest(str(ref), known)} "
                f"(available: {', '.join(known)})"
            )
        return load_object(eps[0].value)
    where, _, attr = ref.rpartition(":")
    if not where or not attr:
        raise ControllerError(f"controller spec {ref!r} must be 'file.py:Name' or 'module:Name'")
    if where.endswith(".py") or "/" in where or "\\" in where:
        module = _load_file(where)
    else:
        module = _load_module(where)
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ControllerError(f"controller spec {ref!r}: {where!r} has no attribute {part!r}")
        obj = getattr(obj, part)
    return obj


def load_controller(ref: str, options: Mapping[str, Any] | None = None) -> LoadedController:
    """Load the controller ``ref`` names, built-in or third-party, by one path.

    Parameters
    ----------
    ref : str
        A registry name (:data:`BUILTIN`), ``path/to/file.py:Name``,
        ``package.module:Name`` or an entry-point name.
    options : mapping, optional
        Keyword arguments for its class (a scenario's ``controller_params[ref]``; for a
        built-in, nested overrides of its parameters).

    Raises
    ------
    ControllerError
        Unknown name, missing file or module, missing attribute, not a controller or
        invalid parameters (one line).
    """
    return from_object(load_object(ref), ref, options)


def _describe(obj: Any) -> str:
    """One line: ``description``, else the first line of the class docstring."""
    desc = getattr(obj, "description", None)
    if not desc:
        desc = (obj if isinstance(obj, type) else type(obj)).__doc__ or ""
    text = str(desc).strip()
    return text.splitlines()[0] if text else "third-party controller"


def get_controller(name: str) -> Any:
    """The class of the built-in controller ``name``; unknown names raise with the closest.

    Raises
    ------
    ControllerError
        ``name`` is not a registry name.
    """
    if name not in BUILTIN:
        raise ControllerError(
            f"unknown controller {name!r}{closest(str(name), BUILTIN)} "
            f"(available: {', '.join(BUILTIN)})"
        )
    return load_object(name)


#: plot styles declared by third-party controllers loaded in this process, by name
_STYLES: dict[str, dict[str, Any]] = {}


def style_of(name: str) -> dict[str, Any]:
    """The plot style controller ``name`` declares (``{}`` if none or unknown).

    A built-in's comes from its module; a third-party controller's is known once it
    has been loaded in this process.
    """
    if name in BUILTIN:
        return dict(getattr(get_controller(name), "style", None) or {})
    return dict(_STYLES.get(name, {}))


def names() -> list[str]:
    """Registry names in order."""
    return list(BUILTIN)


def describe() -> dict[str, str]:
    """``{name: one-line description}`` of the built-ins."""
    return {n: _describe(get_controller(n)) for n in BUILTIN}
