"""A fixed-gain linear feedback ``u = u0 + G z`` (benchmarks, tests, user baselines).

``z = [e_alpha, e_beta, e_mu, p, q, r]`` with ``e = actual - command``.  Parameter
layout: ``CP[0:3] = u0`` (rad), ``CP[3:21] = G`` row-major (3 x 6).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ghvppc._jit import njit
from ghvppc.control.diagnostics import G_E
from ghvppc.vehicle.layout import S_ALPHA, S_P

N_FIXED_PARAMS = 21


def pack_fixed(u0: NDArray[np.float64], gains: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pack trim deflections ``u0`` (3,) and gain matrix ``gains`` (3, 6)."""
    g = np.asarray(gains, dtype=np.float64)
    if g.shape != (3, 6):
        raise ValueError(f"gains must have shape (3, 6), got {g.shape}")
    return np.concatenate([np.asarray(u0, dtype=np.float64).reshape(3), g.reshape(-1)])


@njit(cache=True)
def fixed_step(x, cmd, CP, u_out, diag):
    """Evaluate the linear feedback at state ``x`` and filtered command ``cmd``."""
    z0 = x[S_ALPHA] - cmd[0]
    z1 = x[S_ALPHA + 1] - cmd[1]
    z2 = x[S_ALPHA + 2] - cmd[2]
    diag[G_E] = z0
    diag[G_E + 1] = z1
    diag[G_E + 2] = z2
    for i in range(3):
        base = 3 + 6 * i
        u_out[i] = (
            CP[i]
            + CP[base] * z0
            + CP[base + 1] * z1
            + CP[base + 2] * z2
            + CP[base + 3] * x[S_P]
            + CP[base + 4] * x[S_P + 1]
            + CP[base + 5] * x[S_P + 2]
        )
