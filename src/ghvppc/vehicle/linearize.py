"""Exact linearisation of the rigid-body plant at a moment trim.

The Jacobians are taken by **complex-step differentiation of the plant's own
source**: the Python bodies of the compiled functions that make up
:func:`ghvppc.vehicle.eom.derivative` (the numba dispatchers' ``py_func``) are
re-bound to complex-capable math and evaluated at ``x + i h e_k``; then
``df/dx_k = Im f(x + i h e_k) / h`` with a truncation error ``O(h^2 f''')`` and
no subtractive cancellation, so with ``h = 1e-30`` (relative to each state's
scale) the derivative is exact to rounding.  The equations of motion therefore
stay written once (no hand-derived copy that could drift from them).

Two building blocks are not analytic functions of a complex argument and are
replaced by their exact complex extension ``f(a + i b) = f(a) + i b f'(a)``
(first order is all the complex step reads):

* the US76 atmosphere (a layered function of altitude): value and derivative
  from :func:`ghvppc.atmosphere.us76.atmosphere_gradient_scalar`;
* the servo ``clip`` (a comparison): the branch is chosen on the real part.

The model is evaluated with the nominal plant (no eq. 28 uncertainty is active
at ``t = 0`` unless the plant sets a constant bias) and no external disturbance.
The moment trim is not a force equilibrium (docs/model.md §11 item 12): the rate
``f(x0, u0)`` at the trim point is returned as the drift ``xdot0`` in the
metadata; the linear model describes the perturbations about the trajectory
through ``x0``.

This module is plant level: it imports nothing above :mod:`ghvppc.vehicle`.
python-control is imported only by :func:`linearize`.
"""

from __future__ import annotations

import cmath
import math
import types
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ghvppc.vehicle import layout as L
from ghvppc.vehicle.params import PlantParams

#: Rigid-body states of the linear model by default: the nine of docs/model.md §12
#: (chi, x, y are ignorable: nothing in the other equations depends on them).
RIGID_STATES: tuple[str, ...] = ("V", "gamma", "h", "alpha", "beta", "mu", "p", "q", "r")
#: All twelve rigid-body states in layout order.
PLANT_STATES: tuple[str, ...] = L.STATE_NAMES[: L.N_PLANT]
#: Deflection inputs (actual surface deflections, rad).
INPUTS: tuple[str, ...] = ("delta_e", "delta_a", "delta_r")
UNITS: dict[str, str] = dict(zip(L.STATE_NAMES, L.STATE_UNITS, strict=True))

#: complex-step size relative to max(|x_k|, 1): far below any truncation effect
_CS_STEP = 1e-30


# --- complex-capable versions of the compiled functions --------------------------------


def _is_complex(z: Any) -> bool:
    return isinstance(z, complex)


def _unary(real: Callable[[float], float], cplx: Callable[[complex], complex]):
    def f(z):
        return cplx(z) if _is_complex(z) else real(z)

    return f


class _ComplexMath:
    """``math`` for the complex step: each function takes cmath's branch on a complex value."""

    def __getattr__(self, name: str) -> Any:
        real = getattr(math, name)
        cplx = getattr(cmath, name, None)
        if callable(real) and callable(cplx):
            return _unary(real, cplx)
        return real


_MATH = _ComplexMath()


def _density_and_sound_speed_c(h):
    """Exact first-order complex extension of the layered US76 density and sound speed."""
    from ghvppc.atmosphere.us76 import atmosphere_gradient_scalar, density_and_sound_speed

    if not _is_complex(h):
        return density_and_sound_speed(float(h))
    hr = float(h.real)
    rho, a = density_and_sound_speed(hr)
    _dt, _dp, drho, da = atmosphere_gradient_scalar(hr)
    return complex(rho, h.imag * drho), complex(a, h.imag * da)


