"""``quad-gcs``'s command line: its arguments checked before Textual and the app are imported.

So ``quad-gcs --help`` and a bad argument answer at once; the app itself is
`groundstation.tui.app.GcsApp`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from autopilot.wire.argtypes import Parser, int_in_range, mavlink_url, readable_file
from autopilot.wire.urls import GROUND_STATION_URL as DEFAULT_URL
from autopilot.wire.urls import check_listen

__all__ = ["build_parser", "load_key_or_exit", "main"]


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="quad-gcs", description="The quadpilot ground station, in the terminal.")
    p.add_argument("--connect", type=mavlink_url, default=DEFAULT_URL, metavar="URL",
                   help=f"udpin:HOST:PORT (listen) or udpout:HOST:PORT (send); default {DEFAULT_URL}")  # fmt: skip
    p.add_argument(
        "--sysid", type=int_in_range(1, 255), default=None, metavar="N",
        help="the vehicle's system id (default: first heard)",
    )
    p.add_argument("--signing-key", type=readable_file, default=None, metavar="FILE",
                   help="MAVLink 2 signing key (32 raw bytes or 64 hex characters)")  # fmt: skip
    return p


def load_key_or_exit(path: Path, prog: str) -> bytes | None:
    """The signing key in ``path``, or None after printing why it cannot be used."""
    from autopilot.wire.signing import SigningKeyError, signing_key_option

    try:
        return signing_key_option(path)
    except SigningKeyError as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return None


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``quad-gcs``."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        check_listen(args.connect)  # a busy port: one line now, not a screen waiting for nothing
    except OSError as err:
        print(f"{parser.prog}: error: --connect: {err.strerror or err}", file=sys.stderr)
        return 2
    key = None
    if args.signing_key is not None:
        key = load_key_or_exit(args.signing_key, parser.prog)
        if key is None:
            return 2
    from groundstation.tui.app import GcsApp  # Textual and the screens: only once the arguments are good

    GcsApp(args.connect, args.sysid, key).run()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
