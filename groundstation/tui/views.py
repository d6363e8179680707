"""What the main screen shows, as plain values, and how it is worded.

The widgets never read MAVLink: the app turns the client's latest-value state
into these frozen views on a timer, and each widget redraws only when its
view changes (Textual compares reactive values).  Units are in the names;
frames are MAVLink's (LOCAL_NED, FRD body), angles in degrees for display.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rich.text import Text

from autopilot.wire._dialect import mavlink
from groundstation.modes import is_ardupilot
from groundstation.telemetry import VehicleState
from groundstation.tui.chunks import join_chunks
from groundstation.tui.progress import MissionView, format_mission, mission_view
from groundstation.tui.sensors import SensorsView, format_sensors, sensors_view

__all__ = [
    "LANDED_NAMES",
    "LinkView",
    "StatusView",
    "TelemetryView",
    "format_attitude",
    "format_link",
    "format_rc",
    "format_status",
    "format_telemetry",
    "link_chunks",
    "link_view",
    "rc_chunks",
    "status_chunks",
    "status_view",
    "telemetry_view",
]

#: MAV_LANDED_STATE names as a pilot reads them.
LANDED_NAMES = {0: "LANDED?", 1: "ON GROUND", 2: "IN AIR", 3: "TAKING OFF", 4: "LANDING"}


def _num(value: float | None, fmt: str, missing: str = "—") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return missing
    text = format(value, fmt)
    # a value that rounds to zero reads 0, never -0.00 (a sign the precision cannot show)
    if text.startswith("-") and not any(c in "123456789" for c in text):
        text = ("+" if "+" in fmt else "") + text[1:]
    return text


@dataclass(frozen=True)
class LinkView:
    """The link to the vehicle.

    Attributes
    ----------
    url : str
        Where the ground station listens or sends.
    sysid : int or None
        The vehicle's system id (None until one is heard).
    connected : bool
        A heartbeat was heard recently.
    heartbeat_age_s : float or None
        Seconds since the last HEARTBEAT (None: never).
    received, lost : int
        Packets received, and missed by their MAVLink sequence numbers.
    rssi_pct, remote_rssi_pct : float or None
        RADIO_STATUS signal strengths in percent (None: no radio reports).
    radio_rx_errors : int or None
        RADIO_STATUS ``rxerrors``.
    signing : tuple of 4 int or None
        The vehicle's signature counters (good, bad, replayed, unsigned) when it telemeters them, i.e. when it
        signs (``--signing-key``).
    """

    url: str = ""
    sysid: int | None = None
    connected: bool = False
    heartbeat_age_s: float | None = None
    received: int = 0
    lost: int = 0
    rssi_pct: float | None = None
    remote_rssi_pct: float | None = None
    radio_rx_errors: int | None = None
    signing: tuple[int, int, int, int] | None = None  # the vehicle's sig_ok, sig_bad, sig_replay, sig_unsign

    @property
    def loss_pct(self) -> float | None:
        total = self.received + self.lost
        return 100.0 * self.lost / total if total else None


def link_chunks(v: LinkView) -> list[Text]:
    """The link bar's pieces, most important first (a narrow terminal wraps between them)."""
    chunks = [Text(" quadpilot GCS ", style="bold reverse"), Text(v.url)]
    chunks.append(Text(f"sys {v.sysid}" if v.sysid is not None else "sys ?"))
    if v.connected:
        chunks.append(Text.assemble(("LINK ●", "bold green"), f" {_num(v.heartbeat_age_s, '.1f')} s"))
    elif v.heartbeat_age_s is None:
        chunks.append(Text.assemble((" NO VEHICLE ", "bold black on yellow"), " waiting for a heartbeat"))
    else:
        chunks.append(Text.assemble((" LINK LOST ", "bold white on red"), f" {v.heartbeat_age_s:.0f} s ago"))
    lost = Text(f"lost {v.lost}")  # of the packets the sequence numbers promised (the % says of how many)
    if v.loss_pct is not None:
        lost.append(f" ({v.loss_pct:.1f}%)", style="bold red" if v.loss_pct > 5 else "")
    chunks.append(lost)
    if v.rssi_pct is not None:
        radio = Text(f"RSSI {v.rssi_pct:.0f}%/{_num(v.remote_rssi_pct, '.0f')}%")
        if v.radio_rx_errors:
            radio.append(f" rxerr {v.radio_rx_errors}")
        chunks.append(radio)
    if v.signing is not None:
        ok, bad, replay, unsigned = v.signing
        rejected = f" bad {bad} replay {replay} unsigned {unsigned}"
        chunks.append(Text.assemble(("SIGNED", "bold green"), f" ok {ok}",
                                    (rejected, "bold red" if bad or replay or unsigned else "")))  # fmt: skip
    return chunks


