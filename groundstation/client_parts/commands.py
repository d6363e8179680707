"""MAVLink commands: arm, take off, land, modes, the controller, goto.

It is a part of `groundstation.client.VehicleClient`, which supplies
``core``, ``state``, ``_run``, ``_send``, ``_now``, ``wait_for`` and the
other parts' methods; it is not used on its own.
"""

from __future__ import annotations

import asyncio
import contextlib
import math

from autopilot.wire._dialect import mavlink
from groundstation.client_parts.checks import check_finite
from groundstation.errors import CommandError, VehicleError
from groundstation.modes import set_mode_params
from groundstation.params import ParamValue
from groundstation.transactions import CommandTransaction
from sim.frames import ned_to_geodetic

M = mavlink
FORCE_MAGIC = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: arm/disarm despite checks
_NAN = math.nan
_INT32_MAX = 2**31 - 1
CONTROLLERS = {"lqg": 0, "sdre": 1}

__all__ = ["Commands"]


class Commands:
    """The command protocol's methods (each returns the ACK or raises)."""

    async def command(self, command: int, *params: float, use_int: bool = False, frame: int = 0, x: int = 0,
                      y: int = 0, timeout_s: float = 1.5, retries: int = 4):  # fmt: skip
        """Send one MAV_CMD and wait for its ACK, per the command protocol.

        A lost ACK re-sends with ``confirmation`` + 1; IN_PROGRESS waits for
        the final ACK; a refusal raises `CommandError` with the MAV_RESULT
        and the vehicle's STATUSTEXT reason.

        Parameters
        ----------
        command : int
            MAV_CMD.
        *params : float
            param1... (up to 7; missing ones are 0).
        use_int, frame, x, y
            Send COMMAND_INT in ``frame`` with integer ``x``/``y`` (params 5/6).
        timeout_s, retries
            Per-attempt wait and number of re-sends.

        Returns
        -------
        The COMMAND_ACK message (result ACCEPTED).

        Raises
        ------
        CommandError, CommandTimeout, NotConnected
        """
        t = CommandTransaction(command, params, use_int=use_int, frame=frame, x=x, y=y, timeout_s=timeout_s,
                               retries=retries)  # fmt: skip
        return await self._run(t)

    async def arm(self, force: bool = False, *, wait_ready_s: float = 0.0, retry_period_s: float = 1.0):
        """Arm (``force``: skip the pre-arm checks, param2 = 21196).

        Parameters
        ----------
        wait_ready_s : float
            Keep trying for this long while the vehicle refuses (pre-arm checks
            still settling after start-up: gyro calibration, estimator), every
            ``retry_period_s``; the last refusal is raised after that.
        """
        loop = asyncio.get_running_loop()
        deadline = loop.time() + wait_ready_s
        while True:
            try:
                return await self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, FORCE_MAGIC if force else 0.0)
            except CommandError as exc:
                refused = exc.result in (M.MAV_RESULT_DENIED, M.MAV_RESULT_TEMPORARILY_REJECTED)
                if not refused or loop.time() + retry_period_s > deadline:
                    raise
            await asyncio.sleep(retry_period_s)

    async def disarm(self, force: bool = False):
        """Disarm (``force``: even in flight; the vehicle falls)."""
        return await self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, FORCE_MAGIC if force else 0.0)

    async def takeoff(self, alt_m: float | None = None):
        """Take off to ``alt_m`` above home (None: the vehicle's default, MIS_TAKEOFF_ALT).

        ArduPilot: GUIDED first, then NAV_TAKEOFF with param7 above home.  PX4
        and quadpilot: NAV_TAKEOFF as COMMAND_INT in MAV_FRAME_GLOBAL, z = home
        AMSL + ``alt_m`` (PX4 reads param7 as AMSL).  Returns on the ACK; use
        `wait_altitude` to wait for the climb.
        """
        if alt_m is not None:
            check_finite(alt_m=alt_m)
        if self.core.is_ardupilot:
            if (self.state.mode or "") != "GUIDED":
                await self.set_mode("GUIDED")
            return await self.command(
                M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, _NAN, _NAN, _NAN, _NAN if alt_m is None else alt_m
            )
        home = self.state.home
        if alt_m is None or home is None:
            return await self.command(M.MAV_CMD_NAV_TAKEOFF, _NAN, 0, 0, _NAN, _NAN, _NAN,
                                      _NAN if alt_m is None else alt_m)  # fmt: skip
        return await self.command(M.MAV_CMD_NAV_TAKEOFF, _NAN, 0, 0, _NAN, 0, 0, home.altitude_amsl_m + alt_m,
                                  use_int=True, frame=M.MAV_FRAME_GLOBAL, x=_INT32_MAX, y=_INT32_MAX)  # fmt: skip

    async def land(self):
        """Land where the vehicle is (MAV_CMD_NAV_LAND)."""
        return await self.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, _NAN, _NAN, _NAN, _NAN)

    async def return_to_launch(self):
        """Return home and land (MAV_CMD_NAV_RETURN_TO_LAUNCH)."""
        return await self.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)

    async def hold(self):
        """Hold position (PX4 AUTO.LOITER, ArduPilot LOITER)."""
        return await self.set_mode("HOLD")

    async def set_mode(self, name: str):
        """Switch flight mode by name (MAV_CMD_DO_SET_MODE; see `groundstation.modes`)."""
        p1, p2, p3 = set_mode_params(name, self.core.autopilot)
        return await self.command(M.MAV_CMD_DO_SET_MODE, p1, p2, p3)

    async def set_controller(self, name: str) -> ParamValue:
        """Select quadpilot's controller, ``"lqg"`` or ``"sdre"`` (parameter QP_CTRL)."""
        key = str(name).lower()
        if key not in CONTROLLERS:
            raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {name!r}")
        return await self.set_param("QP_CTRL", CONTROLLERS[key], M.MAV_PARAM_TYPE_INT32)

    def local_origin(self) -> tuple[float, float, float]:
        """Latitude, longitude (deg) and altitude AMSL (m) of the local NED frame's origin, from HOME_POSITION.

        Raises
        ------
        VehicleError
            Before the vehicle sent HOME_POSITION.
        """
        home = self.state.home
        if home is None:
            raise VehicleError("the vehicle's home position is not known yet (no HOME_POSITION)")
        return ned_to_geodetic(-home.north_m, -home.east_m, -home.down_m, home.latitude_deg,
                                      home.longitude_deg, home.altitude_amsl_m)  # fmt: skip

    async def wait_home(self, timeout_s: float = 3.0) -> None:
        """Make sure HOME_POSITION is known: ask for it if it is not, wait up to ``timeout_s``.

        Raises
        ------
        WaitTimeout
        """
        if self.state.home is None:
            with contextlib.suppress(CommandError):
                await self.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
            await self.wait_for(lambda s: s.home is not None, timeout_s, "HOME_POSITION")

    async def goto_local(self, north_m: float, east_m: float, down_m: float, yaw_deg: float | None = None):
        """Fly to a point of the local NED frame (m) and hold there (DO_REPOSITION in AMSL)."""
        check_finite(north_m=north_m, east_m=east_m, down_m=down_m)
        await self.wait_home()
        lat0, lon0, alt0 = self.local_origin()
        lat, lon, alt = ned_to_geodetic(north_m, east_m, down_m, lat0, lon0, alt0)
        return await self._reposition(lat, lon, alt, M.MAV_FRAME_GLOBAL, yaw_deg)

    async def goto_global(self, lat_deg: float, lon_deg: float, rel_alt_m: float, yaw_deg: float | None = None):
        """Fly to a latitude/longitude at ``rel_alt_m`` above home and hold there (DO_REPOSITION)."""
        check_finite(lat_deg=lat_deg, lon_deg=lon_deg, rel_alt_m=rel_alt_m)
        if not (-90 <= lat_deg <= 90 and -180 <= lon_deg <= 180):
            raise ValueError(f"latitude/longitude out of range: {lat_deg}, {lon_deg}")
        return await self._reposition(lat_deg, lon_deg, rel_alt_m, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, yaw_deg)

    async def _reposition(self, lat: float, lon: float, alt: float, frame: int, yaw_deg: float | None):
        yaw = _NAN if yaw_deg is None else float(yaw_deg)
        return await self.command(M.MAV_CMD_DO_REPOSITION, -1.0, M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0.0, yaw,
                                  0, 0, alt, use_int=True, frame=frame, x=round(lat * 1e7),
                                  y=round(lon * 1e7))  # fmt: skip
