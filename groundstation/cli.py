"""``quad-mission``: mission files against a vehicle, from the command line.

::

    quad-mission run FILE [--connect URL] [--timeout S] [--json] [--signing-key FILE]
    quad-mission upload FILE [--connect URL] ...
    quad-mission download FILE [--connect URL] ...     (QGC WPL 110 or .plan, by suffix; row 0 = the vehicle's home)
    quad-mission clear [--connect URL] ...
    quad-mission validate FILE

``run`` connects, uploads, arms, starts the mission and follows it (item n of
N, distance to next, on stderr), then lands and disarms; with ``--json`` it
prints a summary per item (reached, time, worst tracking error) on stdout.

Exit status: 0 when the job succeeded (``run``: every item reached, landed
and disarmed); 1 when it ran but failed (the vehicle refused, timed out,
missed an item, or no vehicle answered); 2 on bad input (arguments, a
mission file; the message names the file, line or JSON path, and field).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from pathlib import Path

from autopilot.wire.argtypes import Parser, int_in_range, mavlink_url, positive_float, readable_file, writable_file
from autopilot.wire.signing import SigningKeyError, signing_key_option
from autopilot.wire.urls import GROUND_STATION_URL
from groundstation.errors import VehicleError
from groundstation.mission_run import plural
from groundstation.missions import MissionFileError, jump_problems, read_mission, validate, write_mission

__all__ = ["build_parser", "quad_mission_main"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
DEFAULT_URL = GROUND_STATION_URL


class _BadInput(Exception):
    """A bad argument or file: printed, exit status 2."""


def build_parser() -> argparse.ArgumentParser:
    """The ``quad-mission`` argument parser."""
    p = Parser(prog="quad-mission", description="Run, upload, download, clear and check missions.")
    sub = p.add_subparsers(dest="command", required=True, metavar="{run,upload,download,clear,validate}")

    def link_options(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--connect", type=mavlink_url, default=DEFAULT_URL, metavar="URL",
                        help=f"udpin:HOST:PORT or udpout:HOST:PORT (default {DEFAULT_URL})")  # fmt: skip
        sp.add_argument("--connect-timeout", type=positive_float, default=15.0, metavar="S",
                        help="seconds to wait for the vehicle's heartbeat (default 15)")  # fmt: skip
        sp.add_argument("--signing-key", type=readable_file, default=None, metavar="FILE",
                        help="MAVLink 2 signing key file (32 bytes or 64 hex characters, chmod 600)")  # fmt: skip
        sp.add_argument("--sysid", "--target-system", dest="target_system", type=int_in_range(1, 255), default=None,
                        metavar="N", help="the vehicle's system id, as in quad-gcs (default: the first heard)")  # fmt: skip
        sp.add_argument("--own-sysid", type=int_in_range(1, 255), default=255, metavar="N",
                        help="this ground station's own system id (default 255)")  # fmt: skip

    run = sub.add_parser("run", help="fly a mission file: upload, arm, start, follow, land, disarm")
    run.add_argument("file", type=Path, metavar="FILE")
    link_options(run)
    run.add_argument("--timeout", type=positive_float, default=300.0, metavar="S",
                     help="seconds the mission may take once started (default 300)")  # fmt: skip
    run.add_argument("--json", action="store_true", help="print a JSON summary per item on stdout")

    up = sub.add_parser("upload", help="upload a mission file")
    up.add_argument("file", type=Path, metavar="FILE")
    link_options(up)
    down = sub.add_parser("download", help="download the vehicle's mission into FILE (.waypoints/.txt or .plan)")
    down.add_argument("file", type=writable_file, metavar="FILE")
    link_options(down)
    clear = sub.add_parser("clear", help="delete the vehicle's mission")
    clear.add_argument("file", type=Path, nargs="?", metavar="FILE", help="ignored (accepted for symmetry)")
    link_options(clear)
    check = sub.add_parser("validate", help="check a mission file without a vehicle")
    check.add_argument("file", type=Path, metavar="FILE")
    return p


def _read(path: Path):
    """Read and validate a mission file; `_BadInput` naming file, line/JSON path and field."""
    try:
        mission = read_mission(path)
    except MissionFileError as exc:
        raise _BadInput(str(exc)) from None
    except OSError as exc:
        raise _BadInput(f"{path}: cannot read: {exc.strerror or exc}") from None
    problems = validate(mission) or jump_problems(mission)  # (jumps: the vehicle's feasibility rules, PX4's)
    if problems:
        raise _BadInput(f"{path}: " + "; ".join(str(pr) for pr in problems))
    return mission


async def _connect(args):
    from groundstation.client import VehicleClient

    try:
        key = signing_key_option(args.signing_key)
    except SigningKeyError as exc:
        raise _BadInput(str(exc)) from None
    try:
        return await VehicleClient.connect(args.connect, sysid=args.own_sysid, target_system=args.target_system,
                                           timeout_s=args.connect_timeout, signing_key=key)  # fmt: skip
    except VehicleError:
        raise  # no heartbeat (a TimeoutError, hence an OSError too): the job failed, the input was fine
    except OSError as exc:
        raise _BadInput(f"--connect: {exc}") from None


def _say(text: str) -> None:
    print(f"quad-mission: {text}", file=sys.stderr, flush=True)


async def _run(args) -> int:
    from groundstation.mission_run import format_progress, run_mission

    mission = _read(args.file)
    if not mission.items:
        raise _BadInput(f"{args.file}: the mission has no items to fly")
    client = await _connect(args)
    async with client:
        if await _fence_refuses(client, mission):
            return EXIT_FAILED
        _say(f"vehicle {client.core.vehicle[0]} on {args.connect}: {plural(len(mission.items), 'item')} from {args.file}")
        last = [""]

        def progress(tracker) -> None:
            line = format_progress(tracker, client.state)
            if line != last[0]:
                _say(line)
                last[0] = line

        report = await run_mission(client, mission, timeout_s=args.timeout, file=str(args.file), progress=progress)
    ok = report.all_reached and report.landed and report.disarmed and report.error is None
    if args.json:
        print(json.dumps(report.as_dict(), indent=2))
    for item in report.items:
        err = "-" if item.worst_tracking_error_m is None else f"{item.worst_tracking_error_m:.2f} m"
        when = "-" if item.time_s is None else f"{item.time_s:.1f} s"
        _say(f"  item {item.item} of {len(report.items)} {item.command}: {'reached' if item.reached else 'NOT reached'} at {when}, "
             f"worst tracking error {err}")  # fmt: skip
    if report.error:
        _say(f"failed: {report.error}")
    reached = sum(i.reached for i in report.items)
    _say(f"{reached} of {plural(len(report.items), 'item')} reached; landed {report.landed}, disarmed {report.disarmed}")
    return EXIT_OK if ok else EXIT_FAILED


async def _fence_refuses(client, mission) -> bool:
    """Check the mission against the vehicle's geofence: True (said why) when it must not be uploaded."""
    from groundstation.fence_check import check_mission_fence

    found, fence = await check_mission_fence(client, mission)
    if not found:
        return False
    refuse = fence.action != 0
    for line in found:
        _say(f"{'error' if refuse else 'warning'}: geofence: {line}")
    if refuse:
        _say(f"not uploaded: the vehicle's GF_ACTION is {fence.action}, and PX4 rejects a mission outside its "
             "geofence unless GF_ACTION is 0")  # fmt: skip
    return refuse


