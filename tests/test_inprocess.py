"""`tests.inprocess.InProcessAutopilot`: quad-autopilot's own code in the test process, as a process behaves."""

from __future__ import annotations


import pytest
from pymavlink import mavutil

from groundstation.client import VehicleClient
from tests.inprocess import InProcessAutopilot
from tests.processes import free_udp_port


async def test_it_serves_a_client_on_loopback_and_stops_as_sigterm_does_closing_its_logs(tmp_path):
    port = free_udp_port()
    ap = InProcessAutopilot(tmp_path, port, speedup=5, duration_s=600)
    try:
        async with await VehicleClient.connect(f"udpin:127.0.0.1:{port}", timeout_s=60) as vehicle:
            await vehicle.wait_message("ATTITUDE", lambda m: m.time_boot_ms > 2000, timeout_s=60)
            assert (await vehicle.set_param("MPC_XY_CRUISE", 3.0)).value == pytest.approx(3.0)
        assert ap.alive()
    finally:
        status = ap.stop()
    assert status == 0 and not ap.alive()
    assert ap.vehicle.time_s > 2.0  # simulated seconds, as the vehicle counted them
    (tlog,) = (tmp_path / "logs").glob("*.tlog")
    conn = mavutil.mavlink_connection(str(tlog), robust_parsing=True)
    assert conn.recv_match(type="HEARTBEAT") is not None  # closed and readable
    conn.close()
    assert "MPC_XY_CRUISE" in (tmp_path / "state" / "instance-0" / "params.toml").read_text()  # its own state dir


def test_bad_input_ends_it_at_start_with_the_commands_message_and_status(tmp_path):
    with pytest.raises(AssertionError, match=r"status 2\): quad-autopilot: error: --fault: NO_SUCH"):
        InProcessAutopilot(tmp_path, free_udp_port(), "--fault", "NO_SUCH=1@0")
