"""Trim: deflections that zero the three body moments at a flight condition."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ghvppc._args import integer, real
from ghvppc.aero.layout import N_PIECES
from ghvppc.atmosphere.us76 import density_and_sound_speed
from ghvppc.vehicle.layout import (
    N_STATE,
    S_ALPHA,
    S_BETA,
    S_DA,
    S_DE,
    S_DR,
    S_GAMMA,
    S_H,
    S_MU,
    S_V,
)
from ghvppc.vehicle.moments import cg_moment_coefficients
from ghvppc.vehicle.params import PlantParams


@dataclass(frozen=True)
class TrimResult:
    """Trim deflections (rad) and how well they zero the moments.

    Attributes
    ----------
    delta_e, delta_a, delta_r : float
        Left elevon, right elevon, rudder (rad).
    residual : ndarray, shape (3,)
        Remaining moment coefficients about the c.g. ``(Cl, Cm, Cn)``.
    angular_acceleration : ndarray, shape (3,)
        ``(p_dot, q_dot, r_dot)`` at the trimmed state with zero rates, rad/s^2.
    within_limits : bool
        All deflections inside the actuator amplitude limit.
    converged : bool
        Newton reached the tolerance (a non-converged result is not a trim).
    iterations : int
        Newton iterations used.
    mach, qbar : float
        Flight condition.
    """

    delta_e: float
    delta_a: float
    delta_r: float
    residual: NDArray[np.float64]
    angular_acceleration: NDArray[np.float64]
    within_limits: bool
    converged: bool
    iterations: int
    mach: float
    qbar: float

    @property
    def deflections(self) -> NDArray[np.float64]:
        """``[delta_e, delta_a, delta_r]`` in rad."""
        return np.array([self.delta_e, self.delta_a, self.delta_r])

    def state(self, velocity: float, altitude: float, alpha: float, beta: float = 0.0,
              mu: float = 0.0, gamma: float = 0.0) -> NDArray[np.float64]:  # fmt: skip
        """Full initial state vector at this trim (zero rates, x = y = chi = 0)."""
        x = np.zeros(N_STATE)
        x[S_V], x[S_H], x[S_ALPHA], x[S_BETA], x[S_MU] = velocity, altitude, alpha, beta, mu
        x[S_GAMMA] = gamma
        x[S_DE], x[S_DA], x[S_DR] = self.delta_e, self.delta_a, self.delta_r
        return x


def trim(
    velocity: float,
    altitude: float,
    alpha: float,
    beta: float = 0.0,
    mu: float = 0.0,
    *,
    plant: PlantParams | None = None,
    tol: float = 1e-14,
    max_iter: int = 50,
) -> TrimResult:
    """Solve for the deflections that zero the roll, pitch and yaw moments.

    Newton's method on the three moment coefficients about the c.g. with the
    exact Jacobian of the polynomial database (body rates zero).  ``mu`` does not
    enter the moments; it is accepted for the paper's call signature.

    Parameters
    ----------
    velocity : float
        Airspeed, m/s.
    altitude : float
        Geometric altitude, m.
    alpha, beta, mu : float
        Wind angles, rad.
    plant : PlantParams, optional
        Nominal plant (default: the paper's vehicle, faithful aero).
    tol : float
        Convergence tolerance on the largest moment coefficient.
    max_iter : int
        Newton iteration limit (>= 1).

    Raises
    ------
    TypeError
        A non-numeric argument (an array, ``None``, a bool).
    ValueError
        A non-finite or out-of-range argument.

    Returns
    -------
    TrimResult
    """
    velocity = real("velocity", velocity, 0.0, low_open=True, unit="m/s")
    altitude = real("altitude", altitude, -5000.0, 86000.0, unit="m")
    alpha = real("alpha", alpha, -math.pi / 2, math.pi / 2, unit="rad")
    beta = real("beta", beta, -math.pi / 2, math.pi / 2, unit="rad")
    mu = real("mu", mu, -math.pi, math.pi, unit="rad")
    tol = real("tol", tol, 0.0, low_open=True)
    max_iter = integer("max_iter", max_iter, 1, 10_000)
    if plant is not None and not isinstance(plant, PlantParams):
        raise TypeError(f"plant must be a PlantParams, got {type(plant).__name__}")
    plant = plant or PlantParams()
    v = plant.vehicle
    rho, a = density_and_sound_speed(float(altitude))
    mach = velocity / a
    qbar = 0.5 * rho * velocity**2
    scale = plant.alpha_factor
    val = np.empty(N_PIECES)
    dal = np.empty(N_PIECES)
    dde = np.empty(N_PIECES)
    jac = np.empty((3, 3))
    d = np.zeros(3)
    it = 0
    res = np.zeros(3)
    for it in range(1, max_iter + 1):  # noqa: B007
        out = cg_moment_coefficients(
            mach, alpha, beta, d[0], d[1], d[2], 0.0, 0.0, 0.0, scale, v.b, v.c, v.x_cg,
            val, dal, dde, jac,
        )  # fmt: skip
        res = np.array(out[:3])
        if np.max(np.abs(res)) < tol:
            break
        step = np.linalg.solve(jac, -res)
        # damp huge steps (far from trim the polynomials are strongly nonlinear)
        big = np.max(np.abs(step))
        if big > 0.2:
            step *= 0.2 / big
        d = d + step
    converged = bool(np.max(np.abs(res)) < tol)
    qs = qbar * v.S
    accel = np.array([qs * v.b * res[0] / v.Jx, qs * v.c * res[1] / v.Jy, qs * v.b * res[2] / v.Jz])
    lim = plant.actuators.limit
    return TrimResult(
        delta_e=float(d[0]),
        delta_a=float(d[1]),
        delta_r=float(d[2]),
        residual=res,
        angular_acceleration=accel,
        within_limits=bool(np.all(np.abs(d) <= lim)) and converged,
        converged=converged,
        iterations=it,
        mach=float(mach),
        qbar=float(qbar),
    )
