"""Shared fixtures and test settings."""

from __future__ import annotations

import os
import tempfile

os.environ.setdefault("MAVLINK20", "1")  # before any pymavlink import
os.environ.setdefault("TEXTUAL_ANIMATIONS", "none")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: threads only cost
# quad-autopilot keeps its parameters under $XDG_STATE_HOME by default: never the user's real home in tests
# (every process a test starts inherits this; AutopilotSubprocess also gives each process its own --state-dir)
os.environ["XDG_STATE_HOME"] = tempfile.mkdtemp(prefix="quadpilot-test-state-")

import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

from sim.params import load_vehicle  # noqa: E402

# Shared, noisy machines: no per-example deadlines (they flake, they test nothing).
# The suite is deterministic (the same examples on every run and machine, so CI never fails on a new random
# draw); `HYPOTHESIS_PROFILE=explore python -m pytest` searches afresh with more examples, to find new bugs.
settings.register_profile("quadpilot", deadline=None, print_blob=True, derandomize=True)
settings.register_profile("explore", deadline=None, print_blob=True, max_examples=1000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "quadpilot"))


@pytest.fixture(scope="session")
def vehicle():
    """The default vehicle (OS4-like)."""
    return load_vehicle("default")


def pytest_collection_modifyitems(config, items):
    """Every end-to-end test (marked ``e2e``) asks for the warm-up first; the fast tier never pays it."""
    for item in items:
        if item.get_closest_marker("e2e") is not None and "warm_numba_cache" not in item.fixturenames:
            item.fixturenames.insert(0, "warm_numba_cache")  # session scope: set up before any module's processes


@pytest.fixture(scope="session")
def warm_numba_cache():
    """Compile every numba kernel once, before any test starts an autopilot subprocess.

    On a fresh clone the on-disk cache is empty: a subprocess would otherwise
    spend its first tens of seconds compiling while a test waits for it.  The
    warm-up is ``quad-autopilot``'s own (`autopilot.sitl.warmup.warm_up`); with a
    warm cache it only loads the kernels.  Only ``e2e`` tests request it (see
    `pytest_collection_modifyitems`): an in-process test compiles what it flies.
    """
    from autopilot.sitl.warmup import warm_up

    warm_up(say=lambda text: print(f"\nquadpilot tests: {text}", flush=True))
