"""Small helpers shared by the protocol modules: addressing and STATUSTEXT.

STATUSTEXT carries at most 50 bytes of text.  MAVLink 2 added two extension
fields to send longer texts as a sequence of chunks: ``id`` (zero for a
single-chunk text, otherwise an opaque identifier shared by all chunks of one
text) and ``chunk_seq`` (0, 1, 2, ...).  A receiver knows it has the last
chunk when the chunk's text contains a NUL, i.e. is shorter than 50 bytes, so
a text whose length is an exact multiple of 50 gets an extra empty chunk.
"""

from __future__ import annotations

from collections.abc import Sequence

from autopilot.wire._dialect import mavlink

__all__ = [
    "STATUSTEXT_LEN",
    "StatusTextChunker",
    "addressed_to",
    "command_name",
    "join_statustext",
    "statustext",
]

#: Bytes of text in one STATUSTEXT message.
STATUSTEXT_LEN = 50

# chunk_seq is a uint8: at most 256 chunks.
_MAX_CHUNKS = 256


def addressed_to(msg, system_id: int, component_id: int) -> bool:
    """Whether a message is meant for the component ``(system_id, component_id)``.

    A message is ours when its ``target_system`` is ours or 0 (broadcast) and
    its ``target_component`` is ours or 0 (``MAV_COMP_ID_ALL``).  Messages
    without target fields (broadcasts by definition) are always ours.

    Parameters
    ----------
    msg : pymavlink message
        A decoded or freshly constructed message.
    system_id, component_id : int
        Our own MAVLink address.

    Returns
    -------
    bool
    """
    target_system = getattr(msg, "target_system", 0)
    target_component = getattr(msg, "target_component", 0)
    return target_system in (0, system_id) and target_component in (0, component_id)


def command_name(command_id: int) -> str:
    """A short human name for a MAV_CMD id, e.g. ``"NAV_TAKEOFF"``.

    Parameters
    ----------
    command_id : int
        A MAV_CMD value.

    Returns
    -------
    str
        The enum name without its ``MAV_CMD_`` prefix, or ``"command <id>"``
        for an id the dialect does not know.
    """
    entry = mavlink.enums["MAV_CMD"].get(command_id)
    name = getattr(entry, "name", "") if entry is not None else ""
    if not name or name.endswith("ENUM_END"):
        return f"command {command_id}"
    return name.removeprefix("MAV_CMD_")


def _split_utf8(data: bytes, size: int) -> list[bytes]:
    """Split ``data`` into pieces of at most ``size`` bytes on character boundaries."""
    pieces = []
    start = 0
    while start < len(data):
        end = min(start + size, len(data))
        if end < len(data):
            # back off so that a multi-byte UTF-8 sequence is never cut
            while end > start and (data[end] & 0xC0) == 0x80:
                end -= 1
            if end == start:  # pathological: not UTF-8 continuation-safe
                end = min(start + size, len(data))
        pieces.append(data[start:end])
        start = end
    return pieces


class StatusTextChunker:
    """Builds STATUSTEXT messages, chunking long texts with MAVLink 2 ``id``/``chunk_seq``.

    Keeps the counter that gives each multi-chunk text its own ``id``
    (1...65535, wrapping, never 0).

    Examples
    --------
    >>> chunker = StatusTextChunker()
    >>> [m.text for m in chunker("hello", mavlink.MAV_SEVERITY_INFO)]
    ['hello']
    """

    def __init__(self) -> None:
        self._next_id = 1

    def __call__(self, text: str, severity: int = mavlink.MAV_SEVERITY_WARNING) -> list:
        """Return the STATUSTEXT messages carrying ``text``.

        Parameters
        ----------
        text : str
            Any text; encoded as UTF-8.  Texts longer than 256 chunks
            (12 800 bytes) are truncated.
        severity : int
            A MAV_SEVERITY value.

        Returns
        -------
        list of MAVLink_statustext_message
            One message (``id`` = 0) when the text fits in 50 bytes, otherwise
            several chunks sharing one non-zero ``id``.
        """
        data = text.encode("utf-8")
        if len(data) <= STATUSTEXT_LEN:
            return [mavlink.MAVLink_statustext_message(severity, data, 0, 0)]
        pieces = _split_utf8(data, STATUSTEXT_LEN)
        if len(pieces[-1]) == STATUSTEXT_LEN:
            pieces.append(b"")  # the NUL that marks the last chunk
        pieces = pieces[:_MAX_CHUNKS]
        text_id = self._next_id
        self._next_id = self._next_id % 0xFFFF + 1
        return [mavlink.MAVLink_statustext_message(severity, piece, text_id, seq) for seq, piece in enumerate(pieces)]


_default_chunker = StatusTextChunker()


def statustext(text: str, severity: int = mavlink.MAV_SEVERITY_WARNING) -> list:
    """Return the STATUSTEXT messages carrying ``text`` (module-wide chunk ids).

    Parameters
    ----------
    text : str
        The text, any length (see `StatusTextChunker`).
    severity : int
        A MAV_SEVERITY value; WARNING by default.

    Returns
    -------
    list of MAVLink_statustext_message
    """
    return _default_chunker(text, severity)


def join_statustext(messages: Sequence) -> str:
    """Reassemble the text of a sequence of STATUSTEXT chunks (for tests and tools).

    Parameters
    ----------
    messages : sequence of STATUSTEXT messages
        The chunks of one text, in ``chunk_seq`` order.

    Returns
    -------
    str
    """
    raw = b"".join(
        (m._text_raw if isinstance(getattr(m, "_text_raw", None), bytes) else m.text.encode()).split(b"\x00", 1)[0]
        for m in sorted(messages, key=lambda m: m.chunk_seq)
    )
    return raw.decode("utf-8", errors="replace")
