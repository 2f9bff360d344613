"""The test suite's own rules (docs/testing.md) that a test can check."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings


def test_the_default_hypothesis_profile_is_deterministic_and_untimed():
    """The ``ci`` profile (conftest.py) replaces hypothesis's built-in one of that name:
    same examples every run, no database, no deadline, no wall-clock health check."""
    if os.environ.get("HYPOTHESIS_PROFILE", "ci") != "ci":
        pytest.skip("another hypothesis profile was asked for")
    for s in (settings.get_profile("ci"), settings.default):
        assert s.derandomize is True and s.database is None
        assert s.deadline is None
        assert HealthCheck.too_slow in s.suppress_health_check
