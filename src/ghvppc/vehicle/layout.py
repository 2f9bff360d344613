"""Index layout of the state vector, the packed plant parameters and the disturbance table.

The compiled kernels take plain float64 arrays; the constants below name their
entries.  Everything is SI (rad, m, s, kg).  Each layout is declared once
(:mod:`ghvppc._layout`: name, unit, meaning); the constant blocks between the
``# <layout ...>`` markers are written from the declarations by
``python tools/layouts.py`` and checked at import.  The actuator entries are
declared by :mod:`ghvppc.actuators.layout` (its kernels index them); this module
composes them with the rigid-body parts.
"""

from __future__ import annotations

from ghvppc._layout import Layout, entry

# the actuator entries are declared by the actuator package (its kernels index them)
from ghvppc.actuators.layout import ACTUATOR_PARAMS, ACTUATOR_STATE
from ghvppc.actuators.layout import DEFLECTIONS as DEFLECTIONS
from ghvppc.actuators.layout import N_ACT_PARAMS as N_ACT_PARAMS
from ghvppc.actuators.layout import N_ACT_STATE as N_ACT_STATE
from ghvppc.actuators.layout import P_ACT_LIMIT as P_ACT_LIMIT
from ghvppc.actuators.layout import P_ACT_ORDER as P_ACT_ORDER
from ghvppc.actuators.layout import P_ACT_RATE as P_ACT_RATE
from ghvppc.actuators.layout import P_ACT_TAU as P_ACT_TAU
from ghvppc.actuators.layout import P_ACT_WN as P_ACT_WN
from ghvppc.actuators.layout import P_ACT_ZETA as P_ACT_ZETA
from ghvppc.actuators.layout import S_DA as S_DA
from ghvppc.actuators.layout import S_DA_DOT as S_DA_DOT
from ghvppc.actuators.layout import S_DE as S_DE
from ghvppc.actuators.layout import S_DE_DOT as S_DE_DOT
from ghvppc.actuators.layout import S_DR as S_DR
from ghvppc.actuators.layout import S_DR_DOT as S_DR_DOT

# --- state vector ---------------------------------------------------------------------
RIGID_BODY_STATE = Layout(
    "rigid-body states",
    [
        entry("S_V", "V", "m/s", "airspeed (no wind: = inertial speed)", long_name="airspeed"),
        entry("S_GAMMA", "gamma", "rad", "flight-path angle"),
        entry("S_CHI", "chi", "rad", "heading angle of the velocity", long_name="heading angle"),
        entry("S_H", "h", "m", "geometric altitude"),
        entry(
            "S_X",
            "x",
            "m",
            "north position (spherical Earth: R_E * latitude)",
            long_name="north position (flat Earth) or R_E * latitude (spherical)",
        ),
        entry(
            "S_Y",
            "y",
            "m",
            "east position (spherical Earth: R_E * longitude)",
            long_name="east position (flat Earth) or R_E * longitude (spherical)",
        ),
        entry("S_ALPHA", "alpha", "rad", "angle of attack"),
        entry("S_BETA", "beta", "rad", "sideslip angle"),
        entry(
            "S_MU",
            "mu",
            "rad",
            "bank angle of the velocity (wind-axis roll)",
            long_name="velocity bank angle",
        ),
        entry(
            "S_P", "p", "rad/s", "body roll rate (inertial, body axes)", long_name="body roll rate"
        ),
        entry(
            "S_Q",
            "q",
            "rad/s",
            "body pitch rate (inertial, body axes)",
            long_name="body pitch rate",
        ),
        entry(
            "S_R", "r", "rad/s", "body yaw rate (inertial, body axes)", long_name="body yaw rate"
        ),
    ],
    size_const="N_PLANT",
)

#: the whole state: rigid body, then the actuator states
STATE = Layout.concat("state vector", [RIGID_BODY_STATE, ACTUATOR_STATE], size_const="N_STATE")

# <layout RIGID_BODY_STATE>
S_V = 0  # V [m/s]
S_GAMMA = 1  # gamma [rad]
S_CHI = 2  # chi [rad]
S_H = 3  # h [m]
S_X = 4  # x [m]
S_Y = 5  # y [m]
S_ALPHA = 6  # alpha [rad]
S_BETA = 7  # beta [rad]
S_MU = 8  # mu [rad]
S_P = 9  # p [rad/s]
S_Q = 10  # q [rad/s]
S_R = 11  # r [rad/s]
N_PLANT = 12  # floats in rigid-body states
# </layout>
# <layout STATE>
N_STATE = 18  # floats in state vector
# </layout>
STATE.verify(globals())

STATE_NAMES: tuple[str, ...] = STATE.names
STATE_UNITS: tuple[str, ...] = tuple(e.unit for e in STATE.entries)

