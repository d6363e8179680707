"""Fly a MAVLink vehicle from Python: the asyncio client that scripts, ``quad-mission`` and ``quad-gcs`` use.

`VehicleClient` is a thin asyncio shell: the socket is the autopilot's own
transport (`autopilot.wire.link.Link`) and everything else the sans-IO
`groundstation.core.ClientCore` (``client.core``), so recorded traffic can be
replayed without a socket.  It speaks only standard MAVLink and hides what
differs between PX4, ArduPilot and quadpilot (README, "Scripted flights").
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import math
import time
from collections.abc import AsyncIterator, Callable, Mapping, Sequence

from autopilot.wire.link import Link
from autopilot.wire.urls import parse_url
from autopilot.wire._dialect import mavlink
from groundstation.core import ClientCore, Event
from groundstation.errors import (
    CommandError,
    CommandTimeout,
    ConnectionTimeout,
    MissionError,
    MissionTimeout,
    NotConnected,
    ParamError,
    ParamTimeout,
    VehicleError,
    WaitTimeout,
)
from groundstation.missions import Home, Mission, MissionItem
from groundstation.modes import set_mode_params
from groundstation.params import ParamValue
from groundstation.repeat_sender import RepeatSender
from groundstation.telemetry import VehicleState
from groundstation.transactions import (
    CommandTransaction,
    MissionClear,
    MissionDownload,
    MissionUpload,
    ParamList,
    ParamRead,
    ParamSet,
    Transaction,
)
from sim.frames import ned_to_geodetic

__all__ = [
    "CommandError",
    "CommandTimeout",
    "ConnectionTimeout",
    "MissionError",
    "MissionTimeout",
    "NotConnected",
    "ParamError",
    "ParamTimeout",
    "VehicleClient",
    "VehicleError",
    "WaitTimeout",
]

M = mavlink
FORCE_MAGIC = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: arm/disarm despite checks
_INT32_MAX = 2**31 - 1
_UINT16_MAX = 65535
_NAN = math.nan
# SET_POSITION_TARGET_LOCAL_NED type_mask bits
_IGNORE_VELOCITY = 0b111 << 3
_IGNORE_ACCEL = 0b111 << 6
_IGNORE_YAW = 1 << 10
_IGNORE_YAW_RATE = 1 << 11
CONTROLLERS = {"lqg": 0, "sdre": 1}


def _class_or_instance_method(func):
    """``func(cls, self_or_None, ...)``: callable on the class (self None) or on an instance."""

    class _Descriptor:
        __doc__ = func.__doc__

        def __get__(self, obj, owner):
            @functools.wraps(func)
            def bound(*args, **kwargs):
                return func(owner, obj, *args, **kwargs)

            return bound

    return _Descriptor()


class VehicleClient:
    """One vehicle over MAVLink: telemetry, commands, parameters, missions.

    Build it with `connect` or `listen`; the constructor wires an existing
    core and is for tests.

    Parameters
    ----------
    core : ClientCore
    url : str
        Where to listen or send (see ``autopilot.wire.urls.parse_url``).
    tick_s : float
        Period of the timer task (heartbeat, retries, streams).
    """

    def __init__(self, core: ClientCore | None = None, url: str = "udpin:0.0.0.0:14550", *,
                 tick_s: float = 0.02) -> None:  # fmt: skip
        parse_url(url)  # a bad URL fails here, naming itself
        self.core = core if core is not None else ClientCore()
        self.url = url
        self.tick_s = tick_s
        self._link: Link | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._ticker: asyncio.Task | None = None
        self._sender: RepeatSender | None = None  # RC override and offboard streams, off the event loop
        self._subscribers: list[tuple[frozenset | None, asyncio.Queue]] = []
        self._event_subscribers: list[asyncio.Queue] = []
        self._waiters: list[tuple[Callable[[VehicleState], bool], asyncio.Future]] = []
        self._rc_channels_used: set[int] = set()
        self._boot_s = time.monotonic()
        self._closed = False
        self.core.listeners.append(self._on_message)
        self.core.event_listeners.append(self._on_event)

    # ================================================================ life cycle
    @classmethod
    async def listen(cls, url: str = "udpin:0.0.0.0:14550", *, sysid: int = 255, compid: int = 190,
                     target_system: int | None = None, signing_key: bytes | None = None, lost_after_s: float = 3.0,
                     tick_s: float = 0.02) -> VehicleClient:  # fmt: skip
        """Open the link without waiting for a vehicle (see `connect` for the parameters)."""
        client = cls(ClientCore(sysid, compid), url, tick_s=tick_s)
        client._configure(target_system, signing_key, lost_after_s)
        await client._open()
        return client

    def _configure(self, target_system, signing_key, lost_after_s) -> None:
        core = self.core
        if target_system is not None and not 1 <= target_system <= 255:
            raise ValueError(f"target_system must be 1..255, got {target_system!r}")
        core.target_system = target_system
        core.lost_after_s = lost_after_s
        if signing_key is not None:
            core.set_signing(signing_key)

    @_class_or_instance_method
    async def connect(cls, self, url: str = "udpin:0.0.0.0:14550", *, sysid: int = 255, compid: int = 190,
                      target_system: int | None = None, timeout_s: float = 10.0, signing_key: bytes | None = None,
                      lost_after_s: float = 3.0, tick_s: float = 0.02) -> VehicleClient:  # fmt: skip
        """Open the link and wait for the vehicle's first HEARTBEAT.

        ``await VehicleClient.connect(url, ...)`` builds a client (closed
        again if no vehicle answers); ``await client.connect(url, ...)`` on a
        client made with ``VehicleClient()`` opens that one (whose ``core``
        a UI may already watch) and keeps it listening after a timeout, so
        it can be called again.

        Parameters
        ----------
        url : str
            ``udpin:HOST:PORT`` (listen; the default is where PX4 and
            quadpilot send) or ``udpout:HOST:PORT``.
        sysid, compid : int
            Our MAVLink address.
        target_system : int, optional
            Adopt only the vehicle with this system id.
        timeout_s : float
            How long to wait for the heartbeat.
        signing_key : bytes, optional
            32-byte MAVLink 2 signing key: sign what we send.
        lost_after_s : float
            Heartbeat silence that counts as link lost.
        tick_s : float
            Timer period.

        Returns
        -------
        VehicleClient

        Raises
        ------
        ConnectionTimeout
            No vehicle heartbeat within ``timeout_s`` (a `TimeoutError`).
        ValueError
            A bad URL or argument.
        OSError
            The socket cannot be opened (e.g. the port is taken); names the URL.
        """
        if self is None:
            client = await cls.listen(url, sysid=sysid, compid=compid, target_system=target_system,
                                      signing_key=signing_key, lost_after_s=lost_after_s, tick_s=tick_s)  # fmt: skip
            try:
                await client.wait_heartbeat(timeout_s)
            except BaseException:
                await client.close()
                raise
            return client
        if self._closed:
            raise NotConnected("client closed")
        if self._link is None:
            parse_url(url)
            self.url, self.tick_s = url, tick_s
            self.core.set_address(sysid, compid)
            self._configure(target_system, signing_key, lost_after_s)
            await self._open()
        await self.wait_heartbeat(timeout_s)
        return self

    async def _open(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._link = Link([self.url], on_receive=self._on_datagram)
        await self._link.open()
        endpoint = self._link.endpoints[0]
        if hasattr(endpoint, "fileno"):  # a datagram socket: the repeats go out from a thread of their own
            self._sender = RepeatSender(self.core, endpoint.fileno(), clock=self._loop.time)
            self._sender.start()
        # on a TCP stream the repeats stay with the ticker (core.tick sends them when no thread does): a second
        # writer would interleave bytes of two frames
        self._ticker = self._loop.create_task(self._tick_forever(), name=f"VehicleClient tick {self.url}")

    async def wait_heartbeat(self, timeout_s: float = 10.0) -> None:
        """Wait until a vehicle has been heard (at once if it has); then ask for its capabilities.

        Raises
        ------
        ConnectionTimeout
        """
        if self.core.vehicle is None:
            try:
                await self.wait_for(lambda s: s.heartbeat is not None, timeout_s, "vehicle heartbeat")
            except WaitTimeout:
                c = self.core.codec.counters
                details = []
                if self.core.other_traffic:
                    details.append(f"{self.core.other_traffic} messages from other systems")
                refused = c.unsigned + c.bad_signature + c.replayed
                if refused:
                    details.append(f"{refused} packets refused by signing (unsigned {c.unsigned}, bad signature "
                                   f"{c.bad_signature}, replayed {c.replayed}): does the vehicle use this key?")  # fmt: skip
                raise ConnectionTimeout(self.url, timeout_s, "; ".join(details)) from None
            self._send(self.core.request_capabilities(self._now()))

    async def close(self) -> None:
        """Release RC override, stop the streams and close the socket (idempotent)."""
        if self._closed:
            return
        with contextlib.suppress(Exception):
            if self._rc_channels_used and self.core.vehicle is not None:
                self.release_rc()
        self._closed = True
        for name in self.core.repeats:
            self.core.clear_repeat(name)
        if self._sender is not None:
            self._sender.stop()
        if self._ticker is not None:
            self._ticker.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await self._ticker
        for t in self.core.pending:
            self.core.cancel(t, NotConnected("client closed"))
        for _, fut in self._waiters:
            if not fut.done():
                fut.set_exception(NotConnected("client closed"))
        self._waiters.clear()
        for _, q in self._subscribers:
            _put_dropping(q, None)
        for q in self._event_subscribers:
            _put_dropping(q, None)
        if self._link is not None:
            self._link.close()
            for _ in range(2):  # the transport closes its socket on a later loop iteration: let it, so the port is free
                await asyncio.sleep(0)

    async def __aenter__(self) -> VehicleClient:
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def local_address(self) -> tuple | None:
        """The socket's own address (the port, when listening on port 0)."""
        return None if self._link is None else self._link.endpoints[0].local_address

    # ================================================================ IO plumbing
    def _now(self) -> float:
        return self._loop.time() if self._loop is not None else time.monotonic()

    def _send(self, msgs) -> None:
        if self._link is None or self._closed:
            return
        with self.core.lock:  # the repeat sender thread encodes and sends too
            for msg in msgs:
                self._link.send(self.core.encode(msg))

    def _wake_sender(self) -> None:
        if self._sender is not None:
            self._sender.wake()

    def send(self, *msgs) -> None:
        """Send pymavlink messages as they are (our address and sequence; signed if signing is on).

        For what the client has no method for; fill the target fields from ``core.target``.
        """
        for msg in msgs:
            self._send(msg if isinstance(msg, list | tuple) else [msg])

    def _on_datagram(self, data: bytes, endpoint_id: int, addr) -> None:
        self._send(self.core.receive(data, self._now()))
        if self._sender is not None:
            self._sender.destinations = tuple(self._link.endpoints[0].peers)
        if self._waiters:
            self._check_waiters()

    async def _tick_forever(self) -> None:
        while not self._closed:
            self._send(self.core.tick(self._now()))
            if self._sender is not None:  # peers expire on the loop's clock: refresh where the sender sends
                self._sender.destinations = tuple(self._link.endpoints[0].peers)
            if self._waiters:
                self._check_waiters()
            await asyncio.sleep(self.tick_s)

    def _on_message(self, msg, now_s: float) -> None:
        kind = msg.get_type()
        for types, q in self._subscribers:
            if types is None or kind in types:
                _put_dropping(q, msg)

    def _on_event(self, event: Event) -> None:
        for q in self._event_subscribers:
            _put_dropping(q, event)

    def _check_waiters(self) -> None:
        state = self.core.state
        keep = []
        for pred, fut in self._waiters:
            if fut.done():
                continue
            try:
                ok = pred(state)
            except Exception as exc:  # noqa: BLE001 - the waiter's own bug goes to the waiter
                fut.set_exception(exc)
                continue
            if ok:
                fut.set_result(state)
            else:
                keep.append((pred, fut))
        self._waiters = keep

    async def _run(self, transaction: Transaction):
        """Start a transaction and wait for its outcome (its own timeouts bound the wait)."""
        if self._closed:
            raise NotConnected("client closed")
        fut = self._loop.create_future()
        transaction.add_done_callback(lambda t: fut.done() or fut.set_result(None))
        self._send(self.core.submit(transaction, self._now()))
        try:
            await fut
        except asyncio.CancelledError:
            self._send(self.core.cancel(transaction, NotConnected("cancelled")))
            raise
        if transaction.error is not None:
            raise transaction.error
        return transaction.result

    # ================================================================ telemetry
    @property
    def state(self) -> VehicleState:
        """The latest of everything (frozen; see `groundstation.telemetry.VehicleState`)."""
        return self.core.state

    @property
    def events(self) -> list[Event]:
        """The event log so far (oldest first)."""
        return list(self.core.events)

    async def messages(self, *types: str, maxsize: int = 1000) -> AsyncIterator:
        """Every message of ``types`` (all when none given) from the vehicle, as it arrives.

        The queue holds ``maxsize`` messages; a consumer that falls behind
        loses the oldest.  The iteration ends when the client closes.
        """
        q: asyncio.Queue = asyncio.Queue(maxsize)
        entry = (frozenset(types) if types else None, q)
        self._subscribers.append(entry)
        try:
            while True:
                msg = await q.get()
                if msg is None:
                    return
                yield msg
        finally:
            with contextlib.suppress(ValueError):
                self._subscribers.remove(entry)

    async def event_stream(self, maxsize: int = 1000) -> AsyncIterator[Event]:
        """Every new event (STATUSTEXT, COMMAND_ACK, link), as it happens; ends when the client closes."""
        q: asyncio.Queue = asyncio.Queue(maxsize)
        self._event_subscribers.append(q)
        try:
            while True:
                ev = await q.get()
                if ev is None:
                    return
                yield ev
        finally:
            with contextlib.suppress(ValueError):
                self._event_subscribers.remove(q)

    async def wait_message(self, kind: str, cond: Callable | None = None, timeout_s: float = 5.0):
        """The next message of type ``kind`` (satisfying ``cond(msg)``) within ``timeout_s``.

        Raises
        ------
        WaitTimeout
        """

        async def first():
            async for msg in self.messages(kind):
                if cond is None or cond(msg):
                    return msg
            raise NotConnected("client closed")

        try:
            return await asyncio.wait_for(first(), timeout_s)
        except TimeoutError:
            raise WaitTimeout(f"{kind} message", timeout_s) from None

    async def wait_for(self, predicate: Callable[[VehicleState], bool], timeout_s: float, what: str = "condition",
                       detail: Callable[[VehicleState], str] | None = None) -> VehicleState:  # fmt: skip
        """Wait until ``predicate(state)`` is true (checked on every message and timer tick).

        Parameters
        ----------
        predicate : callable
            ``predicate(VehicleState) -> bool``.
        timeout_s : float
        what : str
            The condition in words, for the error.
        detail : callable, optional
            ``detail(state) -> str``: the value to report on timeout.

        Returns
        -------
        VehicleState
            The state that satisfied it.

        Raises
        ------
        WaitTimeout
        """
        state = self.core.state
        if predicate(state):
            return state
        if self._closed:
            raise NotConnected("client closed")
        fut = self._loop.create_future()
        entry = (predicate, fut)
        self._waiters.append(entry)
        try:
            return await asyncio.wait_for(fut, timeout_s)
        except TimeoutError:
            extra = ""
            if detail is not None:
                with contextlib.suppress(Exception):
                    extra = detail(self.core.state)
            raise WaitTimeout(what, timeout_s, extra) from None
        finally:
            with contextlib.suppress(ValueError):
                self._waiters.remove(entry)

    # The waits below are satisfied only by telemetry that arrived after they began: right after a command,
    # the last HEARTBEAT or EXTENDED_SYS_STATE may still describe the vehicle as it was before.
    async def wait_altitude(self, alt_m: float, tolerance_m: float = 0.15, timeout_s: float = 30.0) -> VehicleState:
        """Wait until the altitude above home, from a position received from now on, is within ``tolerance_m``."""
        _check_finite(alt_m=alt_m, tolerance_m=tolerance_m)
        since = self._now()

        def fresh(s: VehicleState) -> bool:
            p = s.global_position or s.local_position
            return p is not None and p.time_s >= since and abs(s.altitude_m - alt_m) <= tolerance_m

        return await self.wait_for(fresh, timeout_s, f"altitude {alt_m:g} m (±{tolerance_m:g})",
                                   lambda s: f"altitude {s.altitude_m}")  # fmt: skip

    async def wait_landed(self, timeout_s: float = 60.0) -> VehicleState:
        """Wait until an EXTENDED_SYS_STATE received from now on says MAV_LANDED_STATE_ON_GROUND."""
        since = self._now()
        return await self.wait_for(
            lambda s: s.landed_state == "ON_GROUND" and s.landed_state_time_s >= since, timeout_s, "landed",
            lambda s: f"landed state {s.landed_state}",
        )  # fmt: skip

    @staticmethod
    def _heartbeat_since(since: float, cond: Callable[[VehicleState], bool]) -> Callable[[VehicleState], bool]:
        return lambda s: s.heartbeat is not None and s.heartbeat.time_s >= since and cond(s)

    async def wait_disarmed(self, timeout_s: float = 60.0) -> VehicleState:
        """Wait until a HEARTBEAT received from now on says disarmed."""
        return await self.wait_for(self._heartbeat_since(self._now(), lambda s: not s.armed), timeout_s, "disarmed")

    async def wait_armed(self, timeout_s: float = 10.0) -> VehicleState:
        """Wait until a HEARTBEAT received from now on says armed."""
        return await self.wait_for(self._heartbeat_since(self._now(), lambda s: s.armed), timeout_s, "armed")

    async def wait_mode(self, name: str, timeout_s: float = 10.0) -> VehicleState:
        """Wait until a HEARTBEAT received from now on reports flight mode ``name`` (as `VehicleState.mode` spells it)."""
        want = name.upper()
        return await self.wait_for(self._heartbeat_since(self._now(), lambda s: (s.mode or "").upper() == want),
                                   timeout_s, f"mode {name}", lambda s: f"mode {s.mode}")  # fmt: skip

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

    # ================================================================ commands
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
            _check_finite(alt_m=alt_m)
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
        _check_finite(north_m=north_m, east_m=east_m, down_m=down_m)
        await self.wait_home()
        lat0, lon0, alt0 = self.local_origin()
        lat, lon, alt = ned_to_geodetic(north_m, east_m, down_m, lat0, lon0, alt0)
        return await self._reposition(lat, lon, alt, M.MAV_FRAME_GLOBAL, yaw_deg)

    async def goto_global(self, lat_deg: float, lon_deg: float, rel_alt_m: float, yaw_deg: float | None = None):
        """Fly to a latitude/longitude at ``rel_alt_m`` above home and hold there (DO_REPOSITION)."""
        _check_finite(lat_deg=lat_deg, lon_deg=lon_deg, rel_alt_m=rel_alt_m)
        if not (-90 <= lat_deg <= 90 and -180 <= lon_deg <= 180):
            raise ValueError(f"latitude/longitude out of range: {lat_deg}, {lon_deg}")
        return await self._reposition(lat_deg, lon_deg, rel_alt_m, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, yaw_deg)

    async def _reposition(self, lat: float, lon: float, alt: float, frame: int, yaw_deg: float | None):
        yaw = _NAN if yaw_deg is None else float(yaw_deg)
        return await self.command(M.MAV_CMD_DO_REPOSITION, -1.0, M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0.0, yaw,
                                  0, 0, alt, use_int=True, frame=frame, x=round(lat * 1e7),
                                  y=round(lon * 1e7))  # fmt: skip

    # ------------------------------------------------------------ offboard
    def _position_target(self, north_m, east_m, down_m, yaw_rad, velocity_m_s):
        ts, tc = self.core.target
        mask = _IGNORE_ACCEL | _IGNORE_YAW_RATE
        vx = vy = vz = 0.0
        if velocity_m_s is None:
            mask |= _IGNORE_VELOCITY
        else:
            vx, vy, vz = (float(v) for v in velocity_m_s)
        if yaw_rad is None:
            mask |= _IGNORE_YAW
        boot_ms = int((time.monotonic() - self._boot_s) * 1000) & 0xFFFFFFFF
        return M.MAVLink_set_position_target_local_ned_message(
            boot_ms, ts, tc, M.MAV_FRAME_LOCAL_NED, mask, float(north_m), float(east_m), float(down_m),
            vx, vy, vz, 0.0, 0.0, 0.0, 0.0 if yaw_rad is None else float(yaw_rad), 0.0,
        )  # fmt: skip

    def send_position_target(self, north_m: float, east_m: float, down_m: float, yaw_rad: float | None = None,
                             velocity_m_s: Sequence[float] | None = None) -> None:  # fmt: skip
        """Send one SET_POSITION_TARGET_LOCAL_NED (position in m NED, yaw rad, optional velocity m/s NED)."""
        _check_finite(north_m=north_m, east_m=east_m, down_m=down_m)
        self._send([self._position_target(north_m, east_m, down_m, yaw_rad, velocity_m_s)])

    def update_offboard(self, north_m: float, east_m: float, down_m: float, yaw_rad: float | None = None,
                        velocity_m_s: Sequence[float] | None = None, *, rate_hz: float = 20.0) -> None:  # fmt: skip
        """Stream this setpoint at ``rate_hz`` from now on (starting or retargeting the stream)."""
        _check_finite(north_m=north_m, east_m=east_m, down_m=down_m)
        if yaw_rad is not None:
            _check_finite(yaw_rad=yaw_rad)
        _ = self.core.target
        target = (north_m, east_m, down_m, yaw_rad, None if velocity_m_s is None else tuple(velocity_m_s))
        self.core.set_repeat("offboard", lambda: self._position_target(*target), 1.0 / rate_hz)
        self._wake_sender()
        self._send(self.core.tick(self._now()))  # the first setpoint now

    async def start_offboard(self, north_m: float, east_m: float, down_m: float, yaw_rad: float | None = None, *,
                             rate_hz: float = 20.0):  # fmt: skip
        """Stream a setpoint, then switch to OFFBOARD (ArduPilot: GUIDED); returns the mode change's ACK."""
        self.update_offboard(north_m, east_m, down_m, yaw_rad, rate_hz=rate_hz)
        await asyncio.sleep(max(0.1, 3.0 / rate_hz))  # PX4 wants the stream running before the switch
        return await self.set_mode("OFFBOARD")

    def stop_offboard(self) -> None:
        """Stop the setpoint stream (the vehicle holds after its offboard timeout)."""
        self.core.clear_repeat("offboard")

    @property
    def offboard_active(self) -> bool:
        """Whether a setpoint stream is running."""
        return "offboard" in self.core.repeats

    # ------------------------------------------------------------ RC override
    def _rc_message(self, values: Mapping[int, int]):
        ts, tc = self.core.target
        ch = [_UINT16_MAX] * 8 + [0] * 10  # not overridden: "ignore this field"
        for number, value in values.items():
            ch[number - 1] = value
        return M.MAVLink_rc_channels_override_message(ts, tc, *ch)

    def rc_override(self, channels: Mapping[int, int] | Sequence[int], *, rate_hz: float = 10.0) -> None:
        """Override RC channels (µs), repeated at ``rate_hz`` until changed or released.

        Parameters
        ----------
        channels : mapping or sequence
            ``{channel number (1-18): µs}``, or a sequence for channels 1, 2...
            Values 800-2200 µs; channels not given are left to the radio.
        """
        items = dict(enumerate(channels, start=1)) if not isinstance(channels, Mapping) else dict(channels)
        for number, value in items.items():
            if not (isinstance(number, int) and 1 <= number <= 18):
                raise ValueError(f"RC channel numbers are 1..18, got {number!r}")
            if isinstance(value, bool) or not isinstance(value, int) or not 800 <= value <= 2200:
                raise ValueError(f"RC channel {number}: value must be an integer 800..2200 µs, got {value!r}")
        if not 1 <= rate_hz <= 100:
            raise ValueError(f"rate_hz must be 1..100, got {rate_hz!r}")
        _ = self.core.target
        self._rc_channels_used |= set(items)
        self.core.set_repeat("rc_override", lambda: self._rc_message(items), 1.0 / rate_hz)
        self._wake_sender()
        self._send(self.core.tick(self._now()))

    def rc_sticks(self, roll: float = 0.0, pitch: float = 0.0, throttle: float = 0.5, yaw: float = 0.0, *,
                  rate_hz: float = 10.0) -> None:  # fmt: skip
        """Override the four sticks, normalised: roll/pitch/yaw in [-1, 1] (+1 right / forward / clockwise), throttle in [0, 1].

        Mapped as ArduPilot and MAVProxy (and quadpilot) read RC: ch1 roll,
        ch2 pitch (stick forward = 1000 µs), ch3 throttle (1000 + 1000 x),
        ch4 yaw; 1500 µs centre.
        """
        _check_finite(roll=roll, pitch=pitch, throttle=throttle, yaw=yaw)

        def us(v: float) -> int:
            return int(round(1500 + 500 * max(-1.0, min(1.0, v))))

        self.rc_override({1: us(roll), 2: us(-pitch), 3: int(round(1000 + 1000 * max(0.0, min(1.0, throttle)))),
                          4: us(yaw)}, rate_hz=rate_hz)  # fmt: skip

    def release_rc(self) -> None:
        """Stop overriding: channels 1-8 get 0 and 9-18 UINT16_MAX-1 ("release"), sent three times (no ACK exists)."""
        self.core.clear_repeat("rc_override")
        used, self._rc_channels_used = self._rc_channels_used or set(range(1, 9)), set()
        release = {n: (0 if n <= 8 else _UINT16_MAX - 1) for n in used}
        msg = self._rc_message({})
        for n, v in release.items():
            setattr(msg, f"chan{n}_raw", v)
        self._send([msg, msg, msg])

    @property
    def rc_override_active(self) -> bool:
        return "rc_override" in self.core.repeats

    # ================================================================ parameters
    async def get_param_value(self, name: str, *, timeout_s: float = 1.0, retries: int = 5) -> ParamValue:
        """Read one parameter (PARAM_REQUEST_READ, retried): the full `ParamValue`."""
        _check_param_name(name)
        return await self._run(ParamRead(name, encoding=self.core.param_encoding, timeout_s=timeout_s,
                                         retries=retries))  # fmt: skip

    async def get_param(self, name: str, **kwargs) -> int | float:
        """Read one parameter's value (int for integer parameters)."""
        return (await self.get_param_value(name, **kwargs)).value

    async def set_param(self, name: str, value: int | float, param_type: int | None = None, *,
                        timeout_s: float = 1.0, retries: int = 5) -> ParamValue:  # fmt: skip
        """Write a parameter and wait until the vehicle's PARAM_VALUE confirms it.

        Parameters
        ----------
        name : str
        value : int or float
        param_type : int, optional
            MAV_PARAM_TYPE; read from the vehicle (or its cached PARAM_VALUE) when None.

        Returns
        -------
        ParamValue
            As the vehicle reported it.

        Raises
        ------
        ParamError
            Unknown parameter, or the vehicle refused (``actual`` holds the value in effect).
        ParamTimeout
        ValueError
            A value that does not fit the type (nothing is sent).
        """
        _check_param_name(name)
        if param_type is None:
            cached = self.core.params.get(name)
            param_type = cached.param_type if cached is not None else (await self.get_param_value(name)).param_type
        t = ParamSet(name, value, param_type, encoding=self.core.param_encoding, timeout_s=timeout_s, retries=retries)
        return await self._run(t)

    async def list_params(self) -> dict[str, ParamValue]:
        """Every parameter (PARAM_REQUEST_LIST, then the missing ones by index): name -> `ParamValue`.

        The values also land in ``core.params`` (which every PARAM_VALUE updates).
        """
        return await self._run(ParamList(encoding=self.core.param_encoding))

    get_params = list_params

    # ================================================================ missions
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


def _put_dropping(q: asyncio.Queue, item) -> None:
    """Put without blocking: a full queue loses its oldest item."""
    if q.full():
        with contextlib.suppress(asyncio.QueueEmpty):
            q.get_nowait()
    q.put_nowait(item)


def _check_finite(**values: float) -> None:
    for name, v in values.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"{name} must be a finite number, got {v!r}")


def _check_param_name(name: str) -> None:
    if not isinstance(name, str) or not 1 <= len(name) <= 16 or not name.isascii():
        raise ValueError(f"parameter name must be 1-16 ASCII characters, got {name!r}")
