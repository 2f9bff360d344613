"""Explicit Runge-Kutta methods as data (Butcher tableaus)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class ButcherTableau:
    """An explicit Runge-Kutta method ``(A, b, c)`` and its order."""

    name: str
    A: NDArray[np.float64]
    b: NDArray[np.float64]
    c: NDArray[np.float64]
    order: int

    @property
    def stages(self) -> int:
        """Number of stages."""
        return int(self.b.shape[0])


def _t(
    name: str, A: list[list[float]], b: list[float], c: list[float], order: int
) -> ButcherTableau:
    return ButcherTableau(name, np.array(A, dtype=np.float64), np.array(b), np.array(c), order)


RK4 = _t(
    "rk4",
    [[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1, 0]],
    [1 / 6, 1 / 3, 1 / 3, 1 / 6],
    [0, 0.5, 0.5, 1],
    4,
)
RK38 = _t(
    "rk38",
    [[0, 0, 0, 0], [1 / 3, 0, 0, 0], [-1 / 3, 1, 0, 0], [1, -1, 1, 0]],
    [1 / 8, 3 / 8, 3 / 8, 1 / 8],
    [0, 1 / 3, 2 / 3, 1],
    4,
)
HEUN = _t("heun", [[0, 0], [1, 0]], [0.5, 0.5], [0, 1], 2)
EULER = _t("euler", [[0]], [1], [0], 1)

TABLEAUS: dict[str, ButcherTableau] = {t.name: t for t in (RK4, RK38, HEUN, EULER)}


def get_tableau(name: str) -> ButcherTableau:
    """Look a method up by name (``rk4`` is the paper's and the default)."""
    try:
        return TABLEAUS[name]
    except KeyError:
        from ghvppc._validation import closest

        hint = closest(str(name), TABLEAUS)
        allowed = ", ".join(TABLEAUS)
        raise ValueError(f"unknown integrator {name!r}{hint} (allowed: {allowed})") from None
