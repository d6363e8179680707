"""MAVLink 2 message signing: the shared secret, as both ends load it.

The vehicle (``quad-autopilot --signing-key FILE``) and the ground station
(``quad-gcs``, ``quad-mission``, the Python client) read the same key file
with `load_signing_key` (their CLIs through `signing_key_option`), so the two
ends cannot disagree on its format.

Key file format: the 32-byte secret, either raw (exactly 32 bytes) or as 64
hexadecimal characters (surrounding whitespace ignored), e.g. made with
``python -c "import secrets; print(secrets.token_hex(32))" > key``.  As with
an SSH private key, a file that other users can read is refused.

`MessageSigning` is the rest of MAVLink 2 signing, sans IO: it stamps what
we send and checks what arrives (mavlink.io/en/guide/message_signing.html).
It verifies the signature *before* it touches any replay state: pymavlink's
own check records a frame's timestamp before comparing signatures, so one
forged frame with a far-future timestamp would lock the real sender out.

* A frame is accepted when its signature is the first 6 bytes of
  ``SHA-256(key + frame without the signature)`` and its timestamp is newer
  than the last one accepted from the same stream ``(link_id, system,
  component)``; a stream not seen before must not be more than
  `MAX_NEW_STREAM_AGE_S` (one minute) behind our clock (the spec's rule).
* Our clock is the wall clock in the spec's units (10 us since 2015-01-01
  UTC), never behind the newest timestamp accepted, and it increases by one
  per frame sent: a restarted vehicle does not accept frames recorded before
  the restart, and a receiver never sees our timestamps go backwards.
* Unsigned frames are refused except for message ids in ``allow_unsigned``
  (RADIO_STATUS by default: radio modems inject it unsigned, as PX4 and
  ArduPilot allow).
"""

from __future__ import annotations

import hashlib
import hmac
import stat
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, fields
from pathlib import Path

__all__ = [
    "DEFAULT_ALLOW_UNSIGNED",
    "KEY_BYTES",
    "MAX_NEW_STREAM_AGE_S",
    "MessageSigning",
    "SIGNING_EPOCH_UNIX_S",
    "SigningCounters",
    "SigningKeyError",
    "load_signing_key",
    "signing_key_option",
    "signing_timestamp",
]

#: Length of a MAVLink 2 signing secret key, bytes.
KEY_BYTES = 32


class SigningKeyError(ValueError):
    """A signing key file that is missing, unsafe or not a 32-byte key; the message says which."""


def load_signing_key(path: str | Path) -> bytes:
    """Read a MAVLink 2 signing key file.

    Parameters
    ----------
    path : str or Path
        The key file: 32 raw bytes, or 64 hex characters.

    Returns
    -------
    bytes
        The 32-byte secret key.

    Raises
    ------
    SigningKeyError
        The file cannot be read, is readable or writable by other users
        (group or world), or does not hold a 32-byte key.
    """
    path = Path(path)
    try:
        mode = path.stat().st_mode
        data = path.read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"signing key {path}: cannot read ({exc.strerror})") from exc
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise SigningKeyError(
            f"signing key {path}: permissions {stat.filemode(mode)} let other users read it; run `chmod 600 {path}`"
        )
    if len(data) == KEY_BYTES:
        return data
    text = data.strip()
    if len(text) == 2 * KEY_BYTES:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    raise SigningKeyError(
        f"signing key {path}: expected {KEY_BYTES} raw bytes or {2 * KEY_BYTES} hex characters, got {len(data)} bytes"
    )


def signing_key_option(path: str | Path | None, option: str = "--signing-key") -> bytes | None:
    """The key a command line's ``--signing-key FILE`` names (None without one): what every tool's CLI calls.

    Raises
    ------
    SigningKeyError
        As `load_signing_key`, the message led by ``option`` for the CLI's one-line error.
    """
    if path is None:
        return None
    try:
        return load_signing_key(path)
    except SigningKeyError as err:
        raise SigningKeyError(f"{option}: {err}") from None


# ====================================================================== signing and verification
#: The signing timestamp's epoch, 2015-01-01 00:00:00 UTC, in Unix seconds.
SIGNING_EPOCH_UNIX_S = 1_420_070_400
#: A stream seen for the first time may be this far behind our clock (the spec: one minute).
MAX_NEW_STREAM_AGE_S = 60.0
#: Message ids accepted unsigned while signing is on: RADIO_STATUS (109), injected by radio modems.
DEFAULT_ALLOW_UNSIGNED = frozenset({109})

_V2 = 0xFD
_IFLAG_SIGNED = 0x01
_SIGNATURE_LEN = 13  # link id (1), timestamp (6), signature (6)
_TICKS_PER_S = 100_000  # the timestamp's unit is 10 us

#: `MessageSigning.verify` outcomes.
OK, UNSIGNED_ALLOWED, UNSIGNED, BAD_SIGNATURE, REPLAY = "ok", "unsigned_allowed", "unsigned", "bad_signature", "replay"


def signing_timestamp(unix_s: float) -> int:
    """The MAVLink 2 signing timestamp for a Unix time: 10 us units since 2015-01-01 UTC (>= 0)."""
    return max(0, int((unix_s - SIGNING_EPOCH_UNIX_S) * _TICKS_PER_S))


