"""The errors of the scenario layer: :class:`ScenarioError`, and the control layer's
:class:`~ghvppc.control.errors.ControllerError` (re-exported: a scenario names controllers)."""

from __future__ import annotations

from ghvppc.control.errors import ControllerError

__all__ = ["ControllerError", "ScenarioError"]


class ScenarioError(ValueError):
    """A scenario could not be found, parsed or validated (the message is one line)."""
