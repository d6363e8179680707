"""MAVSDK (native binding) doing what MAVSDK-Python's examples do, over real UDP, past their health gate.

One autopilot with the position sensor at ``--speedup 3``; the tests run in
file order: the gate of every flying example (global position and home),
geofence and rally uploads (``geofence.py``, ``mission_import.py``), failure
injection's parameter and command (``failure_injection.py``), then one flight: takeoff, a goto with an
AMSL altitude (``goto.py``), an orbit (``do_orbit.py``), body-frame offboard
velocity (``offboard_velocity_body.py``) and a land after it.  Judged by the
vehicle's reported state; every wait is bounded in wall-clock seconds.
"""

from __future__ import annotations

import math
import time

import pytest

mavsdk = pytest.importorskip("mavsdk", minversion="4.0")

from mavsdk.plugins.action import Action, OrbitYawBehavior  # noqa: E402
from mavsdk.plugins.failure import Failure, FailureError, FailureResult, FailureType, FailureUnit  # noqa: E402
from mavsdk.plugins.geofence import Circle, FenceType, Geofence, GeofenceData, Point, Polygon  # noqa: E402
from mavsdk.plugins.mission_raw import MissionItem as RawItem  # noqa: E402
from mavsdk.plugins.mission_raw import MissionRaw  # noqa: E402
from mavsdk.plugins.offboard import Offboard, VelocityBodyYawspeed  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode  # noqa: E402

from autopilot.wire._dialect import mavlink as M  # noqa: E402
from tests.autopilot.test_mavsdk import EARTH_M_PER_DEG, HOME, Drone  # noqa: E402

pytestmark = pytest.mark.e2e  # real processes (see pyproject's markers): quad-autopilot and MAVSDK


@pytest.fixture(scope="module")
def drone(tmp_path_factory):
    d = Drone(tmp_path_factory.mktemp("mavsdk_nav"))
    d.action = Action(d.system)
    d.geofence = Geofence(d.system)
    d.raw = MissionRaw(d.system)
    d.failure = Failure(d.system)
    d.offboard = Offboard(d.system)
    try:
        yield d
    finally:
        d.close()


def north_east(drone) -> tuple[float, float]:
    p = drone.telemetry.position_velocity_ned().position
    return p.north_m, p.east_m


def latlon(north_m: float, east_m: float) -> tuple[float, float]:
    return (HOME[0] + north_m / EARTH_M_PER_DEG,
            HOME[1] + east_m / (EARTH_M_PER_DEG * math.cos(math.radians(HOME[0]))))  # fmt: skip


def test_the_examples_health_gate_opens(drone):
    h = drone.wait(lambda: (h := drone.telemetry.health()).is_global_position_ok and h.is_home_position_ok and h,
                   60.0, "global position and home ok")  # fmt: skip
    assert h.is_local_position_ok


def test_geofence_upload_as_the_example_sends_it(drone):
    d = 0.001  # about 110 m: the flights below stay inside
    square = [Point(HOME[0] + a * d, HOME[1] + b * d) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    keep_out = Circle(Point(*latlon(-30.0, 0.0)), 5.0, FenceType.EXCLUSION)  # away from the flights below
    drone.geofence.upload_geofence(GeofenceData([Polygon(square, FenceType.INCLUSION)], [keep_out]))
    back = drone.geofence.download_geofence()
    assert len(back.polygons) == 1 and len(back.polygons[0].points) == 4
    assert len(back.circles) == 1 and back.circles[0].radius == pytest.approx(5.0)
    assert drone.telemetry.health().is_global_position_ok


def test_a_mission_into_the_keep_out_circle_is_stored_but_not_started(drone):
    """PX4's navigator: the upload succeeds, "Geofence violation for waypoint N", Mission mode refused."""
    from mavsdk.plugins.mission import MissionError, MissionPlan

    from tests.autopilot.test_mavsdk import local_to_mission_item

    texts: list[str] = []
    handle = drone.telemetry.subscribe_status_text(lambda st, _ud: texts.append(st.text))
    try:
        drone.mission.upload_mission(MissionPlan([local_to_mission_item(5.0, 0.0, 3.0),
                                                  local_to_mission_item(-30.0, 0.0, 3.0)]))  # fmt: skip
        drone.wait(lambda: any("Geofence violation for waypoint" in t for t in texts), 10.0, "the geofence verdict")
        assert len(drone.mission.download_mission().mission_items) == 2  # stored, as PX4 stores it
        with pytest.raises(MissionError):
            drone.mission.start_mission()
        drone.wait(lambda: any("Switching to Mission is currently not available" in t for t in texts), 10.0,
                   "the refusal's reason")  # fmt: skip
        assert drone.telemetry.flight_mode() != FlightMode.MISSION
    finally:
        drone.telemetry.unsubscribe_status_text(handle)
        drone.mission.clear_mission()


def test_rally_points_upload_and_download(drone):
    lat, lon = latlon(30.0, 0.0)
    item = RawItem(0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_RALLY_POINT, 0, 1, 0, 0, 0, 0,
                   int(lat * 1e7), int(lon * 1e7), 0.0, M.MAV_MISSION_TYPE_RALLY)  # fmt: skip
    drone.raw.upload_rally_points([item])
    back = drone.raw.download_rallypoints()
    assert len(back) == 1 and back[0].command == M.MAV_CMD_NAV_RALLY_POINT and back[0].x == int(lat * 1e7)


def test_failure_injection_needs_its_parameter(drone):
    with pytest.raises(FailureError):
        drone.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, 0)  # SYS_FAILURE_EN 0: denied
    drone.param.set_param_int("SYS_FAILURE_EN", 1)
    # a Failure plugin made now reads SYS_FAILURE_EN = 1 (MAVSDK 4.1's made earlier did not see the change)
    drone.failure = Failure(drone.system)
    assert drone.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, 0) == FailureResult.SUCCESS
    with pytest.raises(FailureError):
        drone.failure.inject(FailureUnit.SENSOR_BARO, FailureType.GARBAGE, 0)  # not simulated: unsupported
    drone.param.set_param_int("SYS_FAILURE_EN", 0)


