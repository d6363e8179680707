"""The vehicle's MAVLink protocol core: bytes in, bytes out, no sockets.

:class:`VehicleProtocol` composes the codec, the command dispatcher, the
parameter, mission, FTP and log protocols and the telemetry streams, and
routes what arrives to the piece that owns it (one concern a module):

* `vehicle_commands`: commands (COMMAND_LONG and COMMAND_INT) to arming,
  takeoff, modes..., each answered by exactly one COMMAND_ACK (and a
  STATUSTEXT on refusal), and SET_MODE;
* `manual_input`: RC_CHANNELS_OVERRIDE and MANUAL_CONTROL to sticks;
* `gcs_link`: which system is the ground station and when it was last heard
  (the GCS-link failsafe's input);
* `setpoints`: SET_POSITION_TARGET_LOCAL_NED, SET_ATTITUDE_TARGET and
  FOLLOW_TARGET to offboard and follow targets;
* `mission_bridge`: uploaded missions, fences and rally points to the modes
  in the paper's frame, and mission progress back;
* `announcements`: queued STATUSTEXTs and the rate limit on refusals.

Conventions worth knowing (see the README):

* ``custom_mode`` uses PX4's layout and numbers, so QGroundControl, MAVProxy
  and MAVSDK name the modes alike; ``autopilot_type`` is MAV_AUTOPILOT_PX4.
* LOCAL_NED positions are relative to the *origin*: where the vehicle rested
  when the autopilot started (z = 0 on the ground); the origin's geodetic
  position is ``--home``.  HOME_POSITION is where the vehicle last armed.

Hostile input: every class of refused input is counted (`InputCounters`,
the codec's `ParseCounters`, the signing counters) and telemetered; a
handler's exception is counted and answered with a STATUSTEXT, never raised.
COMMAND_ACKs are never suppressed.  With signing on
(`Codec.enable_signing`), unsigned, badly signed and replayed frames never
reach `handle`; the first refusal of each kind is announced.  Read-only
requests (PARAM_REQUEST_LIST, MISSION_REQUEST_LIST, REQUEST_MESSAGE...) are
refused unsigned too, as PX4 and ArduPilot do: answering them would hand the
configuration to anyone and let one small forged request draw dozens of
replies.  Telemetry keeps flowing, signed.  SETUP_SIGNING is ignored: the
key comes only from ``--signing-key``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from autopilot.wire._dialect import mavlink
from autopilot.wire.codec import Codec
from autopilot.mavlink.announcements import REFUSAL_TEXT_BURST, REFUSAL_TEXTS_PER_S, Announcements
from autopilot.mavlink.commands import CommandDispatcher
from autopilot.mavlink.component_metadata import ComponentMetadata
from autopilot.mavlink.ftp import FileTree, FtpServer
from autopilot.mavlink.gcs_link import GcsLink
from autopilot.mavlink.input_counters import InputCounters
from autopilot.mavlink.log_list import LogServer
from autopilot.mavlink.manual_input import ManualInput
from autopilot.mavlink.mission_bridge import MAV_RESULT_CANCELLED, MissionBridge
from autopilot.mavlink.missions import MissionItem, MissionServer
from autopilot.mavlink.params import ParamProtocol, ParamStore
from autopilot.mavlink.setpoints import SetpointInput
from autopilot.mavlink.streams import StreamScheduler
from autopilot.mavlink.telemetry import DEFAULT_RATES_HZ, VehicleSnapshot, build
from autopilot.mavlink.util import addressed_to, statustext
from autopilot.mavlink.vehicle_commands import VehicleCommands
from autopilot.flight.modes import MissionStep, Mode, ModeMachine, Result

# members read every sample, bound once (an Enum class's attribute lookup runs EnumType's __getattr__ hook)
_ORBIT = Mode.ORBIT

M = mavlink
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)


class VehicleProtocol:
    """The vehicle side of MAVLink, sans IO: routes each message to the piece that owns its concern.

    Parameters
    ----------
    modes : ModeMachine
        The flight modes commands act on.
    params : ParamStore
    system_id : int
    preflight : callable
        ``preflight() -> list[str]``: the failed pre-arm checks (empty when ready).
    origin_geodetic : (lat deg, lon deg, alt m AMSL) of the local origin.
    local_origin_m : (3,) the K0 point LOCAL_NED calls zero: the CG resting at the start.
    """

    def __init__(self, modes: ModeMachine, params: ParamStore, system_id: int = 1, *,
                 preflight: Callable[[], list[str]] = list,
                 origin_geodetic: tuple[float, float, float] = (47.397742, 8.545594, 488.0),
                 local_origin_m=(0.0, 0.0, 0.0)):  # fmt: skip
        self.modes = modes
        self.params = params
        self.system_id = system_id
        self.component_id = M.MAV_COMP_ID_AUTOPILOT1
        origin_m = np.asarray(local_origin_m, dtype=float)
        self.counters = InputCounters()
        self.codec = Codec(system_id, self.component_id)
        self.commands = CommandDispatcher(system_id, self.component_id, announce_unsupported=True)
        self.param_protocol = ParamProtocol(params, system_id, self.component_id)
        self.metadata = ComponentMetadata.from_specs(params.specs)
        self.ftp = FtpServer(system_id, self.component_id, FileTree(self.metadata.files))
        self.logs = LogServer(system_id, self.component_id)
        self.streams = StreamScheduler(DEFAULT_RATES_HZ)
        self.texts = Announcements(self.counters)
        self.gcs = GcsLink(params)
        self.manual = ManualInput(modes, self.gcs, self.counters, system_id)
        self.setpoints = SetpointInput(modes, self.counters, origin_geodetic, origin_m)
        self.mission_bridge = MissionBridge(modes, system_id, self.component_id, origin_geodetic, origin_m,
                                            self.texts, geofence_action=lambda: int(params.get("GF_ACTION")))  # fmt: skip
        self.missions: MissionServer = self.mission_bridge.server
        self.vehicle_commands = VehicleCommands(modes, params, self.streams, preflight=preflight,
                                                origin_geodetic=origin_geodetic, origin_m=origin_m,
                                                last_snapshot=lambda: self._snapshot,
                                                component_metadata=self.metadata,
                                                home_changed=self.mission_bridge.home_changed)  # fmt: skip
        self._snapshot: VehicleSnapshot | None = None
        self._imu_sent_s = -math.inf  # the IMU sample HIGHRES_IMU last streamed (never streamed twice)
        self.capabilities = CAPABILITIES | self.param_protocol.capability_flags
        self.vehicle_commands.register(self.commands)
        self.mission_bridge.register(self.commands)

    # ------------------------------------------------------------ what the pieces hold, as attributes
    @property
    def origin_geodetic(self) -> tuple[float, float, float]:
        """(lat deg, lon deg, alt m AMSL) of the local origin (read-only: every piece holds the same one)."""
        return self.vehicle_commands.origin_geodetic

    @property
    def origin_m(self) -> np.ndarray:
        """The K0 point LOCAL_NED calls zero (read-only: every piece holds the same one)."""
        return self.vehicle_commands.origin_m

    @property
    def preflight(self) -> Callable[[], list[str]]:
        return self.vehicle_commands.preflight

    @property
    def gcs_last_heartbeat_s(self) -> float | None:
        return self.gcs.last_heartbeat_s

    @property
    def gcs_last_link_s(self) -> float | None:
        """When the ground station was last heard, on the link's clock (the GCS-loss failsafe's input)."""
        return self.gcs.last_link_s

    @property
    def gcs_system_id(self) -> int | None:
        return self.gcs.system_id

    @property
    def sticks_us(self) -> tuple[int, ...]:
        return self.manual.sticks_us

    def mission_steps(self, items: tuple[MissionItem, ...]) -> tuple[MissionStep, ...]:
        """Mission items as the modes' steps in K0 (see `MissionBridge.mission_steps`)."""
        return self.mission_bridge.mission_steps(items)

    # ------------------------------------------------------------ the core
    def handle(self, msg, now_s: float, link_now_s: float | None = None) -> list:
        """Act on one decoded message; returns the messages to send back.

        ``link_now_s`` is the clock of the mission protocol's timers, the same
        one :meth:`tick` is given (default ``now_s``).
        """
        self.counters.messages += 1
        if msg.get_srcSystem() == self.system_id and msg.get_srcComponent() == self.component_id:
            self.counters.own_echo += 1
            return []
        kind = msg.get_type()
        self.gcs.traffic(msg, now_s, link_now_s)
        if not addressed_to(msg, self.system_id, self.component_id):
            self.counters.wrong_target += 1
            return []
        try:
            if kind == "HEARTBEAT":
                if self.gcs.heartbeat(msg, now_s, link_now_s):
                    self.counters.gcs_heartbeats += 1
                return []
            if kind in CommandDispatcher.MESSAGE_TYPES:
                return self.commands.handle(msg, now_s)
            if kind in ParamProtocol.MESSAGE_TYPES:
                return self.param_protocol.handle(msg, now_s)
            if kind in MissionServer.MESSAGE_TYPES:
                return self.mission_bridge.handle(msg, now_s if link_now_s is None else link_now_s)
            if kind in FtpServer.MESSAGE_TYPES:
                return self.ftp.handle(msg, now_s)
            if kind in LogServer.MESSAGE_TYPES:
                return self.logs.handle(msg, now_s)
            if kind in ManualInput.MESSAGE_TYPES:
                return self.manual.handle(msg, now_s, link_now_s)
            if kind in SetpointInput.MESSAGE_TYPES:
                return self.setpoints.handle(msg, now_s)
            if kind == "SET_MODE":
                return self.vehicle_commands.set_mode_message(msg)
        except Exception as err:  # a bad message must never take the vehicle down
            self.counters.handler_errors += 1
            return statustext(f"Error handling {kind}: {type(err).__name__}", M.MAV_SEVERITY_ERROR)
        self.counters.unhandled += 1
        return []

    def receive(self, data: bytes, now_s: float, link_now_s: float | None = None) -> list[bytes]:
        """Decode a datagram, act on it, and encode the answers (``link_now_s``: see :meth:`tick`)."""
        out: list[bytes] = []
        rejected = self.codec.counters.unsigned + self.codec.counters.bad_signature + self.codec.counters.replayed
        for msg in self.codec.decode(data):
            for reply in self.handle(msg, now_s, link_now_s):
                if self.texts.reply_allowed(reply, now_s):
                    out.append(self.codec.encode(reply))
        c = self.codec.counters
        if c.unsigned + c.bad_signature + c.replayed != rejected:
            self.texts.signing_refusal(self.codec.signing)
        return out

    def tick(self, snapshot, now_s: float, link_now_s: float | None = None) -> list[bytes]:
        """Periodic output: events, mission progress, parameter changes and due telemetry.

        ``snapshot`` is a :class:`VehicleSnapshot`, or a callable
        ``snapshot(due)`` returning one for the message ids ``due``: then it
        is built only when some telemetry is due (most control samples send
        none).  ``link_now_s`` drives the mission protocol's
        timeouts (wall-clock seconds when the simulation runs faster than
        real time).
        """
        # each service asked only when it has something to do (most samples: none has)
        modes, link_s = self.modes, now_s if link_now_s is None else link_now_s
        msgs = self.texts.drain(modes.drain_events()) if modes.events or self.texts.pending else []
        msgs.extend(self.mission_bridge.tick(link_s))
        if not self.logs.idle:
            msgs.extend(self.logs.tick(link_s))  # LOG_DATA, paced on the link's clock
        if modes.mode is _ORBIT:
            msgs.extend(self.vehicle_commands.orbit_status(now_s))
        if self.param_protocol.changes_pending:
            msgs.extend(self.param_protocol.pending_messages())
        streams = self.streams
        due = streams.due(now_s) if now_s >= streams.next_due_s else []  # (most samples: none due)
        if due and callable(snapshot):
            snapshot = snapshot(due)
        if due:
            self._snapshot = snapshot
        for msg_id in due:
            if msg_id == M.MAVLINK_MSG_ID_MISSION_CURRENT:
                msgs.append(self.missions.mission_current_msg())  # the mission server's own state
                continue
            if msg_id == M.MAVLINK_MSG_ID_HIGHRES_IMU and streams.get_interval(msg_id) > 0:
                # as PX4's stream, which sends on a new sensor sample only: asked faster than the IMU
                # samples (MAVSDK's set_rate_imu(200) on a 100 Hz IMU), it sends each sample once
                if snapshot.imu_time_s == self._imu_sent_s:
                    continue
                self._imu_sent_s = snapshot.imu_time_s
            msgs.extend(build(msg_id, snapshot))
        return [self.codec.encode(m) for m in msgs] if msgs else []  # most samples: nothing to send

    def announce(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        """Queue a STATUSTEXT for the next tick."""
        self.texts.announce(text, severity)


__all__ = ["CAPABILITIES", "InputCounters", "MAV_RESULT_CANCELLED", "REFUSAL_TEXT_BURST", "REFUSAL_TEXTS_PER_S",
           "Result", "VehicleProtocol", "Mode"]  # fmt: skip
