"""MAVLink frames in datagrams: frame length and message id from the header, splitting and packing.

Nothing here verifies a checksum or decodes a payload (that is the codec's
business, `autopilot.wire.codec`): these read only the header, for tlog
records, radio priorities and packing several frames into one datagram.
"""

from __future__ import annotations

from collections.abc import Sequence

from autopilot.wire._dialect import mavlink

__all__ = ["DATAGRAM_PACK_BYTES", "frame_length", "frame_msgid", "pack_frames", "split_frames"]


_V1 = mavlink.PROTOCOL_MARKER_V1  # 0xFE
_V2 = mavlink.PROTOCOL_MARKER_V2  # 0xFD
_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
_V1_BYTE, _V2_BYTE = bytes((_V1,)), bytes((_V2,))


def frame_length(data: bytes | bytearray | memoryview, i: int) -> int:
    """Length of the frame starting at ``data[i]`` (0 if no magic byte there, -1 if cut short)."""
    n = len(data)
    magic = data[i]
    if magic == _V2:
        if i + 3 > n:
            return -1
        length = 12 + data[i + 1] + (13 if data[i + 2] & _SIGNED else 0)
    elif magic == _V1:
        if i + 2 > n:
            return -1
        length = 8 + data[i + 1]
    else:
        return 0
    return length if i + length <= n else -1


def split_frames(data: bytes) -> list[bytes]:
    """Split a datagram into its MAVLink frames, by the length fields in their headers.

    Bytes before a frame marker are skipped, and an incomplete frame at the
    end is dropped.  No checksum is verified (that needs the codec): this is
    for framing (tlog records, priorities), not for trusting content.

    Parameters
    ----------
    data : bytes
        One datagram.

    Returns
    -------
    list of bytes
        The complete-looking frames, in order.
    """
    out: list[bytes] = []
    i, n = 0, len(data)
    while i < n:
        length = frame_length(data, i)
        if length == 0:  # not a frame marker: resynchronise on the next one
            hits = [k for k in (data.find(_V2_BYTE, i + 1), data.find(_V1_BYTE, i + 1)) if k >= 0]
            i = min(hits, default=n)
            continue
        if length < 0:
            break
        out.append(bytes(data[i : i + length]))
        i += length
    return out


#: Frames are packed into datagrams of at most this many bytes (under Ethernet's 1500-byte MTU, as PX4
#: and ArduPilot pack theirs): one sendto, and one wake-up of each client, for several messages.
DATAGRAM_PACK_BYTES = 1400


def pack_frames(frames: Sequence[bytes], max_bytes: int = DATAGRAM_PACK_BYTES) -> list[bytes]:
    """Join whole MAVLink frames into as few datagrams as fit ``max_bytes`` each, in order.

    The inverse of `split_frames`.  A frame longer than ``max_bytes`` goes
    alone; no frame is ever split.  Every MAVLink client parses a datagram
    as a byte stream, so several frames in one are read as if sent apart.

    Parameters
    ----------
    frames : sequence of bytes
    max_bytes : int

    Returns
    -------
    list of bytes
    """
    if max_bytes < 1:
        raise ValueError(f"max_bytes: must be >= 1, got {max_bytes!r}")
    out: list[bytes] = []
    batch: list[bytes] = []
    size = 0
    for frame in frames:
        if batch and size + len(frame) > max_bytes:
            out.append(b"".join(batch))
            batch, size = [], 0
        batch.append(frame)
        size += len(frame)
    if batch:
        out.append(b"".join(batch))
    return out


def frame_msgid(frame: bytes) -> int | None:
    """The message id in a frame's header, or None if ``frame`` does not start with one.

    Parameters
    ----------
    frame : bytes
        Bytes starting with a MAVLink 1 (0xFE) or 2 (0xFD) frame marker.

    Returns
    -------
    int or None
    """
    if len(frame) >= 10 and frame[0] == _V2:
        return frame[7] | (frame[8] << 8) | (frame[9] << 16)
    if len(frame) >= 6 and frame[0] == _V1:
        return frame[5]
    return None