def format_link(v: LinkView) -> Text:
    return join_chunks(link_chunks(v))


@dataclass(frozen=True)
class StatusView:
    """The state that keeps the vehicle safe, readable at a glance.

    Attributes
    ----------
    mode : str
        Flight mode name (PX4 names), "—" before the first heartbeat.
    armed : bool or None
    landed : str
        A :data:`LANDED_NAMES` value, or "—".
    controller : str
        "LQG", "SDRE" or "—".
    controller_us : float or None
        The controller's solve time per sample, µs.
    fallbacks : int or None
        Controller fallbacks (SDRE to last good gains or LQR).
    deadline_miss_pct : float or None
        Control samples that missed their period, percent.
    real_time_factor : float or None
        The vehicle's (simulated) seconds per wall second, as this ground station measures it.
    slipping : bool
        The vehicle's scheduler skipped control periods lately: the host cannot keep the pace.
    battery_v : float or None
    battery_pct : float or None
    failsafe : str
        Non-empty when the vehicle reports MAV_STATE_CRITICAL or worse.

    Our own RC override is not here: its banner (`format_rc`) and the screen's red frame show it.
    """

    mode: str = "—"
    armed: bool | None = None
    landed: str = "—"
    controller: str = "—"
    controller_us: float | None = None
    fallbacks: int | None = None
    deadline_miss_pct: float | None = None
    real_time_factor: float | None = None
    slipping: bool = False
    battery_v: float | None = None
    battery_pct: float | None = None
    failsafe: str = ""


def status_chunks(v: StatusView) -> list[Text]:
    """The status bar's pieces, what keeps the vehicle safe first (mode, armed, landed, failsafe, battery, RC)."""
    chunks = [Text(f" {v.mode} ", style="bold reverse")]
    if v.armed is None:
        chunks.append(Text(" — "))
    else:
        chunks.append(Text(" ARMED ", style="bold white on red") if v.armed else Text("DISARMED", style="bold green"))
    chunks.append(Text(v.landed))
    if v.failsafe:
        chunks.append(Text(f" {v.failsafe} ", style="bold white on red"))
    batt_style = "bold red" if v.battery_pct is not None and v.battery_pct < 20 else ""
    chunks.append(Text(f"{_num(v.battery_v, '.1f')} V {_num(v.battery_pct, '.0f')}%", style=batt_style))
    ctrl = Text(f"{v.controller} {_num(v.controller_us, '.0f')} µs")
    if v.fallbacks:
        ctrl.append(f" fb {v.fallbacks}", style="yellow")
    chunks.append(ctrl)
    chunks.append(Text(f"miss {_num(v.deadline_miss_pct, '.1f')}%"))
    pace = Text(f"rt {_num(v.real_time_factor, '.2f')}×", style="bold black on yellow" if v.slipping else "")
    if v.slipping:
        pace.append(" host too slow", style="bold yellow")
    chunks.append(pace)
    return chunks


def format_status(v: StatusView) -> Text:
    return join_chunks(status_chunks(v))


@dataclass(frozen=True)
class TelemetryView:
    """Position, velocity, sensors, mission and rotors (LOCAL_NED, m, m/s; rotor commands rad/s).

    ``sensors.position_observed`` False means x/y (and their velocities) are the estimator's dead reckoning:
    without a position sensor they are not observable and drift, so they are shown dimmed and flagged.
    """

    north_m: float | None = None
    east_m: float | None = None
    down_m: float | None = None
    vn_m_s: float | None = None
    ve_m_s: float | None = None
    vd_m_s: float | None = None
    sonar_m: float | None = None  # None: no echo (out of range)
    home_distance_m: float | None = None
    est_error_m: float | None = None  # |estimate - simulator truth|, position
    est_error_tilt_deg: float | None = None  # attitude (roll and pitch combined)
    est_error_yaw_deg: float | None = None
    rotors_rad_s: tuple[float, ...] = ()
    roll_deg: float | None = None
    pitch_deg: float | None = None
    yaw_deg: float | None = None
    sensors: SensorsView = SensorsView()
    mission: MissionView = MissionView()

    @property
    def altitude_m(self) -> float | None:
        return None if self.down_m is None else -self.down_m

    @property
    def position_observed(self) -> bool | None:
        return self.sensors.position_observed


