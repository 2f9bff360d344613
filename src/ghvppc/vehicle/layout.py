"""Index layout of the state vector and of the packed plant-parameter vector.

The compiled kernels take plain float64 arrays; these constants name their
entries.  Everything is SI (rad, m, s, kg).
"""

from __future__ import annotations

# the actuator entries are declared by the actuator package (its kernels index them)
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

# --- state vector ---------------------------------------------------------------
S_V, S_GAMMA, S_CHI, S_H, S_X, S_Y = 0, 1, 2, 3, 4, 5
S_ALPHA, S_BETA, S_MU, S_P, S_Q, S_R = 6, 7, 8, 9, 10, 11
#: actual deflections S_DE, S_DA, S_DR (rad): see ghvppc.actuators.layout
#: deflection rates S_DE_DOT, S_DA_DOT, S_DR_DOT (rad/s), second-order servo only
N_STATE = 18
N_PLANT = 12
STATE_NAMES: tuple[str, ...] = (
    "V", "gamma", "chi", "h", "x", "y", "alpha", "beta", "mu", "p", "q", "r",
    "delta_e", "delta_a", "delta_r", "delta_e_dot", "delta_a_dot", "delta_r_dot",
)  # fmt: skip
STATE_UNITS: tuple[str, ...] = (
    "m/s", "rad", "rad", "m", "m", "m", "rad", "rad", "rad", "rad/s", "rad/s", "rad/s",
    "rad", "rad", "rad", "rad/s", "rad/s", "rad/s",
)  # fmt: skip

# --- packed plant parameters -------------------------------------------------------
P_MASS, P_JX, P_JY, P_JZ = 0, 1, 2, 3
P_S, P_B, P_C, P_XCG = 4, 5, 6, 7
#: factor mapping alpha [rad] to the polynomials' alpha variable
P_ALPHA_SCALE = 8
#: 0 flat non-rotating Earth, 1 spherical non-rotating Earth
P_EARTH = 9
P_RE, P_GM = 10, 11
#: actuator model P_ACT_ORDER, P_ACT_LIMIT, P_ACT_RATE, P_ACT_TAU, P_ACT_WN, P_ACT_ZETA
#: (12-17): see ghvppc.actuators.layout
#: multiplicative uncertainties Delta(t) = c + a * sum_k sin(w_k t + phi), w_k = k/2 rad/s:
#: 3 numbers each, packed as (c, a cos(phi), a sin(phi))
P_UNC = 18
U_MASS, U_JX, U_JY, U_JZ, U_QBAR = 0, 1, 2, 3, 4
U_CD, U_CY, U_CL, U_CLL, U_CM, U_CN = 5, 6, 7, 8, 9, 10
N_UNC = 11
UNCERTAIN_NAMES: tuple[str, ...] = (
    "mass", "Jx", "Jy", "Jz", "qbar", "CD", "CY", "CL", "Cl", "Cm", "Cn",
)  # fmt: skip
N_PARAMS = P_UNC + 3 * N_UNC

# --- disturbance table: one row per event --------------------------------------------
#: columns: channel, kind, t0, duration, amplitude, frequency (rad/s), phase (rad)
D_CHANNEL, D_KIND, D_T0, D_DURATION, D_AMPLITUDE, D_FREQ, D_PHASE = 0, 1, 2, 3, 4, 5, 6
N_DCOL = 7
#: channels: drag-direction force, side force, lift-direction force (N), body moments (N m)
CH_FD, CH_FY, CH_FL, CH_MX, CH_MY, CH_MZ = 0, 1, 2, 3, 4, 5
DISTURBANCE_CHANNELS: tuple[str, ...] = ("F_D", "F_Y", "F_L", "M_x", "M_y", "M_z")
#: kinds: rectangular pulse, step, sinusoid (active from t0 for duration), half-sine pulse
K_PULSE, K_STEP, K_SINE, K_HALFSINE = 0, 1, 2, 3
DISTURBANCE_KINDS: tuple[str, ...] = ("pulse", "step", "sine", "halfsine")
