"""The client under bad conditions: a lossy radio, a bogus "vehicle", signing.

* An autopilot behind its emulated radio losing 20 % of the packets each way
  (``--radio-loss 0.2``): a 30-item mission uploads, and the download equals
  the upload; parameters are written and listed completely.
* A socket that pretends to be a vehicle and sends random bytes, truncated
  frames, bad checksums and NaN fields: counted, no crash, the client stays
  usable.
* An autopilot with ``--signing-key``: the client with the key flies it,
  without the key its commands are ignored, with another key it hears
  nothing and says why.
"""

from __future__ import annotations

import asyncio
import math
import os
import socket
import subprocess

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as pymav

from autopilot.wire._dialect import mavlink as M
from groundstation.client import CommandTimeout, ConnectionTimeout, VehicleClient
from groundstation.missions import Mission, MissionItem, as_transmitted
from tests.processes import START_TIMEOUT_S, AutopilotSubprocess, console_script

pytestmark = pytest.mark.e2e  # real processes (see pyproject's markers)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def thirty_items() -> Mission:
    items = [MissionItem(M.MAV_CMD_NAV_TAKEOFF, M.MAV_FRAME_LOCAL_NED, 0, 0, 0, math.nan, 0, 0, -2.5)]
    for i in range(1, 29):
        if i % 2:
            items.append(MissionItem(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_LOCAL_NED, 0.1 * i, 0.35, 0, math.nan,
                                     0.5 * i, -0.25 * i, -2.0 - 0.1 * i))  # fmt: skip
        else:
            items.append(MissionItem(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0, 0, 0, 10.0 * i,
                                     47.397742 + 3.3e-6 * i, 8.545594 - 1.7e-6 * i, 3.0 + 0.05 * i))  # fmt: skip
    items.append(MissionItem(M.MAV_CMD_NAV_LAND, M.MAV_FRAME_LOCAL_NED, 0, 0, 0, math.nan, 0, 0, 0))
    return Mission(tuple(items))


@pytest.fixture(scope="module")
def lossy(tmp_path_factory):
    port = free_udp_port()
    ap = AutopilotSubprocess(tmp_path_factory.mktemp("lossy"), port, "--radio-loss", "0.2", speedup=2)
    ap.url = f"udpin:127.0.0.1:{port}"
    yield ap
    ap.stop()


async def test_thirty_item_mission_survives_20_percent_loss(lossy):
    mission = thirty_items()
    async with await VehicleClient.connect(lossy.url, timeout_s=START_TIMEOUT_S) as vehicle:
        assert await vehicle.upload_mission(mission) == 30
        back = await vehicle.download_mission()
        assert back.items == as_transmitted(mission).items
        link = vehicle.state.link
    assert link.packets_lost > 0  # the radio did lose packets on the way down
    assert 0.05 < link.loss_fraction < 0.4


async def test_parameters_land_intact_under_loss(lossy):
    async with await VehicleClient.connect(lossy.url, timeout_s=START_TIMEOUT_S) as vehicle:
        for value in (1.5, 2.75, 2.0):
            # 20 % loss each way: a round trip fails 36 % of the time, so six tries
            # all fail once in 460 writes; give it the patience a GCS on a bad link has.
            confirmed = await vehicle.set_param("MPC_XY_CRUISE", value, retries=15)
            assert confirmed.value == pytest.approx(value)
        everything = await vehicle.list_params()
        assert len(everything) == everything["QP_CTRL"].count
        assert everything["MPC_XY_CRUISE"].value == pytest.approx(2.0)


async def test_bogus_vehicle_is_survived():
    """Random bytes, truncated frames, bad CRCs, NaN fields, a stray GCS: counted, no crash, still usable."""
    client = await VehicleClient.listen("udpin:127.0.0.1:0")
    port = client.local_address[1]
    rng = np.random.default_rng(42)
    enc = pymav.MAVLink(None, 1, 1)  # pymavlink as the bogus vehicle's encoder
    enc.robust_parsing = True

    def frame(msg) -> bytes:
        return msg.pack(enc)

    good = [
        frame(pymav.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 1, 3 << 16, 3, 3)),
        frame(pymav.MAVLink_attitude_message(100, math.nan, math.inf, -math.inf, math.nan, 1e38, -1e38)),
        frame(pymav.MAVLink_global_position_int_message(100, 2**31 - 1, -(2**31), -(2**31), 0, -32768, 0, 0, 65535)),
        frame(pymav.MAVLink_named_value_float_message(100, b"ctrl_sdre", math.nan)),
        frame(pymav.MAVLink_statustext_message(4, b"\xff\xfe not utf-8 \x80", 7, 0)),
        frame(pymav.MAVLink_param_value_message(b"QP_CTRL", math.nan, 200, 65535, 65535)),  # unknown type
        frame(pymav.MAVLink_distance_sensor_message(100, 500, 2, 65535, 0, 0, 25, 255)),  # min > max
        frame(pymav.MAVLink_mission_item_reached_message(65535)),
    ]
    stray_gcs = pymav.MAVLink(None, 200, 190)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as bogus:
        try:
            for i in range(4000):
                kind = i % 5
                if kind == 0:
                    data = rng.bytes(int(rng.integers(1, 280)))
                elif kind == 1:
                    f = good[i % len(good)]
                    data = f[: int(rng.integers(1, len(f)))]
                elif kind == 2:
                    b = bytearray(good[i % len(good)])
                    b[int(rng.integers(1, len(b)))] ^= 1 << int(rng.integers(0, 8))
                    data = bytes(b)
                elif kind == 3:
                    data = b"".join(good)  # several frames in one datagram
                else:
                    data = pymav.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, 8, 0, 0, 4, 3).pack(stray_gcs)
                bogus.sendto(data, ("127.0.0.1", port))
                if i % 25 == 0:  # let the client read before the socket's buffer fills (datagrams would be dropped)
                    await asyncio.sleep(0.002)
            await client.wait_for(lambda s: s.link.packets_received > 1000, 60, "the bogus traffic read")
            s = client.state
            assert client.core.vehicle == (1, 1) and s.mode == "POSCTL"
            assert s.link.bad_packets > 500 and client.core.handler_errors == 0
            assert client.core.other_traffic > 0  # the stray GCS was not taken for the vehicle
            assert math.isnan(s.attitude.roll_rad) and s.global_position.heading_deg is None
            assert s.distance_sensor.distance_m is None
            # still usable: a command to a "vehicle" that never answers times out cleanly
            with pytest.raises(CommandTimeout):
                await client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=0.2, retries=1)
        finally:
            await client.close()


