"""Where the actuator model's entries sit in the packed state and plant-parameter vectors.

The actuator kernels index only these; :mod:`ghvppc.vehicle.layout`, which lays out
the whole state and parameter block, composes them with the rigid-body parts (the
plant composes its parts, a part never imports the plant).  SI: rad, rad/s, s.
Declared once below (:mod:`ghvppc._layout`); the constant blocks are written by
``python tools/layouts.py``.
"""

from __future__ import annotations

from ghvppc._layout import Layout, entry

#: the actuator states follow the twelve rigid-body states of the vehicle's state vector
_STATE_START = 12
#: the actuator parameters follow the twelve rigid-body parameters of the plant block
_PARAM_START = 12

DEFLECTIONS = Layout(
    "deflections",
    [
        entry(
            "S_DE",
            "delta_e",
            "rad",
            "left elevon deflection (actual)",
            long_name="left elevon deflection (actual, trailing edge up positive)",
        ),
        entry(
            "S_DA",
            "delta_a",
            "rad",
            "right elevon deflection (actual)",
            long_name="right elevon deflection (actual, trailing edge up positive)",
        ),
        entry(
            "S_DR",
            "delta_r",
            "rad",
            "rudder deflection (actual)",
            long_name="rudder deflection (actual, trailing edge left positive)",
        ),
    ],
    start=_STATE_START,
)
DEFLECTION_RATES = Layout(
    "deflection rates",
    [
        entry(
            "S_DE_DOT",
            "delta_e_dot",
            "rad/s",
            "left elevon rate (second-order servo only)",
            long_name="left elevon rate (second-order servo state)",
        ),
        entry(
            "S_DA_DOT",
            "delta_a_dot",
            "rad/s",
            "right elevon rate (second-order servo only)",
            long_name="right elevon rate (second-order servo state)",
        ),
        entry(
            "S_DR_DOT",
            "delta_r_dot",
            "rad/s",
            "rudder rate (second-order servo only)",
            long_name="rudder rate (second-order servo state)",
        ),
    ],
    start=DEFLECTIONS.stop,
)
ACTUATOR_STATE = Layout.concat(
    "actuator states", [DEFLECTIONS, DEFLECTION_RATES], size_const="N_ACT_STATE"
)

ACTUATOR_PARAMS = Layout(
    "actuator parameters",
    [
        entry(
            "P_ACT_ORDER",
            "order",
            "1",
            "actuator model: 0 ideal (rate/amplitude-limited ZOH), 1 first, 2 second order",
        ),
        entry("P_ACT_LIMIT", "limit", "rad", "deflection amplitude limit"),
        entry("P_ACT_RATE", "rate_limit", "rad/s", "deflection rate limit"),
        entry("P_ACT_TAU", "tau", "s", "first-order servo time constant"),
        entry("P_ACT_WN", "wn", "rad/s", "second-order servo natural frequency"),
        entry("P_ACT_ZETA", "zeta", "1", "second-order servo damping ratio"),
    ],
    start=_PARAM_START,
    size_const="N_ACT_PARAMS",
)

# <layout DEFLECTIONS>
S_DE = 12  # delta_e [rad]
S_DA = 13  # delta_a [rad]
S_DR = 14  # delta_r [rad]
# </layout>
# <layout DEFLECTION_RATES>
S_DE_DOT = 15  # delta_e_dot [rad/s]
S_DA_DOT = 16  # delta_a_dot [rad/s]
S_DR_DOT = 17  # delta_r_dot [rad/s]
# </layout>
# <layout ACTUATOR_STATE>
N_ACT_STATE = 6  # floats in actuator states
# </layout>
ACTUATOR_STATE.verify(globals())

# <layout ACTUATOR_PARAMS>
P_ACT_ORDER = 12  # order [1]
P_ACT_LIMIT = 13  # limit [rad]
P_ACT_RATE = 14  # rate_limit [rad/s]
P_ACT_TAU = 15  # tau [s]
P_ACT_WN = 16  # wn [rad/s]
P_ACT_ZETA = 17  # zeta [1]
N_ACT_PARAMS = 6  # floats in actuator parameters
# </layout>
ACTUATOR_PARAMS.verify(globals())
