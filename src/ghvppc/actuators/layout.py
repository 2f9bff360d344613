"""Where the actuator model's entries sit in the packed state and plant-parameter vectors.

The actuator kernels index only these; :mod:`ghvppc.vehicle.layout`, which lays out
the whole state and parameter block, takes them from here (the plant composes its
parts, a part never imports the plant).  SI: rad, rad/s, s.
"""

from __future__ import annotations

# --- state vector: actuator states ----------------------------------------------------
#: actual deflections: left elevon, right elevon, rudder (rad)
S_DE, S_DA, S_DR = 12, 13, 14
#: deflection rates (rad/s), states of the second-order servo only
S_DE_DOT, S_DA_DOT, S_DR_DOT = 15, 16, 17

# --- packed plant parameters: actuator block -----------------------------------------------
#: actuator model: order 0 ideal (rate/amplitude-limited ZOH), 1 first order, 2 second order
P_ACT_ORDER, P_ACT_LIMIT, P_ACT_RATE, P_ACT_TAU, P_ACT_WN, P_ACT_ZETA = 12, 13, 14, 15, 16, 17