async def _upload(args) -> int:
    mission = _read(args.file)
    async with await _connect(args) as client:
        if await _fence_refuses(client, mission):
            return EXIT_FAILED
        n = await client.upload_mission(mission)
    _say(f"uploaded {plural(n, 'item')} from {args.file}")
    return EXIT_OK


async def _download(args) -> int:
    suffix = args.file.suffix.lower()
    if suffix not in (".waypoints", ".txt", ".plan"):
        raise _BadInput(f"{args.file}: cannot tell the format from {args.file.suffix!r}; use .waypoints, .txt or .plan")
    async with await _connect(args) as client:
        try:
            await client.wait_home()
        except VehicleError:
            _say("the vehicle sent no HOME_POSITION: the file gets no home")
        mission = await client.download_mission()
    try:
        write_mission(mission, args.file)
    except ValueError as exc:
        _say(f"cannot write {args.file}: {exc}")
        return EXIT_FAILED
    _say(f"downloaded {plural(len(mission.items), 'item')} into {args.file}")
    return EXIT_OK


async def _clear(args) -> int:
    async with await _connect(args) as client:
        await client.clear_mission()
    _say("mission cleared")
    return EXIT_OK


def _validate(args) -> int:
    mission = _read(args.file)
    home = mission.home
    where = (
        "no home" if home is None else f"home {home.latitude_deg:.7f}, {home.longitude_deg:.7f}, {home.altitude_m:g} m"
    )
    _say(f"{args.file}: valid, {plural(len(mission.items), 'item')}, {where}")
    return EXIT_OK


def quad_mission_main(argv=None) -> int:
    """Entry point of ``quad-mission``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)  # argparse exits 2 on its own errors, naming the argument
    try:
        if args.command == "validate":
            return _validate(args)
        job = {"run": _run, "upload": _upload, "download": _download, "clear": _clear}[args.command]
        return asyncio.run(job(args))
    except _BadInput as exc:
        print(f"quad-mission: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except VehicleError as exc:  # refused, timed out, no vehicle
        _say(f"failed: {exc}")
        return EXIT_FAILED
    except KeyboardInterrupt:
        _say("interrupted")
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(quad_mission_main())
