"""``quad-mission``, the examples and the Python client against a real autopilot process on loopback.

One ``quad-autopilot`` process (`tests.groundstation.client_vehicle`) is
shared by the module; the subprocesses under test (``quad-mission``, the
examples) listen on its second port, one at a time.  Tests run in file
order: mission files on the ground, then the flights (each ends landed and
disarmed where it started), then a restart of the process.  Every wait is
bounded in wall-clock seconds.  What needs no process (the client's
telemetry, parameters, commands and steering) flies an in-process autopilot
in ``test_client_inprocess``.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

from autopilot.wire._dialect import mavlink as M
from groundstation.cli import quad_mission_main
from groundstation.missions import Mission, MissionItem, as_transmitted, read_mission, validate, write_mission
from tests.groundstation.client_vehicle import SPEEDUP, connect, start_autopilot
from tests.processes import START_TIMEOUT_S, AutopilotSubprocess, console_script

pytestmark = pytest.mark.e2e  # real processes (see pyproject's markers)

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
RUN_TIMEOUT_S = 180.0  # wall-clock bound on any subprocess


@pytest.fixture(scope="module")
def autopilot(tmp_path_factory):
    ap = start_autopilot(AutopilotSubprocess, tmp_path_factory.mktemp("client-e2e"))
    yield ap
    ap.stop()


def run_tool(ap, args: list[str], *, json_out: bool = False):
    assert ap.alive(), ap.stderr()
    r = subprocess.run(args, capture_output=True, text=True, timeout=RUN_TIMEOUT_S, cwd=ROOT)
    return r, (json.loads(r.stdout) if json_out and r.returncode in (0, 1) and r.stdout.strip() else None)


def quad_mission(*args: str) -> list[str]:
    return console_script("quad-mission") + list(args)


# ---------------------------------------------------------------------- mission files
@pytest.mark.parametrize("name,suffix", [("square.waypoints", ".waypoints"), ("square_global.plan", ".plan")])
async def test_mission_file_round_trip_through_the_vehicle(autopilot, tmp_path, name, suffix):
    """File -> upload -> download -> file: the same mission (at MAVLink's precision), home in row 0 / plannedHome."""
    mission = read_mission(EXAMPLES / "missions" / name)
    async with await connect(autopilot) as vehicle:
        assert await vehicle.upload_mission(mission) == len(mission.items)
    out = tmp_path / f"downloaded{suffix}"
    r, _ = run_tool(autopilot, quad_mission("download", str(out), "--connect", autopilot.tool_url,
                                            "--connect-timeout", "30"))  # fmt: skip
    assert r.returncode == 0, r.stderr
    back = read_mission(out)
    assert back.items == as_transmitted(mission).items
    assert back.home is not None and back.home.latitude_deg == pytest.approx(47.397742)
    assert back.home.altitude_m == pytest.approx(488.0)
    if suffix == ".waypoints":
        row0 = out.read_text().splitlines()[1].split("\t")
        assert row0[0] == "0" and float(row0[8]) == pytest.approx(47.397742)  # row 0 is home, not an item


def mission_cli(capsys, *args: str) -> tuple[int, str]:
    """``quad-mission`` in this process (argparse's own errors exit through SystemExit): status and stderr."""
    try:
        status = quad_mission_main(list(args))
    except SystemExit as exc:
        status = exc.code
    return status, capsys.readouterr().err


def test_bad_files_are_refused_with_their_location(tmp_path, capsys):
    bad_wpl = tmp_path / "bad.waypoints"
    bad_wpl.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t0\t0\t0\t1\n1\t0\t3\t16\t0\t0\t0\t0\t95.0\t8.5\t3\t1\n")
    bad_plan = tmp_path / "bad.plan"
    plan = json.loads((EXAMPLES / "missions" / "square_global.plan").read_text())
    plan["mission"]["items"][2]["params"][0] = "soon"
    bad_plan.write_text(json.dumps(plan))
    for args, expected in [
        (["validate", str(bad_wpl)], f"{bad_wpl}: line 3: x: latitude 95.0 out of range"),
        (["upload", str(bad_plan), "--connect", "udpin:127.0.0.1:0"], f"{bad_plan}: mission.items[2].params[0]"),
        (["run", str(tmp_path / "missing.plan")], "missing.plan: cannot read"),
        (["run", str(bad_wpl), "--timeout", "nan"], "argument --timeout: must be a finite number > 0"),
        (["run", str(bad_wpl), "--connect", "tcp:127.0.0.1:0"], "tcpout needs a destination port"),
    ]:
        status, err = mission_cli(capsys, *args)
        assert status == 2 and expected in err, (args, err)
    status, err = mission_cli(capsys, "validate", str(EXAMPLES / "missions" / "square.waypoints"))
    assert status == 0 and "valid, 6 items" in err
    r = subprocess.run(quad_mission("validate", str(bad_wpl)), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "line 3: x: latitude" in r.stderr  # the installed command says the same


def test_quad_mission_without_a_vehicle_exits_1(tmp_path):
    r = subprocess.run(quad_mission("clear", "--connect", "udpin:127.0.0.1:0", "--connect-timeout", "0.5"),
                       capture_output=True, text=True, timeout=60)  # fmt: skip
    assert r.returncode == 1 and "no vehicle heartbeat" in r.stderr


# ---------------------------------------------------------------------- flights
def test_quad_mission_run_reaches_every_item(autopilot):
    r, summary = run_tool(autopilot, quad_mission("run", str(EXAMPLES / "missions" / "square.waypoints"), "--json",
                                                  "--connect", autopilot.tool_url, "--connect-timeout", "30",
                                                  "--timeout", "120"), json_out=True)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    assert summary["all_reached"] and summary["landed"] and summary["disarmed"] and summary["error"] is None
    assert [i["command"] for i in summary["items"]] == ["NAV_TAKEOFF"] + ["NAV_WAYPOINT"] * 4 + ["NAV_LAND"]
    times = [i["time_s"] for i in summary["items"]]
    assert times == sorted(times)
    for item in summary["items"]:
        assert item["reached"] and 0 <= item["worst_tracking_error_m"] < 2.0, item
    assert re.search(r"item [1-6] of 6 \(NAV_[A-Z]+\), distance to next [0-9.]+ m, altitude", r.stderr), r.stderr
    # progress and summary count alike, from 1; the JSON keeps MAVLink's seq (from 0) beside it
    assert "item 1 of 6 NAV_TAKEOFF: reached" in r.stderr and "item 6 of 6 NAV_LAND: reached" in r.stderr
    assert "item 0 " not in r.stderr
    assert [(i["item"], i["seq"]) for i in summary["items"]] == [(k + 1, k) for k in range(6)]
    assert "from 1" in summary["item_numbering"]


def test_a_mission_beyond_the_vehicles_geofence_is_refused_as_px4_does(autopilot, tmp_path, capsys):
    """GF_MAX_HOR_DIST 50 m (set by the fixture), GF_ACTION 3: a waypoint 80 m out is not uploaded (exit 1, says why)."""
    out = Mission((MissionItem(M.MAV_CMD_NAV_TAKEOFF, M.MAV_FRAME_LOCAL_NED, 0, 0, 0, math.nan, 0, 0, -2),
                   MissionItem(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_LOCAL_NED, 0, 0, 0, math.nan, 80.0, 0, -2)))  # fmt: skip
    path = tmp_path / "far.plan"
    write_mission(out, path)
    one = tmp_path / "one.plan"
    write_mission(Mission(out.items[:1]), one)
    status, err = mission_cli(capsys, "validate", str(one))
    assert status == 0 and "valid, 1 item," in err
    r, _ = run_tool(autopilot, quad_mission("upload", str(path), "--connect", autopilot.tool_url,
                                            "--connect-timeout", "30"))  # fmt: skip
    assert r.returncode == 1, r.stderr
    assert "item 2 of 2 is 80.0 m from home, beyond GF_MAX_HOR_DIST 50 m" in r.stderr
    assert "not uploaded" in r.stderr and "GF_ACTION is 3" in r.stderr


def test_quad_mission_run_fails_when_an_item_is_not_reached(autopilot, tmp_path):
    """A timeout too short for the mission: exit 1, the error names the item, and the vehicle lands and disarms."""
    far = Mission((MissionItem(M.MAV_CMD_NAV_TAKEOFF, M.MAV_FRAME_LOCAL_NED, 0, 0, 0, math.nan, 0, 0, -2),
                   MissionItem(M.MAV_CMD_NAV_LOITER_TIME, M.MAV_FRAME_LOCAL_NED, 1.0, 0, 0, 0, 0, 0, -2),
                   MissionItem(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_LOCAL_NED, 0, 0, 0, math.nan, 1.0, 0, -2)))  # fmt: skip
    assert validate(far) == []
    path = tmp_path / "short.plan"
    write_mission(far, path)
    r, summary = run_tool(autopilot, quad_mission("run", str(path), "--json", "--connect", autopilot.tool_url,
                                                  "--connect-timeout", "30", "--timeout", "0.5"),
                          json_out=True)  # fmt: skip
    assert r.returncode == 1, r.stderr[-2000:]
    assert summary["error"].startswith("timeout: 0.5 s passed") and not summary["all_reached"]
    assert summary["landed"] and summary["disarmed"]  # it flew, so it landed and disarmed again


@pytest.mark.parametrize("script,args", [
    ("square_lqg_to_sdre.py", []),
    ("mission_items.py", [str(EXAMPLES / "missions" / "square_global.plan")]),
    ("hover_report.py", ["--hover", "3"]),
])  # fmt: skip
def test_examples_run(autopilot, script, args):
    r, out = run_tool(autopilot, [sys.executable, str(EXAMPLES / script), *args, "--json", "--connect",
                                  autopilot.tool_url], json_out=True)  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    if script == "square_lqg_to_sdre.py":
        assert set(out) == {"LQG", "SDRE"}
        for name in ("LQG", "SDRE"):
            assert out[name]["samples"] > 10 and 0 <= out[name]["rms_m"] <= out[name]["max_m"] < 2.0
    elif script == "mission_items.py":
        assert [i["seq"] for i in out] == list(range(6))
    else:
        # the hover starts within 0.2 m of the target, at the end of the climb; before the take-off's spool-up and
        # ramp (autopilot/flight/takeoff_ramp.py) the estimate was up to 0.59 m off the truth there (this check
        # failed CI with 0.53 m); the flight logs of this module's flights now show at most 0.06 m
        assert abs(out["altitude_estimate_m"] - 1.5) < 0.3 and out["estimate_minus_truth_max_m"] < 0.2


# ---------------------------------------------------------------------- the autopilot restarts
async def test_restart_of_the_autopilot_is_detected(autopilot):
    async with await connect(autopilot) as vehicle:
        await vehicle.wait_for(lambda s: s.attitude is not None and s.attitude.time_boot_s > 3, 20, "3 s of uptime")
        port = int(autopilot.test_url.rsplit(":", 1)[1])
        autopilot.stop()
        await vehicle.wait_for(lambda s: not s.link.connected, 10, "link lost")
        again = AutopilotSubprocess(autopilot.workdir / "again", port, speedup=SPEEDUP)
        try:
            s = await vehicle.wait_for(lambda s: s.link.restarts == 1 and s.link.connected, START_TIMEOUT_S,
                                       "restart detected")  # fmt: skip
            assert s.link.packets_lost < 20  # the new process's sequence numbers are no loss
            texts = [e.text for e in vehicle.events if e.kind == "link"]
            assert any("restarted" in t for t in texts) and any("lost" in t for t in texts)
            assert (await vehicle.get_param("QP_CTRL")) == 0  # the client still works with the new process
        finally:
            again.stop()