def _clip_c(v, lo, hi):
    """``clip`` with the branch chosen on the real part (exact away from the corners)."""
    vr = v.real if _is_complex(v) else v
    return lo if vr < lo else (hi if vr > hi else v)


_OVERRIDES: dict[str, Callable[..., Any]] = {
    "density_and_sound_speed": _density_and_sound_speed_c,
    "density_and_sound_speed_inline": _density_and_sound_speed_c,
    "clip": _clip_c,
}
_REBOUND: dict[int, Callable[..., Any]] = {}


def _rebind(fn: Any) -> Callable[..., Any]:
    """The Python body of compiled ``fn`` with its callees rebound for complex arguments."""
    from numba.core.registry import CPUDispatcher

    key = id(fn)
    if key in _REBOUND:
        return _REBOUND[key]
    py = getattr(fn, "py_func", fn)  # a plain function under NUMBA_DISABLE_JIT
    glb = dict(py.__globals__)
    new = types.FunctionType(py.__code__, glb, py.__name__, py.__defaults__, py.__closure__)
    _REBOUND[key] = new
    for name in py.__code__.co_names:
        if name not in glb:
            continue
        val = glb[name]
        if name in _OVERRIDES:
            glb[name] = _OVERRIDES[name]
        elif val is math:
            glb[name] = _MATH
        elif isinstance(val, CPUDispatcher):
            glb[name] = _rebind(val)
    return new


def _derivative_c() -> Callable[..., Any]:
    from ghvppc.vehicle.eom import derivative

    return _rebind(derivative)


def _rates(f, x: NDArray[Any], P: NDArray[np.float64], t: float) -> NDArray[Any]:
    from ghvppc.vehicle.eom import N_WORK

    out = np.zeros(L.N_STATE, dtype=x.dtype)
    pc = np.full(N_WORK, np.nan, dtype=x.dtype)
    D = np.zeros((0, L.N_DCOL))
    f(t, x, x[L.DEFLECTIONS.span].copy(), P, D, pc, out)
    return out


