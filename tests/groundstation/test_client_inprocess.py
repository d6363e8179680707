"""The Python client against ``quad-autopilot`` run in-process: telemetry, parameters, commands and steering.

One autopilot with the position sensor is shared by the module, at
``--speedup 5``: ``quad-autopilot``'s own code (`tests.inprocess`) on real
loopback UDP, in a thread of the test process, so no process start and no
second load of numba's kernels (a process adds nothing to what these
check).  Tests run in file order: on the ground (telemetry, parameters,
commands, a second session), then one flight that ends landed and disarmed
where it started.  Every wait is bounded in wall-clock seconds.  The real
process keeps its tests in ``test_client_e2e`` (``quad-mission``, the
examples, a restart).
"""

from __future__ import annotations

import asyncio
import math

import pytest

from autopilot.wire._dialect import mavlink as M
from groundstation.client import CommandError, ConnectionTimeout, ParamError, VehicleClient
from groundstation.missions import Mission, MissionItem
from tests.groundstation.client_vehicle import connect, start_autopilot
from tests.inprocess import InProcessAutopilot


@pytest.fixture(scope="module")
def autopilot(tmp_path_factory):
    ap = start_autopilot(InProcessAutopilot, tmp_path_factory.mktemp("client-inprocess"))
    yield ap
    ap.stop()


# ---------------------------------------------------------------------- connecting
async def test_connect_timeout_names_the_url():
    with pytest.raises(ConnectionTimeout, match=r"no vehicle heartbeat on udpin:127.0.0.1:0 within 0.5 s"):
        await VehicleClient.connect("udpin:127.0.0.1:0", timeout_s=0.5)


async def test_telemetry_snapshot_on_the_ground(autopilot):
    async with await connect(autopilot) as vehicle:

        def complete(s) -> bool:
            records = (
                s.home,
                s.controller,
                s.distance_sensor,
                s.sys_status,
                s.rotors,
                s.sim,
                s.battery,
                s.landed_state,
            )
            return None not in records and None not in (s.controller.name, s.controller.innovation_nis)

        s = await vehicle.wait_for(complete, 20, "every record")
        assert s.mode == "POSCTL" and not s.armed and s.landed_state == "ON_GROUND"
        assert s.heartbeat.autopilot == M.MAV_AUTOPILOT_PX4
        assert s.controller.name == "LQG" and s.controller.solve_time_us is not None
        assert s.home.latitude_deg == pytest.approx(47.397742) and s.home.altitude_amsl_m == pytest.approx(488.0)
        assert abs(s.position_ned_m[2]) < 0.1 and abs(s.altitude_m) < 0.1
        assert s.battery.voltage_v > 10
        assert s.link.connected and s.link.packets_received >= 9 and s.link.packets_lost == 0
        assert s.link.bad_packets == 0 and s.link.heartbeat_age_s < 3
        await vehicle.wait_for(lambda _: vehicle.core.capabilities is not None, 10, "AUTOPILOT_VERSION")
        assert vehicle.core.param_encoding == "bytewise"
        got = [m.get_type() async for m in _first(vehicle.messages("ATTITUDE", "LOCAL_POSITION_NED"), 10)]
        assert set(got) == {"ATTITUDE", "LOCAL_POSITION_NED"}


async def _first(stream, n: int):
    async for msg in stream:
        yield msg
        n -= 1
        if n == 0:
            return


# ---------------------------------------------------------------------- parameters and commands
async def test_parameters_read_write_refuse_list(autopilot):
    async with await connect(autopilot) as vehicle:
        assert await vehicle.get_param("QP_CTRL") == 0
        cruise = await vehicle.get_param_value("MPC_XY_CRUISE")
        assert cruise.param_type == M.MAV_PARAM_TYPE_REAL32
        value = await vehicle.set_param("MPC_XY_CRUISE", 2.5)
        assert value.value == pytest.approx(2.5)
        await vehicle.set_param("MPC_XY_CRUISE", cruise.value)
        with pytest.raises(ParamError) as refused:
            await vehicle.set_param("QP_CTRL", 5)
        assert refused.value.actual == 0 and "QP_CTRL" in refused.value.reason
        with pytest.raises(ParamError, match="no such parameter"):
            await vehicle.get_param("NO_SUCH_PARAM")
        everything = await vehicle.list_params()
        assert len(everything) > 30 and everything["QP_CTRL"].value == 0
        assert [p.index for p in everything.values()] == list(range(len(everything)))
        await vehicle.set_controller("sdre")
        await vehicle.wait_for(lambda s: s.controller.name == "SDRE", 10, "SDRE telemetered")
        await vehicle.set_controller("lqg")


async def test_refused_commands_carry_result_and_reason(autopilot):
    async with await connect(autopilot) as vehicle:
        with pytest.raises(CommandError) as err:
            await vehicle.takeoff(2.0)
        assert err.value.result == M.MAV_RESULT_DENIED and err.value.result_name == "DENIED"
        assert "not armed" in err.value.reason
        with pytest.raises(CommandError) as err:
            await vehicle.return_to_launch()
        assert "not flying" in err.value.reason
        with pytest.raises(ValueError, match="unknown flight mode 'WARP'"):
            await vehicle.set_mode("WARP")
        acks = [e for e in vehicle.events if e.kind == "ack"]
        assert any(e.refused and e.text == "NAV_TAKEOFF: DENIED" for e in acks)