@dataclass
class SigningCounters:
    """What `MessageSigning.verify` has decided, by outcome.

    Attributes
    ----------
    good : int
        Signed frames accepted.
    bad_signature : int
        Signed frames whose signature does not match our key (forged, corrupted, or another key).
    replay : int
        Correctly signed frames with a timestamp not newer than the stream's last (replays), or a
        new stream more than a minute behind our clock.
    unsigned : int
        Unsigned frames refused.
    unsigned_allowed : int
        Unsigned frames let through (``allow_unsigned``).
    """

    good: int = 0
    bad_signature: int = 0
    replay: int = 0
    unsigned: int = 0
    unsigned_allowed: int = 0

    @property
    def rejected(self) -> int:
        """Every frame refused."""
        return self.bad_signature + self.replay + self.unsigned

    def as_dict(self) -> dict[str, int]:
        """The counters as a plain dict."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


class MessageSigning:
    """MAVLink 2 signing state of one end: the key, our link id and clock, the streams heard.

    Parameters
    ----------
    key : bytes
        The 32-byte secret (`load_signing_key`).
    link_id : int
        Our link id (0...255), written into every frame we sign.
    clock : callable
        Unix seconds (``time.time`` by default); injected for tests.
    allow_unsigned : iterable of int
        Message ids accepted without a signature (`DEFAULT_ALLOW_UNSIGNED`).

    Attributes
    ----------
    counters : SigningCounters
    last_rejection : tuple or None
        ``(outcome, msgid, system, component)`` of the latest refused frame.
    """

    def __init__(self, key: bytes, link_id: int = 0, clock: Callable[[], float] = time.time,
                 allow_unsigned: Iterable[int] = DEFAULT_ALLOW_UNSIGNED) -> None:  # fmt: skip
        if not isinstance(key, (bytes, bytearray)) or len(key) != KEY_BYTES:
            raise ValueError(f"key: must be {KEY_BYTES} bytes, got {type(key).__name__} of length {len(key)}")
        if not (isinstance(link_id, int) and 0 <= link_id <= 255):
            raise ValueError(f"link_id: must be an integer in 0..255, got {link_id!r}")
        self.key = bytes(key)
        self.link_id = link_id
        self.clock = clock
        self.allow_unsigned = frozenset(allow_unsigned)
        self.counters = SigningCounters()
        self.last_rejection: tuple[str, int, int, int] | None = None
        self._streams: dict[tuple[int, int, int], int] = {}
        self._newest = 0  # the newest timestamp accepted or sent

    @property
    def streams(self) -> int:
        """How many signed streams ``(link_id, system, component)`` have been accepted."""
        return len(self._streams)

    def now(self) -> int:
        """Our clock, in timestamp units: the wall clock, never behind what we accepted or sent."""
        return max(signing_timestamp(self.clock()), self._newest)

    def next_timestamp(self) -> int:
        """The timestamp for the next frame we sign (strictly increasing)."""
        self._newest = max(signing_timestamp(self.clock()), self._newest + 1)
        return self._newest

    def verify(self, frame: bytes) -> str:
        """Decide on one received frame (complete, CRC already checked).

        Returns
        -------
        str
            ``"ok"`` (signed, accepted), ``"unsigned_allowed"``, or a refusal:
            ``"unsigned"``, ``"bad_signature"``, ``"replay"``.
        """
        signed = len(frame) > _SIGNATURE_LEN + 10 and frame[0] == _V2 and frame[2] & _IFLAG_SIGNED
        if frame and frame[0] == _V2 and len(frame) >= 10:
            msgid, sysid, compid = frame[7] | (frame[8] << 8) | (frame[9] << 16), frame[5], frame[6]
        elif len(frame) >= 6:  # MAVLink 1 (never signed)
            msgid, sysid, compid = frame[5], frame[3], frame[4]
        else:
            msgid = sysid = compid = -1
        if not signed:
            if msgid in self.allow_unsigned:
                self.counters.unsigned_allowed += 1
                return UNSIGNED_ALLOWED
            return self._refuse(UNSIGNED, msgid, sysid, compid)
        mac = hashlib.sha256(self.key + bytes(frame[:-6])).digest()[:6]
        if not hmac.compare_digest(mac, bytes(frame[-6:])):
            return self._refuse(BAD_SIGNATURE, msgid, sysid, compid)
        stamp = int.from_bytes(frame[-12:-6], "little")
        stream = (frame[-13], sysid, compid)
        last = self._streams.get(stream)
        if last is not None:
            if stamp <= last:
                return self._refuse(REPLAY, msgid, sysid, compid)
        elif stamp + MAX_NEW_STREAM_AGE_S * _TICKS_PER_S < self.now():
            return self._refuse(REPLAY, msgid, sysid, compid)
        self._streams[stream] = stamp
        self._newest = max(self._newest, stamp)
        self.counters.good += 1
        return OK

    def _refuse(self, outcome: str, msgid: int, sysid: int, compid: int) -> str:
        setattr(self.counters, outcome, getattr(self.counters, outcome) + 1)
        self.last_rejection = (outcome, msgid, sysid, compid)
        return outcome