def test_log_entries_end_at_once_with_no_log_files(drone):
    """``logfile_download.py``: the vehicle keeps no onboard logs; MAVSDK hears so (NO_LOGFILES, not its timeout:
    the vehicle answers the request with an empty list)."""
    from mavsdk.plugins.log_files import LogFiles, LogFilesError, LogFilesResult

    with pytest.raises(LogFilesError) as err:
        LogFiles(drone.system).get_entries()
    assert err.value.result == LogFilesResult.NO_LOGFILES


def test_mavlink_direct_delivers_attitude_with_its_fields(drone):
    """``mavlink_direct_receive.py``: ATTITUDE as JSON with every field of its definition."""
    import json

    from mavsdk.plugins.mavlink_direct import MavlinkDirect

    direct, got = MavlinkDirect(drone.system), []
    handle = direct.subscribe_message("ATTITUDE", lambda message, _ud: got.append(message))
    try:
        drone.wait(lambda: got, 10.0, "an ATTITUDE")
    finally:
        direct.unsubscribe_message(handle)
    fields = json.loads(got[0].fields_json)
    assert {"time_boot_ms", "roll", "pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed"} <= set(fields)


def test_takeoff_and_goto_with_an_amsl_altitude(drone):
    drone.action.arm()
    drone.action.takeoff()
    drone.wait(lambda: drone.telemetry.flight_mode() == FlightMode.HOLD, 40.0, "HOLD after takeoff")
    home_amsl = drone.telemetry.home().absolute_altitude_m
    lat, lon = latlon(6.0, 0.0)
    drone.action.goto_location(lat, lon, home_amsl + 4.0, 0.0)
    drone.wait(lambda: abs(north_east(drone)[0] - 6.0) < 0.6
               and abs(drone.telemetry.position().relative_altitude_m - 4.0) < 0.3, 40.0, "at the goto target")  # fmt: skip


def test_do_orbit_circles(drone):
    # from a settled hover at the last test's goto target (on the circle): still moving, the entry's overshoot is
    # the previous manoeuvre's, not the orbit's (2.88 m seen when the goto was still arriving at 1 m/s)
    drone.wait(lambda: math.hypot(*(lambda v: (v.north_m_s, v.east_m_s, v.down_m_s))(
        drone.telemetry.position_velocity_ned().velocity)) < 0.1 and abs(north_east(drone)[0] - 6.0) < 0.2,
        40.0, "settled at the goto target")  # fmt: skip
    home_amsl = drone.telemetry.home().absolute_altitude_m
    lat, lon = latlon(10.0, 0.0)  # centre 4 m north of the vehicle
    drone.action.do_orbit(4.0, 1.5, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER, lat, lon, home_amsl + 4.0)
    deadline = time.monotonic() + 120.0
    radii, easts = [], []
    while time.monotonic() < deadline and not (easts and min(easts) < -2.5 and max(easts) > 2.5):
        n, e = north_east(drone)
        radii.append(math.hypot(n - 10.0, e))
        easts.append(e)
        time.sleep(0.1)
    assert easts and min(easts) < -2.5 and max(easts) > 2.5, "did not go round both sides of the centre"
    assert 3.0 < min(radii) and max(radii) < 5.0, (min(radii), max(radii))  # on the 4 m circle (3.197 m measured)
    assert abs(drone.telemetry.position().relative_altitude_m - 4.0) < 0.4


def test_offboard_body_velocity_then_land(drone):
    drone.action.hold()
    drone.wait(lambda: drone.telemetry.flight_mode() == FlightMode.HOLD, 10.0, "HOLD")
    heading = math.radians(drone.telemetry.heading().heading_deg)
    n0, e0 = north_east(drone)
    drone.offboard.set_velocity_body(VelocityBodyYawspeed(1.0, 0.0, 0.0, 0.0))
    drone.offboard.start()
    drone.wait(lambda: math.hypot(north_east(drone)[0] - n0, north_east(drone)[1] - e0) > 3.0, 30.0, "moved 3 m")
    n1, e1 = north_east(drone)
    course = math.atan2(e1 - e0, n1 - n0)
    assert abs(math.remainder(course - heading, 2 * math.pi)) < 0.35  # forward = the nose's heading
    drone.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
    drone.offboard.stop()
    drone.action.land()  # after offboard: accepted
    drone.wait(lambda: not drone.telemetry.armed(), 90.0, "landed and disarmed")
