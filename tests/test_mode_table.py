"""The one PX4 mode table (autopilot.wire.modes): both ends read it, and name every mode alike."""

from __future__ import annotations

import pytest

from autopilot.flight.modes import Mode, mode_from_px4, px4_custom_mode
from autopilot.wire import modes as wire_modes
from autopilot.wire._dialect import mavlink as M
from groundstation.modes import mode_name, set_mode_params

FLAG = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
#: What the ground station (and PX4, QGroundControl, MAVProxy) calls each of the autopilot's modes.
GROUND_NAME = {
    Mode.MANUAL: "MANUAL", Mode.ALTCTL: "ALTCTL", Mode.POSCTL: "POSCTL", Mode.OFFBOARD: "OFFBOARD",
    Mode.TAKEOFF: "AUTO.TAKEOFF", Mode.LOITER: "AUTO.LOITER", Mode.MISSION: "AUTO.MISSION", Mode.RTL: "AUTO.RTL",
    Mode.LAND: "AUTO.LAND", Mode.FOLLOW: "AUTO.FOLLOW_TARGET",
    Mode.ORBIT: "POSCTL",  # POSCTL's ORBIT sub mode: PX4 ignores sub modes outside AUTO
}  # fmt: skip


def test_the_layout():
    assert wire_modes.px4_custom_mode(4, 3) == (4 << 16) | (3 << 24)
    assert wire_modes.px4_main_sub((4 << 16) | (6 << 24) | 0xBEEF) == (4, 6)
    for main, sub in wire_modes.PX4_MODES.values():
        assert wire_modes.px4_main_sub(wire_modes.px4_custom_mode(main, sub)) == (main, sub)


@pytest.mark.parametrize("mode", list(Mode))
def test_the_ground_station_names_every_mode_the_autopilot_reports(mode):
    assert mode_name(M.MAV_AUTOPILOT_PX4, FLAG, px4_custom_mode(mode)) == GROUND_NAME[mode]


@pytest.mark.parametrize("name", sorted(wire_modes.PX4_MODES))
def test_what_the_ground_station_sets_the_autopilot_flies_as_named(name):
    _, main, sub = set_mode_params(name, M.MAV_AUTOPILOT_PX4)
    mode = mode_from_px4(wire_modes.px4_custom_mode(int(main), int(sub)))
    if mode is not None:  # ACRO, AUTO.PRECLAND: modes the autopilot does not fly
        assert GROUND_NAME[mode] == name or (name, mode) in (("STABILIZED", Mode.MANUAL), ("AUTO.READY", Mode.LOITER))
