"""MAVSDK, the client library drone developers script with, flying our autopilot over real UDP.

MAVSDK (the native binding, ``pip install mavsdk`` >= 4) decodes any
non-ArduPilot autopilot with PX4's ``custom_mode`` layout, so these tests are
the proof that reporting PX4's mode numbers (autopilot/wire/modes.py) makes a real
third-party client name our modes right.  One autopilot with the position
sensor, at ``--speedup 3``, is shared by the module; the tests run in file
order: identity and parameters on the ground, then one flight (takeoff, a
three-waypoint mission with gimbal angles, camera actions and a loiter time
uploaded and downloaded by MAVSDK, its camera items reaching MAVSDK's CameraServer
(a camera component on its own port, as MAVSDK's camera-server example), return to launch,
auto-disarm).  MAVSDK's calls block in its own threads, with its own timeouts;
every loop here is bounded in wall-clock seconds.
"""

from __future__ import annotations

import math
import socket
import time

import pytest

mavsdk = pytest.importorskip("mavsdk", minversion="4.0")  # the native binding (the gRPC one is mavsdk_grpc)

from mavsdk import Autopilot, ComponentType, Configuration, Mavsdk, Vehicle  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.camera_server import CameraFeedback, CameraServer, CaptureInfo  # noqa: E402
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan  # noqa: E402
from mavsdk.plugins.param import Param  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry  # noqa: E402

from autopilot.parameters import SPECS  # noqa: E402
from autopilot.autopilot import AutopilotOptions  # noqa: E402
from tests.processes import START_TIMEOUT_S, AutopilotSubprocess  # noqa: E402

pytestmark = pytest.mark.e2e  # real processes (see pyproject's markers)

SPEEDUP = 3
HOME = AutopilotOptions().home  # lat deg, lon deg, ground AMSL m
EARTH_M_PER_DEG = 111_320.0  # flat-earth metres per degree of latitude, enough for a 3 m square


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:  # MAVSDK binds the port itself
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Camera:
    """MAVSDK's CameraServer as a MAVLink camera (component 100) on its own port, as its camera-server example."""

    def __init__(self):
        self.port = free_udp_port()
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.CAMERA))
        self.mavsdk.add_any_connection(f"udpin://127.0.0.1:{self.port}")
        self.server = CameraServer(self.mavsdk.server_component(0))
        self.events: list[str] = []
        self.server.subscribe_take_photo(self._take_photo, None)
        self.server.subscribe_start_video(lambda stream, user=None: self._video("start video"), None)
        self.server.subscribe_stop_video(lambda stream, user=None: self._video("stop video"), None)
        self.server.set_in_progress(False)

    def _take_photo(self, index, user_data=None):
        self.events.append("photo")
        info = CaptureInfo()
        info.index, info.is_success, info.time_utc_us = index, True, int(time.time() * 1e6)
        self.server.respond_take_photo(CameraFeedback.OK, info)

    def _video(self, what: str) -> None:
        self.events.append(what)
        (self.server.respond_start_video if what == "start video" else self.server.respond_stop_video)(
            CameraFeedback.OK)


