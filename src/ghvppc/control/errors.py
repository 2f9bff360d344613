"""The error a controller lookup, load or parameter validation raises (one-line message)."""

from __future__ import annotations

__all__ = ["ControllerError"]


class ControllerError(ValueError):
    """Unknown controller, invalid controller parameters or a bad plugin spec (one line)."""