# --- packed plant parameters ----------------------------------------------------------
RIGID_BODY_PARAMS = Layout(
    "rigid-body parameters",
    [
        entry("P_MASS", "mass", "kg", "nominal mass m0"),
        entry("P_JX", "Jx", "kg m^2", "roll inertia"),
        entry("P_JY", "Jy", "kg m^2", "pitch inertia"),
        entry("P_JZ", "Jz", "kg m^2", "yaw inertia"),
        entry("P_S", "S", "m^2", "reference area"),
        entry("P_B", "b", "m", "span"),
        entry("P_C", "c", "m", "mean aerodynamic chord"),
        entry("P_XCG", "x_cg", "m", "moment reference centre to c.g., positive aft"),
        entry(
            "P_ALPHA_SCALE",
            "alpha_scale",
            "1",
            "factor mapping alpha [rad] to the polynomials' alpha variable",
        ),
        entry("P_EARTH", "earth", "1", "0 flat non-rotating Earth, 1 spherical non-rotating"),
        entry("P_RE", "R_E", "m", "Earth radius (spherical Earth)"),
        entry("P_GM", "GM", "m^3/s^2", "gravitational parameter"),
    ],
)

#: the uncertain quantities of eq. (3)/(28), in the order of the packed block
UNCERTAIN = Layout(
    "uncertain quantities",
    [
        entry("U_MASS", "mass", "1", "mass"),
        entry("U_JX", "Jx", "1", "roll inertia"),
        entry("U_JY", "Jy", "1", "pitch inertia"),
        entry("U_JZ", "Jz", "1", "yaw inertia"),
        entry("U_QBAR", "qbar", "1", "dynamic pressure"),
        entry("U_CD", "CD", "1", "drag coefficient"),
        entry("U_CY", "CY", "1", "side-force coefficient"),
        entry("U_CL", "CL", "1", "lift coefficient"),
        entry("U_CLL", "Cl", "1", "rolling-moment coefficient"),
        entry("U_CM", "Cm", "1", "pitching-moment coefficient"),
        entry("U_CN", "Cn", "1", "yawing-moment coefficient"),
    ],
    size_const="N_UNC",
    doc="row numbers of the uncertainty block, not offsets",
)
#: one uncertain quantity's three numbers: Delta(t) = c + a sum_k sin(w_k t + phi),
#: w_k = k/2 rad/s, packed as (c, a cos(phi), a sin(phi))
UNCERTAINTY_TERM = Layout(
    "uncertainty term",
    [
        entry("UT_C", "constant", "1", "constant part c of Delta"),
        entry("UT_ACOS", "a_cos_phi", "1", "a cos(phi): weight of sum_k sin(k t/2)"),
        entry("UT_ASIN", "a_sin_phi", "1", "a sin(phi): weight of sum_k cos(k t/2)"),
    ],
    size_const="N_UT",
)
UNCERTAINTY_BLOCK = Layout(
    "uncertainty block",
    [
        entry(
            "P_UNC",
            "uncertainty",
            "1",
            "multiplicative uncertainties, one term per uncertain quantity (U_* order)",
            size=UNCERTAIN.size * UNCERTAINTY_TERM.size,
            block=UNCERTAINTY_TERM,
        ),
    ],
    start=ACTUATOR_PARAMS.stop,
)
UNCERTAINTY_FLAGS = Layout(
    "uncertainty flags",
    [
        entry(
            "P_UNC_VARYING",
            "time_varying",
            "1",
            "1 if any uncertainty has a harmonic part (a cos(phi) or a sin(phi) nonzero), "
            "else 0 (derived by PlantParams.pack; 0 lets the plant skip the harmonics)",
        ),
    ],
    start=UNCERTAINTY_BLOCK.stop,
)
PLANT_PARAMS = Layout.concat(
    "plant parameters",
    [RIGID_BODY_PARAMS, ACTUATOR_PARAMS, UNCERTAINTY_BLOCK, UNCERTAINTY_FLAGS],
    size_const="N_PARAMS",
)

# <layout RIGID_BODY_PARAMS>
P_MASS = 0  # mass [kg]
P_JX = 1  # Jx [kg m^2]
P_JY = 2  # Jy [kg m^2]
P_JZ = 3  # Jz [kg m^2]
P_S = 4  # S [m^2]
P_B = 5  # b [m]
P_C = 6  # c [m]
P_XCG = 7  # x_cg [m]
P_ALPHA_SCALE = 8  # alpha_scale [1]
P_EARTH = 9  # earth [1]
P_RE = 10  # R_E [m]
P_GM = 11  # GM [m^3/s^2]
# </layout>
# <layout UNCERTAINTY_BLOCK>
P_UNC = 18  # 33 x uncertainty
# </layout>
# <layout UNCERTAINTY_FLAGS>
P_UNC_VARYING = 51  # time_varying [1]
# </layout>
# <layout UNCERTAIN>
U_MASS = 0  # mass [1]
U_JX = 1  # Jx [1]
U_JY = 2  # Jy [1]
U_JZ = 3  # Jz [1]
U_QBAR = 4  # qbar [1]
U_CD = 5  # CD [1]
U_CY = 6  # CY [1]
U_CL = 7  # CL [1]
U_CLL = 8  # Cl [1]
U_CM = 9  # Cm [1]
U_CN = 10  # Cn [1]
N_UNC = 11  # floats in uncertain quantities
# </layout>
# <layout UNCERTAINTY_TERM>
UT_C = 0  # constant [1]
UT_ACOS = 1  # a_cos_phi [1]
UT_ASIN = 2  # a_sin_phi [1]
N_UT = 3  # floats in uncertainty term
# </layout>
# <layout PLANT_PARAMS>
N_PARAMS = 52  # floats in plant parameters
# </layout>
PLANT_PARAMS.verify(globals())
UNCERTAIN.verify(globals())
UNCERTAINTY_TERM.verify(globals())

