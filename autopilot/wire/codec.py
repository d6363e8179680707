"""Bytes in, messages out (and back): a sans-IO wrapper around pymavlink's codec.

pymavlink's generated ``MAVLink`` object already parses a byte stream and packs
messages; what it lacks for a socket-free core is a place to put the bytes it
writes and a guarantee never to raise on hostile input.  `Codec` adds both:

* `Codec.decode` feeds any bytes to the parser in robust mode and returns the
  well-formed messages of known types.  Everything else (bad CRC, bytes that
  do not start a frame, bad signatures, unknown message ids, an incomplete
  frame at the end of a datagram) is counted in `ParseCounters` and dropped.
  No exception escapes.
* `Codec.encode` packs with ``MAVLink.send`` semantics: the sequence number
  increments and the send counters move, exactly as on a real link.  An
  unsigned MAVLink 2 frame is framed here (the message's own generated code
  packs the payload; the header, the trailing-zero cut and the CRC are one
  ``struct`` call, a slice and one CRC call), the same bytes as pymavlink's
  ``_pack`` at half its cost: telemetry is most of what a vehicle encodes.

Signing: `Codec.enable_signing` hands the codec a
`~autopilot.wire.signing.MessageSigning`: every frame it encodes is signed
(timestamps from that object's clock), and every frame it decodes must pass
`MessageSigning.verify` (signature first, then replay) or is dropped and
counted (``bad_signature``, ``replayed``, ``unsigned``).  Decoding then runs
on a second, keyless parser, so pymavlink's own check (which records a
frame's timestamp before checking its signature) never runs.  The underlying
encoder stays reachable as `Codec.mav`; setting ``codec.mav.signing`` by hand
still works as pymavlink does it (for both directions) if `enable_signing`
is not used.
"""

from __future__ import annotations

import logging
import struct
from dataclasses import dataclass, fields

from autopilot.wire import signing as _signing
from autopilot.wire._dialect import mavlink

__all__ = ["Codec", "ParseCounters"]

_log = logging.getLogger(__name__)

_V2_HEADER = struct.Struct("<BBBBBBBHB")  # marker, len, incompat, compat, seq, sysid, compid, msgid (24 bits)
_CRC = struct.Struct("<H")
_FRAMED_HERE = mavlink.WIRE_PROTOCOL_VERSION == "2.0"  # `Codec.encode` frames unsigned MAVLink 2 itself
_mcrf4xx = getattr(mavlink, "mcrf4xx", None)  # the dialect's compiled CRC (fastcrc) when it has one


def _crc16(data: bytes) -> int:
    """MAVLink's CRC-16/MCRF4XX of ``data`` (the dialect's own implementation)."""
    return _mcrf4xx(data, 0xFFFF) if _mcrf4xx is not None else mavlink.x25crc(data).crc


