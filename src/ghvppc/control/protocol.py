"""What a controller provides: the protocols every controller follows, built-in or not.

A controller is one module.  Two kinds run in the same closed loop:

* :class:`CompiledController` -- ``reset``/``step`` are numba kernels; the loop is
  compiled for exactly that controller (:func:`ghvppc.simulate.loop.controller_loop`).
  The built-ins (``nppc``, ``ppc``, ``dsmc``, ``pid``; :mod:`ghvppc.control.builtin`)
  are such controllers, registered in :mod:`ghvppc.control.registry` and loaded by the
  same code as a third-party one.  :class:`ParametrisedController` is their common base
  (validated parameters -> packed ``CP``, settings, search space, plant defaults); a
  third-party controller may use it or not.
* :class:`Controller` -- a plain-Python ``reset``/``step``; it runs through the same step
  sequence as the compiled loop, one Python call per sample
  (:mod:`ghvppc.simulate.python_loop`, ~tens of microseconds per step).

The controller sees the measured state and the *prefiltered* command; it returns the
three deflection commands (rad) and the diagnostics in the layout of
:mod:`ghvppc.control.diagnostics` (a Python controller may return a shorter vector,
zero-padded).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import ValidationError

from ghvppc._validation import StrictModel, format_validation_error, merge_nested
from ghvppc.control.diagnostics import G_E
from ghvppc.control.errors import ControllerError
from ghvppc.control.fixed import (
    FP_GAIN,
    FP_U0,
    N_Z,
    Z_E_ALPHA,
    Z_E_BETA,
    Z_E_MU,
    Z_P,
    Z_Q,
    Z_R,
    pack_fixed,
)
from ghvppc.vehicle.layout import S_ALPHA, S_BETA, S_MU, S_P, S_Q, S_R

if TYPE_CHECKING:
    from ghvppc.vehicle.params import PlantParams

__all__ = [
    "CompiledController",
    "Controller",
    "FixedGainController",
    "ParametrisedController",
]

FloatArray = NDArray[np.float64]


@runtime_checkable
class CompiledController(Protocol):
    """What a compiled controller provides (built-in or third-party).

    ``reset(t, x, cmd, dt, CP, CS, MP)`` and ``step(t, x, cmd, cmd_dot, dt, CP, CS, MP,
    u_out, diag)`` are numba-compiled functions (``@njit``; static methods of the
    class): ``CP`` is :meth:`pack`'s array, ``CS`` the controller state
    (``state_size`` long, zeroed and owned by the loop, one per run), ``MP`` the
    nominal packed plant parameters (the controller's model); ``step`` writes the
    deflection commands (rad) into ``u_out`` and its diagnostics into ``diag``.

    Optional: ``description`` (one line), ``settings()`` (JSON-compatible parameters
    stored with the result), ``is_ppc`` (its diagnostics hold PPC bounds and virtual
    errors), ``style`` (plot line properties: ``label``, ``color``, ``linestyle``,
    ``linewidth``), ``plant_defaults(model)`` (a classmethod: parameter overrides the
    class takes from the model plant, e.g. its actuator limits), ``search_space()``
    (tunable parameters, :class:`ghvppc.control.search.SearchDim`),
    ``step_at_point(t, x, pt, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)`` (compiled: ``step``
    with the loop's *sample point* ``pt`` of ``x``, layout
    :data:`ghvppc.vehicle.layout.SAMPLE_POINT`: ``sin``/``cos`` of alpha, beta, gamma,
    mu and the nominal US76 density and speed of sound, which the loop evaluates once
    per step for the plant's first RK stage too; the loop calls it instead of ``step``,
    which must give the same results; the built-in ISMC controllers have one).
    """

    name: str
    state_size: int
    reset: Any
    step: Any

    def pack(self) -> FloatArray:
        """The float64 parameter array ``CP``."""
        ...


class ParametrisedController:
    """Base of a compiled controller whose parameters are a validated pydantic model.

    Subclasses set the class attributes and the two kernels; the constructor takes
    either a complete parameter object or nested overrides of the defaults (the
    scenario's ``controller_params``), validated with one readable line per problem.

    Parameters
    ----------
    params : StrictModel, optional
        A complete parameter object of ``params_cls``.
    **overrides
        Nested overrides of the defaults (not with ``params``).

    Raises
    ------
    ControllerError
        Unknown key (with the closest match), wrong type or out of range.
    """

    #: registry / display name (result folders, legends, ``attrs["controller"]``)
    name: ClassVar[str]
    #: one line
    description: ClassVar[str]
    #: the validated parameter class (``.pack()`` gives ``CP``)
    params_cls: ClassVar[type[StrictModel]]
    #: length of the controller state ``CS``
    state_size: ClassVar[int]
    #: whether the diagnostics hold performance bounds and virtual errors
    is_ppc: ClassVar[bool] = False
    #: plot line properties (``label``, ``color``, ``linestyle``, ``linewidth``)
    style: ClassVar[dict[str, Any]] = {}
    reset: ClassVar[Any]
    step: ClassVar[Any]

    def __init__(self, params: StrictModel | None = None, **overrides: Any) -> None:
        if params is not None:
            if overrides:
                raise ControllerError(
                    f"controller {self.name!r}: give a parameter object or overrides, not both"
                )
            if not isinstance(params, self.params_cls):
                raise ControllerError(
                    f"controller {self.name!r}: expected {self.params_cls.__name__}, "
                    f"got {type(params).__name__}"
                )
            self.params = params
        else:
            self.params = self.validate(overrides)

    @classmethod
    def validate(cls, overrides: Mapping[str, Any] | None = None) -> StrictModel:
        """The defaults updated (recursively) with ``overrides``, validated."""
        base = merge_nested(cls.params_cls().model_dump(), overrides or {})
        try:
            return cls.params_cls(**base)
        except ValidationError as exc:
            msg = format_validation_error(exc, cls.params_cls)
            raise ControllerError(f"controller {cls.name!r}: {msg}") from None

    @classmethod
    def plant_defaults(cls, model: PlantParams) -> dict[str, Any]:
        """Overrides taken from the model plant before the user's (none by default)."""
        return {}

    @staticmethod
    def actuator_limits(model: PlantParams) -> dict[str, float]:
        """The model plant's actuator limits as ``limit`` (rad) and ``rate_limit`` (rad/s).

        What the built-ins' :meth:`plant_defaults` return (the ISMC ones under
        ``common``): the controller limits its commands to the actuators it models.
        """
        return {"limit": model.actuators.limit, "rate_limit": model.actuators.rate_limit}

    @classmethod
    def search_space(cls) -> tuple[Any, ...]:
        """Tunable parameters (declared by the parameter class)."""
        return tuple(cls.params_cls.search_space())  # type: ignore[attr-defined]

    def pack(self) -> FloatArray:
        """The packed parameters ``CP``."""
        packed: FloatArray = self.params.pack()  # type: ignore[attr-defined]
        return packed

    def settings(self) -> dict[str, Any]:
        """The parameters as JSON-compatible data (the result's ``parameters``)."""
        return dict(self.params.model_dump(mode="json"))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r})"


