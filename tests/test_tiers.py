"""The fast tier stays fast: a test not marked ``e2e`` cannot start ``quad-autopilot``."""

from __future__ import annotations

import pytest

from tests.processes import AutopilotSubprocess


def test_an_unmarked_test_starting_an_autopilot_fails_at_once(tmp_path):
    with pytest.raises(AssertionError, match="not marked e2e"):
        AutopilotSubprocess(tmp_path, 9)
    assert not (tmp_path / "autopilot.stderr").exists()  # refused before anything started
