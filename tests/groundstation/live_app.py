"""The ground station's pilot tests' vehicle and helpers: one autopilot a module shares, a process or in-process.

The vehicle is ``quad-autopilot`` with the paper's sensors (the position
modes are refused) and a 50 m fence (PX4's is off by default; these tests
judge setpoints against one), at ``--speedup 3``, sending to a loopback port
each test's app listens on in turn.  Its own ``.tlog`` (every message in and
out) is the witness of what the ground station sent.
"""

from __future__ import annotations

import functools
import os
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from groundstation.tui.app import GcsApp  # noqa: E402
from tests.processes import free_udp_port  # noqa: E402

SIZE = (100, 32)
MISSION = Path(__file__).parent / "tui_data" / "square.waypoints"
WAIT_S = 90.0  # wall-clock bound of every wait: it catches a hang, not slowness (at load 11 a 6-item upload took over 30 s)
SPEEDUP = 3
IDLE_MAX_S = 0.1  # wall seconds a pilot waits for the app to idle (Textual's own bound: 1 s)


def start_autopilot(kind, workdir):
    """``kind`` (`AutopilotSubprocess` or `InProcessAutopilot`) sending to a free loopback port, kept as ``port``."""
    port = free_udp_port()  # each app binds it in turn
    ap = kind(workdir, port, "--no-position-sensor", "--fault", "GF_MAX_HOR_DIST=50@0", "--fault",
              "GF_MAX_VER_DIST=30@0", speedup=SPEEDUP, duration_s=3600)  # fmt: skip
    # (one autopilot for the module: at 3x, 600 simulated s were 200 wall s, which a slow run of the module
    # outlived, and its last tests then waited for a vehicle that had already stopped)
    ap.port = port
    return ap


def bound_pilot_idle(monkeypatch) -> None:
    """Textual's pilot waits after each key and ``pause()`` until the process spends under 1 ms of CPU in 20 ms
    (``textual._wait.wait_for_idle``), or 1 s.  An app whose vehicle streams telemetry never idles (nor does a
    process with the autopilot flying in a thread of it), so every key cost 2 s of that bound.  Idle is judged by
    the app's own thread and bounded to `IDLE_MAX_S`; what a key does is still processed before the press returns
    (``Pilot._wait_for_screen``), and the tests await every effect with `until`."""
    import textual._wait

    monkeypatch.setattr(textual._wait, "process_time", time.thread_time)
    bounded = functools.partial(textual._wait.wait_for_idle, max_sleep=IDLE_MAX_S)
    for module in ("textual.app", "textual.pilot"):  # both import the function by name
        monkeypatch.setattr(f"{module}.wait_for_idle", bounded)


async def until(pilot, predicate, what: str, timeout_s: float = WAIT_S):
    """Let the app run until ``predicate()`` holds (wall-clock bound)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        await pilot.pause(0.05)
    raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")


def log_text(app) -> str:
    return "\n".join(line.text for line in app.messages)


def tlog_messages(ap, kind: str) -> list:
    """Messages of ``kind`` in the autopilot's tlog so far (it flushes every second)."""
    out = []
    for path in sorted(Path(ap.log_dir).glob("*.tlog")):
        conn = mavutil.mavlink_connection(str(path), robust_parsing=True)
        while (msg := conn.recv_match(type=kind)) is not None:
            out.append(msg)
        conn.close()
    return out


def app_for(ap) -> GcsApp:
    assert ap.alive(), ap.stderr()
    return GcsApp(f"udpin:127.0.0.1:{ap.port}", sysid=1)


async def connected(pilot, app):
    await until(pilot, lambda: app.core is not None and app.core.state.heartbeat is not None, "a heartbeat")
    await until(pilot, lambda: app.core.state.local_position is not None, "LOCAL_POSITION_NED")


