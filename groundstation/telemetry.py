"""The vehicle's latest telemetry, as immutable records in SI units.

`TelemetryTracker` turns each incoming message into a small frozen record
(`Attitude`, `LocalPosition`, ...) and `TelemetryTracker.snapshot` bundles
the latest of each into one frozen `VehicleState`: what a script or a UI
reads, consistent and safe to keep.  Records are None until their message
has arrived.  Frames are MAVLink's: local positions NED relative to where
the vehicle started (our autopilot's LOCAL_NED origin), body rates FRD,
angles in radians, altitudes in metres.

Times: ``time_s`` is the receiver's clock when the message arrived (the
``now_s`` the core was given), ``time_boot_s`` the vehicle's own clock
(``time_boot_ms``), which is simulated time for quadpilot's autopilot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from autopilot.wire._dialect import mavlink
from groundstation.modes import mode_name
from groundstation.realtime import Pace, PaceMeter

__all__ = [
    "Attitude",
    "Battery",
    "Controller",
    "DistanceSensor",
    "GlobalPosition",
    "Heartbeat",
    "HomePosition",
    "LinkHealth",
    "LocalPosition",
    "MissionProgress",
    "Pace",
    "RadioStatus",
    "RcChannels",
    "RotorOutputs",
    "SimState",
    "SysStatus",
    "TelemetryTracker",
    "VehicleState",
    "VfrHud",
]

M = mavlink
_INT16_MAX = 32767
_UINT16_MAX = 65535


@dataclass(frozen=True)
class Heartbeat:
    """The vehicle's HEARTBEAT, decoded.

    Attributes
    ----------
    vehicle_type, autopilot, base_mode, custom_mode, system_status : int
        As sent (MAV_TYPE, MAV_AUTOPILOT, MAV_MODE_FLAG bits, custom mode, MAV_STATE).
    mode : str
        The flight mode's name (see `groundstation.modes.mode_name`).
    armed : bool
    """

    time_s: float
    vehicle_type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int
    mode: str
    armed: bool


@dataclass(frozen=True)
class Attitude:
    """ATTITUDE: Euler angles (rad, NED/FRD, ZYX) and body rates (rad/s, FRD)."""

    time_s: float
    time_boot_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rollspeed_rad_s: float
    pitchspeed_rad_s: float
    yawspeed_rad_s: float


@dataclass(frozen=True)
class LocalPosition:
    """LOCAL_POSITION_NED: position (m) and velocity (m/s) in the local NED frame."""

    time_s: float
    time_boot_s: float
    north_m: float
    east_m: float
    down_m: float
    vn_m_s: float
    ve_m_s: float
    vd_m_s: float


@dataclass(frozen=True)
class GlobalPosition:
    """GLOBAL_POSITION_INT: WGS-84 position, altitudes AMSL and above home (m), NED velocity (m/s)."""

    time_s: float
    time_boot_s: float
    latitude_deg: float
    longitude_deg: float
    altitude_amsl_m: float
    relative_altitude_m: float
    vn_m_s: float
    ve_m_s: float
    vd_m_s: float
    heading_deg: float | None  # None: unknown (UINT16_MAX)


@dataclass(frozen=True)
class HomePosition:
    """HOME_POSITION: where the vehicle will return to (our autopilot: where it last armed).

    ``north_m``/``east_m``/``down_m`` are home in the local NED frame, so the
    local frame's origin is home minus that offset.
    """

    time_s: float
    latitude_deg: float
    longitude_deg: float
    altitude_amsl_m: float
    north_m: float
    east_m: float
    down_m: float


@dataclass(frozen=True)
class DistanceSensor:
    """DISTANCE_SENSOR (the ultrasonic rangefinder): ``distance_m`` is None when nothing is in range."""

    time_s: float
    time_boot_s: float
    distance_m: float | None
    min_distance_m: float
    max_distance_m: float
    sensor_type: int
    orientation: int


@dataclass(frozen=True)
class RotorOutputs:
    """Rotor commands: SERVO_OUTPUT_RAW (PWM, µs) and ACTUATOR_OUTPUT_STATUS (quadpilot: rotor speed, rad/s)."""

    time_s: float
    pwm_us: tuple[int, ...] | None = None
    actuator: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Battery:
    """Battery from SYS_STATUS / BATTERY_STATUS: voltage (V), current (A), remaining charge (0..1, None unknown)."""

    time_s: float
    voltage_v: float | None
    current_a: float | None
    remaining_fraction: float | None


@dataclass(frozen=True)
class RcChannels:
    """RC_CHANNELS: channel values (µs; 0 unused) and RSSI (0..254, 255 unknown)."""

    time_s: float
    channels_us: tuple[int, ...]
    rssi: int


@dataclass(frozen=True)
class Controller:
    """The controller internals quadpilot's autopilot telemeters as NAMED_VALUE_FLOAT.

    Attributes
    ----------
    name : str or None
        ``"LQG"`` or ``"SDRE"`` (``ctrl_sdre``), None until known.
    solve_time_us : float or None
        Controller compute time per sample (``ctrl_us``), µs.
    fallbacks : int or None
        SDRE fallbacks so far (``ctrl_fb``).
    deadline_miss_pct : float or None
        Control deadlines missed, % (``miss_pct``).
    loop_compute_us : float or None
        Whole control-sample compute time (``loop_us``), µs.
    innovation_nis : float or None
        Largest normalised innovation squared of the estimator (``innov_nis``).
    values : Mapping[str, float]
        Every NAMED_VALUE_FLOAT by name (including any others the vehicle sends).
    arrays : Mapping[str, tuple[float, ...]]
        DEBUG_FLOAT_ARRAY by name.
    """

    time_s: float
    name: str | None
    solve_time_us: float | None
    fallbacks: int | None
    deadline_miss_pct: float | None
    loop_compute_us: float | None
    innovation_nis: float | None
    values: Any = field(default_factory=lambda: MappingProxyType({}))
    arrays: Any = field(default_factory=lambda: MappingProxyType({}))


@dataclass(frozen=True)
class SimState:
    """SIM_STATE: the simulator's true state (NED/FRD, rad, m, m/s), to compare with the estimate."""

    time_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    latitude_deg: float
    longitude_deg: float
    altitude_amsl_m: float
    vn_m_s: float
    ve_m_s: float
    vd_m_s: float
    gyro_rad_s: tuple[float, float, float]
    accel_m_s2: tuple[float, float, float]