@dataclass
class ParseCounters:
    """What `Codec.decode` has seen, by kind.

    Attributes
    ----------
    bytes_received : int
        All bytes handed to `Codec.decode`.
    messages : int
        Well-formed messages of known types returned to the caller.
    mavlink1 : int
        Of those, how many came in MAVLink 1 frames.
    bad_crc : int
        Frames whose checksum did not match (corruption, or a message whose
        definition differs from ours).
    bad_magic : int
        Runs of bytes that did not start with a frame marker (0xFD / 0xFE).
    bad_signature : int
        Frames rejected by the signing check (only once signing is set up).
    replayed : int
        Correctly signed frames refused as replays (old timestamp), with `Codec.enable_signing`.
    unsigned : int
        Unsigned frames refused, with `Codec.enable_signing`.
    bad_header : int
        Frames with unknown incompatibility flags.
    truncated : int
        Incomplete frames left over at the end of a datagram (datagram mode).
    unknown_id : int
        Frames with a message id this dialect does not define (their CRC
        cannot be checked, so they are dropped).
    other_errors : int
        Anything else the parser complained about.
    """

    bytes_received: int = 0
    messages: int = 0
    mavlink1: int = 0
    bad_crc: int = 0
    bad_magic: int = 0
    bad_signature: int = 0
    replayed: int = 0
    unsigned: int = 0
    bad_header: int = 0
    truncated: int = 0
    unknown_id: int = 0
    other_errors: int = 0

    @property
    def errors(self) -> int:
        """Everything that was not a good message: the sum of the error counters."""
        return (
            self.bad_crc
            + self.bad_magic
            + self.bad_signature
            + self.replayed
            + self.unsigned
            + self.bad_header
            + self.truncated
            + self.unknown_id
            + self.other_errors
        )

    def as_dict(self) -> dict[str, int]:
        """The counters as a plain dict (for telemetry or logs)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


class _Sink:
    """The "file" pymavlink writes packed frames to: keeps the last frame."""

    __slots__ = ("frames",)

    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))

    def take(self) -> bytes:
        data = b"".join(self.frames)
        self.frames.clear()
        return data


class Codec:
    """MAVLink 2 encoder/decoder for one component, with no IO.

    Parameters
    ----------
    system_id : int
        Our MAVLink system id (1...255), written into every frame we encode.
    component_id : int
        Our MAVLink component id, e.g. ``MAV_COMP_ID_AUTOPILOT1`` (1).
    datagram : bool
        True (the default) for UDP: every `decode` call is one datagram, and
        an incomplete frame at its end is counted as truncated and discarded
        instead of waiting for more bytes.  False for byte streams (serial,
        TCP), where a frame may span several reads.

    Attributes
    ----------
    counters : ParseCounters
        Running counts of what `decode` has seen.

    Examples
    --------
    >>> a, b = Codec(1, 1), Codec(255, 190)
    >>> data = a.encode(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 0, 3))
    >>> [m.get_type() for m in b.decode(data)]
    ['HEARTBEAT']
    """

    def __init__(self, system_id: int, component_id: int, *, datagram: bool = True) -> None:
        if not (0 <= system_id <= 255 and 0 <= component_id <= 255):
            raise ValueError(f"system/component id out of range: {system_id}/{component_id}")
        self._sink = _Sink()
        self._mav = mavlink.MAVLink(self._sink, system_id, component_id)
        self._mav.robust_parsing = True
        self._rx = self._mav  # the parser; a separate keyless one once enable_signing is called
        self._datagram = datagram
        self._signing: _signing.MessageSigning | None = None
        self.counters = ParseCounters()

    # ------------------------------------------------------------ properties
    @property
    def mav(self):
        """The underlying ``pymavlink`` ``MAVLink`` object (signing lives on ``mav.signing``)."""
        return self._mav

    @property
    def signing(self) -> _signing.MessageSigning | None:
        """The signing state set by `enable_signing` (None: signing off)."""
        return self._signing

    def enable_signing(self, signing: _signing.MessageSigning) -> None:
        """Sign every frame from now on and accept only frames `MessageSigning.verify` accepts.

        Parameters
        ----------
        signing : MessageSigning
            The key, our link id and clock, and the replay state.
        """
        self._signing = signing
        s = self._mav.signing
        s.secret_key = signing.key
        s.link_id = signing.link_id
        s.sign_outgoing = True
        if self._rx is self._mav:
            self._rx = mavlink.MAVLink(None, self._mav.srcSystem, self._mav.srcComponent)
            self._rx.robust_parsing = True

    @property
    def system_id(self) -> int:
        """Our system id."""
        return self._mav.srcSystem

    @property
    def component_id(self) -> int:
        """Our component id."""
        return self._mav.srcComponent

    # ------------------------------------------------------------ decoding
    def decode(self, data: bytes) -> list:
        """Parse bytes into messages; never raises.

        Parameters
        ----------
        data : bytes
            One datagram (or, with ``datagram=False``, the next piece of a
            byte stream).  Any content is accepted.

        Returns
        -------
        list of pymavlink messages
            The well-formed messages of known types, in arrival order.  Bad
            and unknown frames are counted in `counters` and left out.
        """
        data = bytes(data)
        self.counters.bytes_received += len(data)
        out: list = []
        self._feed(data, out, count_errors=True)
        if self._datagram and self._rx.buf_len() > 0:
            # An incomplete frame at the end of a datagram will never be
            # completed.  Its length byte may simply be corrupt, so look for
            # frames in what it swallowed, one byte further each time
            # (errors met while resynchronising are not counted again).
            self.counters.truncated += 1
            while self._rx.buf_len() > 0:
                rest = bytes(self._rx.buf[self._rx.buf_index + 1 :])
                self._reset_parser()
                self._feed(rest, out, count_errors=False)
        return out

    def _feed(self, data: bytes, out: list, *, count_errors: bool) -> None:
        chunk = data
        while True:
            try:
                msg = self._rx.parse_char(chunk)
            except Exception:  # noqa: BLE001 - hostile bytes must never escape
                _log.debug("parser raised; resynchronising", exc_info=True)
                if count_errors:
                    self.counters.other_errors += 1
                self._reset_parser()
                return
            chunk = b""
            if msg is None:
                return
            self._classify(msg, out, count_errors)

    def _classify(self, msg, out: list, count_errors: bool = True) -> None:
        if not count_errors and isinstance(msg, (mavlink.MAVLink_bad_data, mavlink.MAVLink_unknown)):
            return
        if isinstance(msg, mavlink.MAVLink_bad_data):
            reason = str(getattr(msg, "reason", ""))
            if reason.startswith("Bad prefix"):
                self.counters.bad_magic += 1
            elif "CRC" in reason:
                self.counters.bad_crc += 1
            elif "signature" in reason.lower():
                self.counters.bad_signature += 1
            elif "incompat" in reason:
                self.counters.bad_header += 1
            else:
                self.counters.other_errors += 1
            return
        if isinstance(msg, mavlink.MAVLink_unknown):
            self.counters.unknown_id += 1
            return
        buf = msg.get_msgbuf()
        if self._signing is not None:
            outcome = self._signing.verify(buf)
            if outcome not in (_signing.OK, _signing.UNSIGNED_ALLOWED):
                if count_errors:
                    field = {_signing.REPLAY: "replayed", _signing.UNSIGNED: "unsigned"}.get(outcome, "bad_signature")
                    setattr(self.counters, field, getattr(self.counters, field) + 1)
                return
            if outcome == _signing.OK:
                msg._signed, msg._link_id = True, buf[-13]
        self.counters.messages += 1
        if buf and buf[0] == mavlink.PROTOCOL_MARKER_V1:
            self.counters.mavlink1 += 1
        out.append(msg)

    def _reset_parser(self) -> None:
        mav = self._rx
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False

    # ------------------------------------------------------------ encoding
    def encode(self, msg) -> bytes:
        """Pack one message into a frame, as ``MAVLink.send`` would.

        The frame carries our system/component id and the next sequence
        number; the send counters of `mav` advance; signing applies if it has
        been enabled on `mav`.

        Parameters
        ----------
        msg : pymavlink message
            A message object, e.g. ``mavlink.MAVLink_heartbeat_message(...)``.

        Returns
        -------
        bytes
            The complete frame.
        """
        mav = self._mav
        if not _FRAMED_HERE or self._signing is not None or mav.signing.sign_outgoing or mav.send_callback is not None:
            if self._signing is not None:
                mav.signing.timestamp = self._signing.next_timestamp()
            mav.send(msg)
            return self._sink.take()
        msg._pack = _Frame(msg, mav)  # the generated pack() hands its payload to _pack: framed here
        buf = msg.pack(mav)
        del msg._pack
        mav.seq = (mav.seq + 1) % 256
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(buf)
        return buf

    def encode_many(self, msgs) -> list[bytes]:
        """Pack several messages, one frame each, in order.

        Parameters
        ----------
        msgs : iterable of pymavlink messages

        Returns
        -------
        list of bytes
        """
        return [self.encode(m) for m in msgs]


class _Frame:
    """pymavlink's ``MAVLink_message._pack`` for an unsigned MAVLink 2 frame: the same bytes, set on the message."""

    __slots__ = ("msg", "mav")

    def __init__(self, msg, mav) -> None:
        self.msg, self.mav = msg, mav

    def __call__(self, mav, crc_extra: int, payload: bytes, force_mavlink1: bool = False) -> bytes:
        msg = self.msg
        if force_mavlink1:  # never asked by Codec.encode: pymavlink's own path, should it be
            return type(msg)._pack(msg, mav, crc_extra, payload, force_mavlink1=True)
        body = payload.rstrip(b"\x00") or payload[:1]  # MAVLink 2 drops the trailing zeros (one byte stays)
        msg_id = msg._header.msgId
        msg._header = header = mavlink.MAVLink_header(msg_id, mlen=len(body), seq=mav.seq, srcSystem=mav.srcSystem,
                                                      srcComponent=mav.srcComponent)  # fmt: skip
        frame = _V2_HEADER.pack(mavlink.PROTOCOL_MARKER_V2, header.mlen, 0, 0, header.seq, header.srcSystem,
                                header.srcComponent, msg_id & 0xFFFF, msg_id >> 16) + body  # fmt: skip
        msg._crc = crc = _crc16(frame[1:] + bytes((crc_extra,)))
        msg._payload = body
        msg._msgbuf = frame = frame + _CRC.pack(crc)
        return frame
