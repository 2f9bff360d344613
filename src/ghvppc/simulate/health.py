"""The health-limit vector of the compiled loop: divergence limits and the aero-fit range.

Declared once (:mod:`ghvppc._layout`); the constant block is written by
``python tools/layouts.py``.  SI, except the polynomials' own alpha argument.
"""

from __future__ import annotations

import numpy as np

from ghvppc._layout import Layout, entry
from ghvppc.aero.kernels import RAD2DEG

HEALTH = Layout(
    "health limits",
    [
        entry("H_MAX_ALPHA", "max_alpha", "rad", "|alpha| above this: diverged"),
        entry("H_MAX_BETA", "max_beta", "rad", "|beta| above this: diverged"),
        entry("H_MAX_RATE", "max_rate", "rad/s", "|p|, |q| or |r| above this: diverged"),
        entry("H_MIN_V", "min_velocity", "m/s", "airspeed below this: diverged"),
        entry("H_MIN_H", "min_altitude", "m", "altitude below this: diverged"),
        entry("H_MAX_H", "max_altitude", "m", "altitude above this: diverged"),
        entry("H_MACH_LO", "mach_lo", "1", "aero fit valid from this Mach (validity flag)"),
        entry("H_MACH_HI", "mach_hi", "1", "aero fit valid up to this Mach (validity flag)"),
        entry(
            "H_ALPHA_POLY_LO",
            "alpha_poly_lo",
            "deg (polynomial argument)",
            "aero fit valid from this polynomial alpha argument (validity flag)",
        ),
        entry(
            "H_ALPHA_POLY_HI",
            "alpha_poly_hi",
            "deg (polynomial argument)",
            "aero fit valid up to this polynomial alpha argument (validity flag)",
        ),
    ],
    size_const="N_HEALTH",
)
# <layout HEALTH>
H_MAX_ALPHA = 0  # max_alpha [rad]
H_MAX_BETA = 1  # max_beta [rad]
H_MAX_RATE = 2  # max_rate [rad/s]
H_MIN_V = 3  # min_velocity [m/s]
H_MIN_H = 4  # min_altitude [m]
H_MAX_H = 5  # max_altitude [m]
H_MACH_LO = 6  # mach_lo [1]
H_MACH_HI = 7  # mach_hi [1]
H_ALPHA_POLY_LO = 8  # alpha_poly_lo [deg (polynomial argument)]
H_ALPHA_POLY_HI = 9  # alpha_poly_hi [deg (polynomial argument)]
N_HEALTH = 10  # floats in health limits
# </layout>
HEALTH.verify(globals())


def default_health(
    max_alpha_deg: float = 60.0,
    max_beta_deg: float = 30.0,
    max_rate: float = 5.0,
    min_velocity: float = 500.0,
    min_altitude: float = 0.0,
    max_altitude: float = 86000.0,
    mach_range: tuple[float, float] = (4.0, 24.0),
    alpha_poly_range: tuple[float, float] = (0.0, 12.0),
) -> np.ndarray:
    """Health/validity limits vector (SI; alpha_poly in the polynomials' unit)."""
    return HEALTH.pack(
        {
            "max_alpha": max_alpha_deg / RAD2DEG,
            "max_beta": max_beta_deg / RAD2DEG,
            "max_rate": max_rate,
            "min_velocity": min_velocity,
            "min_altitude": min_altitude,
            "max_altitude": max_altitude,
            "mach_lo": mach_range[0],
            "mach_hi": mach_range[1],
            "alpha_poly_lo": alpha_poly_range[0],
            "alpha_poly_hi": alpha_poly_range[1],
        }
    )