@runtime_checkable
class Controller(Protocol):
    """What a user-written controller provides."""

    def reset(self, t: float, x: FloatArray, cmd: FloatArray) -> None:
        """Start of a run at time ``t`` with state ``x`` and the filtered command ``cmd``."""
        ...

    def step(
        self, t: float, x: FloatArray, cmd: FloatArray, cmd_dot: FloatArray
    ) -> tuple[ArrayLike, ArrayLike | None]:
        """One sample: return ``(u, diag)``; ``u`` (3,) in rad, ``diag`` or ``None``.

        Parameters
        ----------
        t : float
            Time, s.
        x : ndarray (18,)
            Measured state (do not modify).
        cmd, cmd_dot : ndarray (3,)
            Prefiltered command ``[alpha_d, beta_d, mu_d]`` and its derivative.
        """
        ...


class FixedGainController:
    """Python re-implementation of the compiled fixed-gain law (:mod:`~ghvppc.control.fixed`).

    ``u = u0 + G z`` with ``z = [e_alpha, e_beta, e_mu, p, q, r]``; evaluated in the
    same order of operations as :func:`ghvppc.control.fixed.fixed_step`, so its results
    are bit-identical to the compiled path (a test checks this).

    Parameters
    ----------
    u0 : array_like (3,)
        Trim deflections, rad.
    gains : array_like (3, 6)
        Gain matrix.
    """

    def __init__(self, u0: ArrayLike, gains: ArrayLike) -> None:
        self.CP = pack_fixed(np.asarray(u0, dtype=np.float64), np.asarray(gains, dtype=np.float64))

    def reset(self, t: float, x: FloatArray, cmd: FloatArray) -> None:
        """Nothing to initialise (stateless)."""

    def step(
        self, t: float, x: FloatArray, cmd: FloatArray, cmd_dot: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Linear feedback at ``(x, cmd)``; diagnostics hold the errors."""
        cp = self.CP
        z0 = float(x[S_ALPHA]) - float(cmd[0])
        z1 = float(x[S_BETA]) - float(cmd[1])
        z2 = float(x[S_MU]) - float(cmd[2])
        p = float(x[S_P])
        q = float(x[S_Q])
        r = float(x[S_R])
        u = np.empty(3)
        for i in range(3):
            b = FP_GAIN + N_Z * i
            u[i] = (
                float(cp[FP_U0 + i])
                + float(cp[b + Z_E_ALPHA]) * z0
                + float(cp[b + Z_E_BETA]) * z1
                + float(cp[b + Z_E_MU]) * z2
                + float(cp[b + Z_P]) * p
                + float(cp[b + Z_Q]) * q
                + float(cp[b + Z_R]) * r
            )
        diag = np.zeros(G_E + 3)
        diag[G_E : G_E + 3] = (z0, z1, z2)
        return u, diag
