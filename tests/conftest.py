"""Shared fixtures and test settings."""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")  # before any pymavlink import
os.environ.setdefault("TEXTUAL_ANIMATIONS", "none")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: threads only cost

import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

from sim.params import load_vehicle  # noqa: E402

# Shared, noisy machines: no per-example deadlines (they flake, they test nothing).
settings.register_profile("quadpilot", deadline=None, print_blob=True)
settings.load_profile("quadpilot")


@pytest.fixture(scope="session")
def vehicle():
    """The default vehicle (OS4-like)."""
    return load_vehicle("default")
