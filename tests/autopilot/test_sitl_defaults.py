"""What ``quad-autopilot`` fits by default: a position sensor (every SITL has GPS); the paper's sensors on request."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as M

from autopilot.sitl.cli import build_quad_autopilot_parser, build_quad_sim_parser, fitted_sensors
from autopilot.autopilot import AutopilotOptions
from tests.autopilot.flight import Flight

POSITION_BITS = M.MAV_SYS_STATUS_SENSOR_GPS  # the position sensor reports as a GPS


@pytest.mark.parametrize(("argv", "position", "barometer"), [
    ([], True, True),
    (["--position-sensor"], True, True),  # old command lines keep working
    (["--no-position-sensor"], False, True),
    (["--no-barometer"], True, False),
    (["--paper-sensors"], False, False),
])  # fmt: skip
def test_quad_autopilot_fits_the_position_sensor_unless_told_the_papers_sensors(argv, position, barometer):
    fitted = fitted_sensors(build_quad_autopilot_parser().parse_args(argv))
    assert fitted == {"position_sensor": position, "barometer": barometer}


def test_position_sensor_options_exclude_each_other(capsys):
    with pytest.raises(SystemExit) as exc:
        build_quad_autopilot_parser().parse_args(["--position-sensor", "--paper-sensors"])
    assert exc.value.code == 2 and "not allowed with" in capsys.readouterr().err


def test_quad_sim_fly_keeps_the_papers_sensors():
    assert build_quad_sim_parser().parse_args(["fly"]).position_sensor is False


@pytest.mark.parametrize("fitted", [True, False])
def test_sys_status_reports_the_position_sensor_when_fitted(vehicle, fitted):
    f = Flight(vehicle, AutopilotOptions(position_sensor=fitted))
    f.run(3.0)  # the GPS bit is healthy once the estimator has settled (2 s), as MAVSDK's examples need
    status = f.last("SYS_STATUS")
    for field in ("present", "enabled", "health"):
        bits = getattr(status, f"onboard_control_sensors_{field}") & POSITION_BITS
        assert bits == (POSITION_BITS if fitted else 0), (field, hex(bits))
