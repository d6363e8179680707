"""Hostile MAVLink traffic, by class, for the robustness tests and ``benchmarks/robustness.py``.

Every class is traffic the vehicle must survive *without acting on it*:

``random``       random bytes;
``truncated``    valid frames cut short;
``bad_crc``      valid frames with a corrupted byte (CRC mismatch);
``unknown_id``   well-formed MAVLink 2 frames of message ids the dialect does not define;
``wrong_target`` valid commands, parameter and mission writes, setpoints for another system or component;
``bad_fields``   valid frames from the ground station's own system id whose fields are NaN, +-inf or out of
                 range, of every message type the vehicle acts on (commands, setpoints, RC override, manual
                 control, parameter writes, SET_MODE);
``flood``        bursts of harmless valid messages, hundreds per control period;
``unsigned``     valid commands without a signature (only hostile when the vehicle signs).

The generator is seeded (`numpy.random.Generator`), so a run is repeatable.
Frames are packed by pymavlink ``MAVLink`` objects of their own (GCS system
255, component 190 unless the class says otherwise).
"""

from __future__ import annotations

import math
import struct

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

M = mavlink
VEHICLE = (1, 1)
CLASSES = ("random", "truncated", "bad_crc", "unknown_id", "wrong_target", "bad_fields", "flood", "unsigned")
_POS_MASK = 0b110111111000
_BAD_FLOATS = (math.nan, math.inf, -math.inf, 1e30, -1e30, 3.4e38)


class _Sink:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))


def _packer(sysid: int = 255, compid: int = 190):
    return M.MAVLink(_Sink(), sysid, compid)


def _pack(mav, msg) -> bytes:
    mav.send(msg)
    return mav.file.frames.pop()


def _unknown_ids() -> list[int]:
    return [i for i in (7, 13, 99, 180, 255, 9999, 60000, 0xFFFFFF) if i not in M.mavlink_map]


