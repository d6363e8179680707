"""MAVProxy as a real ground station against the autopilot process.

The autopilot sends to two UDP ports: MAVProxy's master (``udpin``) and a
pymavlink listener that watches what the vehicle does (its HEARTBEATs,
PARAM_VALUEs).  MAVProxy runs interactively with its stdin on a pipe: that
works headless (``--non-interactive`` ignores stdin, and ``--cmd`` runs
before the vehicle is even heard), so each command is written when the
previous one has had its effect.  ``HOME``, the working directory and
``--state-basedir`` are a temporary directory, so MAVProxy's logs and
parameter dumps land there.  The ``ftp`` module is left out here: MAVProxy
is started with the autopilot, and its parameter module's ``@PARAM/param.pck``
FTP request on connect goes out before the vehicle is heard (a ``udpin``
master drops it), so it prints "FTP: request timed out" when the vehicle takes
over ~10 s to come up, before its PARAM_REQUEST_LIST fallback.  The ``ftp``
module against a vehicle already up is tested in
``tests/autopilot/mavlink/test_ftp.py``.

MAVProxy's ``wp load`` of a file written the way MAVProxy writes them (home
row first, frame 0, AMSL) and the flight of it are in
`test_mavproxy_loads_and_flies_a_mavproxy_waypoint_file`; MAVProxy has no
``auto`` for PX4 and its ``rtl`` fails client-side like ``mode NAME``, so the
mission is started with ``long MISSION_START`` (README, "MAVProxy recipes").

Known client limitation (MAVProxy 1.8.75 with pymavlink 2.4.50): for a PX4
vehicle, ``mode ALTCTL`` fails inside MAVProxy ("required argument is not a
float": it hands pymavlink's ``(base, main, sub)`` tuple to
``set_mode``), whatever the vehicle does; so the modes are changed with
MAVProxy's ``long DO_SET_MODE 1 <main> <sub>``, which is what ``set_mode``
would have sent, and MAVProxy's naming of the PX4 modes from the HEARTBEAT
is checked in its output.
"""

from __future__ import annotations

import math
import os
import re
import socket
import subprocess
import time
from pathlib import Path

import pytest

from sim import frames
from tests.autopilot.test_autopilot_e2e import (
    PX4_ALTCTL,
    PX4_LOITER,
    PX4_POSCTL,
    AutopilotProcess,
    M,
    armed,
    param_name,
    venv_script,
    wait_prearm_ok,
)

pytestmark = pytest.mark.e2e  # real processes (see pyproject's markers)

PX4_MISSION = (4 << 16) | (4 << 24)  # AUTO.MISSION
#: The vehicle's --speedup: its protocol timers count simulated time (a mission item re-requested after 0.25 s,
#: a transfer dropped after 5 s), MAVProxy's its own wall-clock ones, which a loopback answer meets at any speed.
SPEEDUP = 2
MODULES = "log,signing,wp,rally,fence,param,relay,tuneopt,arm,mode,calibration,rc,auxopt,misc,cmdlong,battery,output"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class MavProxy:
    """``mavproxy.py`` with its stdin on a pipe and its output in a file."""

    def __init__(self, workdir: Path, master: str):
        workdir.mkdir(parents=True, exist_ok=True)
        self.workdir = workdir
        self.out_path = workdir / "mavproxy.out"
        self._out = open(self.out_path, "w")  # noqa: SIM115 - closed in stop()
        env = dict(os.environ, HOME=str(workdir), PYTHONUNBUFFERED="1", MAVLINK20="1")
        cmd = venv_script("mavproxy.py") + [f"--master={master}", f"--state-basedir={workdir}",
                                            f"--default-modules={MODULES}", "--nowait"]  # fmt: skip
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=self._out, stderr=subprocess.STDOUT,
                                     env=env, cwd=workdir, text=True)  # fmt: skip
        self._seen = 0

    def output(self) -> str:
        return self.out_path.read_text(errors="replace")

    def send(self, line: str) -> None:
        self._seen = len(self.output())  # expect() looks at what comes after this command
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout: float = 15.0, pump=None) -> re.Match:
        """The first match of ``pattern`` in MAVProxy's output since the last command."""
        deadline = time.monotonic() + timeout
        while True:
            text = self.output()
            match = re.search(pattern, text[self._seen:])
            if match:
                return match
            if self.proc.poll() is not None:
                raise AssertionError(f"MAVProxy exited ({self.proc.returncode}): {text[-2000:]}")
            if time.monotonic() >= deadline:
                raise AssertionError(f"MAVProxy did not print {pattern!r} within {timeout} s: {text[-2000:]}")
            if pump is not None:
                pump(0.1)
            else:
                time.sleep(0.1)

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()  # EOF: MAVProxy stops
                self.proc.wait(10)
            except (subprocess.TimeoutExpired, OSError):
                self.proc.kill()
                self.proc.wait(5)
        self._out.close()


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    base = tmp_path_factory.mktemp("mavproxy")
    port = free_udp_port()
    ap = AutopilotProcess(base / "autopilot", "--position-sensor", speedup=SPEEDUP, log_dir=False,
                          extra_urls=(f"udpout:127.0.0.1:{port}",))  # fmt: skip
    mp = MavProxy(base / "mavproxy", f"udpin:127.0.0.1:{port}")
    try:
        ap.connect()
        yield ap, mp
    finally:
        mp.stop()
        ap.stop()


