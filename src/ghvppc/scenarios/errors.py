"""The error a scenario lookup, parse or validation raises (lowest module of the package)."""

from __future__ import annotations


class ScenarioError(ValueError):
    """A scenario could not be found, parsed or validated (the message is one line)."""


class ControllerError(ValueError):
    """Unknown controller, invalid controller parameters or a bad plugin spec (one line)."""
