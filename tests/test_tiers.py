"""The fast tier stays fast: a test not marked ``e2e`` cannot start ``quad-autopilot``."""

from __future__ import annotations

import pytest

from tests.processes import AutopilotSubprocess


def test_an_unmarked_test_starting_an_autopilot_fails_at_once(tmp_path):
    with pytest.raises(AssertionError, match="not marked e2e"):
        AutopilotSubprocess(tmp_path, 9)
    assert not (tmp_path / "autopilot.stderr").exists()  # refused before anything started


def test_the_longest_files_handed_out_first_exist_and_lead_the_collection(request):
    from pathlib import Path

    from tests.conftest import LONGEST_FIRST

    root = Path(__file__).resolve().parent.parent
    assert all((root / path).is_file() for path in LONGEST_FIRST), LONGEST_FIRST
    files = list(dict.fromkeys(item.nodeid.split("::", 1)[0] for item in request.session.items))
    present = [p for p in LONGEST_FIRST if p in files]
    assert files[: len(present)] == present
