"""A sans-IO flight for the tests: one `SimulatedVehicle`, a pymavlink ground station, simulated time only.

Every message crosses real MAVLink 2 bytes both ways (the ground station has
its own ``MAVLink`` objects: its own sequence numbers, its own parser); no
sockets, no threads.  Any `AutopilotOptions` (signing, scheduled faults) and
vehicle, a GCS heartbeat that can be switched off, optional MAVLink 2 signing
on the ground side, and the true altitude recorded every sample.
``test_vehicle_protocol.Ground`` is this with the protocol tests' habits.
"""

from __future__ import annotations

import math
import struct
import time

from pymavlink.dialects.v20 import common as mavlink

from autopilot.wire.signing import signing_timestamp
from autopilot.autopilot import AutopilotOptions
from autopilot.sitl.simulated_vehicle import SimulatedVehicle, SimulatorOptions

M = mavlink
VEHICLE = (1, 1)
UINT16_MAX = 65535


class _Sink:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))


def ground_mav(sysid: int = 255, compid: int = 190, key: bytes | None = None, link_id: int = 0):
    """A pymavlink MAVLink object writing to a sink, signing with ``key`` when given."""
    mav = M.MAVLink(_Sink(), sysid, compid)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = link_id
        mav.signing.timestamp = signing_timestamp(time.time())
    return mav


class Flight:
    """One `SimulatedVehicle` and its ground station: ``sim``, its ``ap`` (the autopilot) and ``world``.

    Parameters
    ----------
    vehicle : Vehicle
    options : AutopilotOptions
    key : bytes or None
        Sign what the ground station sends (and verify what it receives) with this key.
    heartbeat : bool
        Send a GCS HEARTBEAT every simulated second while stepping.
    sysid : int
        The ground station's system id.
    simulator : SimulatorOptions or None
        The world's seed, rate and scheduled faults.
    """

    def __init__(self, vehicle, options: AutopilotOptions | None = None, key: bytes | None = None,
                 heartbeat: bool = True, sysid: int = 255, simulator: SimulatorOptions | None = None):  # fmt: skip
        self.sim = SimulatedVehicle(vehicle, options or AutopilotOptions(position_sensor=True), simulator=simulator)
        self.ap = self.sim.autopilot
        self.world = self.sim.world
        self.mav = ground_mav(sysid, key=key)
        self.parser = M.MAVLink(None)
        self.parser.robust_parsing = True
        if key is not None:
            self.parser.signing.secret_key = key
        self.heartbeat = heartbeat
        self._next_heartbeat_s = 0.0
        self.last_heartbeat_s: float | None = None
        self.last_sent_s: float | None = None  # when the ground station last sent anything
        self.log: list = []  # every message from the vehicle
        self._texts: list[str] = []  # texts_of(self.log), kept up to date by decode
        self._text_chunks: dict[int, dict[int, str]] = {}
        self.z_true: list[tuple[float, float]] = []  # (time, true altitude) every sample

    # ------------------------------------------------------------ traffic
    def decode(self, datagrams) -> list:
        out = []
        parser = self.parser
        for data in datagrams:
            for msg in parse_datagram(parser, data):
                if msg.get_type() != "BAD_DATA":
                    out.append(msg)
        self.log += out
        _join_texts(out, self._texts, self._text_chunks)  # as texts_of(self.log), kept as the log grows
        return out

    def frame(self, msg, mav=None) -> bytes:
        """``msg`` packed by ``mav`` (the ground station by default)."""
        mav = mav or self.mav
        mav.send(msg)
        return mav.file.frames.pop()

    def send(self, msg, mav=None) -> list:
        """Send ``msg``; the vehicle's immediate replies."""
        if mav is None or mav is self.mav:
            self.last_sent_s = self.ap.time_s  # anything from the GCS's system id keeps its link alive
        return self.decode(self.sim.receive(self.frame(msg, mav)))

    def command(self, command: int, *params: float, mav=None):
        """COMMAND_LONG; (the ACKs, the STATUSTEXTs) of the immediate replies."""
        p = list(params) + [0.0] * (7 - len(params))
        replies = self.send(M.MAVLink_command_long_message(*VEHICLE, command, 0, *p), mav)
        return [m for m in replies if m.get_type() == "COMMAND_ACK"], texts_of(replies)

    def set_param(self, name: str, value: float) -> list:
        """PARAM_SET (INT32 parameters bytewise, as the vehicle declares); asserts it took. The replies."""
        spec = self.ap.params.spec(name)
        if spec.is_integer:
            wire, kind = struct.unpack("<f", struct.pack("<i", int(value)))[0], M.MAV_PARAM_TYPE_INT32
        else:
            wire, kind = float(value), M.MAV_PARAM_TYPE_REAL32
        replies = self.send(M.MAVLink_param_set_message(*VEHICLE, name.encode(), wire, kind))
        now = self.ap.params.get(name)
        assert now == value or math.isclose(now, value, rel_tol=1e-6), (name, value, texts_of(replies))
        return replies

    # ------------------------------------------------------------ time
    def step(self, n: int = 1) -> list:
        out = []
        for _ in range(n):
            if self.heartbeat and self.ap.time_s >= self._next_heartbeat_s:
                self.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
                self.last_heartbeat_s = self.ap.time_s
                self._next_heartbeat_s = self.ap.time_s + 1.0
            out += self.decode(self.sim.step())
            assert self.ap.failsafe_errors == 0, "the failsafe monitor raised (see the log)"
            # (the plant's live state: truth.position_m[2] without building a Truth a sample)
            self.z_true.append((self.ap.time_s, float(self.world.plant.state_buffer[2])))
        return out

    def run(self, seconds: float) -> list:
        return self.step(int(round(seconds * self.ap.rate_hz)))

    def run_until(self, pred, max_s: float, what: str = "") -> list:
        """Step until ``pred()`` holds (checked every sample); the messages meanwhile."""
        out = []
        for _ in range(int(max_s * self.ap.rate_hz)):
            out += self.step()
            if pred():
                return out
        raise AssertionError(f"not within {max_s} s simulated: {what}; texts {texts_of(self.log)[-12:]}")

    # ------------------------------------------------------------ flying
    def take_off(self) -> None:
        self.run(2.1)  # the estimator's start-up (pre-arm check)
        acks, texts = self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
        acks, texts = self.command(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)
        assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
        self.run_until(lambda: any("Takeoff complete" in t for t in self.texts()[-3:]), 15, "takeoff")
        self.run(1.0)

    def texts(self) -> list[str]:
        """The STATUSTEXTs received so far (``texts_of(self.log)``, without reading the whole log each call)."""
        return list(self._texts)

    def last(self, kind: str):
        return next(m for m in reversed(self.log) if m.get_type() == kind)

    def named(self, name: str) -> float:
        """The latest NAMED_VALUE_FLOAT ``name``."""
        return next(m.value for m in reversed(self.log) if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == name)

    def altitude_range(self, since_s: float) -> tuple[float, float]:
        zs = [z for t, z in self.z_true if t >= since_s]
        return min(zs), max(zs)


