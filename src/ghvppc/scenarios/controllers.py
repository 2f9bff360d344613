"""Adapter from a scenario's controller names to loaded controllers for the loop.

The controllers live in :mod:`ghvppc.control` (the registry and loader,
:mod:`ghvppc.control.registry`, treats built-ins and third-party controllers alike);
this module is the one place where the scenario layer talks to them.  It turns a
name, the scenario's parameter overrides and the model plant (its actuator limits,
through the controller's ``plant_defaults``) into a :class:`BuiltController`, with
errors as one-line :class:`ControllerError`.  It also provides ``lqr``, a fixed-gain
LQR on the linearisation at the initial trim (not in the paper; a cheap baseline for
tests and campaigns).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ghvppc._validation import merge_nested
from ghvppc.control.registry import (
    BUILTIN,
    ENTRY_POINT_GROUP,
    LoadedController,
    describe,
    entry_point_names,
    from_object,
    is_spec,
    load_object,
)
from ghvppc.scenarios.errors import ControllerError
from ghvppc.vehicle.params import PlantParams

__all__ = [
    "BuiltController",
    "ControllerError",
    "available_controllers",
    "build_controller",
    "check_controller_ref",
    "known_controller_names",
    "search_space",
]


@dataclass(frozen=True)
class BuiltController:
    """A controller ready for one run.

    Attributes
    ----------
    name : str
        Display name (registry name for the built-ins).
    params : ndarray
        Packed parameters ``CP``.
    state_size : int
        Length of the controller state ``CS``.
    is_ppc : bool
        Whether the controller produces performance bounds and virtual errors.
    settings : dict
        The controller parameters as plain JSON-compatible data (for the
        result's ``parameters`` attribute).
    controller : LoadedController
        The loaded controller (its kernels run in a loop compiled for it).
    """

    name: str
    params: NDArray[np.float64]
    state_size: int
    is_ppc: bool
    settings: dict[str, Any] = field(default_factory=dict)
    controller: Any = None


_LQR_DESC = "fixed-gain LQR on the linearisation at the initial trim (not in the paper)"


def available_controllers() -> dict[str, str]:
    """``{name: one-line description}`` of the registered controllers and ``lqr``."""
    out = {str(k): str(v) for k, v in describe().items()}
    out["lqr"] = _LQR_DESC
    for name in entry_point_names():
        out.setdefault(name, f"entry point ({ENTRY_POINT_GROUP})")
    return out


def known_controller_names() -> list[str]:
    """Registry names a scenario may list (plus installed entry points; specs are checked apart)."""
    return [*BUILTIN, "lqr", *entry_point_names()]


def _with_lqr(name: str, exc: ControllerError) -> str:
    """The registry's one line, where an unknown name gets its hint and list with ``lqr``
    (the registry knows no lqr: ``lqrr`` got no "did you mean 'lqr'?")."""
    msg = str(exc).splitlines()[0]
    if msg.startswith("unknown controller") and msg.endswith(")"):
        from ghvppc._validation import closest

        known = known_controller_names()
        msg = f"unknown controller {name!r}{closest(name, known)} (available: {', '.join(known)})"
    return msg


def _load(ref: str, model: PlantParams | None, overrides: Mapping[str, Any] | None) -> Any:
    """Load ``ref`` with its plant defaults (``plant_defaults(model)``) under ``overrides``."""
    obj = load_object(ref)
    defaults = getattr(obj, "plant_defaults", None)
    base = (
        defaults(model)
        if model is not None and isinstance(obj, type) and callable(defaults)
        else {}
    )
    options = merge_nested(base, overrides or {}) if base else dict(overrides or {})
    return from_object(obj, ref, options)


def check_controller_ref(name: str, options: Mapping[str, Any] | None = None) -> str | None:
    """None when ``name`` is a usable controller (name, entry point, loadable spec), else why.

    ``options``: a plugin's constructor arguments (checked by constructing it).
    """
    if name in BUILTIN or name == "lqr":
        return None
    if is_spec(name) or name in entry_point_names():
        try:
            _load(name, None, options)
        except ControllerError as exc:
            return str(exc)
        return None
    return f"unknown controller {name!r}"


def built(loaded: LoadedController) -> BuiltController:
    """The run inputs of a loaded controller (packed ``CP``, state size, settings)."""
    return BuiltController(
        name=loaded.name,
        params=loaded.params(),
        state_size=loaded.state_size,
        is_ppc=loaded.is_ppc,
        settings=json.loads(json.dumps(loaded.settings(), default=str)),
        controller=loaded,
    )


def build_controller(
    name: str | Any,
    model_plant: PlantParams,
    x0: NDArray[np.float64],
    overrides: Mapping[str, Any] | None = None,
) -> BuiltController:
    """Build the inputs of controller ``name`` for one run.

    Parameters
    ----------
    name : str or object
        Controller name (``nppc``, ``ppc``, ``dsmc``, ``pid``, ``lqr``), an entry-point
        name, a spec ``file.py:Name`` / ``module:Name``, or a controller object
        (:mod:`ghvppc.control.registry`; parameter overrides do not apply to those).
    model_plant : PlantParams
        The controller's nominal model (a controller's ``plant_defaults`` take its
        actuator limits unless ``overrides`` set them).
    x0 : ndarray (18,)
        Initial (trimmed) state (``lqr`` linearises there).
    overrides : mapping, optional
        Parameter overrides (the scenario's ``controller_params[name]``),
        nested like the parameter class.

    Raises
    ------
    ControllerError
        Unknown name (with the closest one) or invalid parameters.
    """
    if isinstance(name, LoadedController):
        return built(name)
    if not isinstance(name, str):
        return built(from_object(name))
    if name == "lqr":
        return _build_lqr(model_plant, x0, dict(overrides or {}))
    try:
        loaded = _load(name, model_plant, overrides)
    except ControllerError as exc:
        raise ControllerError(_with_lqr(name, exc)) from None
    return built(loaded)


#: tunable LQR weights (only the ratios to r_input matter, so r_input stays at 1)
def _lqr_search_space() -> tuple[Any, ...]:
    from ghvppc.control.search import SearchDim

    return (
        SearchDim("q_angle", 1.0, 1e5, tied=False, unit="1/rad^2"),
        SearchDim("q_rate", 0.01, 1e3, tied=False, unit="s^2/rad^2"),
    )


def search_space(name: str) -> tuple[Any, ...]:
    """The tunable parameters of controller ``name`` (:class:`~ghvppc.control.search.SearchDim`).

    Declared by each parameter class (``search_space()`` next to its fields) and,
    for ``lqr``, beside its weights here.

    Raises
    ------
    ControllerError
        Unknown name (with the closest one).
    """
    if name == "lqr":
        return _lqr_search_space()
    if name not in BUILTIN:
        try:
            load_object(name)
        except ControllerError as exc:
            raise ControllerError(_with_lqr(name, exc)) from None
    space = getattr(load_object(name), "search_space", None)
    if not callable(space):
        raise ControllerError(f"controller {name!r} declares no search_space()")
    return tuple(space())


def _build_lqr(
    model_plant: PlantParams, x0: NDArray[np.float64], overrides: dict[str, Any]
) -> BuiltController:
    import scipy.linalg

    from ghvppc.control.builtin.fixed import FixedGain
    from ghvppc.vehicle.layout import DEFLECTIONS
    from ghvppc.vehicle.linearize import jacobians

    allowed = {"q_angle", "q_rate", "r_input"}
    unknown = set(overrides) - allowed
    if unknown:
        from ghvppc._validation import closest

        bad = sorted(unknown)[0]
        raise ControllerError(
            f"unknown lqr parameter {bad!r}{closest(bad, allowed)} (allowed: {', '.join(allowed)})"
        )
    weights = {"q_angle": 400.0, "q_rate": 10.0, "r_input": 1.0}
    for key in weights:
        v = overrides.get(key, weights[key])
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ControllerError(f"lqr {key} must be a number > 0 (finite, <= 1e12), got {v!r}")
        if not (math.isfinite(v) and 0.0 < v <= 1e12):
            raise ControllerError(f"lqr {key} must be > 0 and <= 1e12 (finite), got {v!r}")
        weights[key] = float(v)
    q_angle, q_rate, r_input = weights["q_angle"], weights["q_rate"], weights["r_input"]
    A, B = jacobians(np.asarray(x0, dtype=np.float64), model_plant)
    idx = np.arange(6, 12)
    As = A[np.ix_(idx, idx)]
    Bs = B[idx, :]
    Q = np.diag([q_angle] * 3 + [q_rate] * 3)
    R = np.eye(3) * r_input
    try:
        Pm = scipy.linalg.solve_continuous_are(As, Bs, Q, R)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ControllerError(
            f"lqr: no stabilising solution of the Riccati equation ({exc})"
        ) from None
    K = np.linalg.solve(R, Bs.T @ Pm)
    u0 = np.asarray(x0[DEFLECTIONS.span], dtype=np.float64)
    settings = {"q_angle": q_angle, "q_rate": q_rate, "r_input": r_input, "gain": (-K).tolist()}
    law = FixedGain(u0, -K, name="lqr")
    return BuiltController(
        name="lqr",
        params=law.pack(),
        state_size=1,
        is_ppc=False,
        settings=json.loads(json.dumps(settings)),
        controller=from_object(law),
    )