class Drone:
    """An autopilot subprocess and MAVSDK's System for it, with its plugins; MAVSDK's camera server beside it."""

    def __init__(self, workdir, speedup: float = SPEEDUP):
        port = free_udp_port()
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        self.mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        self.camera = Camera()
        self.process = AutopilotSubprocess(workdir, port, "--position-sensor", "--mavlink",
                                           f"udpout:127.0.0.1:{self.camera.port}", speedup=speedup,
                                           log_dir=False)  # fmt: skip
        self.system = self.mavsdk.first_autopilot(START_TIMEOUT_S)
        if self.system is None:
            self.close()
            raise AssertionError(f"MAVSDK found no autopilot within {START_TIMEOUT_S} s: {self.process.stderr()}")
        self.telemetry = Telemetry(self.system)
        self.action = Action(self.system)
        self.mission = Mission(self.system)
        self.param = Param(self.system)

    def close(self) -> None:
        self.process.stop()
        self.mavsdk.destroy()
        self.camera.mavsdk.destroy()

    def wait(self, cond, timeout_s: float, what: str):
        """Poll ``cond()`` every 0.1 s until it is truthy; its value."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            value = cond()
            if value:
                return value
            time.sleep(0.1)
        raise AssertionError(f"{what} not within {timeout_s} s (mode {self.telemetry.flight_mode()!r})")


@pytest.fixture(scope="module")
def drone(tmp_path_factory):
    d = Drone(tmp_path_factory.mktemp("mavsdk"))
    try:
        yield d
    finally:
        d.close()


def local_to_mission_item(north_m: float, east_m: float, up_m: float, **extra) -> MissionItem:
    lat = HOME[0] + north_m / EARTH_M_PER_DEG
    lon = HOME[1] + east_m / (EARTH_M_PER_DEG * math.cos(math.radians(HOME[0])))
    return MissionItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=up_m, speed_m_s=1.0,
                       is_fly_through=False, acceptance_radius_m=0.5, **extra)  # fmt: skip


# ---------------------------------------------------------------------- on the ground
def test_mavsdk_sees_a_px4_multicopter(drone):
    assert drone.system.autopilot_type() == Autopilot.PX4
    assert drone.system.vehicle_type() == Vehicle.MULTICOPTER
    # our custom_mode decodes as a PX4 mode, and EXTENDED_SYS_STATE as a landed state (once they have come)
    drone.wait(lambda: drone.telemetry.flight_mode() != FlightMode.UNKNOWN, 10.0, "a known flight mode")
    drone.wait(lambda: drone.telemetry.landed_state() == LandedState.ON_GROUND, 10.0, "landed state ON_GROUND")
    assert not drone.telemetry.armed()


def test_mavsdk_reads_and_writes_parameters(drone):
    every = drone.param.get_all_params()
    names = {p.name for p in every.int_params} | {p.name for p in every.float_params}
    assert names == {spec.name for spec in SPECS}
    assert drone.param.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(2.5)
    drone.param.set_param_float("MIS_TAKEOFF_ALT", 3.0)
    assert drone.param.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(3.0)
    drone.param.set_param_int("SDRE_TILT_Q", 1)  # an INT32 under bytewise encoding
    assert drone.param.get_param_int("SDRE_TILT_Q") == 1
    drone.param.set_param_int("SDRE_TILT_Q", 0)
    assert drone.param.get_param_int("SDRE_TILT_Q") == 0


def test_mavsdk_is_told_at_once_that_a_parameter_does_not_exist(drone):
    """PX4 answers an unknown PARAM_SET / PARAM_REQUEST_READ with PARAM_ERROR; MAVSDK then fails at once
    with DOES_NOT_EXIST instead of retrying into a timeout."""
    for call in (lambda: drone.param.set_param_float("NO_SUCH_PARAM", 1.0),
                 lambda: drone.param.get_param_float("NO_SUCH_PARAM")):  # fmt: skip
        with pytest.raises(Exception, match="DOES_NOT_EXIST"):
            call()


def test_mavsdk_health_and_home(drone):
    health = drone.wait(lambda: (h := drone.telemetry.health()).is_armable and h, 30.0, "armable")
    assert health.is_gyrometer_calibration_ok and health.is_accelerometer_calibration_ok
    assert health.is_local_position_ok and health.is_home_position_ok
    home = drone.telemetry.home()
    assert home.latitude_deg == pytest.approx(HOME[0], abs=1e-7)
    assert home.longitude_deg == pytest.approx(HOME[1], abs=1e-7)
    assert home.absolute_altitude_m == pytest.approx(HOME[2], abs=0.01)


# ---------------------------------------------------------------------- one flight
def test_mavsdk_takeoff_and_hold(drone):
    drone.action.set_takeoff_altitude(2.5)
    drone.action.arm()
    drone.wait(drone.telemetry.armed, 5.0, "armed")
    drone.action.takeoff()
    drone.wait(lambda: drone.telemetry.flight_mode() == FlightMode.TAKEOFF, 5.0, "TAKEOFF mode")
    drone.wait(lambda: drone.telemetry.flight_mode() == FlightMode.HOLD, 30.0, "HOLD after takeoff")
    # it holds 2.5 m (seen 0.2 m over it at the switch, on a loaded machine: let the hold settle)
    drone.wait(lambda: abs(drone.telemetry.position().relative_altitude_m - 2.5) < 0.15, 10.0, "holding 2.5 m")
    assert drone.telemetry.in_air()


def test_mavsdk_mission_upload_download_and_flight(drone):
    corners = [(3.0, 0.0, 3.0), (3.0, 3.0, 3.0), (0.0, 3.0, 3.0)]
    # as MAVSDK's mission example: gimbal angles and camera actions (its plugin adds gimbal-manager and camera
    # items), and a loiter time (NAV_DELAY)
    action = MissionItem.CameraAction
    extras = [dict(gimbal_pitch_deg=20.0, gimbal_yaw_deg=60.0, camera_action=action.TAKE_PHOTO),
              dict(gimbal_pitch_deg=-45.0, gimbal_yaw_deg=0.0, camera_action=action.START_VIDEO, loiter_time_s=1.0),
              dict(camera_action=action.STOP_VIDEO)]  # fmt: skip
    drone.mission.upload_mission(MissionPlan([local_to_mission_item(*c, **x) for c, x in zip(corners, extras)]))
    back = drone.mission.download_mission().mission_items
    assert len(back) == len(corners)
    for item, (n, e, u), x in zip(back, corners, extras, strict=True):
        want = local_to_mission_item(n, e, u, **x)
        assert item.latitude_deg == pytest.approx(want.latitude_deg, abs=1e-7)  # MISSION_ITEM_INT: 1e-7 deg
        assert item.longitude_deg == pytest.approx(want.longitude_deg, abs=1e-7)
        assert item.relative_altitude_m == pytest.approx(u, abs=1e-3)
        assert item.camera_action == want.camera_action
        for name in ("gimbal_pitch_deg", "gimbal_yaw_deg", "loiter_time_s"):
            if name in x:
                assert getattr(item, name) == pytest.approx(x[name]), name

    drone.mission.start_mission()
    drone.wait(lambda: drone.telemetry.flight_mode() == FlightMode.MISSION, 5.0, "MISSION mode")
    reached = []
    deadline = time.monotonic() + 90.0
    while not drone.mission.is_mission_finished():
        assert time.monotonic() < deadline, f"mission not finished; progress {drone.mission.mission_progress()}"
        progress = drone.mission.mission_progress()
        if progress.current > len(reached) and progress.current <= len(corners):
            p = drone.telemetry.position_velocity_ned().position
            reached.append((p.north_m, p.east_m, -p.down_m))
        time.sleep(0.05)
    p = drone.telemetry.position_velocity_ned().position
    assert math.dist((p.north_m, p.east_m), corners[-1][:2]) < 0.6  # at the last corner
    assert -p.down_m == pytest.approx(3.0, abs=0.3)
    drone.wait(lambda: drone.telemetry.flight_mode() == FlightMode.HOLD, 10.0, "HOLD after the mission")
    # the camera items reached the camera as PX4's navigator sends them (COMMAND_LONG to component 100), in order
    drone.wait(lambda: len(drone.camera.events) >= 3, 5.0, f"the camera's three actions ({drone.camera.events})")
    assert drone.camera.events == ["photo", "start video", "stop video"]


def test_mavsdk_return_to_launch_lands_and_disarms(drone):
    drone.action.return_to_launch()
    drone.wait(lambda: drone.telemetry.flight_mode() == FlightMode.RETURN_TO_LAUNCH, 5.0, "RTL mode")
    drone.wait(lambda: not drone.telemetry.armed(), 90.0, "auto-disarm after landing")
    p = drone.telemetry.position_velocity_ned().position
    assert math.hypot(p.north_m, p.east_m) < 0.6  # back over home
    assert drone.telemetry.landed_state() == LandedState.ON_GROUND