def parse_datagram(parser, data: bytes):
    """``parser.parse_buffer(data) or ()``: the messages of a datagram, with the parser's counters as it keeps them.

    A datagram that is one whole MAVLink 2 frame, on a robust parser with nothing buffered and no callback (the
    vehicle sends one frame a datagram), is decoded as parse_buffer would decode it, without its byte-by-byte
    buffer bookkeeping (the flights decode every datagram the vehicle sends); anything else goes through it.
    """
    n, flags = len(data), data[2] if len(data) >= 3 else -1
    if (parser.buf or parser.buf_index or parser.callback is not None or not parser.robust_parsing or n < 3
            or data[0] != M.PROTOCOL_MARKER_V2 or flags & ~M.MAVLINK_IFLAG_SIGNED
            or n != data[1] + M.HEADER_LEN_V2 + 2 + (M.MAVLINK_SIGNATURE_BLOCK_LEN if flags else 0)):  # fmt: skip
        return parser.parse_buffer(data) or ()
    parser.total_bytes_received += n
    parser.have_prefix_error = False
    parser.expected_length = M.HEADER_LEN_V2 + 2
    frame = bytearray(data)
    try:
        msg = parser.decode(frame)
    except M.MAVError as reason:
        msg = M.MAVLink_bad_data(frame, reason.message)
        parser.total_receive_errors += 1
    parser.total_packets_received += 1
    return (msg,)


def texts_of(msgs) -> list[str]:
    """The STATUSTEXTs among ``msgs``, chunked ones (MAVLink 2 ``id``/``chunk_seq``) joined."""
    out: list[str] = []
    _join_texts(msgs, out, {})
    return out


def _join_texts(msgs, out: list[str], chunks: dict[int, dict[int, str]]) -> None:
    """Append the STATUSTEXTs of ``msgs`` to ``out``; ``chunks`` holds the chunked ones still incomplete."""
    for m in msgs:
        if m.get_type() != "STATUSTEXT":
            continue
        if m.id == 0:
            out.append(m.text)
            continue
        parts = chunks.setdefault(m.id, {})
        parts[m.chunk_seq] = m.text
        if len(m.text.encode()) < 50:  # the last chunk (it holds the NUL)
            out.append("".join(parts[k] for k in sorted(parts)))
            del chunks[m.id]


def rc_override(*channels: int):
    """RC_CHANNELS_OVERRIDE with ``channels`` in 1.., the rest of 1-8 ignored (UINT16_MAX), 9-18 ignored (0)."""
    ch = list(channels) + [UINT16_MAX] * (8 - len(channels)) if len(channels) <= 8 else list(channels)
    ch += [0] * (18 - len(ch))
    return M.MAVLink_rc_channels_override_message(*VEHICLE, *ch)
