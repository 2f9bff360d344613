"""Control-surface actuators: amplitude (±20°) and rate (10 rad/s) limits, optional servos.

Three surfaces (left elevon ``delta_e``, right elevon ``delta_a``, rudder
``delta_r``) share one model selected by ``P[P_ACT_ORDER]``:

* **0, ideal** (default, the paper's Remark 2 and §4): no dynamics. Once per step
  (:func:`actuator_sample`) the deflection moves toward the amplitude-limited
  command by at most ``rate * dt`` and is then held over the step.
* **1, first-order servo**: ``delta' = clip((sat(u) - delta) / tau, ±rate)``,
  integrated with the plant.
* **2, second-order servo**: ``delta'' = 2 zeta wn (clip(wn/(2 zeta) (sat(u) - delta),
  ±rate) - delta')``, i.e. a rate-limited velocity loop; integrated with the plant.

The servo states live in the plant state vector (``S_DE`` ... ``S_DR_DOT``) so one RK step
integrates plant and actuators together.
"""

from __future__ import annotations

from ghvppc._jit import njit
from ghvppc.actuators.layout import (
    N_ACT_STATE,
    P_ACT_LIMIT,
    P_ACT_ORDER,
    P_ACT_RATE,
    P_ACT_TAU,
    P_ACT_WN,
    P_ACT_ZETA,
    S_DA,
    S_DA_DOT,
    S_DE,
    S_DE_DOT,
    S_DR,
    S_DR_DOT,
)


@njit(cache=True, inline="always")
def clip(v, lo, hi):
    """``min(max(v, lo), hi)`` (NaN passes through unchanged)."""
    return lo if v < lo else (hi if v > hi else v)


@njit(cache=True, inline="always")
def _servo_rate(order, lim, rate, tau, wn, zeta, d, dd, u):
    """``(d', d'')`` of one surface with deflection ``d``, rate ``dd`` and command ``u``."""
    if order == 0.0:
        return 0.0, 0.0
    if order == 1.0:
        return clip((clip(u, -lim, lim) - d) / tau, -rate, rate), 0.0
    rate_cmd = clip(wn / (2.0 * zeta) * (clip(u, -lim, lim) - d), -rate, rate)
    return dd, 2.0 * zeta * wn * (rate_cmd - dd)


@njit(cache=True, inline="always")
def servo_rates(order, lim, rate, tau, wn, zeta, d0, d1, d2, dd0, dd1, dd2, u0, u1, u2):
    """The six actuator-state derivatives from scalars (no array: see eom.derivative).

    Returns ``(d0', d1', d2', d0'', d1'', d2'')`` in the order of the actuator states
    (``S_DE`` ... ``S_DR_DOT``).
    """
    a0, b0 = _servo_rate(order, lim, rate, tau, wn, zeta, d0, dd0, u0)
    a1, b1 = _servo_rate(order, lim, rate, tau, wn, zeta, d1, dd1, u1)
    a2, b2 = _servo_rate(order, lim, rate, tau, wn, zeta, d2, dd2, u2)
    return a0, a1, a2, b0, b1, b2


@njit(cache=True, inline="always")
def actuator_rates(x, u, P, xdot):
    """Write the actuator-state derivatives (``S_DE`` ... ``S_DR_DOT``) for commands ``u`` (rad)."""
    r = servo_rates(
        P[P_ACT_ORDER], P[P_ACT_LIMIT], P[P_ACT_RATE], P[P_ACT_TAU], P[P_ACT_WN], P[P_ACT_ZETA],
        x[S_DE], x[S_DA], x[S_DR], x[S_DE_DOT], x[S_DA_DOT], x[S_DR_DOT], u[0], u[1], u[2],
    )  # fmt: skip
    for k in range(N_ACT_STATE):
        xdot[S_DE + k] = r[k]


@njit(cache=True, inline="always")
def actuator_sample(x, u, P, dt):
    """Zero-order-hold actuator update applied once per step, before integration.

    For the ideal actuator (order 0) the deflection moves toward the amplitude-
    limited command by at most ``rate * dt``; for servo models the deflection
    states are clipped to the amplitude limit (their dynamics are integrated).
    """
    lim = P[P_ACT_LIMIT]
    if P[P_ACT_ORDER] == 0.0:
        step = P[P_ACT_RATE] * dt
        for k in range(3):
            target = clip(u[k], -lim, lim)
            x[S_DE + k] = clip(x[S_DE + k] + clip(target - x[S_DE + k], -step, step), -lim, lim)
    else:
        for k in range(3):
            x[S_DE + k] = clip(x[S_DE + k], -lim, lim)
