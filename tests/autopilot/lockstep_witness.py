"""A seeded lock-step flight recorded message by message, the witness that a faster step changes no result.

`record` flies one `SimulatedVehicle` (LQG, the default sensors, a scheduled
sonar fault) through take-off, a reposition, stream-rate changes, one-shot
requests, a parameter change, a ground-station loss and its failsafe, RTL and
landing, with a pymavlink ground station on the sans-IO seam, and returns
every message the vehicle sent (with the simulated time of the sample or
reply that produced it) and the true and estimated states of every sample.
The few fields that report the host's wall clock (SYS_STATUS ``load``,
NAMED_VALUE_FLOAT ``ctrl_us`` and ``loop_us``) are left out, and a chunked
STATUSTEXT's ``id`` (a counter of the process, so it depends on what ran
before) is numbered by appearance; everything else is compared exactly.

`digests` condenses a record to one hash per simulated second (so a
difference is pinned to its second); ``tests/autopilot/data/lockstep_witness.json``
holds the digests of the flight recorded on the code before the lock-step
step was trimmed.  Regenerate it (only for a change that is meant to alter
the flight) with ``python -m tests.autopilot.lockstep_witness --write``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path

from autopilot.autopilot import AutopilotOptions
from autopilot.sitl.simulated_vehicle import SimulatorOptions
from tests.autopilot.flight import VEHICLE, Flight, M

GOLDEN = Path(__file__).parent / "data" / "lockstep_witness.json"
#: fields that report the host's wall clock, not the flight: left out of the record
WALL_CLOCK_FIELDS = {"SYS_STATUS": ("load",)}
WALL_CLOCK_NAMES = (b"ctrl_us", b"loop_us", "ctrl_us", "loop_us")


def _canonical(msg, text_ids: dict[int, int]) -> str:
    d = msg.to_dict()
    kind = d.pop("mavpackettype")
    for name in WALL_CLOCK_FIELDS.get(kind, ()):
        d.pop(name)
    if kind == "NAMED_VALUE_FLOAT" and d["name"] in WALL_CLOCK_NAMES:
        d.pop("value")
    if kind == "STATUSTEXT" and d["id"]:  # a chunked text's id comes from a counter of the process: by appearance
        d["id"] = text_ids.setdefault(d["id"], len(text_ids) + 1)
    return f"{msg.get_seq()} {kind} {sorted(d.items())!r}"


class _Recorder(Flight):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.lines: list[tuple[float, str]] = []
        self._text_ids: dict[int, int] = {}

    def decode(self, datagrams) -> list:
        out = super().decode(datagrams)
        t = self.ap.time_s
        self.lines.extend((t, _canonical(m, self._text_ids)) for m in out)
        return out

    def step(self, n: int = 1) -> list:
        out = []
        for _ in range(n):
            out += super().step()
            x_true, x_hat = self.world.truth.euler_state(), self.ap.onboard.last_x_hat
            self.lines.append((self.ap.time_s, "x " + x_true.tobytes().hex() + " " + x_hat.tobytes().hex()))
        return out


def record() -> list[tuple[float, str]]:
    """The witness flight: (simulated s, canonical message or ``x <true> <estimate>``) in the order produced."""
    from sim.params import load_vehicle

    simulator = SimulatorOptions(seed=7, faults=((14.0, "SIM_SONAR_FAIL", 1.0), (16.0, "SIM_SONAR_FAIL", 0.0)))
    f = _Recorder(load_vehicle("default"), AutopilotOptions(position_sensor=True), simulator=simulator)
    f.take_off()
    nan = math.nan
    ack, _ = f.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 10_000)  # 100 Hz
    ack, _ = f.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HIGHRES_IMU, -1)  # off
    ack, _ = f.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SYSTEM_TIME, 300_000)  # on request only: on
    f.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    f.run(1.0)
    lat, lon, alt = f.ap.options.home
    f.send(M.MAVLink_command_int_message(*VEHICLE, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                         -1, 0, 0, nan, int((lat + 3e-5) * 1e7), int((lon + 4e-5) * 1e7), 4.0))  # fmt: skip
    f.run(3.0)
    f.set_param("MPC_XY_VEL_MAX", 2.0)
    f.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 0)  # back to the default
    f.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE)
    f.send(M.MAVLink_command_int_message(*VEHICLE, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                         -1, 0, 0, nan, int(lat * 1e7), int(lon * 1e7), 3.0))  # fmt: skip
    f.run(4.0)  # the sonar fails at 14 s and recovers at 16 s meanwhile
    f.heartbeat = False  # the ground station goes quiet: the data-link failsafe
    f.run(float(f.ap.params.get("COM_DL_LOSS_T")) + 3.0)
    f.heartbeat = True
    f.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    f.run(25.0)
    return f.lines


def digests(lines) -> list[list]:
    """[second, lines, sha256 of that second's lines (16 hex digits)] for every simulated second."""
    out: dict[int, hashlib._Hash] = {}
    counts: dict[int, int] = {}
    for t, line in lines:
        k = int(math.floor(t + 1e-9))
        out.setdefault(k, hashlib.sha256()).update(f"{t!r} {line}\n".encode())
        counts[k] = counts.get(k, 0) + 1
    return [[k, counts[k], h.hexdigest()[:16]] for k, h in sorted(out.items())]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"write the digests to {GOLDEN}")
    parser.add_argument("--dump", type=Path, default=None, help="write the full record (one line each) here")
    args = parser.parse_args(argv)
    lines = record()
    if args.dump is not None:
        args.dump.write_text("".join(f"{t!r} {line}\n" for t, line in lines))
    d = digests(lines)
    if args.write:
        GOLDEN.write_text(json.dumps(d) + "\n")
    print(f"{len(lines)} lines over {len(d)} simulated seconds", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
