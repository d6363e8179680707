"""Missions: upload, download, clear, start, and waits on their progress.

It is a part of `groundstation.client.VehicleClient`, which supplies
``core``, ``state``, ``_run``, ``_send``, ``_now``, ``wait_for`` and the
other parts' methods; it is not used on its own.
"""

from __future__ import annotations

from collections.abc import Sequence

from autopilot.wire._dialect import mavlink
from groundstation.errors import MissionError
from groundstation.missions import Home, Mission, MissionItem
from groundstation.telemetry import VehicleState
from groundstation.transactions import MissionClear, MissionDownload, MissionUpload

M = mavlink

__all__ = ["Missions"]


class Missions:
    """The mission protocol's methods (ArduPilot's home item 0 hidden)."""

    @property
    def mission_seq_offset(self) -> int:
        """The vehicle's seq of a mission's first item: 1 on ArduPilot (which keeps home as item 0), else 0."""
        return 1 if self.core.is_ardupilot else 0

    async def upload_mission(self, mission: Mission | Sequence[MissionItem], *, timeout_s: float = 1.5,
                             item_timeout_s: float = 0.25, retries: int = 10) -> int:  # fmt: skip
        """Upload a mission (replacing the vehicle's); returns the number of items the vehicle accepted.

        Raises
        ------
        MissionError
            The vehicle refused it (``result``: MAV_MISSION_RESULT, ``seq``: the item).
        MissionTimeout
        ValueError
            An item that cannot be encoded (nothing is sent).
        """
        items = tuple(mission.items) if isinstance(mission, Mission) else tuple(mission)
        ts, tc = self.core.target
        wire = []
        if self.core.is_ardupilot:
            home = self.state.home
            lat, lon, alt = (home.latitude_deg, home.longitude_deg, home.altitude_amsl_m) if home else (0.0, 0.0, 0.0)
            items = (MissionItem(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, 0, 0, 0, 0, lat, lon, alt),) + items
        for seq, item in enumerate(items):
            if not isinstance(item, MissionItem):
                raise ValueError(f"mission item {seq}: expected a groundstation.missions.MissionItem, got {item!r}")
            wire.append(item.to_mission_item_int(seq, ts, tc, current=int(seq == 0)))
        result = await self._run(MissionUpload(wire, timeout_s=timeout_s, item_timeout_s=item_timeout_s,
                                               retries=retries))  # fmt: skip
        self.core.telemetry.reset_mission_progress()
        return result - self.mission_seq_offset

    async def download_mission(self, *, timeout_s: float = 1.5, item_timeout_s: float = 0.25,
                               retries: int = 10) -> Mission:  # fmt: skip
        """Download the vehicle's mission, with its home (HOME_POSITION) when known."""
        wire = await self._run(MissionDownload(timeout_s=timeout_s, item_timeout_s=item_timeout_s, retries=retries))
        items = []
        for msg in wire[self.mission_seq_offset :]:
            try:
                items.append(MissionItem.from_mission_item_int(msg))
            except ValueError as exc:
                raise MissionError("download", None, seq=msg.seq,
                                   message=f"mission download: item {msg.seq}: {exc}") from None  # fmt: skip
        home = self.state.home
        return Mission(tuple(items), None if home is None else Home(home.latitude_deg, home.longitude_deg,
                                                                    home.altitude_amsl_m))  # fmt: skip

    async def clear_mission(self, *, timeout_s: float = 1.5, retries: int = 10) -> None:
        """Delete the vehicle's mission (MISSION_CLEAR_ALL)."""
        await self._run(MissionClear(timeout_s=timeout_s, retries=retries))
        self.core.telemetry.reset_mission_progress()

    async def start_mission(self, first_seq: int = 0):
        """Start (or restart) the mission at item ``first_seq`` (MAV_CMD_MISSION_START; ArduPilot: in AUTO)."""
        if not isinstance(first_seq, int) or first_seq < 0:
            raise ValueError(f"first_seq must be an integer >= 0, got {first_seq!r}")
        self.core.telemetry.reset_mission_progress()
        off = self.mission_seq_offset
        if self.core.is_ardupilot and (self.state.mode or "") != "AUTO":
            await self.set_mode("AUTO")
        return await self.command(M.MAV_CMD_MISSION_START, first_seq + off, 0)

    async def set_current_mission_item(self, seq: int):
        """Make ``seq`` the item to fly next (MAV_CMD_DO_SET_MISSION_CURRENT)."""
        return await self.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, seq + self.mission_seq_offset)

    async def wait_mission_item_reached(self, seq: int, timeout_s: float = 60.0) -> VehicleState:
        """Wait until MISSION_ITEM_REACHED for item ``seq`` (numbered as in the uploaded mission, from 0)."""
        vseq = seq + self.mission_seq_offset
        return await self.wait_for(lambda s: s.mission is not None and vseq in s.mission.reached, timeout_s,
                                   f"mission item {seq} reached",
                                   lambda s: f"current item {None if s.mission is None else s.mission.current_seq}")  # fmt: skip

    async def wait_mission_complete(self, count: int, timeout_s: float = 300.0) -> VehicleState:
        """Wait until every one of ``count`` items was reached."""
        off = self.mission_seq_offset
        want = set(range(off, off + count))
        return await self.wait_for(lambda s: s.mission is not None and want <= s.mission.reached, timeout_s,
                                   f"all {count} mission items reached",
                                   lambda s: f"reached {sorted(s.mission.reached) if s.mission else []}")  # fmt: skip
