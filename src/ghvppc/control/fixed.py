"""A fixed-gain linear feedback ``u = u0 + G z`` (benchmarks, tests, user baselines).

``z = [e_alpha, e_beta, e_mu, p, q, r]`` (layout :data:`FEEDBACK`) with
``e = actual - command``.  Parameters: :data:`FIXED_PARAMS` (``u0``, then ``G``
row-major, one row of ``N_Z`` gains per surface).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ghvppc._jit import njit
from ghvppc._layout import Layout, entry
from ghvppc.control.diagnostics import G_E
from ghvppc.vehicle.layout import S_ALPHA, S_BETA, S_MU, S_P, S_Q, S_R

#: the feedback vector z (one row of the gain matrix)
FEEDBACK = Layout(
    "fixed-gain feedback vector",
    [
        entry("Z_E_ALPHA", "e_alpha", "rad", "alpha error (actual - command)"),
        entry("Z_E_BETA", "e_beta", "rad", "beta error"),
        entry("Z_E_MU", "e_mu", "rad", "mu error"),
        entry("Z_P", "p", "rad/s", "roll rate"),
        entry("Z_Q", "q", "rad/s", "pitch rate"),
        entry("Z_R", "r", "rad/s", "yaw rate"),
    ],
    size_const="N_Z",
)
# <layout FEEDBACK>
Z_E_ALPHA = 0  # e_alpha [rad]
Z_E_BETA = 1  # e_beta [rad]
Z_E_MU = 2  # e_mu [rad]
Z_P = 3  # p [rad/s]
Z_Q = 4  # q [rad/s]
Z_R = 5  # r [rad/s]
N_Z = 6  # floats in fixed-gain feedback vector
# </layout>
FEEDBACK.verify(globals())

FIXED_PARAMS = Layout(
    "fixed-gain parameters",
    [
        entry(
            "FP_U0",
            "u0",
            "rad",
            "trim deflections",
            size=3,
            labels=("delta_e", "delta_a", "delta_r"),
        ),
        entry(
            "FP_GAIN",
            "gains",
            "rad per unit of z",
            "gain matrix G (3 x N_Z, row-major; row i drives surface i)",
            size=3 * N_Z,
        ),
    ],
    size_const="N_FIXED_PARAMS",
)
# <layout FIXED_PARAMS>
FP_U0 = 0  # 3 x u0 [rad]
FP_GAIN = 3  # 18 x gains [rad per unit of z]
N_FIXED_PARAMS = 21  # floats in fixed-gain parameters
# </layout>
FIXED_PARAMS.verify(globals())


def pack_fixed(u0: NDArray[np.float64], gains: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pack trim deflections ``u0`` (3,) and gain matrix ``gains`` (3, N_Z)."""
    g = np.asarray(gains, dtype=np.float64)
    if g.shape != (3, N_Z):
        raise ValueError(f"gains must have shape (3, {N_Z}), got {g.shape}")
    return FIXED_PARAMS.pack({"u0": np.asarray(u0, dtype=np.float64).reshape(3), "gains": g})


@njit(cache=True)
def fixed_step(x, cmd, CP, u_out, diag):
    """Evaluate the linear feedback at state ``x`` and filtered command ``cmd``."""
    z0 = x[S_ALPHA] - cmd[0]
    z1 = x[S_BETA] - cmd[1]
    z2 = x[S_MU] - cmd[2]
    diag[G_E] = z0
    diag[G_E + 1] = z1
    diag[G_E + 2] = z2
    for i in range(3):
        base = FP_GAIN + N_Z * i
        u_out[i] = (
            CP[FP_U0 + i]
            + CP[base + Z_E_ALPHA] * z0
            + CP[base + Z_E_BETA] * z1
            + CP[base + Z_E_MU] * z2
            + CP[base + Z_P] * x[S_P]
            + CP[base + Z_Q] * x[S_Q]
            + CP[base + Z_R] * x[S_R]
        )
