"""Command-line entry points: ``quad-sim`` (and, later, ``quad-autopilot``, ``quad-study``).

Every command exits 0 on success, 1 when the job ran but failed its
criterion (e.g. a flight that did not recover), 2 on bad input; errors name
the bad argument or field.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from sim.params import ParameterError, load_vehicle


class CliError(Exception):
    """Bad input on the command line: printed and exit status 2."""


def _print_trim(trim: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(trim, indent=2))
        return
    width = max(len(k) for k in trim)
    for key, value in trim.items():
        if isinstance(value, float):
            value = f"{value:.6g}"
        print(f"{key:<{width}}  {value}")


def cmd_trim(args) -> int:
    from sim.trim import hover_trim

    vehicle = load_vehicle(args.vehicle)
    _print_trim(hover_trim(vehicle), args.json)
    return 0


def build_quad_sim_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quad-sim", description="The quadpilot simulator, without MAVLink.")
    sub = parser.add_subparsers(dest="command", required=True)
    trim = sub.add_parser("trim", help="hover trim and the vehicle's key figures")
    trim.add_argument("--vehicle", default="default", help="shipped vehicle name or a vehicle .toml file")
    trim.add_argument("--json", action="store_true", help="print one JSON object")
    trim.set_defaults(func=cmd_trim)
    return parser


def _run(parser: argparse.ArgumentParser, argv) -> int:
    args = parser.parse_args(argv)  # argparse exits 2 on its own errors
    try:
        return args.func(args)
    except (ParameterError, CliError) as err:
        print(f"{parser.prog}: error: {err}", file=sys.stderr)
        return 2


def quad_sim_main(argv=None) -> int:
    """Entry point of ``quad-sim``."""
    return _run(build_quad_sim_parser(), argv)


def finite_float(text: str) -> float:
    """argparse type: a finite float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return value


if __name__ == "__main__":  # pragma: no cover
    sys.exit(quad_sim_main())
