"""Adapter from controller names to the compiled loop's controller inputs.

The controllers live in :mod:`ghvppc.control` (registry
:mod:`ghvppc.control.registry`); this module is the one place where the
scenario layer talks to them.  It turns a name, the scenario's parameter
overrides and the plant's actuator limits into a :class:`BuiltController`
(kind, packed parameters, state size), with errors as one-line
:class:`ControllerError`.  It also provides ``lqr``, a fixed-gain LQR on the
linearisation at the initial trim (not in the paper; a cheap baseline for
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
from ghvppc.scenarios.errors import ControllerError
from ghvppc.scenarios.plugins import (
    ENTRY_POINT_GROUP,
    Plugin,
    entry_point_names,
    is_spec,
    load_plugin,
    plugin_from_object,
)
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
    """What the compiled loop needs from a controller.

    Attributes
    ----------
    name : str
        Registry name.
    kind : int
        Compiled controller kind (:mod:`ghvppc.control.dispatch`).
    params : ndarray
        Packed parameters ``CP``.
    state_size : int
        Length of the controller state ``CS``.
    is_ppc : bool
        Whether the controller produces performance bounds and virtual errors.
    plugin : Plugin or None
        The third-party controller (``kind`` is then -1; its own kernels run).
    settings : dict
        The controller parameters as plain JSON-compatible data (for the
        result's ``parameters`` attribute).
    """

    name: str
    kind: int
    params: NDArray[np.float64]
    state_size: int
    is_ppc: bool
    settings: dict[str, Any] = field(default_factory=dict)
    #: a third-party controller (:class:`ghvppc.scenarios.plugins.Plugin`), else None
    plugin: Any = None


_LQR_DESC = "fixed-gain LQR on the linearisation at the initial trim (not in the paper)"


def _registry() -> Any:
    import importlib

    return importlib.import_module("ghvppc.control.registry")


def available_controllers() -> dict[str, str]:
    """``{name: one-line description}`` of the registered controllers and ``lqr``."""
    out = {str(k): str(v) for k, v in _registry().describe().items()}
    out["lqr"] = _LQR_DESC
    for name in entry_point_names():
        out.setdefault(name, f"entry point ({ENTRY_POINT_GROUP})")
    return out


def known_controller_names() -> list[str]:
    """Registry names a scenario may list (plus installed entry points; specs are checked apart)."""
    return [*_registry().names(), "lqr", *entry_point_names()]


def check_controller_ref(name: str, options: Mapping[str, Any] | None = None) -> str | None:
    """None when ``name`` is a usable controller (name, entry point, loadable spec), else why.

    ``options``: a plugin's constructor arguments (checked by constructing it).
    """
    if name in _registry().names() or name == "lqr":
        return None
    if is_spec(name) or name in entry_point_names():
        try:
            load_plugin(name, options)
        except ControllerError as exc:
            return str(exc)
        return None
    return f"unknown controller {name!r}"


def _build_plugin(plugin: Plugin) -> BuiltController:
    return BuiltController(
        name=plugin.name,
        kind=-1,
        params=plugin.params(),
        state_size=plugin.state_size,
        is_ppc=False,
        settings=json.loads(json.dumps(plugin.settings(), default=str)),
        plugin=plugin,
    )


def _actuator_defaults(params_cls: Any, plant: PlantParams) -> dict[str, Any]:
    """The plant's actuator limits as controller parameters (the controller knows them)."""
    limits = {"limit": plant.actuators.limit, "rate_limit": plant.actuators.rate_limit}
    fields = getattr(params_cls, "model_fields", {})
    if "common" in fields:
        return {"common": limits}
    if "limit" in fields and "rate_limit" in fields:
        return limits
    return {}


def build_controller(
    name: str | Any,
    model_plant: PlantParams,
    x0: NDArray[np.float64],
    overrides: Mapping[str, Any] | None = None,
) -> BuiltController:
    """Build the compiled inputs of controller ``name`` for one run.

    Parameters
    ----------
    name : str or object
        Controller name (``nppc``, ``ppc``, ``dsmc``, ``pid``, ``lqr``), an entry-point
        name, a spec ``file.py:Name`` / ``module:Name``, or a controller object
        (:mod:`ghvppc.scenarios.plugins`; parameter overrides do not apply to those).
    model_plant : PlantParams
        The controller's nominal model (its actuator limits become the
        controller's ``limit``/``rate_limit`` unless ``overrides`` set them).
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
    if isinstance(name, Plugin):
        return _build_plugin(name)
    if not isinstance(name, str):
        return _build_plugin(plugin_from_object(name))
    if name == "lqr":
        return _build_lqr(model_plant, x0, dict(overrides or {}))
    if is_spec(name) or (name not in _registry().names() and name in entry_point_names()):
        return _build_plugin(load_plugin(name, overrides))
    try:
        spec = _registry().get_controller(name)
        merged = merge_nested(_actuator_defaults(spec.params_cls, model_plant), overrides or {})
        params = spec.params(merged)
        packed = np.ascontiguousarray(spec.pack(params), dtype=np.float64)
    except (ValueError, TypeError) as exc:
        msg = str(exc).splitlines()[0]
        if msg.startswith("unknown controller"):
            msg = msg.replace(")", ", lqr)") if msg.endswith(")") else msg
        raise ControllerError(msg) from None
    return BuiltController(
        name=name,
        kind=int(spec.kind),
        params=packed,
        state_size=int(spec.state_size),
        is_ppc=bool(spec.is_ppc),
        settings=params.model_dump(mode="json"),
    )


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
    try:
        spec = _registry().get_controller(name)
    except ValueError as exc:
        raise ControllerError(str(exc).splitlines()[0].replace(")", ", lqr)")) from None
    return tuple(spec.params_cls.search_space())


def _build_lqr(
    model_plant: PlantParams, x0: NDArray[np.float64], overrides: dict[str, Any]
) -> BuiltController:
    import scipy.linalg

    from ghvppc.control.dispatch import KIND_FIXED
    from ghvppc.control.fixed import pack_fixed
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
    u0 = np.asarray(x0[12:15], dtype=np.float64)
    settings = {"q_angle": q_angle, "q_rate": q_rate, "r_input": r_input, "gain": (-K).tolist()}
    return BuiltController(
        name="lqr",
        kind=KIND_FIXED,
        params=pack_fixed(u0, -K),
        state_size=1,
        is_ppc=False,
        settings=json.loads(json.dumps(settings)),
    )