def format_telemetry(v: TelemetryView) -> Text:
    """The position panel, most important line first (a short panel cuts the last ones)."""
    t = Text(no_wrap=True, overflow="ellipsis")
    t.append(f"alt {_num(v.altitude_m, '.2f')} m", style="bold")
    t.append(f"  sonar {_num(v.sonar_m, '.2f', 'no echo')}\n")
    unobserved = v.position_observed is False
    xy_style = "dim" if unobserved else ""
    t.append(f"x {_num(v.north_m, '+.2f')}  y {_num(v.east_m, '+.2f')} m", style=xy_style)
    if unobserved:  # dead reckoning: the distance from home means nothing either
        t.append("  (not observed, drifts)", style="bold yellow")
    else:
        t.append(f"  home {_num(v.home_distance_m, '.1f')} m")
    t.append("\n")
    t.append(f"vx {_num(v.vn_m_s, '+.2f')}  vy {_num(v.ve_m_s, '+.2f')}", style=xy_style)
    t.append(f"  vz {_num(v.vd_m_s, '+.2f')} m/s\n")
    t.append_text(format_sensors(v.sensors))
    t.append("\n")
    t.append_text(format_mission(v.mission))
    t.append("\n")
    t.append(f"est−truth {_num(v.est_error_m, '.2f')} m  tilt {_num(v.est_error_tilt_deg, '.1f')}°"
             f"  yaw {_num(v.est_error_yaw_deg, '.1f')}°\n")  # fmt: skip
    rotors = " ".join(f"{w:.0f}" for w in v.rotors_rad_s) if v.rotors_rad_s else "—"
    t.append(f"rotors {rotors} rad/s")
    return t


def format_attitude(v: TelemetryView) -> Text:
    """Two lines under the horizon: roll and pitch, then the heading (yaw), so 30 columns hold them all."""
    return Text(f"roll {_num(v.roll_deg, '+.1f')}°  pitch {_num(v.pitch_deg, '+.1f')}°\n"
                f"yaw {_num(v.yaw_deg, '.0f')}° (heading)", no_wrap=True, overflow="ellipsis")  # fmt: skip


def rc_chunks(channels_us: tuple[int, ...], sending: bool) -> list[Text]:
    """The RC override banner's pieces: what we send, unmistakably, then the keys."""
    if not sending:
        return []
    roll, pitch, throttle, yaw = channels_us[:4]
    return [
        Text(" RC OVERRIDE ON ", style="bold white on red"),
        Text(f"thr {throttle} yaw {yaw} pitch {pitch} roll {roll} µs", style="bold"),
        Text("w/x throttle  q/e yaw  ↑↓ pitch  ←→ roll", style="dim"),
        Text("space centre  o off", style="dim"),
    ]


def format_rc(channels_us: tuple[int, ...], sending: bool) -> Text:
    return join_chunks(rc_chunks(channels_us, sending))


# ------------------------------------------------------------------ from the client's state
_EARTH_RADIUS_M = 6_378_137.0


def _wrap_deg(angle: float) -> float:
    return (angle + 180.0) % 360.0 - 180.0


def link_view(state: VehicleState | None, url: str) -> LinkView:
    """The link bar's view of a client `VehicleState` (None: not started yet)."""
    if state is None:
        return LinkView(url=url)
    link, radio = state.link, state.radio
    return LinkView(
        url=url,
        sysid=link.vehicle[0] if link.vehicle else None,
        connected=link.connected,
        heartbeat_age_s=None if link.heartbeat_age_s is None else round(link.heartbeat_age_s, 1),
        received=link.packets_received,
        lost=link.packets_lost,
        rssi_pct=None if radio is None or radio.rssi == 255 else round(100.0 * radio.rssi / 254.0),
        remote_rssi_pct=None if radio is None or radio.remote_rssi == 255 else round(100.0 * radio.remote_rssi / 254.0),
        radio_rx_errors=None if radio is None else radio.rx_errors,
        signing=_signing_counters(state),
    )


def _signing_counters(state: VehicleState) -> tuple[int, int, int, int] | None:
    values = state.controller.values if state.controller else {}
    counts = [values.get(name) for name in ("sig_ok", "sig_bad", "sig_replay", "sig_unsign")]
    if any(c is None or not math.isfinite(c) for c in counts):
        return None
    return tuple(int(c) for c in counts)