def jacobians(
    x: NDArray[np.float64], plant: PlantParams, t: float = 0.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact Jacobians of the rigid-body equations at state ``x``.

    Parameters
    ----------
    x : ndarray, shape (18,)
        Full state (see :mod:`ghvppc.vehicle.layout`); ``x[12:15]`` are the
        deflections the moments see.
    plant : PlantParams
        Plant whose nominal model is linearised (the servo model plays no role:
        the inputs are the actual deflections).
    t : float
        Time at which eq. (28)'s uncertainty (if any) is evaluated, s.

    Returns
    -------
    A : ndarray, shape (12, 12)
        ``d(xdot[:12]) / d(x[:12])``.
    B : ndarray, shape (12, 3)
        ``d(xdot[:12]) / d(delta_e, delta_a, delta_r)``, per rad.

    Notes
    -----
    Complex-step differentiation of the plant's own source (module docstring);
    exact to rounding.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (L.N_STATE,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x must be a finite state of shape ({L.N_STATE},)")
    P = plant.nominal().pack()
    P[L.P_ACT_ORDER] = 0.0  # inputs are the actual deflections
    f = _derivative_c()
    # columns: the rigid-body states, then the deflections (they follow them)
    n_in = L.DEFLECTIONS.stop
    J = np.zeros((L.N_PLANT, n_in))
    for k in range(n_in):
        h = _CS_STEP * max(abs(x[k]), 1.0)
        xc = x.astype(np.complex128)
        xc[k] += 1j * h
        J[:, k] = _rates(f, xc, P, t)[: L.N_PLANT].imag / h
    return J[:, : L.N_PLANT].copy(), J[:, L.DEFLECTIONS.span].copy()


def state_derivative(x: NDArray[np.float64], plant: PlantParams, t: float = 0.0) -> NDArray:
    """``xdot[:12]`` of the nominal plant with the deflections held (compiled kernel)."""
    from ghvppc.vehicle.eom import derivative, new_work

    x = np.asarray(x, dtype=np.float64)
    P = plant.nominal().pack()
    P[L.P_ACT_ORDER] = 0.0
    out = np.zeros(L.N_STATE)
    derivative(t, x, x[L.DEFLECTIONS.span].copy(), P, np.zeros((0, L.N_DCOL)), new_work(), out)
    return out[: L.N_PLANT]


# --- the public linear model ----------------------------------------------------------


@dataclass(frozen=True)
class TrimPoint:
    """Where a linear model was taken (SI units, rad).

    Attributes
    ----------
    velocity, altitude, alpha, beta, mu : float
        Flight condition (m/s, m, rad).
    deflections : tuple of float
        Trim ``(delta_e, delta_a, delta_r)``, rad.
    state : tuple of float
        The full 18-element state ``x0`` (layout order).
    xdot0 : dict
        The drift ``f(x0, u0)`` of every rigid-body state (the moment trim is not a
        force equilibrium), SI per second.
    mach, qbar : float
        Mach number and dynamic pressure (Pa).
    aero_variant : str
        ``"faithful"`` or ``"paper"``.
    within_limits : bool
        Trim deflections inside the actuator amplitude limit.
    units : dict
        Unit of every state and input name.
    """

    velocity: float
    altitude: float
    alpha: float
    beta: float
    mu: float
    deflections: tuple[float, float, float]
    state: tuple[float, ...]
    xdot0: dict[str, float]
    mach: float
    qbar: float
    aero_variant: str
    within_limits: bool
    units: dict[str, str] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON-serialisable dictionary."""
        return {
            "velocity": self.velocity,
            "altitude": self.altitude,
            "alpha": self.alpha,
            "beta": self.beta,
            "mu": self.mu,
            "deflections": list(self.deflections),
            "state": list(self.state),
            "xdot0": dict(self.xdot0),
            "mach": self.mach,
            "qbar": self.qbar,
            "aero_variant": self.aero_variant,
            "within_limits": self.within_limits,
            "units": dict(self.units),
        }


def _check_states(states: Sequence[str]) -> list[int]:
    if isinstance(states, str):
        states = [s.strip() for s in states.split(",") if s.strip()]
    idx = []
    for s in states:
        if s not in PLANT_STATES:
            from ghvppc._validation import closest

            raise ValueError(
                f"states: unknown state {s!r}{closest(str(s), PLANT_STATES)}; "
                f"allowed: {', '.join(PLANT_STATES)}"
            )
        idx.append(PLANT_STATES.index(s))
    if not idx:
        raise ValueError("states: at least one state is needed")
    if len(set(idx)) != len(idx):
        raise ValueError("states: each state may appear once")
    return idx


def linearize(
    velocity: float,
    altitude: float,
    alpha: float,
    *,
    beta: float = 0.0,
    mu: float = 0.0,
    aero_variant: str = "faithful",
    states: Sequence[str] = RIGID_STATES,
    plant: PlantParams | None = None,
) -> Any:
    """Trim the vehicle and return its linear rigid-body model as a ``control.StateSpace``.

    Parameters
    ----------
    velocity : float
        Airspeed, m/s.
    altitude : float
        Geometric altitude, m.
    alpha : float
        Angle of attack, rad.
    beta, mu : float
        Sideslip and bank angle, rad.
    aero_variant : {"faithful", "paper"}
        Angle-of-attack scaling inside the polynomials (docs/model.md §11 item 14);
        ignored when ``plant`` is given (its own variant is used).
    states : sequence of str
        Rigid-body states kept, in this order (names of
        :data:`ghvppc.vehicle.layout.STATE_NAMES`, first twelve).  The default is
        the nine of docs/model.md §12: ``V, gamma, h, alpha, beta, mu, p, q, r``.
        A subset is the sub-block of the Jacobian (the states left out are held
        at the trim values).
    plant : PlantParams, optional
        Plant to linearise (default: the paper's vehicle).  Its nominal model is
        used (no uncertainty, no disturbance).

    Returns
    -------
    control.StateSpace
        ``dx/dt = A dx + B du``, ``y = dx`` (``C = I``, ``D = 0``) with named
        ``states``, ``inputs = (delta_e, delta_a, delta_r)`` (rad, actual
        deflections) and ``outputs`` equal to the states; SI units (m/s, m, rad,
        rad/s).  The attribute ``trim`` holds a :class:`TrimPoint` (flight
        condition, trim deflections, drift ``xdot0``, units) and ``trim_result``
        the :class:`~ghvppc.vehicle.trim.TrimResult`.

    Raises
    ------
    ValueError
        Invalid flight condition, unknown state name, or a trim that does not
        converge.

    Examples
    --------
    >>> import ghvppc
    >>> sys = ghvppc.linearize(4590.0, 33000.0, 0.0)   # doctest: +SKIP
    >>> sys.poles()                                     # doctest: +SKIP
    """
    import control

    from ghvppc.vehicle.trim import trim

    for name, val in (("velocity", velocity), ("altitude", altitude), ("alpha", alpha),
                      ("beta", beta), ("mu", mu)):  # fmt: skip
        if isinstance(val, bool) or not isinstance(val, int | float | np.floating | np.integer):
            raise ValueError(f"{name} must be a real number, got {type(val).__name__}")
        if not math.isfinite(float(val)):
            raise ValueError(f"{name} must be finite, got {val}")
    if not -math.pi / 2 < float(alpha) < math.pi / 2:
        raise ValueError(f"alpha must be in (-pi/2, pi/2) rad, got {alpha}")
    if not -math.pi / 2 < float(beta) < math.pi / 2:
        raise ValueError(f"beta must be in (-pi/2, pi/2) rad, got {beta}")
    if plant is None:
        if aero_variant not in ("faithful", "paper"):
            raise ValueError(f"aero_variant must be 'faithful' or 'paper', got {aero_variant!r}")
        plant = PlantParams(aero_variant=aero_variant)  # type: ignore[arg-type]
    idx = _check_states(states)
    v, h, a, b, m = (float(velocity), float(altitude), float(alpha), float(beta), float(mu))
    tr = trim(v, h, a, b, m, plant=plant.nominal())
    if not tr.converged:
        raise ValueError(
            f"no moment trim at V = {v} m/s, h = {h} m, alpha = {a} rad "
            f"(residual {np.max(np.abs(tr.residual)):.2e})"
        )
    x0 = tr.state(v, h, a, b, m)
    A, B = jacobians(x0, plant)
    xd = state_derivative(x0, plant)
    names = [PLANT_STATES[i] for i in idx]
    sys = control.ss(
        A[np.ix_(idx, idx)],
        B[idx, :],
        np.eye(len(idx)),
        np.zeros((len(idx), 3)),
        states=names,
        inputs=list(INPUTS),
        outputs=names,
        name=f"ghv_{plant.aero_variant}",
    )
    sys.trim = TrimPoint(
        velocity=v,
        altitude=h,
        alpha=a,
        beta=b,
        mu=m,
        deflections=(tr.delta_e, tr.delta_a, tr.delta_r),
        state=tuple(float(z) for z in x0),
        xdot0={PLANT_STATES[i]: float(xd[i]) for i in range(L.N_PLANT)},
        mach=tr.mach,
        qbar=tr.qbar,
        aero_variant=plant.aero_variant,
        within_limits=tr.within_limits,
        units={n: UNITS[n] for n in (*PLANT_STATES, *INPUTS)},
    )
    sys.trim_result = tr
    return sys


__all__ = [
    "INPUTS",
    "PLANT_STATES",
    "RIGID_STATES",
    "TrimPoint",
    "jacobians",
    "linearize",
    "state_derivative",
]