@dataclass(frozen=True)
class SysStatus:
    """SYS_STATUS: sensor bits (MAV_SYS_STATUS_SENSOR), load, link figures the vehicle measures."""

    time_s: float
    sensors_present: int
    sensors_enabled: int
    sensors_health: int
    load_pct: float
    drop_rate_comm_pct: float
    errors_comm: int

    @property
    def unhealthy_sensors(self) -> tuple[str, ...]:
        """Names of the enabled sensors reported unhealthy, e.g. ``("3D_GYRO",)``."""
        bad = self.sensors_enabled & ~self.sensors_health
        names = []
        for bit, entry in M.enums["MAV_SYS_STATUS_SENSOR"].items():
            if bit and bad & bit and (bit & (bit - 1)) == 0:
                names.append(entry.name.removeprefix("MAV_SYS_STATUS_SENSOR_").removeprefix("MAV_SYS_STATUS_"))
        return tuple(names)


@dataclass(frozen=True)
class RadioStatus:
    """RADIO_STATUS from the (emulated) telemetry radio."""

    time_s: float
    rssi: int
    remote_rssi: int
    tx_buffer_pct: int
    noise: int
    remote_noise: int
    rx_errors: int
    fixed: int


@dataclass(frozen=True)
class MissionProgress:
    """Mission progress: MISSION_CURRENT and MISSION_ITEM_REACHED.

    Attributes
    ----------
    current_seq : int
        The item being flown (the vehicle's numbering).
    total : int or None
        Items in the mission (None: unknown or no mission).
    mission_state : int
        MISSION_STATE (0 unknown, 1 no mission, 2 not started, 3 active, 4 paused, 5 complete).
    last_reached_seq : int or None
        The last MISSION_ITEM_REACHED.
    reached : frozenset of int
        Every seq reached since the last upload or start.
    """

    time_s: float
    current_seq: int = 0
    total: int | None = None
    mission_state: int = 0
    last_reached_seq: int | None = None
    reached: frozenset = frozenset()


