"""Connection strings: pymavlink-style ``udpin``/``udpout``/``tcpin``/``tcpout`` URLs, parsed and offset per instance.

``udpout:HOST:PORT`` sends to ``HOST:PORT`` from one socket bound to an
ephemeral local port (a loopback one for a loopback destination,
`LinkUrl.is_loopback`); ``udpin:HOST:PORT`` binds and answers every peer
(``udp:`` is its alias, as in ``mavutil``); ``tcpin`` listens and ``tcpout``
(``tcp:``) connects.  Parsing is kept apart from the sockets so the CLIs can
check a URL before anything opens.
"""

from __future__ import annotations

import ipaddress
import socket
from dataclasses import dataclass

__all__ = ["GROUND_STATION_URL", "INSTANCE_PORT_STRIDE", "LinkUrl", "check_listen", "offset_url", "parse_url"]

#: Where a ground station listens by default: PX4 SITL's ground-station port, 14550, on every interface.
GROUND_STATION_URL = "udpin:0.0.0.0:14550"


#: Port offset per ``--instance`` step (ArduPilot SITL's ``-I N`` convention).
INSTANCE_PORT_STRIDE = 10

_SCHEMES = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout", "tcpin": "tcpin", "tcp": "tcpout",
            "tcpout": "tcpout"}  # fmt: skip


@dataclass(frozen=True)
class LinkUrl:
    """A parsed connection string.

    Attributes
    ----------
    scheme : str
        ``"udpin"`` (bind and answer every peer), ``"udpout"`` (send to one
        address), ``"tcpin"`` (listen) or ``"tcpout"`` (connect).  ``udp:`` is
        normalised to ``"udpin"``, ``tcp:`` to ``"tcpout"``.
    host : str
        Host name or address, without IPv6 brackets.  Empty only for
        ``udpin``, where it means every local address.
    port : int
        UDP port.  ``udpin`` accepts 0 (an ephemeral port, for tests).
    url : str
        The string as given.
    """

    scheme: str
    host: str
    port: int
    url: str

    def __str__(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.scheme}:{host}:{self.port}"

    @property
    def is_server(self) -> bool:
        """True for ``udpin`` and ``tcpin`` (answer whoever talks to them)."""
        return self.scheme in ("udpin", "tcpin")

    @property
    def is_tcp(self) -> bool:
        """True for ``tcpin`` and ``tcpout``."""
        return self.scheme in ("tcpin", "tcpout")

    @property
    def is_loopback(self) -> bool:
        """Whether this link stays on the machine: a loopback address (or ``localhost``) to bind or send to.

        ``udpin`` with an empty host or ``0.0.0.0`` / ``::`` listens on every
        interface and is not loopback; a host name other than ``localhost``
        is taken as reaching the network (it is not resolved here).
        """
        host = self.host.lower()
        if host == "localhost":
            return True
        try:
            return ipaddress.ip_address(host).is_loopback
        except ValueError:
            return False