async def test_a_new_session_after_the_gcs_link_counted_as_lost_arms_and_stays_armed(autopilot):
    """Issue 13: two scripted runs back to back, the second after the vehicle counted the first's link as lost.

    The GCS-link failsafe counts COM_DL_LOSS_T on the link clock (wall-clock
    seconds), so the gap between the sessions is a sleep longer than it; what
    is checked is measured in the vehicle's time (ATTITUDE ``time_boot_ms``).
    Before, the new client's arm (sent before its first HEARTBEAT) was accepted
    and the vehicle disarmed in the next sample: "GCS link lost ... on the ground".
    """
    async with await connect(autopilot) as first:
        await first.set_param("COM_DL_LOSS_T", 1.5)
    await asyncio.sleep(2.5)  # > COM_DL_LOSS_T on the link clock: the vehicle now counts its GCS as lost
    async with await connect(autopilot) as second:
        try:
            await second.arm(wait_ready_s=10.0)  # at once, as quad-mission run does
            await second.set_param("COM_DL_LOSS_T", 10.0)  # no heartbeat jitter under load is taken for a loss
            armed_at_ms = (await second.wait_message("ATTITUDE")).time_boot_ms
            await second.wait_message("ATTITUDE", lambda m: m.time_boot_ms > armed_at_ms + 3000, timeout_s=30.0)
            texts = [e.text for e in second.events]
            assert second.state.armed, texts
            assert not any("GCS link lost" in t for t in texts), texts
        finally:
            await second.set_param("COM_DL_LOSS_T", 10.0)
            if second.state.armed:
                await second.disarm()
                await second.wait_disarmed(timeout_s=10.0)


def test_fence_violations_are_counted_from_1_and_off_at_0():
    from groundstation.fence_check import Fence, violations

    m = Mission((MissionItem(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_LOCAL_NED, 0, 0, 0, math.nan, 30.0, 40.0, -60.0),))
    assert violations(m, None, (0.0, 0.0, 0.0), Fence(50.0, 100.0, 3)) == []
    assert violations(m, None, (0.0, 0.0, 0.0), Fence(49.0, 50.0, 3)) == [
        "item 1 of 1 is 50.0 m from home, beyond GF_MAX_HOR_DIST 49 m",
        "item 1 of 1 is 60.0 m above home, beyond GF_MAX_VER_DIST 50 m",
    ]
    assert violations(m, None, (0.0, 0.0, 0.0), Fence(0.0, 0.0, 3)) == []  # 0: that limit is off


# ---------------------------------------------------------------------- a flight
async def test_offboard_goto_hold_and_rc_override_flight(autopilot):
    """One flight through the client's other ways of steering: offboard setpoints, DO_REPOSITION, RC override."""

    def near(target, tol=0.45):
        return lambda s: s.position_ned_m is not None and math.dist(s.position_ned_m, target) < tol

    async with await connect(autopilot) as v:
        await v.wait_disarmed(30)
        await v.arm(wait_ready_s=60)
        await v.takeoff(2.0)
        await v.wait_altitude(2.0, tolerance_m=0.2, timeout_s=60)
        n0, e0, _ = v.state.position_ned_m
        # offboard: the stream first, then the mode; the vehicle flies the setpoints as given
        await v.start_offboard(n0 + 1.0, e0, -2.0, rate_hz=25)
        await v.wait_mode("OFFBOARD")
        await v.wait_for(near((n0 + 1.0, e0, -2.0)), 30, "offboard setpoint 1")
        v.update_offboard(n0 + 1.0, e0 + 1.0, -2.5, rate_hz=25)
        await v.wait_for(near((n0 + 1.0, e0 + 1.0, -2.5)), 30, "offboard setpoint 2")
        v.stop_offboard()  # the stream stops: the vehicle holds by itself (COM_OF_LOSS_T)
        await v.wait_mode("AUTO.LOITER", timeout_s=20)
        # DO_REPOSITION to a latitude/longitude 1.5 m north of the origin, 2 m above home
        lat0, lon0, _ = v.local_origin()
        await v.goto_global(lat0 + 1.5 / 111_320.0, lon0, 2.0)
        await v.wait_for(near((1.5, 0.0, -2.0)), 30, "reposition")
        await v.hold()
        # RC override in ALTCTL: throttle up climbs; released, the altitude is held
        await v.set_mode("ALTCTL")
        start_alt = v.state.altitude_m
        v.rc_sticks(throttle=0.75, rate_hz=25)
        assert v.rc_override_active
        await v.wait_for(lambda s: s.altitude_m > start_alt + 0.5, 30, "climb on the throttle stick")
        await v.wait_for(lambda s: s.rc is not None and s.rc.channels_us[2] == 1750, 10, "RC echoed")
        v.release_rc()
        await v.wait_for(lambda s: s.rc is not None and s.rc.channels_us[2] in (0, 1500), 10, "RC released")
        await v.land()
        await v.wait_landed(60)
        await v.wait_disarmed(30)
