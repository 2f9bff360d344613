"""Argument checks of the public functions: one-line ``TypeError``/``ValueError`` naming the
parameter and the allowed range."""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["finite_array", "integer", "real"]


def _range_text(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    if low is None and high is None:
        return "finite"
    lo = "" if low is None else f"{'>' if low_open else '>='} {low:g}"
    hi = "" if high is None else f"{'<' if high_open else '<='} {high:g}"
    return " and ".join(p for p in (lo, hi) if p)


def real(
    name: str,
    value: Any,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
    unit: str = "",
) -> float:
    """``value`` as a finite float within the bounds, else a one-line error naming ``name``."""
    rng = _range_text(low, high, low_open, high_open)
    u = f" {unit}" if unit else ""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "fiu":
            value = value.item()
        else:
            kind = "an array" if np.ndim(value) > 0 else type(value).__name__
            raise TypeError(f"{name} must be a real number ({rng}{u}), got {kind}")
    v = float(value)
    bad = not math.isfinite(v)
    bad = bad or (low is not None and (v <= low if low_open else v < low))
    bad = bad or (high is not None and (v >= high if high_open else v > high))
    if bad:
        raise ValueError(f"{name} must be finite and {rng}{u}, got {value!r}")
    return v


def integer(name: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int within ``[low, high]`` (booleans refused)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}")
    v = int(value)
    if (low is not None and v < low) or (high is not None and v > high):
        rng = _range_text(low, high, False, False)
        raise ValueError(f"{name} must be an integer {rng}, got {v}")
    return v


def finite_array(name: str, value: Any, low: float | None = None, *, low_open: bool = False
                 ) -> NDArray[np.float64]:  # fmt: skip
    """``value`` as a float64 array with every element finite (and above ``low``)."""
    if value is None or isinstance(value, str | bytes):
        raise TypeError(
            f"{name} must be a number or an array of numbers, got {type(value).__name__}"
        )
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(
            f"{name} must be a number or an array of numbers, got {type(value).__name__}"
        ) from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    if low is not None and np.any(arr <= low if low_open else arr < low):
        op = ">" if low_open else ">="
        raise ValueError(f"{name} must be {op} {low:g}")
    return arr