def parse_url(url: str) -> LinkUrl:
    """Parse a pymavlink-style connection string.

    Parameters
    ----------
    url : str
        ``udpout:HOST:PORT``, ``udpin:HOST:PORT``, ``udp:HOST:PORT`` (same
        as ``udpin``), ``tcpin:HOST:PORT``, ``tcpout:HOST:PORT`` or
        ``tcp:HOST:PORT`` (same as ``tcpout``).  IPv6 hosts go in brackets:
        ``udpin:[::1]:14550``.

    Returns
    -------
    LinkUrl

    Raises
    ------
    ValueError
        With a message naming the URL and what is wrong with it (unknown or
        unsupported scheme, missing host or port, port out of range).

    Examples
    --------
    >>> parse_url("udpout:127.0.0.1:14550")
    LinkUrl(scheme='udpout', host='127.0.0.1', port=14550, url='udpout:127.0.0.1:14550')
    >>> str(parse_url("udp::14550"))
    'udpin::14550'
    """
    if not isinstance(url, str):
        raise ValueError(f"connection URL must be a string, got {url!r}")

    def bad(why: str) -> ValueError:
        return ValueError(f"bad connection URL {url!r}: {why}")

    text = url.strip()
    scheme, sep, rest = text.partition(":")
    scheme = scheme.lower()
    if not sep:
        raise bad("expected SCHEME:HOST:PORT, e.g. udpout:127.0.0.1:14550, udpin:0.0.0.0:14550 or tcpin:0.0.0.0:5760")
    if scheme not in _SCHEMES:
        raise bad(f"unknown scheme {scheme!r}; expected one of udpin, udpout, udp, tcpin, tcpout, tcp")
    scheme = _SCHEMES[scheme]
    host, sep, port_text = rest.rpartition(":")
    if not sep:
        raise bad("missing port; expected HOST:PORT after the scheme")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            raise bad(f"{host!r} in brackets is not an IPv6 address") from None
    elif ":" in host:
        raise bad("too many ':'; write IPv6 addresses in brackets, e.g. udpin:[::1]:14550")
    if any(c.isspace() for c in host):
        raise bad(f"host {host!r} contains whitespace")
    if host and all(c.isdigit() or c == "." for c in host):  # dotted digits: an IPv4 address, or nothing
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            raise bad(f"{host!r} is not an IPv4 address") from None
    if not port_text.isdigit():
        raise bad(f"port {port_text!r} is not a number")
    port = int(port_text)
    if port > 65535:
        raise bad(f"port {port} is out of range 0..65535")
    if scheme in ("udpout", "tcpout"):
        if not host:
            raise bad(f"{scheme} needs a destination host")
        if port == 0:
            raise bad(f"{scheme} needs a destination port (1..65535), not 0")
    return LinkUrl(scheme, host, port, url)


def check_listen(url: str) -> None:
    """Bind and release the address a ``udpin`` URL listens on, as its link will (nothing for ``udpout``).

    A program checks this before it opens a full-screen UI, so a busy port is
    refused with one line instead of a screen waiting for nothing.

    Raises
    ------
    ValueError
        A malformed URL (:func:`parse_url`).
    OSError
        The address cannot be bound (the port is taken, the host is not ours); the message names the URL.
    """
    parsed = parse_url(url)
    if not parsed.is_server:
        return
    host = parsed.host or "0.0.0.0"
    try:
        family, _, _, _, sockaddr = socket.getaddrinfo(host, parsed.port, type=socket.SOCK_DGRAM)[0]
        with socket.socket(family, socket.SOCK_DGRAM) as s:
            s.bind(sockaddr)
    except OSError as exc:
        raise OSError(exc.errno, f"{url}: cannot listen on UDP port {parsed.port}: {exc.strerror or exc}") from exc


def offset_url(url: str, n: int) -> str:
    """The URL for vehicle instance ``n``: the port plus ``10 * n``.

    Several emulated vehicles on one machine need distinct ports.  We follow
    ArduPilot's SITL, whose ``-I N`` adds ``10 * N`` to every port (PX4's
    SITL adds ``N`` to its base ports instead; a stride of 10 leaves room for
    several ports per vehicle).  Port 0 (ephemeral) stays 0.

    Parameters
    ----------
    url : str
        A connection string accepted by `parse_url`.
    n : int
        Instance number, 0 or more; 0 returns the URL unchanged (normalised).

    Returns
    -------
    str
        The normalised URL with the offset port.

    Raises
    ------
    ValueError
        If the URL is bad, ``n`` is negative, or the port would exceed 65535.

    Examples
    --------
    >>> offset_url("udpout:127.0.0.1:14550", 2)
    'udpout:127.0.0.1:14570'
    """
    parsed = parse_url(url)
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise ValueError(f"instance number must be an integer >= 0, got {n!r}")
    if parsed.port == 0:
        return str(parsed)
    port = parsed.port + INSTANCE_PORT_STRIDE * n
    if port > 65535:
        raise ValueError(f"instance {n} moves {url!r} to port {port}, beyond 65535")
    return str(LinkUrl(parsed.scheme, parsed.host, port, url))
