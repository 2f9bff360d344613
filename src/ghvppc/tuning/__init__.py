"""Seeded, resumable controller tuning (Optuna) and the equal-budget benchmark.

``ghvppc tune`` and ``ghvppc benchmark`` (:mod:`ghvppc.tuning.cli`) call
:func:`ghvppc.tuning.study.tune` and :func:`ghvppc.tuning.benchmark.benchmark`;
the objectives are in :mod:`ghvppc.tuning.objectives` and ``docs/tuning.md``.
Importing this package does not import Optuna.
"""

from __future__ import annotations

__all__: list[str] = []
