"""Shared fixtures."""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import pytest

from sim.params import load_vehicle


@pytest.fixture(scope="session")
def vehicle():
    """The default vehicle (OS4-like)."""
    return load_vehicle("default")

from hypothesis import settings

# Shared, noisy machines: no per-example deadlines (they flake, they test nothing).
settings.register_profile("quadpilot", deadline=None, print_blob=True)
settings.load_profile("quadpilot")