@pytest.fixture(scope="module")
def signed(tmp_path_factory):
    workdir = tmp_path_factory.mktemp("signed")
    key_path = workdir / "key"
    key = bytes(range(32))
    key_path.write_text(key.hex())
    os.chmod(key_path, 0o600)
    port = free_udp_port()
    ap = AutopilotSubprocess(workdir, port, "--signing-key", str(key_path), speedup=2)
    ap.url, ap.key, ap.key_path = f"udpin:127.0.0.1:{port}", key, key_path
    yield ap
    ap.stop()


async def test_signing_with_the_key_without_it_and_with_another(signed):
    async with await VehicleClient.connect(signed.url, timeout_s=START_TIMEOUT_S, signing_key=signed.key) as v:
        assert await v.get_param("QP_CTRL") == 0  # a signed request answered
        assert v.state.link.signing["good"] > 0 and v.state.link.signing["bad_signature"] == 0
    # without a key we hear the (signed) telemetry, but the vehicle ignores our unsigned commands
    async with await VehicleClient.connect(signed.url, timeout_s=START_TIMEOUT_S) as v:
        with pytest.raises(CommandTimeout):
            await v.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, timeout_s=0.3, retries=1)
    # another key: every packet is refused, and the timeout says so
    with pytest.raises(ConnectionTimeout, match="refused by signing.*does the vehicle use this key"):
        await VehicleClient.connect(signed.url, timeout_s=2.0, signing_key=bytes(32))


def test_quad_mission_signs_with_a_key_file(signed, tmp_path):
    r = subprocess.run(console_script("quad-mission") + ["clear", "--connect", signed.url, "--connect-timeout", "30",
                                                         "--signing-key", str(signed.key_path)],
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 0 and "mission cleared" in r.stderr, r.stderr
    loose = tmp_path / "loose.key"
    loose.write_text(signed.key.hex())
    os.chmod(loose, 0o644)
    r = subprocess.run(console_script("quad-mission") + ["clear", "--connect", signed.url, "--signing-key", str(loose)],
                       capture_output=True, text=True, timeout=60)  # fmt: skip
    assert r.returncode == 2 and f"--signing-key: signing key {loose}: permissions" in r.stderr, r.stderr


@pytest.fixture(scope="module")
def very_lossy(tmp_path_factory):
    port = free_udp_port()
    ap = AutopilotSubprocess(tmp_path_factory.mktemp("very-lossy"), port, "--radio-loss", "0.3", "--radio-latency",
                             "200", "--seed", "5", speedup=1)  # fmt: skip
    ap.url = f"udpin:127.0.0.1:{port}"
    yield ap
    ap.stop()


async def test_the_ground_station_stays_connected_and_shows_the_loss_at_30_percent_and_200_ms(very_lossy):
    """Issue 7's lossy radio: 30 % loss each way and 200 ms latency; the link never drops, the bar shows the loss."""
    from groundstation.tui.views import format_link, link_view

    async with await VehicleClient.connect(very_lossy.url, timeout_s=START_TIMEOUT_S) as vehicle:
        for _ in range(40):  # 10 s of wall time, at speedup 1
            await asyncio.sleep(0.25)
            link = vehicle.state.link
            assert link.connected, f"link dropped: heartbeat {link.heartbeat_age_s} s old"
        # retried until acknowledged: an attempt needs both ways through (0.7² ≈ 0.5), so allow many
        confirmed = await vehicle.set_param("MPC_XY_CRUISE", 2.25, M.MAV_PARAM_TYPE_REAL32, retries=20)
        assert confirmed.value == pytest.approx(2.25)
        state = vehicle.state
    assert 0.15 < state.link.loss_fraction < 0.45  # the radio's 30 %, seen from the sequence numbers
    text = format_link(link_view(state, very_lossy.url)).plain
    assert f"lost {state.link.packets_lost} (" in text and "LINK ●" in text
    assert state.link.link_losses == 0  # heartbeats go missing, three in a row now and then; the telemetry flows
