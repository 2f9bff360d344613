"""ghvppc: prescribed-performance attitude control of the winged-cone hypersonic vehicle.

Importing the package is cheap: heavy sub-packages (numba kernels, matplotlib,
dask) load only when first used.  It has no side effects on your process: no
environment variable is set and no folder is created or deleted (where compiled
kernels are cached: :mod:`ghvppc._jitcache`).
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

__all__ = ["__version__", "aero", "linearize", "trim", "simulate"]


def __getattr__(name: str) -> Any:
    import importlib

    if name == "aero":
        return importlib.import_module("ghvppc.aero")
    if name == "trim":
        from ghvppc.vehicle.trim import trim

        return trim
    if name == "linearize":
        from ghvppc.vehicle.linearize import linearize

        return linearize
    if name == "simulate":
        # the callable package (the same object however ghvppc.simulate.* was imported)
        return importlib.import_module("ghvppc.simulate")
    raise AttributeError(f"module 'ghvppc' has no attribute {name!r}")