@dataclass(frozen=True)
class VfrHud:
    """VFR_HUD: speeds (m/s), heading (deg), throttle (%), altitude (m AMSL), climb (m/s)."""

    time_s: float
    airspeed_m_s: float
    groundspeed_m_s: float
    heading_deg: float
    throttle_pct: float
    altitude_amsl_m: float
    climb_m_s: float


@dataclass(frozen=True)
class LinkHealth:
    """How the link to the vehicle is doing, as the ground station measures it.

    Attributes
    ----------
    vehicle : (int, int) or None
        The vehicle's (system id, component id) once heard.
    connected : bool
        The vehicle has sent a HEARTBEAT, and some message within the last ``lost_after_s``.
    heartbeat_age_s : float or None
        Seconds since the last vehicle HEARTBEAT (None: none yet).
    packets_received : int
        Messages from the vehicle's system.
    packets_lost : int
        Messages missing from the MAVLink sequence numbers.
    bad_packets : int
        Frames the codec dropped: bad CRC, junk bytes, truncated, unknown ids, bad signatures.
    restarts : int
        Autopilot restarts detected (its ``time_boot_ms`` went back).
    link_losses : int
        Times the heartbeat stopped for longer than ``lost_after_s``.
    signing : Mapping[str, int]
        The signature counters (``good``, ``bad_signature``, ``replay``, ``unsigned``, ``unsigned_allowed``)
        when signing is on.
    """

    vehicle: tuple[int, int] | None
    connected: bool
    heartbeat_age_s: float | None
    packets_received: int
    packets_lost: int
    bad_packets: int
    restarts: int
    link_losses: int
    parse_errors: Any = field(default_factory=lambda: MappingProxyType({}))
    signing: Any = field(default_factory=lambda: MappingProxyType({}))

    @property
    def loss_fraction(self) -> float:
        """Lost / (received + lost), 0 when nothing was expected yet."""
        total = self.packets_received + self.packets_lost
        return self.packets_lost / total if total else 0.0


@dataclass(frozen=True)
class VehicleState:
    """Everything known about the vehicle, at one instant (records None until heard).

    The shortcuts (`mode`, `armed`, `landed_state`, `altitude_m`...) read the
    records for the questions scripts ask most.
    """

    time_s: float
    link: LinkHealth
    heartbeat: Heartbeat | None = None
    attitude: Attitude | None = None
    local_position: LocalPosition | None = None
    global_position: GlobalPosition | None = None
    home: HomePosition | None = None
    distance_sensor: DistanceSensor | None = None
    rotors: RotorOutputs | None = None
    battery: Battery | None = None
    rc: RcChannels | None = None
    controller: Controller | None = None
    sim: SimState | None = None
    sys_status: SysStatus | None = None
    radio: RadioStatus | None = None
    mission: MissionProgress | None = None
    vfr_hud: VfrHud | None = None
    pace: Pace | None = None  # the vehicle's clock against ours (real-time factor), from ATTITUDE's time_boot_ms
    landed_state_value: int | None = None  # MAV_LANDED_STATE from EXTENDED_SYS_STATE
    landed_state_time_s: float | None = None  # when that EXTENDED_SYS_STATE arrived (receiver clock)

    @property
    def mode(self) -> str | None:
        """Flight mode name (PX4 names for PX4-layout autopilots, ArduCopter names for ArduPilot)."""
        return None if self.heartbeat is None else self.heartbeat.mode

    @property
    def armed(self) -> bool:
        return self.heartbeat is not None and self.heartbeat.armed

    @property
    def landed_state(self) -> str | None:
        """``"ON_GROUND"``, ``"IN_AIR"``, ``"TAKEOFF"``, ``"LANDING"``, ``"UNDEFINED"`` or None (unknown)."""
        if self.landed_state_value is None:
            return None
        entry = M.enums["MAV_LANDED_STATE"].get(self.landed_state_value)
        return entry.name.removeprefix("MAV_LANDED_STATE_") if entry is not None else str(self.landed_state_value)

    @property
    def altitude_m(self) -> float | None:
        """Estimated altitude above home (GLOBAL_POSITION_INT), else above the local origin (-LOCAL z), m."""
        if self.global_position is not None:
            return self.global_position.relative_altitude_m
        if self.local_position is not None:
            return -self.local_position.down_m
        return None

    @property
    def ultrasonic_m(self) -> float | None:
        """The rangefinder's reading (m), None when out of range or not reported."""
        return None if self.distance_sensor is None else self.distance_sensor.distance_m

    @property
    def position_ned_m(self) -> tuple[float, float, float] | None:
        """(north, east, down) in the local frame, m."""
        p = self.local_position
        return None if p is None else (p.north_m, p.east_m, p.down_m)


