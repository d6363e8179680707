"""MAVLink 2 message signing: the shared secret, as both ends load it.

The vehicle (``quad-autopilot --signing-key FILE``) and the ground station
(``quad-gcs``, ``quad-mission``, the Python client) read the same key file
with `load_signing_key`, so the two ends cannot disagree on its format.

Key file format: the 32-byte secret, either raw (exactly 32 bytes) or as 64
hexadecimal characters (surrounding whitespace ignored), e.g. made with
``python -c "import secrets; print(secrets.token_hex(32))" > key``.  As with
an SSH private key, a file that other users can read is refused.
"""

from __future__ import annotations

import stat
from pathlib import Path

__all__ = ["KEY_BYTES", "SigningKeyError", "load_signing_key"]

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
            f"signing key {path}: permissions {stat.filemode(mode)} let other users read it; "
            f"run `chmod 600 {path}`"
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
        f"signing key {path}: expected {KEY_BYTES} raw bytes or {2 * KEY_BYTES} hex characters, "
        f"got {len(data)} bytes"
    )