def test_mavproxy_connects_lists_params_changes_mode_and_arms(setup):
    ap, mp = setup
    gcs = ap.gcs  # the listener: what the vehicle does
    pump = gcs.poll
    mp.expect(r"online system 1", timeout=30, pump=pump)
    mp.expect(r"POSCTL>", pump=pump)  # MAVProxy names the PX4 mode from HEARTBEAT's custom_mode

    # parameters: the whole list, then one by name, then a write the vehicle confirms
    mp.send("param fetch")
    count = int(mp.expect(r"Received (\d+) parameters", timeout=30, pump=pump).group(1))
    assert count == len(gcs.download_params())
    mp.send("param show MIS_TAKEOFF_ALT")
    assert float(mp.expect(r"MIS_TAKEOFF_ALT\s+([-\d.]+)", pump=pump).group(1)) == pytest.approx(2.5)
    mp.send("param set MIS_TAKEOFF_ALT 3.5")
    echo = gcs.wait("PARAM_VALUE", lambda m: param_name(m) == "MIS_TAKEOFF_ALT", 10)
    assert echo.param_value == pytest.approx(3.5)
    assert echo.param_type == M.MAV_PARAM_TYPE_REAL32

    # mode change: POSCTL -> ALTCTL
    assert gcs.wait("HEARTBEAT", timeout=10).custom_mode == PX4_POSCTL
    mp.send(f"long DO_SET_MODE {M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED} 2 0")
    mp.expect(r"DO_SET_MODE: ACCEPTED", pump=pump)
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == PX4_ALTCTL, 10, "ALTCTL HEARTBEAT")
    mp.expect(r"ALTCTL>", pump=pump)

    # arm (once the estimator has settled)
    wait_prearm_ok(gcs)
    mp.send("arm throttle")
    mp.expect(r"COMPONENT_ARM_DISARM: ACCEPTED", pump=pump)
    gcs.wait("HEARTBEAT", armed, 10, "armed HEARTBEAT")
    mp.expect(r"ARMED", pump=pump)

    # AUTO/LOITER while armed on the ground, then disarm
    mp.send(f"long DO_SET_MODE {M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED} 4 3")
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == PX4_LOITER and armed(m), 10, "LOITER HEARTBEAT")
    mp.expect(r"LOITER>", pump=pump)
    mp.send("disarm")
    gcs.wait("HEARTBEAT", lambda m: not armed(m), 10, "disarmed HEARTBEAT")
    mp.expect(r"DISARMED", pump=pump)

    # the vehicle's refusals reach MAVProxy's console as STATUSTEXT
    mp.send("long DO_SET_SERVO 5 1500")
    mp.expect(r"DO_SET_SERVO not supported", pump=pump)
    out = mp.output()
    assert "fence breach" not in out  # SYS_STATUS reports the geofence, healthy
    assert "Traceback" not in out, out[-3000:]

    # MAVProxy's own state went to the temporary directory
    assert (mp.workdir / "mav.tlog").stat().st_size > 0
    assert (mp.workdir / "mav.parm").exists()


@pytest.mark.xfail(strict=True, reason="MAVProxy 1.8.75 + pymavlink 2.4.50: `mode NAME` passes the px4_map tuple to "
                   "set_mode for PX4 vehicles and fails client-side ('required argument is not a float')")
def test_mavproxy_mode_by_name(setup):
    ap, mp = setup
    assert ap.gcs.wait("HEARTBEAT", timeout=10).custom_mode != PX4_POSCTL
    mp.send("mode POSCTL")
    ap.gcs.wait("HEARTBEAT", lambda m: m.custom_mode == PX4_POSCTL, 3, "POSCTL HEARTBEAT")


def write_mavproxy_wpl(path: Path, home: tuple[float, float, float], rows: list[tuple]) -> None:
    """A ``QGC WPL 110`` file exactly as pymavlink's ``MAVWPLoader.save`` (MAVProxy's ``wp save``) writes it:
    the home row first (frame 0, AMSL altitude, current 1), then ``rows`` of ``(frame, command, lat, lon, z)``."""
    lines = ["QGC WPL 110"]
    allrows = [(1, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, *home)] + [(0, *r) for r in rows]
    for seq, (current, frame, command, lat, lon, z) in enumerate(allrows):
        lines.append("%u\t%u\t%u\t%u\t%f\t%f\t%f\t%f\t%f\t%f\t%f\t%u" % (
            seq, current, frame, command, 0.0, 0.0, 0.0, 0.0, lat, lon, z, 1))  # fmt: skip
    path.write_text("\n".join(lines) + "\n")


