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

The servo states live in the plant state vector (indices 12-17) so one RK step
integrates plant and actuators together.
"""

from __future__ import annotations

from ghvppc._jit import njit
from ghvppc.actuators.layout import (
    P_ACT_LIMIT,
    P_ACT_ORDER,
    P_ACT_RATE,
    P_ACT_TAU,
    P_ACT_WN,
    P_ACT_ZETA,
)


@njit(cache=True, inline="always")
def clip(v, lo, hi):
    """``min(max(v, lo), hi)`` (NaN passes through unchanged)."""
    return lo if v < lo else (hi if v > hi else v)


@njit(cache=True, inline="always")
def actuator_rates(x, u, P, xdot):
    """Write the actuator-state derivatives ``xdot[12:18]`` for commands ``u`` (rad)."""
    order = P[P_ACT_ORDER]
    lim = P[P_ACT_LIMIT]
    rate = P[P_ACT_RATE]
    if order == 0.0:
        for k in range(3):
            xdot[12 + k] = 0.0
            xdot[15 + k] = 0.0
    elif order == 1.0:
        tau = P[P_ACT_TAU]
        for k in range(3):
            xdot[12 + k] = clip((clip(u[k], -lim, lim) - x[12 + k]) / tau, -rate, rate)
            xdot[15 + k] = 0.0
    else:
        wn = P[P_ACT_WN]
        zeta = P[P_ACT_ZETA]
        for k in range(3):
            rate_cmd = clip(wn / (2.0 * zeta) * (clip(u[k], -lim, lim) - x[12 + k]), -rate, rate)
            xdot[12 + k] = x[15 + k]
            xdot[15 + k] = 2.0 * zeta * wn * (rate_cmd - x[15 + k])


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
            x[12 + k] = clip(x[12 + k] + clip(target - x[12 + k], -step, step), -lim, lim)
    else:
        for k in range(3):
            x[12 + k] = clip(x[12 + k], -lim, lim)
