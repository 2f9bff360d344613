"""Static pitch-trim demand along a scenario's command profile under eq. (28).

At each time ``t`` the symmetric elevon deflection ``delta_e = delta_a = d`` (rudder 0)
that zeroes the pitch moment about the c.g. of the *perturbed* true plant at the
commanded angle of attack, p = q = r = 0 and beta = 0, at the scenario's initial
flight condition (V0, h0, so Mach fixed)::

    Cm (1 + D_m(t)) + (x_cg / c) [CD (1 + D_D(t)) sin(alpha_c) + CL (1 + D_L(t)) cos(alpha_c)] = 0

with ``D_i(t) = c_i + s a_i sum_k sin(w_k t + phi_i)`` (eq. 28; ``s`` the amplitude
scale, 1 = the scenario's amplitude).  With beta = 0 and equal elevons the rolling and
yawing moments vanish by symmetry, so this is the full moment trim of the perturbed
plant.  Where ``|d|`` exceeds the amplitude limit no controller can hold the command
statically; the dynamic demand (rates, the prefilter) comes on top.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["TrimDemand", "trim_demand"]

_W = (0.5, 1.0, 1.5, 2.0)
_ITER = 52


@dataclass(frozen=True)
class TrimDemand:
    """Static trim demand along a command profile.

    Attributes
    ----------
    t : ndarray
        Times, s.
    alpha_cmd : ndarray
        Raw commanded angle of attack, rad.
    delta : ndarray
        Trim deflection of each elevon, rad (NaN where no trim exists in +-40 deg).
    delta_m, delta_l, delta_d : ndarray
        The perturbations ``D_m, D_L, D_D`` used.
    scale : float
        Amplitude scale of eq. (28) (1 = the scenario's).
    mach : float
        Mach number of the fixed flight condition.
    """

    t: NDArray[np.float64]
    alpha_cmd: NDArray[np.float64]
    delta: NDArray[np.float64]
    delta_m: NDArray[np.float64]
    delta_l: NDArray[np.float64]
    delta_d: NDArray[np.float64]
    scale: float
    mach: float

    def peak(self) -> tuple[float, float]:
        """``(max |delta| in rad, time of it in s)``; NaN entries count as infinite."""
        mag = np.where(np.isfinite(self.delta), np.abs(self.delta), np.inf)
        k = int(np.argmax(mag))
        return float(mag[k]), float(self.t[k])


def _perturbation(p: Any, t: NDArray[np.float64], scale: float) -> NDArray[np.float64]:
    s = sum(np.sin(w * t + p.phase) for w in _W)
    return p.constant + scale * p.amplitude * s


def trim_demand(
    scenario: Any = "paper-reentry",
    scale: float = 1.0,
    times: Sequence[float] | NDArray[np.float64] | None = None,
) -> TrimDemand:
    """Static pitch-trim demand of a scenario's true plant along its alpha command.

    Parameters
    ----------
    scenario : str, Scenario or mapping
        Scenario (default ``paper-reentry``); its plant's aero variant, vehicle and
        eq. (28) perturbations of CD, CL, Cm are used.
    scale : float
        Multiplies every perturbation amplitude (0 to 1 spans 0 to 100 % of the
        scenario's; the constant parts are kept).
    times : sequence of float, optional
        Evaluation times, s (default every 0.05 s over the scenario's duration).

    Returns
    -------
    TrimDemand

    Raises
    ------
    ValueError
        Scale outside [0, 2], non-finite times, or a non-zero beta command.
    """
    from ghvppc.aero.api import coefficients
    from ghvppc.atmosphere.us76 import density_and_sound_speed
    from ghvppc.scenarios.loader import load_scenario

    if not (math.isfinite(scale) and 0.0 <= scale <= 2.0):
        raise ValueError(f"scale must be in [0, 2], got {scale}")
    sc = load_scenario(scenario)
    if any(v != 0.0 for _t, v in sc.commands.channel("beta")):
        raise ValueError("trim_demand assumes beta_cmd = 0 (symmetric elevons)")
    if times is None:
        t = np.arange(0.0, sc.duration + 1e-9, 0.05)
    else:
        t = np.asarray(times, dtype=np.float64).ravel()
        if t.size == 0 or not np.all(np.isfinite(t)):
            raise ValueError("times must be a non-empty array of finite values")
    v0 = float(sc.initial.V)
    _rho, a_sound = density_and_sound_speed(float(sc.initial.h))
    mach = v0 / a_sound
    u = sc.plant.uncertainty
    dm, dl, dd = (_perturbation(getattr(u, k), t, scale) for k in ("Cm", "CL", "CD"))
    veh = sc.plant.vehicle
    kx = veh.x_cg / veh.c
    variant = sc.plant.aero_variant
    alpha = np.radians([sc.commands.value_deg("alpha", float(tt)) for tt in t])
    sa, ca = np.sin(alpha), np.cos(alpha)
    zero = np.zeros_like(t)

    def moment(d: NDArray[np.float64]) -> NDArray[np.float64]:
        c = coefficients(np.full_like(t, mach), alpha, zero, d, d, zero, zero, zero, zero,
                         np.full_like(t, v0), variant=variant)  # fmt: skip
        cm, cd, cl = c["Cm"], c["CD"], c["CL"]
        return cm * (1 + dm) + kx * (cd * (1 + dd) * sa + cl * (1 + dl) * ca)  # type: ignore[no-any-return]

    # vectorised bisection on [-0.7, 0.7] rad (+-40 deg): 1.4 / 2**_ITER < 1e-15 rad
    lo = np.full_like(t, -0.7)
    hi = np.full_like(t, 0.7)
    f_lo = moment(lo)
    bracket = np.sign(f_lo) * np.sign(moment(hi)) <= 0.0
    for _ in range(_ITER):
        mid = 0.5 * (lo + hi)
        f_mid = moment(mid)
        left = np.sign(f_mid) * np.sign(f_lo) <= 0.0
        hi = np.where(left, mid, hi)
        lo = np.where(left, lo, mid)
        f_lo = np.where(left, f_lo, f_mid)
    out = np.where(bracket, 0.5 * (lo + hi), np.nan)
    return TrimDemand(t=t, alpha_cmd=alpha, delta=out, delta_m=dm, delta_l=dl, delta_d=dd,
                      scale=float(scale), mach=float(mach))  # fmt: skip
