"""Fly a mission unattended and measure it: what ``quad-mission run`` does.

`MissionTracker` is the sans-IO part: given each item's target in the local
NED frame, it follows LOCAL_POSITION_NED and MISSION_ITEM_REACHED and keeps,
per item, whether and when it was reached and the worst tracking error on
the way to it.  `run_mission` is the flight: upload, arm, start, follow,
land, disarm, with a bounded wait for each step.

Tracking error of item k: the largest distance between the vehicle and the
straight leg from where the vehicle was when item k-1 was reached (the
mission start, for the first item) to item k's target, while item k was the
one being flown.  Coordinates an item leaves free (NaN, a takeoff's
horizontal position, lat/lon 0) are those of the leg's start.  Items without
a position (speed changes, return to launch) have no tracking error.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

from autopilot.wire._dialect import mavlink
from groundstation.errors import CommandError, VehicleError, WaitTimeout
from groundstation.missions import AMSL_FRAMES, COMMAND_NAMES, FRAME_LOCAL_NED, GLOBAL_FRAMES, Mission, MissionItem
from sim.frames import geodetic_to_ned

__all__ = ["ItemReport", "MissionReport", "MissionTracker", "item_targets_ned", "run_mission"]

M = mavlink
Target = tuple[float, float, float] | None  # NED, m; NaN components: free

_NO_POSITION = frozenset({M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_DO_CHANGE_SPEED})


def item_targets_ned(mission: Mission, origin: tuple[float, float, float] | None,
                     home_down_m: float = 0.0) -> list[Target]:  # fmt: skip
    """Each item's target in the local NED frame (m), None for items without a position.

    Parameters
    ----------
    mission : Mission
    origin : (lat deg, lon deg, alt m AMSL) or None
        The local frame's origin (``VehicleClient.local_origin()``); needed for global-frame items.
    home_down_m : float
        Home's down coordinate in the local frame (relative altitudes are above home).

    Raises
    ------
    ValueError
        A global-frame item without an origin.
    """
    nan = math.nan
    out: list[Target] = []
    for it in mission.items:
        if it.command in _NO_POSITION or not it.is_positional:
            out.append(None)
            continue
        if it.frame == FRAME_LOCAL_NED:
            target = [it.x, it.y, it.z]
        elif it.frame in GLOBAL_FRAMES:
            if origin is None:
                raise ValueError("global-frame mission items need the vehicle's home position")
            if it.x == 0 and it.y == 0 or math.isnan(it.x) or math.isnan(it.y):
                north = east = nan
            else:
                north, east, _ = geodetic_to_ned(it.x, it.y, 0.0, origin[0], origin[1], 0.0)
            down = origin[2] - it.z if it.frame in AMSL_FRAMES else home_down_m - it.z
            target = [north, east, down]
        else:
            out.append(None)
            continue
        if it.command == M.MAV_CMD_NAV_TAKEOFF:
            target[0] = target[1] = nan  # a takeoff climbs where the vehicle is
            if it.frame != FRAME_LOCAL_NED and it.z <= 0:
                target[2] = nan  # 0 altitude: the vehicle's default
        if it.command == M.MAV_CMD_NAV_LAND:
            target[2] = home_down_m  # down to the ground
        out.append((target[0], target[1], target[2]))
    return out


def plural(n: int, word: str) -> str:
    """``1 item``, ``2 items``, ``0 items``."""
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


@dataclass
class ItemReport:
    """One item's outcome.

    Attributes
    ----------
    seq : int
        Index in the mission file, from 0 (the MAVLink mission seq, home not counted).
    item : int
        The same item counted from 1, as every message to the user says it: ``item 1 of N`` is ``seq`` 0.
    command : str
        E.g. ``"NAV_WAYPOINT"``.
    reached : bool
    time_s : float or None
        Seconds after the mission start (receiver clock) when it was reached.
    vehicle_time_s : float or None
        The vehicle's clock (``time_boot_ms``; simulated time) when it was reached.
    worst_tracking_error_m : float or None
        See the module docs (None for items without a position).
    """

    seq: int
    command: str
    reached: bool = False
    time_s: float | None = None
    vehicle_time_s: float | None = None
    worst_tracking_error_m: float | None = None

    @property
    def item(self) -> int:
        return self.seq + 1


@dataclass
class MissionReport:
    """A whole run: the items, and how it ended."""

    file: str
    items: list[ItemReport] = field(default_factory=list)
    uploaded: bool = False
    started: bool = False
    landed: bool = False
    disarmed: bool = False
    duration_s: float | None = None
    error: str | None = None

    @property
    def all_reached(self) -> bool:
        return bool(self.items) and all(i.reached for i in self.items)

    def as_dict(self) -> dict:
        """The report as JSON-able data; each item has ``seq`` (from 0, MAVLink's) and ``item`` (from 1)."""
        d = asdict(self)
        for row, it in zip(d["items"], self.items, strict=True):
            row["item"] = it.item
        d["all_reached"] = self.all_reached
        d["item_numbering"] = "item counts from 1 (as the messages do); seq is the MAVLink mission seq, from 0"
        return d


def _segment_distance(p, a, b) -> float:
    ab = [b[i] - a[i] for i in range(3)]
    ap = [p[i] - a[i] for i in range(3)]
    denom = sum(v * v for v in ab)
    t = 0.0 if denom == 0 else max(0.0, min(1.0, sum(ab[i] * ap[i] for i in range(3)) / denom))
    return math.dist(p, [a[i] + t * ab[i] for i in range(3)])


class MissionTracker:
    """Per-item progress from the vehicle's messages, sans IO (feed it with `on_message`).

    Parameters
    ----------
    targets : sequence of (north, east, down) or None
        Each item's target (`item_targets_ned`).
    commands : sequence of str
        Each item's command name.
    seq_offset : int
        The vehicle's seq of the file's item 0 (1 on ArduPilot, which keeps home as item 0).
    """

    def __init__(self, targets: Sequence[Target], commands: Sequence[str], seq_offset: int = 0):
        self.targets = list(targets)
        self.reports = [ItemReport(i, c) for i, c in enumerate(commands)]
        self.seq_offset = seq_offset
        self.position: tuple[float, float, float] | None = None
        self.vehicle_time_s: float | None = None
        self.start_s: float | None = None
        self._leg_start: tuple[float, float, float] | None = None

    def start(self, now_s: float) -> None:
        """The mission starts now (times are counted from here)."""
        self.start_s = now_s
        self._leg_start = self.position

    @property
    def current(self) -> int | None:
        """The first item not reached yet (None when all are)."""
        return next((r.seq for r in self.reports if not r.reached), None)

    @property
    def all_reached(self) -> bool:
        return all(r.reached for r in self.reports)

    def _filled(self, target, base):
        return tuple(base[i] if math.isnan(target[i]) else target[i] for i in range(3))

    def distance_to_current_m(self) -> float | None:
        """Straight-line distance from the vehicle to the current item's target."""
        k = self.current
        if k is None or self.position is None or self.targets[k] is None:
            return None
        return math.dist(self.position, self._filled(self.targets[k], self.position))

    def on_message(self, msg, now_s: float) -> None:
        """Take LOCAL_POSITION_NED and MISSION_ITEM_REACHED (others are ignored)."""
        kind = msg.get_type()
        if hasattr(msg, "time_boot_ms"):
            self.vehicle_time_s = msg.time_boot_ms / 1000.0
        if kind == "LOCAL_POSITION_NED":
            p = (float(msg.x), float(msg.y), float(msg.z))
            if not all(math.isfinite(v) for v in p):
                return
            self.position = p
            if self.start_s is None:
                return
            if self._leg_start is None:
                self._leg_start = p
            k = self.current
            if k is not None and self.targets[k] is not None:
                leg_end = self._filled(self.targets[k], self._leg_start)
                err = _segment_distance(p, self._leg_start, leg_end)
                r = self.reports[k]
                r.worst_tracking_error_m = (
                    err if r.worst_tracking_error_m is None else max(r.worst_tracking_error_m, err)
                )
        elif kind == "MISSION_ITEM_REACHED" and self.start_s is not None:
            k = int(msg.seq) - self.seq_offset
            if 0 <= k < len(self.reports) and not self.reports[k].reached:
                r = self.reports[k]
                r.reached, r.time_s, r.vehicle_time_s = True, now_s - self.start_s, self.vehicle_time_s
                if r.worst_tracking_error_m is None and self.targets[k] is not None and self.position is not None:
                    r.worst_tracking_error_m = 0.0 if self._leg_start is None else _segment_distance(
                        self.position, self._leg_start, self._filled(self.targets[k], self._leg_start))  # fmt: skip
                if self.position is not None:
                    self._leg_start = self.position


def _command_name(item: MissionItem) -> str:
    return COMMAND_NAMES.get(item.command, f"MAV_CMD {item.command}").removeprefix("MAV_CMD_")


async def run_mission(client, mission: Mission, *, timeout_s: float = 300.0, file: str = "",
                      progress: Callable[[MissionTracker], None] | None = None,
                      progress_period_s: float = 1.0, arm_timeout_s: float = 60.0) -> MissionReport:  # fmt: skip
    """Upload ``mission``, arm, start, follow it to the last item, land and disarm.

    Parameters
    ----------
    client : VehicleClient
        Connected.
    mission : Mission
    timeout_s : float
        Wall-clock seconds the items may take, from the start.
    file : str
        For the report.
    progress : callable, optional
        ``progress(tracker)`` every ``progress_period_s`` while flying.
    arm_timeout_s : float
        How long arming may be refused (pre-arm checks settling) before giving up.

    Returns
    -------
    MissionReport
        ``error`` says what went wrong, if anything; the vehicle is asked to
        land (and disarm) whatever happened once it flew.
    """
    report = MissionReport(file)
    loop = asyncio.get_running_loop()
    try:
        await client.wait_home()
        home = client.state.home
        targets = item_targets_ned(mission, client.local_origin(), home.down_m)
    except (VehicleError, ValueError) as exc:
        report.error = f"home position: {exc}"
        return report
    tracker = MissionTracker(targets, [_command_name(it) for it in mission.items], client.mission_seq_offset)
    report.items = tracker.reports
    client.core.listeners.append(tracker.on_message)
    t0 = loop.time()
    try:
        await client.upload_mission(mission)
        report.uploaded = True
        await client.arm(wait_ready_s=arm_timeout_s)
        armed_at = loop.time()
        tracker.start(armed_at)
        await client.start_mission()
        report.started = True
        deadline = tracker.start_s + timeout_s
        next_progress = 0.0
        while not tracker.all_reached:
            now = loop.time()
            if now > deadline:
                k = tracker.current
                report.error = f"timeout: {timeout_s:g} s passed with item {k + 1} of {len(mission.items)} not reached"
                break
            state = client.state
            hb = state.heartbeat
            if hb is not None and hb.time_s > armed_at and not state.armed:  # a heartbeat newer than the arm
                report.error = f"the vehicle disarmed before item {tracker.current + 1} was reached"
                break
            if progress is not None and now >= next_progress:
                progress(tracker)
                next_progress = now + progress_period_s
            await asyncio.sleep(0.05)
        if progress is not None:
            progress(tracker)
    except (VehicleError, ValueError) as exc:
        report.error = str(exc)
    finally:
        with contextlib.suppress(ValueError):
            client.core.listeners.remove(tracker.on_message)
    if report.started or client.state.armed:
        await _land_and_disarm(client, report)
    report.duration_s = loop.time() - t0
    return report


async def _land_and_disarm(client, report: MissionReport) -> None:
    """Land and disarm (the vehicle's auto-disarm, else a command), bounded; judged by telemetry from now on.

    The land command goes out whatever the last telemetry said: it may predate the takeoff.  A vehicle
    already on the ground and disarmed refuses it, which is fine.
    """
    try:
        with contextlib.suppress(CommandError):
            await client.land()
        await client.wait_landed(timeout_s=60.0)
        report.landed = True
        if client.state.armed:
            try:
                await client.wait_disarmed(timeout_s=8.0)  # COM_DISARM_LAND
            except WaitTimeout:
                await client.disarm()
                await client.wait_disarmed(timeout_s=5.0)
        report.disarmed = True
    except VehicleError as exc:
        report.error = report.error or f"landing: {exc}"


def format_progress(tracker: MissionTracker, state) -> str:
    """One progress line: item n of N, what it is, distance to it, altitude."""
    n = len(tracker.reports)
    k = tracker.current
    if k is None:
        return f"all {plural(n, 'item')} reached"
    dist = tracker.distance_to_current_m()
    alt = state.altitude_m
    parts = [f"item {k + 1} of {n} ({tracker.reports[k].command})"]
    parts.append("distance to next " + ("?" if dist is None else f"{dist:.1f} m"))
    parts.append("altitude " + ("?" if alt is None else f"{alt:.1f} m"))
    parts.append(state.mode or "?")
    return ", ".join(parts)
