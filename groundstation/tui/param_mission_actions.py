"""The ground station's parameter and mission screens, wired to the vehicle client."""

from __future__ import annotations

from groundstation.errors import VehicleError
from groundstation.tui.mission_screen import MissionScreen
from groundstation.tui.param_screen import ParamEntry, ParamScreen, ParamSetOutcome
from groundstation.tui.progress import mission_view

__all__ = ["ParamMissionActions"]


class ParamMissionActions:
    """`groundstation.tui.app.GcsApp`'s ``p`` (parameters) and ``n`` (mission) keys."""

    def param_entries(self) -> dict[str, ParamEntry]:
        if self.core is None:
            return {}
        return {name: ParamEntry(name, float(p.value), p.is_integer) for name, p in self.core.params.items()}

    async def _refresh_params(self) -> None:
        client = self._vehicle_or_none()
        if client is None:
            raise VehicleError("no vehicle")
        await client.list_params()

    async def _set_param(self, name: str, value: float) -> ParamSetOutcome:
        client = self._vehicle_or_none()
        if client is None:
            raise VehicleError("no vehicle")
        entry = self.core.params.get(name)
        typed = int(value) if entry is not None and entry.is_integer else value
        try:
            actual = await client.set_param(name, typed)
        except VehicleError as exc:
            if getattr(exc, "actual", None) is not None or getattr(exc, "reason", ""):
                return ParamSetOutcome(False, getattr(exc, "actual", None), getattr(exc, "reason", "") or str(exc))
            raise
        return ParamSetOutcome(True, float(getattr(actual, "value", actual)))

    def action_params(self) -> None:
        self.push_screen(ParamScreen(self.param_entries, self._refresh_params, self._set_param))

    def action_mission(self) -> None:
        async def upload(mission) -> None:
            client = self._vehicle_or_none()
            if client is None:
                raise VehicleError("no vehicle")
            await client.upload_mission(mission)

        async def start() -> None:
            client = self._vehicle_or_none()
            if client is None:
                raise VehicleError("no vehicle")
            await client.start_mission()

        def progress():
            state = None if self.core is None else self.core.state
            return mission_view(state, self.core is not None and self.core.is_ardupilot)

        self.push_screen(MissionScreen(upload, start, progress=progress))
