"""Deflection-command limiting shared by the controllers (so the integrators know).

The controllers clip their deflection commands to the actuator amplitude limit
themselves and flag a surface as saturated when the command was clipped or
when the ideal (zero-order-hold) actuator cannot reach it within one step at
its rate limit; the flags drive the conditional-integration anti-windup.
"""

from __future__ import annotations

import math

from ghvppc._jit import njit
from ghvppc._layout import Entry, entry
from ghvppc.actuators.servo import clip
from ghvppc.control.diagnostics import G_SAT
from ghvppc.vehicle.layout import P_ACT_ORDER, S_DE


def limit_entries(prefix: str) -> list[Entry]:
    """The command-limit and allocation entries every dual-loop controller packs.

    Deflection amplitude and rate limit (read by :func:`limit_commands`), the
    conditioning threshold and damping of the regularised 3x3 solve
    (:func:`ghvppc.control.linalg3.solve3_regularised`) and the anti-windup switch,
    with constants ``{prefix}_LIMIT``, ``{prefix}_RATE``, ``{prefix}_RCOND``,
    ``{prefix}_DLS``, ``{prefix}_ANTIWINDUP``: declared once for ISMC and PID.
    """
    return [
        entry(
            f"{prefix}_LIMIT", "limit", "rad", "deflection amplitude limit used by the controller"
        ),
        entry(f"{prefix}_RATE", "rate_limit", "rad/s", "deflection rate limit (saturation flag)"),
        entry(f"{prefix}_RCOND", "rcond_min", "1", "minimum rcond of g_f for the direct solve"),
        entry(
            f"{prefix}_DLS", "dls_damping", "1", "relative damping of the least-squares fallback"
        ),
        entry(f"{prefix}_ANTIWINDUP", "antiwindup", "1", "0 off, 1 conditional integration"),
    ]


@njit(cache=True, inline="always")
def limit_commands(u0, u1, u2, x, lim, rate, dt, MP, u_out, diag):
    """Clip ``(u0, u1, u2)`` to ``±lim`` into ``u_out``; return 1.0 if any surface saturates.

    Rate saturation is known one step ahead only for the ideal actuator model
    (``MP[P_ACT_ORDER] == 0``); with servo dynamics only amplitude saturation is
    flagged.  Per-surface flags go to ``diag[G_SAT + j]``.
    """
    step_max = rate * dt if MP[P_ACT_ORDER] == 0.0 else math.inf
    sat = 0.0
    for j in range(3):
        uj = u0 if j == 0 else (u1 if j == 1 else u2)
        uc = clip(uj, -lim, lim)
        flag = 0.0
        if uc != uj or abs(uc - x[S_DE + j]) > step_max * (1.0 + 1e-9):
            flag = 1.0
            sat = 1.0
        u_out[j] = uc
        diag[G_SAT + j] = flag
    return sat
