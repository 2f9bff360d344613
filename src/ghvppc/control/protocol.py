"""Protocol for user-written Python controllers, and a reference implementation.

A Python controller runs through the same simulation entry point as the compiled
ones (:func:`ghvppc.simulate.engine.run` with ``python_controller=...``, or
:func:`ghvppc.simulate.python_loop.run_python_controller` directly): the loop is the
same step sequence as :func:`ghvppc.simulate.loop.run_loop`, only the controller
sample is a Python call (slower, ~tens of microseconds per step).

The controller sees the measured state and the *prefiltered* command; it returns
the three deflection commands (rad) and optionally a diagnostics vector in the
layout of :mod:`ghvppc.control.diagnostics` (shorter vectors are zero-padded).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ghvppc.control.diagnostics import G_E
from ghvppc.control.fixed import (
    FP_GAIN,
    FP_U0,
    N_Z,
    Z_E_ALPHA,
    Z_E_BETA,
    Z_E_MU,
    Z_P,
    Z_Q,
    Z_R,
    pack_fixed,
)
from ghvppc.vehicle.layout import S_ALPHA, S_BETA, S_MU, S_P, S_Q, S_R

__all__ = ["Controller", "FixedGainController"]

FloatArray = NDArray[np.float64]


@runtime_checkable
class Controller(Protocol):
    """What a user-written controller provides."""

    def reset(self, t: float, x: FloatArray, cmd: FloatArray) -> None:
        """Start of a run at time ``t`` with state ``x`` and the filtered command ``cmd``."""
        ...

    def step(
        self, t: float, x: FloatArray, cmd: FloatArray, cmd_dot: FloatArray
    ) -> tuple[ArrayLike, ArrayLike | None]:
        """One sample: return ``(u, diag)``; ``u`` (3,) in rad, ``diag`` or ``None``.

        Parameters
        ----------
        t : float
            Time, s.
        x : ndarray (18,)
            Measured state (do not modify).
        cmd, cmd_dot : ndarray (3,)
            Prefiltered command ``[alpha_d, beta_d, mu_d]`` and its derivative.
        """
        ...


class FixedGainController:
    """Python re-implementation of the compiled fixed-gain controller (``KIND_FIXED``).

    ``u = u0 + G z`` with ``z = [e_alpha, e_beta, e_mu, p, q, r]``; evaluated in the
    same order of operations as :func:`ghvppc.control.fixed.fixed_step`, so its results
    are bit-identical to the compiled path (a test checks this).

    Parameters
    ----------
    u0 : array_like (3,)
        Trim deflections, rad.
    gains : array_like (3, 6)
        Gain matrix.
    """

    def __init__(self, u0: ArrayLike, gains: ArrayLike) -> None:
        self.CP = pack_fixed(np.asarray(u0, dtype=np.float64), np.asarray(gains, dtype=np.float64))

    def reset(self, t: float, x: FloatArray, cmd: FloatArray) -> None:
        """Nothing to initialise (stateless)."""

    def step(
        self, t: float, x: FloatArray, cmd: FloatArray, cmd_dot: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Linear feedback at ``(x, cmd)``; diagnostics hold the errors."""
        cp = self.CP
        z0 = float(x[S_ALPHA]) - float(cmd[0])
        z1 = float(x[S_BETA]) - float(cmd[1])
        z2 = float(x[S_MU]) - float(cmd[2])
        p = float(x[S_P])
        q = float(x[S_Q])
        r = float(x[S_R])
        u = np.empty(3)
        for i in range(3):
            b = FP_GAIN + N_Z * i
            u[i] = (
                float(cp[FP_U0 + i])
                + float(cp[b + Z_E_ALPHA]) * z0
                + float(cp[b + Z_E_BETA]) * z1
                + float(cp[b + Z_E_MU]) * z2
                + float(cp[b + Z_P]) * p
                + float(cp[b + Z_Q]) * q
                + float(cp[b + Z_R]) * r
            )
        diag = np.zeros(G_E + 3)
        diag[G_E : G_E + 3] = (z0, z1, z2)
        return u, diag
