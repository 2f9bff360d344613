"""Registry of the built-in controllers, as data.

Each entry names the compiled kind (:mod:`ghvppc.control.dispatch`), the
validated parameter class (:mod:`ghvppc.control.params`), the length of the
controller state ``CS`` and a one-line description.

>>> from ghvppc.control.registry import get_controller
>>> spec = get_controller("nppc")
>>> kind, CP, n_state = spec.kind, spec.pack(), spec.state_size
>>> get_controller("nppx")  # doctest: +IGNORE_EXCEPTION_DETAIL
Traceback (most recent call last):
ValueError: unknown controller 'nppx'; did you mean 'nppc'? ...
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import ValidationError

from ghvppc._validation import StrictModel, closest, format_validation_error, merge_nested
from ghvppc.control.dispatch import KIND_DSMC, KIND_NPPC, KIND_PID, KIND_PPC
from ghvppc.control.ismc import N_ISMC_STATE
from ghvppc.control.params import DSMCParams, NPPCParams, PIDParams, PPCParams
from ghvppc.control.pid import N_PID_STATE

__all__ = [
    "CONTROLLERS",
    "ControllerSpec",
    "describe",
    "get_controller",
    "names",
]


@dataclass(frozen=True)
class ControllerSpec:
    """One built-in controller.

    Attributes
    ----------
    name : str
        Registry name.
    kind : int
        Compiled kind for ``run_loop``.
    params_cls : type
        Parameter class (frozen pydantic model with ``.pack()``).
    state_size : int
        Length of the controller state array ``CS``.
    description : str
        One line.
    is_ppc : bool
        Whether the controller reports performance bounds / virtual errors.
    """

    name: str
    kind: int
    params_cls: type[StrictModel]
    state_size: int
    description: str
    is_ppc: bool

    def params(self, overrides: Mapping[str, Any] | None = None) -> StrictModel:
        """Validated parameters: defaults updated (recursively) with ``overrides``.

        Raises
        ------
        ValueError
            One readable line per problem (unknown key with a close match, range).
        """
        base = merge_nested(self.params_cls().model_dump(), overrides or {})
        try:
            return self.params_cls(**base)
        except ValidationError as exc:
            msg = format_validation_error(exc, self.params_cls)
            raise ValueError(f"controller {self.name!r}: {msg}") from None

    def pack(self, params: StrictModel | Mapping[str, Any] | None = None) -> NDArray[np.float64]:
        """Packed ``CP`` of ``params`` (a parameter object, overrides, or the defaults)."""
        if params is None or isinstance(params, Mapping):
            params = self.params(params)
        if not isinstance(params, self.params_cls):
            raise TypeError(f"{self.name}: expected {self.params_cls.__name__}")
        packed: NDArray[np.float64] = params.pack()  # type: ignore[attr-defined]
        return packed


CONTROLLERS: dict[str, ControllerSpec] = {
    s.name: s
    for s in (
        ControllerSpec(
            "nppc", KIND_NPPC, NPPCParams, N_ISMC_STATE,
            "novel PPC (AAC funnel, PCR, T2) in the dual-loop integral sliding-mode controller",
            True,
        ),
        ControllerSpec(
            "ppc", KIND_PPC, PPCParams, N_ISMC_STATE,
            "conventional PPC (eq. 8 funnel, T1, no reset) in the same dual-loop ISMC",
            True,
        ),
        ControllerSpec(
            "dsmc", KIND_DSMC, DSMCParams, N_ISMC_STATE,
            "dual-loop integral sliding-mode controller on the raw errors (no PPC)",
            False,
        ),
        ControllerSpec(
            "pid", KIND_PID, PIDParams, N_PID_STATE,
            "cascaded PID (angle PI -> rate PI -> g_f allocation), tuned by ghvppc tune",
            False,
        ),
    )
}  # fmt: skip


def get_controller(name: str) -> ControllerSpec:
    """Registry entry of ``name``; unknown names raise with the closest match."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        hint = closest(str(name), CONTROLLERS)
        raise ValueError(
            f"unknown controller {name!r}{hint} (available: {', '.join(CONTROLLERS)})"
        ) from None


def names() -> list[str]:
    """Registry names in order."""
    return list(CONTROLLERS)


def describe() -> dict[str, str]:
    """``{name: one-line description}``."""
    return {n: s.description for n, s in CONTROLLERS.items()}