UNCERTAIN_NAMES: tuple[str, ...] = UNCERTAIN.names

# --- disturbance table: one row per event --------------------------------------------
DISTURBANCE_COLUMNS = Layout(
    "disturbance table columns",
    [
        entry("D_CHANNEL", "channel", "1", "channel code (CH_*)"),
        entry("D_KIND", "kind", "1", "kind code (K_*)"),
        entry("D_T0", "t0", "s", "start time"),
        entry("D_DURATION", "duration", "s", "active time (ignored by a step)"),
        entry("D_AMPLITUDE", "amplitude", "N or N m", "amplitude"),
        entry("D_FREQ", "frequency", "rad/s", "sine frequency"),
        entry("D_PHASE", "phase", "rad", "sine phase"),
    ],
    size_const="N_DCOL",
    doc="one row per event; the kernels read the columns",
)
# <layout DISTURBANCE_COLUMNS>
D_CHANNEL = 0  # channel [1]
D_KIND = 1  # kind [1]
D_T0 = 2  # t0 [s]
D_DURATION = 3  # duration [s]
D_AMPLITUDE = 4  # amplitude [N or N m]
D_FREQ = 5  # frequency [rad/s]
D_PHASE = 6  # phase [rad]
N_DCOL = 7  # floats in disturbance table columns
# </layout>
DISTURBANCE_COLUMNS.verify(globals())

#: channels: drag-direction force, side force, lift-direction force (N), body moments (N m)
CH_FD, CH_FY, CH_FL, CH_MX, CH_MY, CH_MZ = 0, 1, 2, 3, 4, 5
DISTURBANCE_CHANNELS: tuple[str, ...] = ("F_D", "F_Y", "F_L", "M_x", "M_y", "M_z")
#: kinds: rectangular pulse, step, sinusoid (active from t0 for duration), half-sine pulse
K_PULSE, K_STEP, K_SINE, K_HALFSINE = 0, 1, 2, 3
DISTURBANCE_KINDS: tuple[str, ...] = ("pulse", "step", "sine", "halfsine")

#: the sample point: the parameter-free values of the plant derivative that depend on the
#: state's angles and altitude alone (:func:`ghvppc.vehicle.eom.sample_point`); the
#: simulation loop evaluates them once per step for the controller's model and the RK
#: step's first stage
SAMPLE_POINT = Layout(
    "sample point",
    [
        entry("PT_SIN_ALPHA", "sin_alpha", "1", "sin(alpha)"),
        entry("PT_COS_ALPHA", "cos_alpha", "1", "cos(alpha)"),
        entry("PT_SIN_BETA", "sin_beta", "1", "sin(beta)"),
        entry("PT_COS_BETA", "cos_beta", "1", "cos(beta)"),
        entry("PT_SIN_GAMMA", "sin_gamma", "1", "sin(gamma)"),
        entry("PT_COS_GAMMA", "cos_gamma", "1", "cos(gamma)"),
        entry("PT_SIN_MU", "sin_mu", "1", "sin(mu)"),
        entry("PT_COS_MU", "cos_mu", "1", "cos(mu)"),
        entry("PT_RHO", "rho", "kg/m^3", "nominal US76 density at h"),
        entry("PT_A", "a", "m/s", "nominal US76 speed of sound at h"),
    ],
    size_const="N_POINT",
)
# <layout SAMPLE_POINT>
PT_SIN_ALPHA = 0  # sin_alpha [1]
PT_COS_ALPHA = 1  # cos_alpha [1]
PT_SIN_BETA = 2  # sin_beta [1]
PT_COS_BETA = 3  # cos_beta [1]
PT_SIN_GAMMA = 4  # sin_gamma [1]
PT_COS_GAMMA = 5  # cos_gamma [1]
PT_SIN_MU = 6  # sin_mu [1]
PT_COS_MU = 7  # cos_mu [1]
PT_RHO = 8  # rho [kg/m^3]
PT_A = 9  # a [m/s]
N_POINT = 10  # floats in sample point
# </layout>
SAMPLE_POINT.verify(globals())