def _f(value) -> float:
    """A float field, NaN kept (the receiver decides what NaN means)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0]


class TelemetryTracker:
    """Latest-value store: `update` with each message from the vehicle, `snapshot` for a frozen view.

    Parameters
    ----------
    named_value_limit : int
        At most this many distinct NAMED_VALUE_FLOAT / DEBUG_FLOAT_ARRAY names
        are kept (a hostile vehicle cannot grow the store without bound).
    """

    #: The message types `update` reads.
    MESSAGE_TYPES = frozenset({
        "HEARTBEAT", "ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "HOME_POSITION", "DISTANCE_SENSOR",
        "SERVO_OUTPUT_RAW", "ACTUATOR_OUTPUT_STATUS", "SYS_STATUS", "BATTERY_STATUS", "RC_CHANNELS",
        "NAMED_VALUE_FLOAT", "DEBUG_FLOAT_ARRAY", "SIM_STATE", "RADIO_STATUS", "MISSION_CURRENT",
        "MISSION_ITEM_REACHED", "VFR_HUD", "EXTENDED_SYS_STATE",
    })  # fmt: skip

    def __init__(self, named_value_limit: int = 64) -> None:
        self._records: dict[str, Any] = {}
        self._named: dict[str, float] = {}
        self._arrays: dict[str, tuple[float, ...]] = {}
        self._named_limit = named_value_limit
        self._reached: set[int] = set()
        self._battery_status_seen = False
        self._pace = PaceMeter()
        self.version = 0  # bumps on every change (UIs can skip redraws)

    def reset_mission_progress(self) -> None:
        """Forget the items reached (a new mission, or a new start)."""
        self._reached = set()
        m = self._records.get("mission")
        if m is not None:
            self._records["mission"] = MissionProgress(m.time_s, m.current_seq, m.total, m.mission_state, None)
        self.version += 1

    def update(self, msg, now_s: float) -> bool:
        """Take one message from the vehicle into the store.

        Parameters
        ----------
        msg : pymavlink message
        now_s : float
            Receiver clock, seconds.

        Returns
        -------
        bool
            Whether the message was a telemetry message this store reads.
        """
        kind = msg.get_type()
        handler = getattr(self, "_on_" + kind.lower(), None) if kind in self.MESSAGE_TYPES else None
        if handler is None:
            return False
        handler(msg, now_s)
        self.version += 1
        return True

    def snapshot(self, now_s: float, link: LinkHealth) -> VehicleState:
        """The latest of everything, frozen."""
        return VehicleState(time_s=now_s, link=link, **self._records)

    @property
    def heartbeat(self) -> Heartbeat | None:
        return self._records.get("heartbeat")

    # ------------------------------------------------------------ message handlers
    def _on_heartbeat(self, m, t: float) -> None:
        self._records["heartbeat"] = Heartbeat(
            t, m.type, m.autopilot, m.base_mode, m.custom_mode, m.system_status,
            mode_name(m.autopilot, m.base_mode, m.custom_mode), bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED),
        )  # fmt: skip

    def _on_attitude(self, m, t: float) -> None:
        self._records["attitude"] = Attitude(t, m.time_boot_ms / 1000.0, _f(m.roll), _f(m.pitch), _f(m.yaw),
                                             _f(m.rollspeed), _f(m.pitchspeed), _f(m.yawspeed))  # fmt: skip
        self._pace.add_clock(m.time_boot_ms / 1000.0, t)  # the most frequent stamped message every autopilot sends
        self._records["pace"] = self._pace.pace()

    def _on_local_position_ned(self, m, t: float) -> None:
        self._records["local_position"] = LocalPosition(t, m.time_boot_ms / 1000.0, _f(m.x), _f(m.y), _f(m.z),
                                                        _f(m.vx), _f(m.vy), _f(m.vz))  # fmt: skip

    def _on_global_position_int(self, m, t: float) -> None:
        heading = None if m.hdg == _UINT16_MAX else m.hdg / 100.0
        self._records["global_position"] = GlobalPosition(
            t, m.time_boot_ms / 1000.0, m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0, m.relative_alt / 1000.0,
            m.vx / 100.0, m.vy / 100.0, m.vz / 100.0, heading,
        )  # fmt: skip

    def _on_home_position(self, m, t: float) -> None:
        self._records["home"] = HomePosition(t, m.latitude / 1e7, m.longitude / 1e7, m.altitude / 1000.0,
                                             _f(m.x), _f(m.y), _f(m.z))  # fmt: skip

    def _on_distance_sensor(self, m, t: float) -> None:
        lo, hi, cur = m.min_distance / 100.0, m.max_distance / 100.0, m.current_distance / 100.0
        reading = cur if lo <= cur <= hi else None  # max + 1 cm: nothing in range (spec)
        self._records["distance_sensor"] = DistanceSensor(t, m.time_boot_ms / 1000.0, reading, lo, hi, m.type,
                                                          m.orientation)  # fmt: skip

    def _on_servo_output_raw(self, m, t: float) -> None:
        pwm = tuple(int(getattr(m, f"servo{i}_raw", 0) or 0) for i in range(1, 17))
        used = max((i + 1 for i, v in enumerate(pwm) if v), default=0)
        old = self._records.get("rotors")
        self._records["rotors"] = RotorOutputs(t, pwm[: max(used, 4)], None if old is None else old.actuator)

    def _on_actuator_output_status(self, m, t: float) -> None:
        active = int(m.active)
        n = max((i + 1 for i in range(32) if active & (1 << i)), default=0)
        values = tuple(_f(v) for v in list(m.actuator)[:n])
        old = self._records.get("rotors")
        self._records["rotors"] = RotorOutputs(t, None if old is None else old.pwm_us, values)

    def _on_sys_status(self, m, t: float) -> None:
        self._records["sys_status"] = SysStatus(t, m.onboard_control_sensors_present,
                                                m.onboard_control_sensors_enabled, m.onboard_control_sensors_health,
                                                m.load / 10.0, m.drop_rate_comm / 100.0, m.errors_comm)  # fmt: skip
        if not self._battery_status_seen:
            voltage = None if m.voltage_battery == _UINT16_MAX else m.voltage_battery / 1000.0
            current = None if m.current_battery == -1 else m.current_battery / 100.0
            remaining = None if m.battery_remaining == -1 else m.battery_remaining / 100.0
            self._records["battery"] = Battery(t, voltage, current, remaining)

    def _on_battery_status(self, m, t: float) -> None:
        self._battery_status_seen = True  # BATTERY_STATUS is richer: it wins over SYS_STATUS from now on
        cells = [v for v in m.voltages if v != _UINT16_MAX]
        voltage = sum(cells) / 1000.0 if cells else None
        current = None if m.current_battery == -1 else m.current_battery / 100.0
        remaining = None if m.battery_remaining == -1 else m.battery_remaining / 100.0
        self._records["battery"] = Battery(t, voltage, current, remaining)

    def _on_rc_channels(self, m, t: float) -> None:
        ch = tuple(int(getattr(m, f"chan{i}_raw")) for i in range(1, 19))
        self._records["rc"] = RcChannels(t, ch, int(m.rssi))

    def _on_named_value_float(self, m, t: float) -> None:
        name = _name(m.name)
        if name not in self._named and len(self._named) >= self._named_limit:
            return
        self._named[name] = _f(m.value)
        if name == "slip_s":
            self._pace.add_slip(self._named[name], t)
        self._controller(t)

    def _on_debug_float_array(self, m, t: float) -> None:
        name = _name(m.name)
        if name not in self._arrays and len(self._arrays) >= self._named_limit:
            return
        self._arrays[name] = tuple(_f(v) for v in m.data)
        self._controller(t)

    def _controller(self, t: float) -> None:
        v = self._named

        def num(key):
            x = v.get(key)
            return None if x is None else x

        def count(key):
            x = v.get(key)
            return None if x is None or not math.isfinite(x) else int(x)

        sdre = v.get("ctrl_sdre")
        name = None if sdre is None or not math.isfinite(sdre) else ("SDRE" if sdre >= 0.5 else "LQG")
        self._records["controller"] = Controller(
            t, name, num("ctrl_us"), count("ctrl_fb"), num("miss_pct"), num("loop_us"), num("innov_nis"),
            MappingProxyType(dict(v)), MappingProxyType(dict(self._arrays)),
        )  # fmt: skip

    def _on_sim_state(self, m, t: float) -> None:
        lat, lon = _f(m.lat), _f(m.lon)  # degrees, as float32: steps of about 0.4 m at mid latitudes
        lat_int, lon_int = getattr(m, "lat_int", 0) or 0, getattr(m, "lon_int", 0) or 0
        if lat_int or lon_int:  # the MAVLink 2 extensions, degE7 (1 cm): what the estimate is compared with
            lat, lon = lat_int * 1e-7, lon_int * 1e-7
        self._records["sim"] = SimState(
            t, _f(m.roll), _f(m.pitch), _f(m.yaw), lat, lon, _f(m.alt), _f(m.vn), _f(m.ve), _f(m.vd),
            (_f(m.xgyro), _f(m.ygyro), _f(m.zgyro)), (_f(m.xacc), _f(m.yacc), _f(m.zacc)),
        )  # fmt: skip

    def _on_radio_status(self, m, t: float) -> None:
        self._records["radio"] = RadioStatus(t, m.rssi, m.remrssi, m.txbuf, m.noise, m.remnoise, m.rxerrors, m.fixed)

    def _on_mission_current(self, m, t: float) -> None:
        old = self._records.get("mission")
        total = getattr(m, "total", _UINT16_MAX)
        state = getattr(m, "mission_state", 0)
        self._records["mission"] = MissionProgress(
            t, int(m.seq), None if total == _UINT16_MAX else int(total), int(state),
            None if old is None else old.last_reached_seq, frozenset(self._reached),
        )  # fmt: skip

    def _on_mission_item_reached(self, m, t: float) -> None:
        self._reached.add(int(m.seq))
        old = self._records.get("mission") or MissionProgress(t)
        self._records["mission"] = MissionProgress(t, old.current_seq, old.total, old.mission_state, int(m.seq),
                                                   frozenset(self._reached))  # fmt: skip

    def _on_vfr_hud(self, m, t: float) -> None:
        self._records["vfr_hud"] = VfrHud(t, _f(m.airspeed), _f(m.groundspeed), float(m.heading), float(m.throttle),
                                          _f(m.alt), _f(m.climb))  # fmt: skip

    def _on_extended_sys_state(self, m, t: float) -> None:
        self._records["landed_state_value"] = int(m.landed_state)
        self._records["landed_state_time_s"] = t
