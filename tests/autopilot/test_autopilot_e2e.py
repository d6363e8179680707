"""The autopilot process end to end: a subprocess, real UDP on loopback, a pymavlink ground station.

One autopilot with the position sensor is shared by the module (it starts in
about 4 s: imports and the controllers' set-up), run at ``--speedup 2`` and
with ``--log-dir``; the tests use it in file order: a legacy mission upload on
the ground, then one flight (arm, takeoff, controller switch, offboard, land,
auto-disarm), then SIGTERM and the logs.  What a process adds nothing to
(identity, streams, parameters and commands on the ground) runs in-process in
``test_ground_protocol``.  A second autopilot, without
the position sensor and behind a lossy radio (``--radio-loss 0.2``), runs at
real time for the refusals that need it and for RADIO_STATUS.

Every port is ephemeral (the ground station binds port 0 and the autopilot
sends to it), so these tests can run side by side with others.  Rates are
measured in simulated time (``time_boot_ms``): the autopilot's clock, which
runs at ``speedup`` times the wall clock when the machine keeps up.
Every wait is bounded in wall-clock seconds; the fixtures kill what they start.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink's first import

import pyarrow.parquet as pq  # noqa: E402
import pytest  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from tests.processes import START_TIMEOUT_S, AutopilotSubprocess, autopilot_command, venv_script  # noqa: E402,F401
from tests.param_bits import int_param_bits, param_name, param_value

pytestmark = pytest.mark.e2e  # real processes (see pyproject's markers)

M = mavutil.mavlink
SPEEDUP = 2
VEHICLE = (1, 1)
GCS_SYSID, GCS_COMPID = 255, 190
PX4_POSCTL = 3 << 16
PX4_ALTCTL = 2 << 16
PX4_OFFBOARD = 6 << 16
PX4_LOITER = (4 << 16) | (3 << 24)
POSITION_ONLY = 0b110111111000  # SET_POSITION_TARGET type_mask: position, no velocity/accel/yaw/yaw rate
#: How near a position target counts as reached, m.  With the IMU fusion gains of sim/vehicles/default.toml
#: at the time of writing (kp 0.2, ki 0.005) the attitude estimate keeps a ~2 deg bias for tens of seconds
#: after start, which holds the vehicle up to ~0.35 m off its position setpoint.
NEAR_M = 0.45


# ---------------------------------------------------------------------- helpers


class Gcs:
    """A pymavlink ground station on an ephemeral loopback port.

    ``udpin`` binds and answers whoever sends to it, so the autopilot is
    started with ``udpout:127.0.0.1:<port>``.  Every received message goes
    through `poll`, which keeps the vehicle's simulated clock (the latest
    ``time_boot_ms``), every STATUSTEXT and the latest message of each type,
    sends our HEARTBEAT at 1 Hz and calls the registered streams (e.g. an
    offboard setpoint stream) on time.
    """

    def __init__(self, sysid: int = GCS_SYSID, compid: int = GCS_COMPID):
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=sysid, source_component=compid)
        self.port = self.conn.port.getsockname()[1]
        self.sim_s: float | None = None
        self.texts: list[str] = []
        self._chunks: dict[int, dict[int, str]] = {}
        self.last: dict[str, object] = {}
        self.streams: dict[str, tuple[float, Callable[[], None], list[float]]] = {}
        self._next_heartbeat = 0.0

    def close(self) -> None:
        self.conn.close()

    @property
    def mav(self):
        return self.conn.mav

    def drain(self, limit_s: float = 3.0) -> None:
        """Read (and record) whatever queued up in the socket while nobody listened."""
        deadline = time.monotonic() + limit_s
        while time.monotonic() < deadline and self.conn.recv_match(blocking=False) is not None:
            pass

    # ------------------------------------------------------------ receiving
    def _service(self) -> None:
        now = time.monotonic()
        if now >= self._next_heartbeat and self.conn.clients:
            self.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
            self._next_heartbeat = now + 1.0
        for period, send, due in self.streams.values():
            if now >= due[0]:
                send()
                due[0] = now + period

    def poll(self, timeout: float = 0.02):
        """One message (or None after ``timeout`` s), recorded."""
        self._service()
        msg = self.conn.recv_match(blocking=True, timeout=timeout)
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        if msg.get_srcSystem() != VEHICLE[0]:
            return None
        kind = msg.get_type()
        if hasattr(msg, "time_boot_ms"):
            self.sim_s = msg.time_boot_ms / 1000.0
        if kind == "STATUSTEXT":
            self._statustext(msg)
        self.last[kind] = msg
        return msg

    def _statustext(self, msg) -> None:
        """Keep the text; chunks of a long one (MAVLink 2 ``id``/``chunk_seq``) joined."""
        if msg.id == 0:
            self.texts.append(msg.text)
            return
        parts = self._chunks.setdefault(msg.id, {})
        parts[msg.chunk_seq] = msg.text
        if len(msg.text.encode()) < 50:  # the last chunk holds the terminating NUL
            self.texts.append("".join(parts[k] for k in sorted(parts)))
            del self._chunks[msg.id]

    def wait(self, kind: str | tuple[str, ...], cond: Callable | None = None, timeout: float = 10.0, what: str = ""):
        """The first message of ``kind`` (satisfying ``cond``) within ``timeout`` wall seconds."""
        kinds = (kind,) if isinstance(kind, str) else kind
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.poll(0.05)
            if msg is not None and msg.get_type() in kinds and (cond is None or cond(msg)):
                return msg
        raise AssertionError(f"no {what or kinds} within {timeout} s; last texts: {self.texts[-8:]}")

    def wait_sim(self, seconds: float, timeout: float = 30.0, on_msg: Callable | None = None) -> None:
        """Let ``seconds`` of simulated time pass, passing every message to ``on_msg``."""
        self.wait("ATTITUDE", timeout=timeout)
        end = self.sim_s + seconds
        deadline = time.monotonic() + timeout
        while self.sim_s < end:
            assert time.monotonic() < deadline, f"simulated time stalled at {self.sim_s} s"
            msg = self.poll(0.05)
            if msg is not None and on_msg is not None:
                on_msg(msg)

    def wait_text(self, fragment: str, since: int = 0, timeout: float = 5.0) -> str:
        """A STATUSTEXT containing ``fragment`` (case-insensitive) at or after ``self.texts[since]``."""
        deadline = time.monotonic() + timeout
        while True:
            for text in self.texts[since:]:
                if fragment.lower() in text.lower():
                    return text
            if time.monotonic() >= deadline:
                raise AssertionError(f"no STATUSTEXT with {fragment!r}; got {self.texts[since:]}")
            self.poll(0.05)

    # ------------------------------------------------------------ sending
    def command(self, command: int, *params: float, timeout: float = 5.0, tries: int = 3):
        """COMMAND_LONG to the autopilot; its COMMAND_ACK (re-sent with confirmation + 1 if none came)."""
        p = list(params) + [0.0] * (7 - len(params))
        for confirmation in range(tries):
            self.mav.command_long_send(*VEHICLE, command, confirmation, *p)
            try:
                return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout / tries, f"ACK of {command}")
            except AssertionError:
                continue
        raise AssertionError(f"no COMMAND_ACK for command {command} after {tries} tries; texts {self.texts[-8:]}")

    def refused(self, expected_result: int, fragment: str, command: int, *params: float) -> str:
        """Send a command that must be refused: the ACK's result, and the STATUSTEXT saying why."""
        mark = len(self.texts)
        ack = self.command(command, *params)
        assert ack.result == expected_result, (ack, self.texts[mark:])
        assert ack.target_system == GCS_SYSID and ack.target_component == GCS_COMPID
        return self.wait_text(fragment, since=mark)

    def set_param(self, name: str, value: float, param_type: int = M.MAV_PARAM_TYPE_REAL32, timeout: float = 5.0):
        """PARAM_SET; the PARAM_VALUE echo."""
        wire = int_param_bits(value) if param_type != M.MAV_PARAM_TYPE_REAL32 else float(value)
        for _ in range(3):
            self.mav.param_set_send(*VEHICLE, name.encode(), wire, param_type)
            try:
                return self.wait("PARAM_VALUE", lambda m: param_name(m) == name, timeout / 3, f"PARAM_VALUE {name}")
            except AssertionError:
                continue
        raise AssertionError(f"no PARAM_VALUE echo for {name}")

    def download_params(self, timeout: float = 10.0) -> dict[int, tuple[str, int, float]]:
        """PARAM_REQUEST_LIST: {index: (name, count, value)} until every index arrived."""
        self.mav.param_request_list_send(*VEHICLE)
        got: dict[int, tuple[str, int, float]] = {}
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.poll(0.05)
            if msg is None or msg.get_type() != "PARAM_VALUE":
                continue
            got[msg.param_index] = (param_name(msg), msg.param_count, param_value(msg))
            if len(got) == msg.param_count:
                return got
        raise AssertionError(f"parameter download incomplete: {len(got)} received")


