"""The ground station's flight commands: arm, take-off, land, hold, RTL, mode, controller, go-to (each a key).

Each runs in a worker (:meth:`VehicleActions.command`); a failure that is
not already in the message log (an ACK, the vehicle's STATUSTEXT) gets a line.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Awaitable, Callable

from textual import work

from autopilot.wire._dialect import mavlink
from groundstation.errors import CommandError, VehicleError
from groundstation.modes import ARDUCOPTER_MODES, PX4_MODES, is_ardupilot
from groundstation.tui.screens import ChoiceScreen, ConfirmScreen, SetpointScreen
from groundstation.tui.setpoint import Fence, LocalTarget

__all__ = ["CONTROLLERS", "PX4_MENU", "VehicleActions"]

#: The modes our autopilot flies, in the order a pilot looks for them (PX4 names).
PX4_MENU = ("MANUAL", "ALTCTL", "POSCTL", "AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.LAND", "AUTO.RTL", "AUTO.MISSION",
            "OFFBOARD", "STABILIZED")  # fmt: skip
CONTROLLERS = ("LQG", "SDRE")


class VehicleActions:
    """`groundstation.tui.app.GcsApp`'s flight commands (its ``client``, ``core`` and ``log_line``)."""

    def _vehicle_or_none(self):
        if self.client is None or self.core is None or self.core.vehicle is None:
            self.log_line("no vehicle: nothing sent" + (" (replay)" if self.replay else ""), "warning")
            return None
        return self.client

    def command(self, label: str, call: Callable[[object], Awaitable[object]]) -> None:
        """Run ``call(client)`` in a worker; failures that are not already in the log get a line."""
        client = self._vehicle_or_none()
        if client is None:
            return

        async def run() -> None:
            try:
                await call(client)
            except CommandError as exc:
                if exc.result is None:  # a timeout: no ACK in the log
                    self.log_line(f"{label}: {exc}", "refusal")
                # a refusal is in the log already (the ACK, then the vehicle's reason)
            except VehicleError as exc:
                self.log_line(f"{label}: {exc}", "refusal")
            except Exception as exc:  # noqa: BLE001 - the UI stays up whatever the link does
                self.log_line(f"{label}: {type(exc).__name__}: {exc}", "refusal")

        self.run_worker(run(), group="commands", exit_on_error=False)

    def action_arm(self) -> None:
        state = None if self.core is None else self.core.state
        armed = state is not None and state.armed
        in_air = state is not None and state.landed_state_value not in (None, mavlink.MAV_LANDED_STATE_ON_GROUND)
        if armed:  # in the air only a forced disarm stops the rotors (the vehicle refuses a plain one)
            question = "FORCE DISARM in the air? The rotors stop and it falls." if in_air else "Disarm?"
        else:
            question = "Arm? The rotors will spin."

        def answered(yes: bool | None) -> None:
            if yes:
                self.command("disarm" if armed else "arm", lambda c: c.disarm(force=in_air) if armed else c.arm())

        self.push_screen(ConfirmScreen(question), answered)

    def action_takeoff(self) -> None:
        self.command("takeoff", lambda c: c.takeoff())

    def action_land(self) -> None:
        self.command("land", lambda c: c.land())

    def action_hold(self) -> None:
        self.command("hold", lambda c: c.hold())

    def action_rtl(self) -> None:
        self.command("return to launch", lambda c: c.return_to_launch())

    def action_mode(self) -> None:
        autopilot = None if self.core is None else self.core.autopilot
        names = list(ARDUCOPTER_MODES) if is_ardupilot(autopilot) else [m for m in PX4_MENU if m in PX4_MODES]
        current = None if self.core is None else self.core.state.mode

        def chosen(name: str | None) -> None:
            if name:
                self.command(f"mode {name}", lambda c: c.set_mode(name))

        self.push_screen(ChoiceScreen("Flight mode", names, current), chosen)

    def action_controller(self) -> None:
        ctrl = None if self.core is None else self.core.state.controller
        current = None if ctrl is None else ctrl.name

        def chosen(name: str | None) -> None:
            if name:
                self.command(f"controller {name}", lambda c: c.set_controller(name))

        self.push_screen(ChoiceScreen("Controller (QP_CTRL, switched without a jump)", list(CONTROLLERS), current),
                         chosen)  # fmt: skip

    def fence(self) -> Fence | None:
        """The autopilot's geofence from its GF_MAX_* parameters (None until both were read)."""
        if self.core is None:
            return None
        radius, height = self.core.params.get("GF_MAX_HOR_DIST"), self.core.params.get("GF_MAX_VER_DIST")
        if radius is None or height is None:
            return None
        home = self.core.state.home
        home_ned = (home.north_m, home.east_m, home.down_m) if home is not None else (0.0, 0.0, 0.0)
        return Fence(float(radius.value), float(height.value), home_ned)

    def action_setpoint(self) -> None:
        defaults = {"x": "0", "y": "0", "alt": "2", "yaw": "0"}
        state = None if self.core is None else self.core.state
        if state is not None and state.local_position is not None:
            p = state.local_position
            defaults.update(x=f"{p.north_m:.1f}", y=f"{p.east_m:.1f}", alt=f"{max(0.0, -p.down_m):.1f}")
        if state is not None and state.attitude is not None:
            defaults["yaw"] = f"{math.degrees(state.attitude.yaw_rad):.0f}"
        if self.fence() is None:
            self.fetch_fence()

        def chosen(target: LocalTarget | None) -> None:
            if target is not None:
                self.command("goto", lambda c: c.goto_local(target.north_m, target.east_m, target.down_m,
                                                             math.degrees(target.yaw_rad)))  # fmt: skip

        self.push_screen(SetpointScreen(self.fence, defaults), chosen)

    @work(group="params-fetch", exclusive=True, exit_on_error=False)
    async def fetch_fence(self) -> None:
        if self.client is None or self.core is None or self.core.vehicle is None:
            return
        for name in ("GF_MAX_HOR_DIST", "GF_MAX_VER_DIST"):
            with contextlib.suppress(VehicleError, TimeoutError):
                await self.client.get_param(name)
