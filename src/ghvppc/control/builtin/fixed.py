"""Fixed gain: ``u = u0 + G z`` with ``z = [e_alpha, e_beta, e_mu, p, q, r]``.

Kernel :func:`ghvppc.control.fixed.fixed_step`.  Not a registry name of its own: the
``lqr`` baseline (:mod:`ghvppc.scenarios.controllers`) designs its gains, fixed-gain
campaign cases and plant-only benchmarks (zero gains: the surfaces hold zero) use it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ghvppc._jit import njit
from ghvppc.control.fixed import N_FIXED_PARAMS, N_Z, fixed_step, pack_fixed

__all__ = ["FixedGain"]


@njit(cache=True, inline="always")
def reset(t, x, cmd, dt, CP, CS, MP):
    """Stateless: clear ``CS``."""
    for k in range(CS.shape[0]):
        CS[k] = 0.0


@njit(cache=True, inline="always")
def step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
    """The linear feedback at the measured state."""
    fixed_step(x, cmd, CP, u_out, diag)


class FixedGain:
    """Linear feedback with trim deflections ``u0`` (3,) and gains ``gains`` (3, 6).

    Parameters
    ----------
    u0 : array_like (3,), optional
        Trim deflections, rad (default zero).
    gains : array_like (3, 6), optional
        Gain matrix (default zero: the surfaces hold ``u0``).
    name : str
        Display name (``lqr`` for the LQR baseline).
    """

    description = "fixed-gain linear feedback u = u0 + G z"
    state_size = 1
    is_ppc = False
    style: dict[str, Any] = {}
    reset = staticmethod(reset)
    step = staticmethod(step)

    def __init__(
        self, u0: ArrayLike | None = None, gains: ArrayLike | None = None, name: str = "fixed"
    ) -> None:
        u = np.zeros(3) if u0 is None else np.asarray(u0, dtype=np.float64)
        g = np.zeros((3, N_Z)) if gains is None else np.asarray(gains, dtype=np.float64)
        self.CP = pack_fixed(u, g)
        self.name = name

    @classmethod
    def from_packed(cls, CP: ArrayLike, name: str = "fixed") -> FixedGain:
        """From a packed ``CP`` (``N_FIXED_PARAMS`` values)."""
        cp = np.ascontiguousarray(CP, dtype=np.float64)
        if cp.shape != (N_FIXED_PARAMS,):
            raise ValueError(f"CP must have {N_FIXED_PARAMS} values, got shape {cp.shape}")
        out = cls(name=name)
        out.CP = cp.copy()
        return out

    def pack(self) -> NDArray[np.float64]:
        """The packed ``CP`` (``u0`` then ``G`` row-major)."""
        return self.CP