class AutopilotProcess:
    """``quad-autopilot`` as a subprocess, talking to its own `Gcs`."""

    def __init__(self, workdir: Path, *args: str, speedup: float = SPEEDUP, log_dir: bool = True,
                 extra_urls: tuple[str, ...] = ()):  # fmt: skip
        self.gcs = Gcs()
        more = [arg for url in extra_urls for arg in ("--mavlink", url)]
        self.sub = AutopilotSubprocess(workdir, self.gcs.port, *more, *args, speedup=speedup, log_dir=log_dir)
        self.proc = self.sub.proc
        self.log_dir = self.sub.log_dir
        self.stderr_path = self.sub.stderr_path

    def connect(self, timeout: float = START_TIMEOUT_S):
        """The first HEARTBEAT (the process is up and its loop runs)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise AssertionError(f"autopilot exited with {self.proc.returncode}: {self.stderr()}")
            msg = self.gcs.poll(0.1)
            if msg is not None and msg.get_type() == "HEARTBEAT":
                return msg
        raise AssertionError(f"no HEARTBEAT within {timeout} s: {self.stderr()}")

    def stderr(self) -> str:
        return self.sub.stderr()

    def stop(self) -> None:
        (self.stderr_path.parent / "statustext.txt").write_text("\n".join(self.gcs.texts) + "\n")
        self.sub.stop()
        self.gcs.close()


def wait_prearm_ok(gcs: Gcs, timeout: float = 20.0):
    """SYS_STATUS with the pre-arm check healthy (the estimator has settled)."""
    return gcs.wait("SYS_STATUS", lambda m: m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK,
                    timeout, "SYS_STATUS with PREARM_CHECK healthy")  # fmt: skip


def armed(hb) -> bool:
    return bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)


# ---------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def processes(tmp_path_factory):
    """Both autopilots, started together so that their start-up times overlap."""
    base = tmp_path_factory.mktemp("e2e")
    main = AutopilotProcess(base / "main", "--position-sensor")
    lossy = AutopilotProcess(base / "lossy", "--no-position-sensor", "--radio-loss", "0.2", "--seed", "3", speedup=1, log_dir=False)
    try:
        yield main, lossy
    finally:
        main.stop()
        lossy.stop()


@pytest.fixture(scope="module")
def ap(processes) -> AutopilotProcess:
    main = processes[0]
    if main.proc.poll() is None and main.gcs.sim_s is None:
        main.connect()
    return main


@pytest.fixture(scope="module")
def lossy(processes) -> AutopilotProcess:
    p = processes[1]
    p.gcs.drain()  # nobody listened while the other tests ran
    if p.gcs.sim_s is None:
        p.connect(START_TIMEOUT_S + 30)
    return p


# ---------------------------------------------------------------------- missions
def test_mission_upload_with_legacy_mission_request(ap):
    """A client that knows neither MISSION_REQUEST_INT nor MISSION_ITEM_INT: ACK UNSUPPORTED, then floats."""
    gcs = ap.gcs
    items = [  # (frame, command, x, y, z) in LOCAL_NED metres
        (M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, -2.0),
        (M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, 1.5, -0.5, -2.0),
        (M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_LAND, 1.5, -0.5, 0.0),
    ]
    gcs.mav.mission_count_send(*VEHICLE, len(items), M.MAV_MISSION_TYPE_MISSION)
    requests_int = requests_old = 0
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        msg = gcs.poll(0.05)
        if msg is None:
            continue
        kind = msg.get_type()
        if kind == "MISSION_REQUEST_INT":
            requests_int += 1
            gcs.mav.mission_ack_send(*VEHICLE, M.MAV_MISSION_UNSUPPORTED, M.MAV_MISSION_TYPE_MISSION)
        elif kind == "MISSION_REQUEST":
            requests_old += 1
            frame, command, x, y, z = items[msg.seq]
            gcs.mav.mission_item_send(*VEHICLE, msg.seq, frame, command, 0, 1, 0, 0, 0, math.nan, x, y, z,
                                      M.MAV_MISSION_TYPE_MISSION)  # fmt: skip
        elif kind == "MISSION_ACK":
            assert msg.type == M.MAV_MISSION_ACCEPTED, (msg, gcs.texts[-5:])
            break
    else:
        raise AssertionError(f"no MISSION_ACK; texts {gcs.texts[-5:]}")
    assert requests_int >= 1 and requests_old >= len(items)
    # the vehicle reports it in MISSION_CURRENT
    gcs.wait("MISSION_CURRENT", lambda m: m.total == len(items), 10)
    # and it downloads back as we sent it
    gcs.mav.mission_request_list_send(*VEHICLE, M.MAV_MISSION_TYPE_MISSION)
    count = gcs.wait("MISSION_COUNT", timeout=5)
    assert count.count == len(items)
    for seq, (frame, command, x, y, z) in enumerate(items):
        gcs.mav.mission_request_int_send(*VEHICLE, seq, M.MAV_MISSION_TYPE_MISSION)
        item = gcs.wait("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s, 5)
        assert (item.frame, item.command) == (frame, command)
        assert (item.x / 1e4, item.y / 1e4, item.z) == pytest.approx((x, y, z))
    gcs.mav.mission_ack_send(*VEHICLE, M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_TYPE_MISSION)


# ---------------------------------------------------------------------- the flight
def test_flight_takeoff_switch_offboard_land_disarm(ap):
    gcs = ap.gcs
    wait_prearm_ok(gcs)
    # MAVSDK's takeoff: MIS_TAKEOFF_ALT, arm, NAV_TAKEOFF with every parameter NaN
    echo = gcs.set_param("MIS_TAKEOFF_ALT", 2.5)
    assert echo.param_value == pytest.approx(2.5) and echo.param_type == M.MAV_PARAM_TYPE_REAL32
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", armed, 5, "armed HEARTBEAT")
    nan = math.nan
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, nan, nan, nan, nan, nan, nan, nan).result == M.MAV_RESULT_ACCEPTED
    gcs.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 500, 15, "climbing")
    # a client re-sending the takeoff while climbing: accepted again (idempotent)
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, nan, nan, nan, nan, nan, nan, nan).result == M.MAV_RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == PX4_LOITER, 30, "LOITER after takeoff")
    gcs.wait_text("Takeoff complete")
    gcs.wait_sim(1.0)
    assert gcs.last["GLOBAL_POSITION_INT"].relative_alt == pytest.approx(2500, abs=200)
    assert gcs.last["LOCAL_POSITION_NED"].z == pytest.approx(-2.5, abs=0.25)
    assert gcs.wait("EXTENDED_SYS_STATE", timeout=5).landed_state == M.MAV_LANDED_STATE_IN_AIR

    # refusals in flight
    gcs.refused(M.MAV_RESULT_DENIED, "flying", M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert armed(gcs.wait("HEARTBEAT", timeout=5))
    # a take-off re-sent after the climb (its ack lost on a lossy link): accepted, as PX4; the altitude is kept
    mark = len(gcs.texts)
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, nan, nan, nan, nan, nan, nan, nan).result == M.MAV_RESULT_ACCEPTED
    gcs.wait_text("Takeoff complete", since=mark)
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == PX4_LOITER, 10, "LOITER again")
    assert gcs.wait("GLOBAL_POSITION_INT", timeout=5).relative_alt == pytest.approx(2500, abs=200)

    # the controller switch, mid-air: SDRE, then back to LQG, holding the altitude throughout
    mark = len(gcs.texts)
    echo = gcs.set_param("QP_CTRL", 1, M.MAV_PARAM_TYPE_INT32)
    assert echo.param_type == M.MAV_PARAM_TYPE_INT32 and param_value(echo) == 1
    gcs.wait_text("switched to SDRE", since=mark)
    gcs.wait("NAMED_VALUE_FLOAT", lambda m: m.name == "ctrl_sdre" and m.value == 1.0, 20, "ctrl_sdre = 1")
    altitudes = []

    def note_altitude(m):
        if m.get_type() == "GLOBAL_POSITION_INT":
            altitudes.append(m.relative_alt / 1000.0)

    gcs.wait_sim(1.0, timeout=60, on_msg=note_altitude)  # SDRE is slow: give it wall time
    mark = len(gcs.texts)
    assert param_value(gcs.set_param("QP_CTRL", 0, M.MAV_PARAM_TYPE_INT32, timeout=20)) == 0
    gcs.wait_text("switched to LQG", since=mark, timeout=20)
    gcs.wait("NAMED_VALUE_FLOAT", lambda m: m.name == "ctrl_sdre" and m.value == 0.0, 20, "ctrl_sdre = 0")
    gcs.wait_sim(1.0, timeout=30, on_msg=note_altitude)
    assert altitudes and min(altitudes) > 2.2 and max(altitudes) < 2.8, altitudes

    # offboard: stream setpoints first (PX4 wants them before the switch), then DO_SET_MODE OFFBOARD
    target = (1.0, -0.6, -2.0)  # LOCAL_NED: 1 m north, 0.6 m west, 2 m up

    def setpoint():
        gcs.mav.set_position_target_local_ned_send(0, *VEHICLE, M.MAV_FRAME_LOCAL_NED, POSITION_ONLY, *target,
                                                   0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip

    gcs.streams["offboard"] = (0.05, setpoint, [0.0])  # 20 Hz wall
    try:
        gcs.wait_sim(0.3)
        ack = gcs.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6)
        assert ack.result == M.MAV_RESULT_ACCEPTED, gcs.texts[-5:]
        gcs.wait("HEARTBEAT", lambda m: m.custom_mode == PX4_OFFBOARD, 5, "OFFBOARD")

        def near(m):
            return math.dist((m.x, m.y, m.z), target) < NEAR_M and math.hypot(m.vx, m.vy) < 0.3

        gcs.wait("LOCAL_POSITION_NED", near, 30, f"arrival at {target}")
        gcs.wait_sim(1.0)
        assert gcs.last["HEARTBEAT"].custom_mode == PX4_OFFBOARD
        pos = gcs.last["LOCAL_POSITION_NED"]
        assert math.dist((pos.x, pos.y, pos.z), target) < NEAR_M
    finally:
        del gcs.streams["offboard"]

    # land where it is, and disarm by itself
    assert gcs.command(M.MAV_CMD_NAV_LAND).result == M.MAV_RESULT_ACCEPTED
    gcs.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_LANDING, 5, "LANDING")
    gcs.wait("HEARTBEAT", lambda m: not armed(m), 40, "disarmed HEARTBEAT")
    gcs.wait_text("Disarmed after landing")
    assert gcs.wait("EXTENDED_SYS_STATE", timeout=5).landed_state == M.MAV_LANDED_STATE_ON_GROUND
    pos = gcs.last["LOCAL_POSITION_NED"]
    assert math.hypot(pos.x - target[0], pos.y - target[1]) < NEAR_M  # landed below the offboard point
    assert gcs.last["GLOBAL_POSITION_INT"].relative_alt == pytest.approx(0, abs=150)


# ---------------------------------------------------------------------- shutdown and logs
def test_sigterm_shuts_down_cleanly_and_logs_are_readable(ap):
    gcs = ap.gcs
    gcs.wait("HEARTBEAT", timeout=10)  # running (the signal handler is installed)
    gcs.wait_sim(max(0.0, 11.0 - gcs.sim_s), timeout=60)  # ten vehicle heartbeats in the tlog, whatever ran before
    ap.proc.send_signal(signal.SIGTERM)
    assert ap.proc.wait(15) == 0, ap.stderr()
    tlogs = list(ap.log_dir.glob("*.tlog"))
    logs = list(ap.log_dir.glob("*.parquet"))  # the flight log, merged from its parts at a clean stop
    assert len(tlogs) == 1 and len(logs) == 1, list(ap.log_dir.iterdir())

    out = subprocess.run(venv_script("mavlogdump.py") + ["--types", "HEARTBEAT,COMMAND_ACK", str(tlogs[0])],
                         capture_output=True, text=True, timeout=60, env=dict(os.environ, MAVLINK20="1"))  # fmt: skip
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    vehicle_beats = [ln for ln in lines if "HEARTBEAT" in ln and "type : 2," in ln]
    assert len(vehicle_beats) >= 10, out.stdout[-2000:]
    assert any("COMMAND_ACK" in ln for ln in lines)
    assert any("type : 6," in ln for ln in lines if "HEARTBEAT" in ln)  # the ground's heartbeats: both directions

    # record timestamps follow simulated time: vehicle heartbeats 1 s apart
    log = mavutil.mavlink_connection(str(tlogs[0]))
    stamps = []
    while (msg := log.recv_match(type="HEARTBEAT")) is not None:
        if msg.get_srcSystem() == VEHICLE[0]:
            stamps.append(msg._timestamp)
    gaps = sorted(b - a for a, b in zip(stamps, stamps[1:], strict=False))
    assert gaps[len(gaps) // 2] == pytest.approx(1.0, abs=0.1), gaps[len(gaps) // 2]

    table = pq.read_table(logs[0])
    assert table.num_rows > 1000
    assert {"time_s", "mode", "armed", "true_down_m", "est_down_m"} <= set(table.column_names)
    armed, time_s = table.column("armed").to_pylist(), table.column("time_s").to_pylist()
    assert any(armed) and not armed[-1]
    assert time_s[-1] > time_s[0]


# ---------------------------------------------------------------------- no position sensor, lossy radio
def lossy_refused(gcs: Gcs, expected_result: int, fragment: str, command: int, *params: float) -> None:
    """Over a lossy link: re-send until both the ACK and the STATUSTEXT came through."""
    for _ in range(10):
        mark = len(gcs.texts)
        try:
            ack = gcs.command(command, *params, timeout=1.0, tries=1)
        except AssertionError:
            continue
        assert ack.result == expected_result, ack
        try:
            gcs.wait_text(fragment, since=mark, timeout=0.3)
            return
        except AssertionError:
            continue
    raise AssertionError(f"no refusal with {fragment!r} after 10 tries")


def test_position_mode_denied_without_position_sensor(lossy):
    gcs = lossy.gcs
    hb = gcs.wait("HEARTBEAT", timeout=10)
    assert hb.custom_mode == PX4_ALTCTL  # without a position sensor it starts in ALTCTL
    lossy_refused(gcs, M.MAV_RESULT_DENIED, "position sensor", M.MAV_CMD_DO_SET_MODE,
                  M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3)  # fmt: skip
    lossy_refused(gcs, M.MAV_RESULT_DENIED, "position sensor", M.MAV_CMD_DO_SET_MODE,
                  M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 4)  # AUTO/MISSION  # fmt: skip
    assert gcs.wait("HEARTBEAT", timeout=10).custom_mode == PX4_ALTCTL


def test_radio_status_is_live(lossy):
    gcs = lossy.gcs
    first = gcs.wait("RADIO_STATUS", timeout=10)
    assert first.rssi == first.remrssi == round(254 * 0.8)
    assert 0 <= first.txbuf <= 100
    # 200 messages up the lossy link: about 40 lost, counted in rxerrors
    for i in range(200):
        gcs.mav.param_request_read_send(*VEHICLE, b"", i % 40)
    deadline = time.monotonic() + 15
    while True:
        msg = gcs.wait("RADIO_STATUS", timeout=10)
        if (msg.rxerrors - first.rxerrors) % 65536 >= 15:
            break
        assert time.monotonic() < deadline, f"rxerrors stuck at {msg.rxerrors} (first {first.rxerrors})"
    # the loss shows on the ground side too: the vehicle's sequence numbers have gaps
    seqs = []
    deadline = time.monotonic() + 3
    while time.monotonic() < deadline:
        m = gcs.poll(0.05)
        if m is not None:
            seqs.append(m.get_seq())
    gaps = sum((b - a) % 256 - 1 for a, b in zip(seqs, seqs[1:], strict=False) if (b - a) % 256 != 1)
    assert 0.1 < gaps / (gaps + len(seqs)) < 0.3