#: The autopilot's failsafe bits (SYS_STATUS ``errors_count1``, NAMED_VALUE_FLOAT ``fs_flags``), as the vehicle
#: documents them (README, "Failsafes"); tests/groundstation/test_tui_parts.py checks them against the autopilot.
FAILSAFE_BITS = (
    (1, "GCS LINK"),
    (2, "OFFBOARD"),
    (4, "RC"),
    (8, "BATT LOW"),
    (16, "BATT CRIT"),
    (32, "BATT EMERG"),
    (64, "SONAR"),
    (128, "ESTIMATOR"),
    (256, "CONTROLLER"),
    (512, "FENCE"),
    (1024, "POSITION"),
)


def failsafe_names(flags: int) -> str:
    """The active failsafes' short names, e.g. ``"GCS LINK+SONAR"`` (empty for none)."""
    return "+".join(name for bit, name in FAILSAFE_BITS if flags & bit)


def status_view(state: VehicleState | None) -> StatusView:
    """The status bar's view (mode, armed, landed, controller, battery, failsafe)."""
    if state is None or state.heartbeat is None:
        return StatusView()
    hb, ctrl, batt = state.heartbeat, state.controller, state.battery
    landed = state.landed_state_value
    failsafe = ""
    flags = ctrl.values.get("fs_flags") if ctrl else None
    if flags is not None and math.isfinite(flags) and int(flags):
        failsafe = "FAILSAFE " + failsafe_names(int(flags))
    elif hb.system_status >= mavlink.MAV_STATE_CRITICAL:
        failsafe = "FAILSAFE" if hb.system_status == mavlink.MAV_STATE_CRITICAL else "EMERGENCY"
    return StatusView(
        mode=hb.mode,
        armed=hb.armed,
        landed=LANDED_NAMES.get(landed, "—") if landed is not None else "—",
        controller=(ctrl.name or "—") if ctrl else "—",
        controller_us=None if ctrl is None else ctrl.solve_time_us,
        fallbacks=None if ctrl is None else ctrl.fallbacks,
        deadline_miss_pct=None if ctrl is None else ctrl.deadline_miss_pct,
        real_time_factor=None if state.pace is None else round(state.pace.real_time_factor, 2),
        slipping=state.pace is not None and state.pace.slipping,
        battery_v=None if batt is None else batt.voltage_v,
        battery_pct=None if batt is None or batt.remaining_fraction is None else 100.0 * batt.remaining_fraction,
        failsafe=failsafe,
    )


def telemetry_view(state: VehicleState | None) -> TelemetryView:
    """The position panel's and the attitude indicator's view."""
    if state is None:
        return TelemetryView()
    autopilot = None if state.heartbeat is None else state.heartbeat.autopilot
    fields: dict = {"sensors": sensors_view(state), "mission": mission_view(state, is_ardupilot(autopilot))}
    p = state.local_position
    if p is not None:
        fields.update(north_m=p.north_m, east_m=p.east_m, down_m=p.down_m, vn_m_s=p.vn_m_s, ve_m_s=p.ve_m_s,
                      vd_m_s=p.vd_m_s)  # fmt: skip
        if state.home is not None:
            fields["home_distance_m"] = math.hypot(p.north_m - state.home.north_m, p.east_m - state.home.east_m)
    if state.distance_sensor is not None:
        fields["sonar_m"] = state.distance_sensor.distance_m
    a = state.attitude
    if a is not None:
        fields.update(roll_deg=math.degrees(a.roll_rad), pitch_deg=math.degrees(a.pitch_rad),
                      yaw_deg=math.degrees(a.yaw_rad) % 360.0)  # fmt: skip
    sim, g = state.sim, state.global_position
    if sim is not None and g is not None:
        dn = math.radians(g.latitude_deg - sim.latitude_deg) * _EARTH_RADIUS_M
        de = (
            math.radians(_wrap_deg(g.longitude_deg - sim.longitude_deg))
            * _EARTH_RADIUS_M
            * math.cos(math.radians(sim.latitude_deg))
        )
        du = g.altitude_amsl_m - sim.altitude_amsl_m
        fields["est_error_m"] = math.sqrt(dn * dn + de * de + du * du)
    if sim is not None and a is not None:
        fields["est_error_tilt_deg"] = math.degrees(math.hypot(a.roll_rad - sim.roll_rad, a.pitch_rad - sim.pitch_rad))
        fields["est_error_yaw_deg"] = abs(_wrap_deg(math.degrees(a.yaw_rad - sim.yaw_rad)))
    r = state.rotors
    if r is not None and r.actuator:
        fields["rotors_rad_s"] = tuple(r.actuator[:4])
    return TelemetryView(**fields)
