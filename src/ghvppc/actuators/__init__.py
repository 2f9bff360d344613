"""Actuator models (amplitude- and rate-limited surfaces, optional servo dynamics).

The kernels load on first use (``ghvppc.actuators.layout`` imports without numba).
"""

from __future__ import annotations

from typing import Any

__all__ = ["actuator_rates", "actuator_sample", "clip"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from ghvppc.actuators import servo

        return getattr(servo, name)
    raise AttributeError(f"module 'ghvppc.actuators' has no attribute {name!r}")
