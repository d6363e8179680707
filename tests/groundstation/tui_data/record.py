"""Record what a ground station hears from a real ``quad-autopilot`` into ``flight.tlog``.

Run once (``python tests/groundstation/tui_data/record.py``) to regenerate the
test data of the ground station's snapshot tests: the autopilot starts, the
recorder arms it, takes off to 2.5 m, asks for POSCTL (refused: no position
sensor), switches to SDRE and holds.  Each datagram from the vehicle is
written as a tlog record (8-byte big-endian microseconds, then the frame), as
QGroundControl and MAVProxy write them.  Only standard pymavlink is used here:
this is a fixture, not the ground station.
"""

from __future__ import annotations

import os
import socket
import struct
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT))
from tests.processes import AutopilotSubprocess  # noqa: E402

OUT = Path(__file__).with_name("flight.tlog")


class _Sink:
    def __init__(self) -> None:
        self.data = b""

    def write(self, b: bytes) -> None:
        self.data += b


def main() -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.02)
    ap = AutopilotSubprocess(Path("/tmp/quadpilot-record"), sock.getsockname()[1], "--no-position-sensor",
                             speedup=1, log_dir=False, duration_s=120)  # fmt: skip
    sink = _Sink()
    mav = mavlink.MAVLink(sink, srcSystem=255, srcComponent=190)
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    peer = None
    records = []
    script = [  # (wall seconds after the first heartbeat, message)
        (0.5, lambda: mav.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)),
        (1.0, lambda: mav.param_request_read_encode(1, 1, b"GF_MAX_HOR_DIST", -1)),  # the setpoint form's fence
        (1.1, lambda: mav.param_request_read_encode(1, 1, b"GF_MAX_VER_DIST", -1)),
        (4.0, lambda: mav.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)),
        (4.5, lambda: mav.command_long_encode(1, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, math_nan, 0, 0, 2.5)),
        (11.0, lambda: mav.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 3, 0, 0, 0, 0, 0)),
        (
            12.0,
            lambda: mav.param_set_encode(
                1, 1, b"QP_CTRL", struct.unpack("<f", struct.pack("<i", 1))[0], mavlink.MAV_PARAM_TYPE_INT32
            ),
        ),  # fmt: skip
        (13.0, lambda: mav.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4, 3, 0, 0, 0, 0)),
    ]
    start = None
    last_hb = 0.0
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            now = time.monotonic()
            try:
                data, peer = sock.recvfrom(65535)
            except TimeoutError:
                data = b""
            if data:
                stamp = time.time_ns() // 1000
                for msg in parser.parse_buffer(data) or ():
                    if msg.get_type() == "BAD_DATA":
                        continue
                    records.append(struct.pack(">Q", stamp) + msg.get_msgbuf())
                    if start is None and msg.get_type() == "HEARTBEAT":
                        start = now
            if peer is not None and now - last_hb > 1.0:
                last_hb = now
                sock.sendto(mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(mav),
                            peer)  # fmt: skip
            while start is not None and script and now - start >= script[0][0]:
                _, make = script.pop(0)
                sock.sendto(make().pack(mav), peer)
            if start is not None and now - start > 17.0:
                break
    finally:
        ap.stop()
    OUT.write_bytes(b"".join(records))
    print(f"{len(records)} records, {OUT.stat().st_size} bytes -> {OUT}")


math_nan = float("nan")

if __name__ == "__main__":
    main()