class HostileTraffic:
    """Datagrams of hostile traffic.

    Parameters
    ----------
    rng : numpy.random.Generator
    target : (system, component)
        The vehicle (``wrong_target`` aims elsewhere, the rest at it).
    """

    def __init__(self, rng: np.random.Generator, target: tuple[int, int] = VEHICLE):
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng: must be a numpy.random.Generator, got {type(rng).__name__}")
        self.rng = rng
        self.target = target
        self.gcs = _packer()
        self._unknown = _unknown_ids()

    # ------------------------------------------------------------ valid traffic to spoil
    def valid_messages(self, target: tuple[int, int] | None = None) -> list:
        """Messages the vehicle would act on (for ``target``), with sane fields."""
        ts, tc = target or self.target
        return [
            M.MAVLink_command_long_message(ts, tc, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0),
            M.MAVLink_command_long_message(ts, tc, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0),
            M.MAVLink_command_long_message(ts, tc, M.MAV_CMD_DO_SET_MODE, 0, 129, 4, 6, 0, 0, 0, 0),
            M.MAVLink_command_int_message(
                ts,
                tc,
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                M.MAV_CMD_DO_REPOSITION,
                0,
                0,
                -1,
                0,
                0,
                0,
                473977420,
                85455940,
                3.0,
            ),  # fmt: skip
            M.MAVLink_param_set_message(ts, tc, b"MIS_TAKEOFF_ALT", 4.0, M.MAV_PARAM_TYPE_REAL32),
            M.MAVLink_mission_count_message(ts, tc, 2, 0),
            M.MAVLink_mission_clear_all_message(ts, tc, 0),
            M.MAVLink_set_position_target_local_ned_message(
                0, ts, tc, M.MAV_FRAME_LOCAL_NED, _POS_MASK, 1.0, 0.0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0
            ),  # fmt: skip
            M.MAVLink_set_attitude_target_message(0, ts, tc, 0, [1, 0, 0, 0], 0, 0, 0, 0.7),
            M.MAVLink_rc_channels_override_message(ts, tc, 1500, 1500, 1900, 1500, *([65535] * 4), *([0] * 10)),
            M.MAVLink_manual_control_message(ts, 0, 0, 900, 0, 0),
            M.MAVLink_set_mode_message(ts, 1, 6 << 16),
        ]

    def valid_frames(self) -> list[bytes]:
        return [_pack(self.gcs, m) for m in self.valid_messages()]

    # ------------------------------------------------------------ the classes
    def random(self) -> bytes:
        n = int(self.rng.integers(1, 300))
        data = bytearray(self.rng.integers(0, 256, n, dtype=np.uint8).tobytes())
        if n > 1 and self.rng.random() < 0.5:
            data[0] = 0xFD  # looks like a frame start
        return bytes(data)

    def _some_valid_frame(self) -> bytes:
        msgs = self.valid_messages()
        return _pack(self.gcs, msgs[int(self.rng.integers(len(msgs)))])

    def truncated(self) -> bytes:
        frame = self._some_valid_frame()
        return frame[: int(self.rng.integers(1, len(frame)))]

    def bad_crc(self) -> bytes:
        frame = bytearray(self._some_valid_frame())
        i = int(self.rng.integers(10, len(frame)))  # payload or CRC, never the header (that would be another class)
        frame[i] ^= int(self.rng.integers(1, 256))
        return bytes(frame)

    def unknown_id(self) -> bytes:
        msgid = self._unknown[int(self.rng.integers(len(self._unknown)))]
        payload = self.rng.integers(0, 256, int(self.rng.integers(1, 60)), dtype=np.uint8).tobytes()
        header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, int(self.rng.integers(256)), 255, 190,
                             msgid & 0xFFFF, msgid >> 16)  # fmt: skip
        return header + payload + self.rng.integers(0, 256, 2, dtype=np.uint8).tobytes()

    def wrong_target(self) -> bytes:
        other = (self.target[0] + 1, self.target[1]) if self.rng.random() < 0.5 else (self.target[0], 5)
        msgs = [m for m in self.valid_messages(other) if m.get_type() not in ("MANUAL_CONTROL",)]
        msgs = [m for m in msgs if m.get_type() != "SET_MODE" or other[1] == self.target[1]]
        return _pack(self.gcs, msgs[int(self.rng.integers(len(msgs)))])

    def bad_fields(self) -> bytes:
        ts, tc = self.target
        r = self.rng
        bad = _BAD_FLOATS[int(r.integers(len(_BAD_FLOATS)))]
        inf = math.inf if r.random() < 0.5 else -math.inf
        kind = int(r.integers(9))
        if kind == 0:  # a position setpoint at NaN / inf / far outside the fence
            xyz = [1.0, 0.0, -3.0]
            xyz[int(r.integers(3))] = bad
            msg = M.MAVLink_set_position_target_local_ned_message(0, ts, tc, M.MAV_FRAME_LOCAL_NED, _POS_MASK,
                                                                  *xyz, 0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
        elif kind == 1:
            q = [1.0, 0.0, 0.0, 0.0]
            q[int(r.integers(4))] = bad if not math.isfinite(bad) else 40.0  # NaN/inf, or far from unit length
            msg = M.MAVLink_set_attitude_target_message(0, ts, tc, 0, q, 0, 0, 0, 0.6)
        elif kind == 2:  # RC pulses no receiver gives
            ch = [1500, 1500, 1500, 1500] + [65535] * 4 + [0] * 10
            ch[int(r.integers(4))] = int(r.choice([1, 500, 2500, 30000, 65533]))
            msg = M.MAVLink_rc_channels_override_message(ts, tc, *ch)
        elif kind == 3:
            axes = [0, 0, 500, 0]
            axes[int(r.integers(4))] = int(r.choice([-32768, -1001, 1001, 32766]))
            msg = M.MAVLink_manual_control_message(ts, *axes, 0)
        elif kind == 4:  # commands that would change the flight, with an infinite parameter
            cmd = [M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                   M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_CMD_DO_REPOSITION][int(r.integers(5))]  # fmt: skip
            p = [0.0] * 7
            p[int(r.integers(7))] = inf
            msg = M.MAVLink_command_long_message(ts, tc, cmd, 0, *p)
        elif kind == 5:  # set mode with NaN / inf / unknown modes
            p1, p2, p3 = [(math.nan, 4, 6), (129, inf, 0), (129, 99, 0), (129, 4, 77), (0, 4, 6)][int(r.integers(5))]
            msg = M.MAVLink_command_long_message(ts, tc, M.MAV_CMD_DO_SET_MODE, 0, p1, p2, p3, 0, 0, 0, 0)
        elif kind == 6:  # reposition outside the geofence or off the globe, speeds no vehicle flies
            which = int(r.integers(3))
            if which == 0:
                msg = M.MAVLink_command_long_message(ts, tc, M.MAV_CMD_DO_REPOSITION, 0, -1, 0, 0, math.nan,
                                                     47.397742 + 0.01, 8.545594, math.nan)  # fmt: skip
            elif which == 1:
                msg = M.MAVLink_command_int_message(ts, tc, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                    M.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, 0, 2_000_000_000,
                                                    85455940, 3.0)  # fmt: skip
            else:
                speed = float(r.choice([1e9, -5.0, 500.0]))
                msg = M.MAVLink_command_long_message(ts, tc, M.MAV_CMD_DO_CHANGE_SPEED, 0, 1, speed, -1, 0, 0, 0, 0)
        elif kind == 7:  # parameter writes out of range, NaN, inf
            name = [b"MIS_TAKEOFF_ALT", b"MPC_XY_CRUISE", b"COM_DL_LOSS_T", b"GF_MAX_VER_DIST"][int(r.integers(4))]
            msg = M.MAVLink_param_set_message(ts, tc, name, bad if bad != 1e30 else -1e30, M.MAV_PARAM_TYPE_REAL32)
        else:
            msg = M.MAVLink_set_mode_message(ts, 1, int(r.choice([0xFFFFFFFF, 99 << 16, (4 << 16) | (99 << 24)])))
        return _pack(self.gcs, msg)

    def flood(self, n: int = 300) -> list[bytes]:
        """``n`` harmless valid datagrams at once (HEARTBEATs of another vehicle, unanswered requests)."""
        other = _packer(77, 1)
        hb = M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_GENERIC, 0, 0, 0, 3)
        return [_pack(other, hb) for _ in range(n)]

    def unsigned(self) -> bytes:
        return self._some_valid_frame()

    def datagram(self, kind: str) -> bytes:
        """One datagram of class ``kind`` (not ``flood``)."""
        if kind not in CLASSES or kind == "flood":
            raise ValueError(f"kind: must be one of {CLASSES} but flood, got {kind!r}")
        return getattr(self, kind)()