def test_mavproxy_loads_and_flies_a_mavproxy_waypoint_file(setup):
    """``wp load`` of a MAVProxy-written file (home row in frame 0), then ``arm throttle`` and MISSION_START
    (MAVProxy's `auto` for PX4 is `long MISSION_START`): every item reached, landed, auto-disarmed."""
    ap, mp = setup
    gcs = ap.gcs
    pump = gcs.poll
    h = gcs.wait("HOME_POSITION", timeout=10)
    home = (h.latitude / 1e7, h.longitude / 1e7, h.altitude / 1e3)
    north = home[0] + math.degrees(3.0 / frames.EARTH_RADIUS_M)
    east = home[1] + math.degrees(3.0 / (frames.EARTH_RADIUS_M * math.cos(math.radians(home[0]))))
    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
    wpl = mp.workdir / "mission.txt"
    write_mavproxy_wpl(wpl, home, [(rel, M.MAV_CMD_NAV_WAYPOINT, north, home[1], 3.0),
                                   (rel, M.MAV_CMD_NAV_WAYPOINT, north, east, 3.0),
                                   (rel, M.MAV_CMD_NAV_LAND, north, east, 0.0)])  # fmt: skip
    mp.send(f"wp load {wpl}")
    mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", pump=pump)  # was refused: frame 0 not supported
    mp.send("wp list")
    mp.expect(r"Saved 4 waypoints to \S*way\.txt", pump=pump)  # the vehicle serves the home row back as item 0

    wait_prearm_ok(gcs)
    mp.send("arm throttle")
    mp.expect(r"COMPONENT_ARM_DISARM: ACCEPTED", pump=pump)
    reached: list[int] = []
    seen = {"top_m": 0.0, "mission": False, "disarmed": False}

    def watching(timeout: float = 0.05):
        m = gcs.poll(timeout)
        if m is None:
            return None
        if m.get_type() == "MISSION_ITEM_REACHED" and m.seq not in reached:
            reached.append(m.seq)
        elif m.get_type() == "GLOBAL_POSITION_INT":
            seen["top_m"] = max(seen["top_m"], m.relative_alt / 1e3)
        elif m.get_type() == "HEARTBEAT":
            seen["mission"] |= m.custom_mode == PX4_MISSION and armed(m)
            seen["disarmed"] = seen["mission"] and not armed(m)
        return m

    start_s = gcs.sim_s
    mp.send("long MISSION_START")
    mp.expect(r"MISSION_START: ACCEPTED", pump=watching)
    mp.expect(r"MISSION>", pump=watching)  # MAVProxy names AUTO.MISSION from the HEARTBEAT
    deadline = time.monotonic() + 120
    while not seen["disarmed"]:
        watching()
        assert time.monotonic() < deadline, f"not landed and disarmed; reached {reached}; {gcs.texts[-8:]}"
    assert seen["mission"]
    assert reached == [0, 1, 2, 3]
    assert seen["top_m"] > 2.5  # flew at the file's 3 m above home
    assert gcs.sim_s - start_s < 60  # simulated seconds from MISSION_START to disarmed
    pos = gcs.last["GLOBAL_POSITION_INT"]
    n, e, _ = frames.geodetic_to_ned(pos.lat / 1e7, pos.lon / 1e7, 0.0, home[0], home[1], 0.0)
    assert math.hypot(n - 3.0, e - 3.0) < 1.0  # landed at the land item
    assert "Traceback" not in mp.output()


def test_mavproxy_wp_loop_closes_the_mission_with_a_do_jump_the_vehicle_takes(setup):
    """``wp loop`` appends DO_JUMP back to item 1, repeat -1 (for ever, ArduPilot's way) and uploads it again."""
    ap, mp = setup
    gcs = ap.gcs
    h = gcs.wait("HOME_POSITION", timeout=10)
    home = (h.latitude / 1e7, h.longitude / 1e7, h.altitude / 1e3)
    north = home[0] + math.degrees(3.0 / frames.EARTH_RADIUS_M)
    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
    wpl = mp.workdir / "loop.txt"
    write_mavproxy_wpl(wpl, home, [(rel, M.MAV_CMD_NAV_WAYPOINT, north, home[1], 3.0),
                                   (rel, M.MAV_CMD_NAV_WAYPOINT, home[0], home[1], 3.0)])  # fmt: skip
    mp.send(f"wp load {wpl}")
    mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", pump=gcs.poll)
    mp.send("wp loop")
    mp.expect(r"Closed loop on mission", pump=gcs.poll)
    mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", pump=gcs.poll)  # was UNSUPPORTED: no DO_JUMP
    mp.send("wp list")
    saved = Path(mp.expect(r"Saved 4 waypoints to (\S*way\.txt)", pump=gcs.poll).group(1))
    rows = [line.split("\t") for line in (mp.workdir / saved if not saved.is_absolute() else saved).read_text()
            .splitlines()[1:]]  # fmt: skip
    assert [int(r[3]) for r in rows] == [M.MAV_CMD_NAV_WAYPOINT] * 3 + [M.MAV_CMD_DO_JUMP]
    assert (float(rows[3][4]), float(rows[3][5])) == (1.0, -1.0)  # back to item 1, for ever
    mp.send("wp clear")
    mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", pump=gcs.poll)
