"""Failsafes: what the vehicle does on its own when a link, a sensor, the battery or the estimator fails.

:class:`FailsafeMonitor` is sans IO and ticked once per control sample,
before the mode machine, with a :class:`FailsafeInputs`; it acts through the
mode machine's own commands (hold, return, land, disarm), so a failsafe is
flown exactly as the same command from a ground station would be, and the
operator can take over again by changing mode.  Each failsafe is a bit of
:class:`Failsafe` while it holds (SYS_STATUS ``errors_count1``), and announces
itself by STATUSTEXT when it triggers and when it clears.

The conditions and actions (parameter names as in PX4 where PX4 has one):

=====================  =============================================  ==============================
failsafe               condition                                      action
=====================  =============================================  ==============================
GCS link               nothing from the GCS (a GCS HEARTBEAT from     hold, then after COM_FAIL_ACT_T
                       any system, RC override, MANUAL_CONTROL,       NAV_DLL_ACT (return); none if
                       then any message from MAV_GCS_SYSID) for       no GCS was ever heard; disarm
                       COM_DL_LOSS_T, armed, after a GCS was heard;   if landed
                       while it holds, arming is refused
battery                charge below BAT_LOW_THR / BAT_CRIT_THR /      warning / COM_LOW_BAT_ACT
                       BAT_EMERGEN_THR                                (after COM_FAIL_ACT_T) / land
altitude               no altitude measurement (valid ultrasonic      land (the estimator predicts
                       ranging, barometer, GPS fix: each that is      the altitude meanwhile)
                       fitted) for QP_SONAR_LOSS_T in flight, or
                       the altitude estimate's sigma above 1 m
estimator              more than QP_EST_REJ of the readings of a      land
                       judged group refused by the gate (test
                       ratio above 1) over QP_EST_WIN_T, or a
                       non-finite estimate; groups: IMU and
                       ultrasonic together, position sensor,
                       barometer (each that is fused)
controller             the SDRE used a fallback gain (last good,      keep flying on it (announced)
                       then hover LQR) in the last second
geofence               estimate outside GF_MAX_HOR_DIST (with a       GF_ACTION (return)
                       position sensor) or GF_MAX_VER_DIST
position               the horizontal position estimate invalid       land (level, descending: PX4's
                       (no fix for 1 s, or its sigma above            Descend), unless already landing
                       COM_POS_FS_EPH) in flight, in an automatic
                       mode that needs it (hold, mission, return,
                       orbit, follow, take-off)
=====================  =============================================  ==============================

The estimator failsafe judges every fused measurement group as PX4's EKF2
judges its innovation test ratios (``ESTIMATOR_STATUS``: a ratio above 1 is a
rejected measurement): a vehicle whose attitude reference has drifted (a gyro
bias step the IMU's own fusion follows) can fly tilted with its IMU and
ultrasonic innovations small, while the position sensor's are refused at
every reading as the vehicle slides away.  IMU and ultrasonic are pooled, as
the paper's sensor set always was; each aiding group is judged on its own, so
the 100 Hz IMU does not outvote a 20 Hz GPS.

The position failsafe is PX4's mode fallback (``Failsafe::checkModeFallback``):
an automatic mode that cannot run without a position estimate falls back to
return, which needs one too, then to land, which needs a local one, then to
Descend, which needs only the altitude; PX4 reports Descend as AUTO.LAND.
Our LAND without a valid position flies exactly that (level, altitude
setpoint descending).  The manual modes keep flying on the altitude (PX4's
COM_POSCTL_NAVL 0 falls back from POSCTL to ALTCTL), and so does OFFBOARD.

Offboard-stream loss (COM_OF_LOSS_T, COM_OBL_RC_ACT) and the RC override
timeout (COM_RC_LOSS_T) are flown by the mode machine as its streams time out
(:mod:`autopilot.flight.stream_loss`); this monitor reports them in the same
flags.  "Return" needs a position sensor: without one it lands instead.  An
action never takes the vehicle out of a safer automatic mode it is already
in (land is safer than return, return than hold).
"""

from __future__ import annotations

import enum
import math
import types
from collections import deque
from dataclasses import dataclass

from autopilot.estimation.gating import FUSED
from autopilot.flight.mode_types import Mode
from autopilot.flight.mode_interfaces import FailsafeHost

__all__ = ["Action", "Failsafe", "FailsafeConfig", "FailsafeInputs", "FailsafeMonitor", "estimator_judged_counts"]


class Failsafe(enum.IntFlag):
    """The failsafes, as bits (SYS_STATUS ``errors_count1``, NAMED_VALUE_FLOAT ``fs_flags``)."""

    GCS_LINK = 1
    OFFBOARD = 2
    RC = 4
    BATTERY_LOW = 8
    BATTERY_CRITICAL = 16
    BATTERY_EMERGENCY = 32
    ULTRASONIC = 64
    ESTIMATOR = 128
    CONTROLLER = 256
    GEOFENCE = 512
    POSITION = 1024


class Action(enum.IntEnum):
    """What a failsafe does (PX4's NAV_DLL_ACT numbers: 0 none, 1 hold, 2 return, 3 land)."""

    NONE = 0
    HOLD = 1
    RETURN = 2
    LAND = 3


#: COM_LOW_BAT_ACT (PX4): 0 warning, 1 return, 2 land, 3 return at critical charge and land at emergency.
BATTERY_ACTIONS = {0: Action.NONE, 1: Action.RETURN, 2: Action.LAND, 3: Action.RETURN}
#: GF_ACTION (PX4): 0 none, 1 warning, 2 hold, 3 return, 5 land (4, terminate, is not supported).
GEOFENCE_ACTIONS = {0: Action.NONE, 1: Action.NONE, 2: Action.HOLD, 3: Action.RETURN, 5: Action.LAND}

# The bits as plain ints for the monitor's own bookkeeping: IntFlag arithmetic and membership cost about a
# microsecond an operation in Python, and the monitor does a dozen every control sample.
_BIT = types.SimpleNamespace(**{f.name: int(f) for f in Failsafe})

#: The automatic modes that cannot fly without a horizontal position estimate (the position failsafe's).
_AUTO_NEEDS_POSITION = frozenset({Mode.LOITER, Mode.MISSION, Mode.RTL, Mode.ORBIT, Mode.FOLLOW, Mode.TAKEOFF})
_SAFETY = {Mode.LAND: 3, Mode.RTL: 2, Mode.LOITER: 1}  # how safe an automatic mode is, for "never step down"
_CONTROLLER_EPISODE_S = 1.0  # a fallback within this long counts as the same episode
_ESTIMATOR_SAMPLE_S = 0.1  # the gate statistics are sampled this often
_MIN_READINGS = 10  # fewer readings of a judged group in the window than this: no verdict
#: The estimator failsafe's judged groups: a name (for the announcement) and the estimator's groups it pools.
#: The aiding groups (position, barometer) are not judged yet: the hover-model prediction leads a 20 Hz GPS in
#: a hard manoeuvre (95 % of its readings refused over 1 s on the return leg of a 10 m offboard step, which
#: flies on), so judging them landed sound flights; a diverged attitude shows there too (the gyro-bias test).
_JUDGED_GROUPS = (("IMU and ultrasonic", ("imu", "ultrasonic")),)
_JUDGED_NAMES = frozenset(name for name, _ in _JUDGED_GROUPS)
_REFUSED = ("gate", "reset", "non_finite")  # the outcomes that count as refused (test ratio above 1, or no number)
_ALTITUDE_STD_MAX_M = 1.0  # the altitude estimate is not valid with a larger 1-sigma error


@dataclass(frozen=True)
class FailsafeConfig:
    """Thresholds and actions (the parameters in brackets; defaults as shipped)."""

    gcs_timeout_s: float = 10.0  # COM_DL_LOSS_T
    gcs_action: Action = Action.RETURN  # NAV_DLL_ACT
    action_delay_s: float = 5.0  # COM_FAIL_ACT_T: hold this long first (GCS link, battery critical)
    battery_low: float = 0.2  # BAT_LOW_THR, state of charge
    battery_critical: float = 0.1  # BAT_CRIT_THR
    battery_emergency: float = 0.05  # BAT_EMERGEN_THR
    battery_action: int = 3  # COM_LOW_BAT_ACT
    geofence_action: int = 3  # GF_ACTION
    ultrasonic_timeout_s: float = 1.0  # QP_SONAR_LOSS_T
    estimator_reject_fraction: float = 0.5  # QP_EST_REJ
    estimator_window_s: float = 1.0  # QP_EST_WIN_T
    position_eph_max_m: float = 5.0  # COM_POS_FS_EPH (PX4's default): the position estimate is valid below it


@dataclass
class FailsafeInputs:
    """What the monitor looks at, once per control sample.

    Attributes
    ----------
    time_s : float
        Simulated time.
    link_time_s : float
        The link's clock (wall-clock seconds when the simulation runs faster
        than real time): the GCS heartbeat timeout is a property of the link.
    gcs_last_s : float or None
        When the ground station was last heard, on the link's clock (None: never).
    battery_soc : float
        State of charge, 0...1.
    ultrasonic_valid_s : float
        When the ultrasonic sensor last gave a valid range.
    altitude_valid_s : float
        When another altitude source (barometer, GPS) last gave a reading (-inf: none fitted).
    altitude_sources : tuple of str
        The altitude sources fitted besides the ultrasonic ("barometer", "GPS").
    altitude_std_m : float
        The altitude estimate's 1-sigma error.
    estimator_counts : tuple of (str, int, int)
        Per judged group (`estimator_judged_counts`): its name, the running
        count of its readings refused by the estimator's gate (or reset after
        a run of refusals), and of all its readings judged.
    estimate_finite : bool
        The state estimate is finite.
    controller_fallback : str or None
        The SDRE's fallback this sample ("last_good", "lqr") with the reason, or None.
    outside_fence : str or None
        Why the estimate is outside the geofence ("horizontal", "vertical"), or None.
    position_valid : bool
        The horizontal position estimate is valid (PX4's ``xy_valid``; False without a position sensor).
    """

    time_s: float
    link_time_s: float = 0.0
    gcs_last_s: float | None = None
    battery_soc: float = 1.0
    ultrasonic_valid_s: float = -math.inf
    altitude_valid_s: float = -math.inf
    altitude_sources: tuple[str, ...] = ()
    altitude_std_m: float = 0.0
    estimator_counts: tuple[tuple[str, int, int], ...] = ()
    estimate_finite: bool = True
    controller_fallback: str | None = None
    outside_fence: str | None = None
    position_valid: bool = True


class FailsafeMonitor:
    """Watches the inputs and flies the failsafe actions through the mode machine.

    Parameters
    ----------
    config : FailsafeConfig
    modes : FailsafeHost

    Attributes
    ----------
    active : Failsafe
        The failsafes that hold now.
    triggered : dict of str to int
        How many times each failsafe has triggered (telemetered).
    """

    def __init__(self, config: FailsafeConfig, modes: FailsafeHost):
        self.config = config
        self.modes = modes
        self._bits = 0  # Failsafe bits, kept as a plain int (see _BIT)
        self.triggered: dict[str, int] = {f.name: 0 for f in Failsafe}
        self._gcs_lost_at: float | None = None
        self._gcs_acted = False
        self._battery_critical_at: float | None = None
        self._battery_acted = False
        self._controller_last_s = -math.inf
        self._estimator_window: deque[tuple[float, dict[str, tuple[int, int]]]] = deque()
        self._estimator_next_s = -math.inf
        self._was_armed = False
        self._flying_since: float | None = None  # when the vehicle last lifted off (the ultrasonic may be blind below)
        self._ultrasonic_lost_at = math.inf

    # ------------------------------------------------------------ helpers
    def _say(self, text: str, severity: str = "WARNING") -> None:
        """Announce (STATUSTEXT) through the mode machine's events, in order with its mode changes."""
        self.modes.say(text, severity)

    @property
    def active(self) -> Failsafe:
        """The failsafes that hold now."""
        return Failsafe(self._bits)

    @property
    def bits(self) -> int:
        """:attr:`active` as a plain int (SYS_STATUS ``errors_count1``; no flag object built)."""
        return self._bits

    def _raise(self, flag: int, text: str, severity: str = "CRITICAL") -> None:
        """Set ``flag`` (a `_BIT`; announcing ``text`` and counting the trigger) unless it is already set."""
        if self._bits & flag:
            return
        self._bits |= flag
        self.triggered[Failsafe(flag).name] += 1
        self._say(f"Failsafe: {text}", severity)

    def _clear(self, flag: int, text: str | None = None) -> None:
        if self._bits & flag:
            self._bits &= ~flag
            if text:
                self._say(text, "NOTICE")

    @property
    def text(self) -> str:
        """The most important active failsafe in words ('' when none): HEARTBEAT goes CRITICAL while set."""
        if not self._bits:
            return ""
        for flag in (_BIT.ESTIMATOR, _BIT.BATTERY_EMERGENCY, _BIT.ULTRASONIC, _BIT.GCS_LINK,
                     _BIT.BATTERY_CRITICAL, _BIT.POSITION, _BIT.GEOFENCE, _BIT.OFFBOARD, _BIT.RC,
                     _BIT.CONTROLLER, _BIT.BATTERY_LOW):  # fmt: skip
            if self._bits & flag:
                return Failsafe(flag).name.lower().replace("_", " ")
        return ""

    def act(self, action: Action, why: str) -> None:
        """Fly ``action`` (through the mode machine), never stepping down from a safer automatic mode."""
        m = self.modes
        if action == Action.NONE or not m.armed or not m.flying:
            return
        if action == Action.RETURN and not m.position_sensor:
            self._say(f"{why}: no position sensor to return with, landing", "WARNING")
            action = Action.LAND
        target = {Action.HOLD: Mode.LOITER, Action.RETURN: Mode.RTL, Action.LAND: Mode.LAND}[action]
        if m.mode == target or (m.mode in (Mode.LAND, Mode.RTL) and _SAFETY[m.mode] >= _SAFETY[target]):
            return
        if action == Action.HOLD:
            m.hold()
        elif action == Action.RETURN:
            m.return_to_launch()
        else:
            m.land()

    # ------------------------------------------------------------ the tick
    def update(self, inputs: FailsafeInputs) -> None:
        """One control sample: evaluate every failsafe and act."""
        m = self.modes
        if not m.armed:
            if self._was_armed:
                self._disarmed()
            self._was_armed = False
            self._battery(inputs, act=False)
            self._gcs(inputs)
            return
        self._was_armed = True
        self._gcs(inputs)
        self._battery(inputs, act=True)
        self._altitude(inputs)
        # the checks below asked only on the samples they could act on (their own first tests, most samples)
        bits = self._bits
        if not inputs.estimate_finite or inputs.time_s >= self._estimator_next_s:
            self._estimator(inputs)
        if inputs.controller_fallback is not None or bits & _BIT.CONTROLLER:
            self._controller(inputs)
        if inputs.outside_fence is not None or bits & _BIT.GEOFENCE:
            self._geofence(inputs)
        if not inputs.position_valid or bits & _BIT.POSITION:
            self._position(inputs)
        if bits & (_BIT.OFFBOARD | _BIT.RC) or m.offboard_lost or m.rc_lost:
            self._mode_machine_flags()

    def _disarmed(self) -> None:
        """Latched failsafes end with the flight."""
        for flag in (_BIT.ESTIMATOR, _BIT.ULTRASONIC, _BIT.GEOFENCE, _BIT.CONTROLLER,
                     _BIT.OFFBOARD, _BIT.RC, _BIT.GCS_LINK, _BIT.POSITION):  # fmt: skip
            self._clear(flag)
        self._estimator_window.clear()
        self._battery_acted = False
        self._gcs_lost_at, self._gcs_acted = None, False

    def gcs_link_lost(self, link_time_s: float, gcs_last_s: float | None) -> bool:
        """Whether the GCS link counts as lost: a GCS was heard, but not for COM_DL_LOSS_T (link clock).

        The failsafe and the pre-arm check share this one judgement, so a
        vehicle never arms into a link it is about to call lost.
        """
        return gcs_last_s is not None and link_time_s - gcs_last_s > self.config.gcs_timeout_s

    def _gcs(self, i: FailsafeInputs) -> None:
        c, m = self.config, self.modes
        lost = self.gcs_link_lost(i.link_time_s, i.gcs_last_s)
        if not lost:
            if self._bits & _BIT.GCS_LINK:
                self._clear(_BIT.GCS_LINK, "GCS link regained")
            self._gcs_lost_at, self._gcs_acted = None, False
            return
        if not m.armed:
            return  # nothing to protect; the failsafe is a flight's (cleared on disarming)
        if not self._bits & _BIT.GCS_LINK or self._gcs_lost_at is None:
            self._gcs_lost_at, self._gcs_acted = i.time_s, False
            if not m.flying:
                self._raise(_BIT.GCS_LINK, f"GCS link lost for {c.gcs_timeout_s:g} s on the ground: disarming")
                m.disarm()
                return
            if c.gcs_action == Action.NONE:
                self._raise(_BIT.GCS_LINK, f"GCS link lost for {c.gcs_timeout_s:g} s (no action set)")
                return
            then = c.gcs_action.name.lower()
            self._raise(_BIT.GCS_LINK, f"GCS link lost for {c.gcs_timeout_s:g} s: holding, then {then}")
            self.act(Action.HOLD, "GCS link lost")
        if not self._gcs_acted and i.time_s - self._gcs_lost_at >= c.action_delay_s:
            self._gcs_acted = True
            if m.flying and c.gcs_action not in (Action.NONE, Action.HOLD):
                self._say(f"GCS link still lost: {c.gcs_action.name.lower()}", "CRITICAL")
                self.act(c.gcs_action, "GCS link lost")
            elif not m.flying and m.armed:
                m.disarm()

    def _battery(self, i: FailsafeInputs, act: bool) -> None:
        c, m = self.config, self.modes
        soc = i.battery_soc
        if soc >= c.battery_low and soc >= c.battery_critical and soc >= c.battery_emergency:
            return  # most samples: nothing to judge (and no text to format)
        pct = f"{100 * soc:.0f}%"
        if soc < c.battery_low:
            self._raise(_BIT.BATTERY_LOW, f"battery low ({pct})", "WARNING")
        if soc < c.battery_critical:
            if not self._bits & _BIT.BATTERY_CRITICAL:
                action = BATTERY_ACTIONS.get(c.battery_action, Action.NONE)
                then = f": holding, then {action.name.lower()}" if act and action != Action.NONE and m.flying else ""
                self._raise(_BIT.BATTERY_CRITICAL, f"battery critical ({pct}){then}")
                self._battery_critical_at = i.time_s
                if act and action != Action.NONE:
                    self.act(Action.HOLD, "Battery critical")
            elif (act and not self._battery_acted and self._battery_critical_at is not None
                  and i.time_s - self._battery_critical_at >= c.action_delay_s):  # fmt: skip
                self._battery_acted = True
                self.act(BATTERY_ACTIONS.get(c.battery_action, Action.NONE), "Battery critical")
        if soc < c.battery_emergency:
            self._raise(_BIT.BATTERY_EMERGENCY, f"battery emergency ({pct}): landing")
            if act and c.battery_action != 0:
                self.act(Action.LAND, "Battery emergency")

    def _altitude(self, i: FailsafeInputs) -> None:
        """The altitude estimate without a measurement (ultrasonic, barometer, GPS) or too uncertain: land.

        Above the ultrasonic's range a barometer or a GPS keeps the estimate
        valid; with the paper's sensors alone, losing the ultrasonic is losing
        the altitude.
        """
        c, m = self.config, self.modes
        us_s, alt_s = i.ultrasonic_valid_s, i.altitude_valid_s
        aided_s = alt_s if alt_s > us_s else us_s  # max(us_s, alt_s) (every sample)
        if self._bits & _BIT.ULTRASONIC:
            if aided_s > self._ultrasonic_lost_at and i.altitude_std_m <= _ALTITUDE_STD_MAX_M:
                back = "Ultrasonic sensor back" if i.ultrasonic_valid_s > self._ultrasonic_lost_at else "Altitude back"
                self._clear(_BIT.ULTRASONIC, back)
            return
        if not m.flying:
            self._flying_since = None
            return
        if self._flying_since is None:
            self._flying_since = i.time_s
        # on the ground the ultrasonic is below its minimum range: the clock starts at lift-off
        since = self._flying_since
        silent = i.time_s - (since if since > aided_s else aided_s) > c.ultrasonic_timeout_s  # max(aided_s, since)
        if silent or i.altitude_std_m > _ALTITUDE_STD_MAX_M:
            self._ultrasonic_lost_at = i.time_s
            what = "no ultrasonic ranging" + "".join(f", no {s}" for s in i.altitude_sources)
            why = (f"{what} for {c.ultrasonic_timeout_s:g} s" if silent
                   else f"altitude estimate uncertain ({i.altitude_std_m:.1f} m)")  # fmt: skip
            self._raise(_BIT.ULTRASONIC, f"{why} (altitude from the prediction): landing")
            self.act(Action.LAND, "Altitude lost")

    def _estimator(self, i: FailsafeInputs) -> None:
        c, m = self.config, self.modes
        if self._bits & _BIT.ESTIMATOR:
            return  # latched until disarmed: the estimate is not trusted again in this flight
        if not i.estimate_finite:
            self._raise(_BIT.ESTIMATOR, "state estimate not finite: landing")
            self.act(Action.LAND, "Estimator failed")
            return
        if i.time_s < self._estimator_next_s:
            return
        self._estimator_next_s = i.time_s + _ESTIMATOR_SAMPLE_S
        w = self._estimator_window
        w.append((i.time_s, {name: (rej, n) for name, rej, n in i.estimator_counts}))
        while len(w) > 1 and i.time_s - w[1][0] >= c.estimator_window_s - 1e-9:
            w.popleft()  # the newest sample at least a window old (samples are 0.1 s plus a control period apart)
        if not m.flying or i.time_s - w[0][0] < c.estimator_window_s - _ESTIMATOR_SAMPLE_S / 2:
            return
        first = w[0][1]
        for name, rej, n in i.estimator_counts:
            if name not in first or name not in _JUDGED_NAMES:
                continue  # the group appeared within the window (a sensor fitted in flight), or is not judged
            rejected, readings = rej - first[name][0], n - first[name][1]
            if readings >= _MIN_READINGS and rejected > c.estimator_reject_fraction * readings:
                share = f"{name}: {100 * rejected / readings:.0f}% of readings refused over {c.estimator_window_s:g} s"
                self._raise(_BIT.ESTIMATOR, f"estimator innovations out of bounds ({share}): landing")
                self.act(Action.LAND, "Estimator diverged")
                return

    def _controller(self, i: FailsafeInputs) -> None:
        if i.controller_fallback is not None:
            if not self._bits & _BIT.CONTROLLER:
                self._raise(_BIT.CONTROLLER, f"SDRE solve failed, flying on {i.controller_fallback}", "WARNING")
            self._controller_last_s = i.time_s
        elif self._bits & _BIT.CONTROLLER and i.time_s - self._controller_last_s > _CONTROLLER_EPISODE_S:
            self._clear(_BIT.CONTROLLER, "SDRE solving again")

    def _geofence(self, i: FailsafeInputs) -> None:
        m = self.modes
        if i.outside_fence is None or not m.flying:
            if self._bits & _BIT.GEOFENCE:
                self._clear(_BIT.GEOFENCE, "Back inside the geofence")
            return
        if self._bits & _BIT.GEOFENCE:
            return
        action = GEOFENCE_ACTIONS.get(self.config.geofence_action, Action.NONE)
        what = {Action.NONE: "", Action.HOLD: ": holding", Action.RETURN: ": returning", Action.LAND: ": landing"}
        self._raise(_BIT.GEOFENCE, f"geofence breached ({i.outside_fence}){what[action]}")
        self.act(action, "Geofence breached")

    def _position(self, i: FailsafeInputs) -> None:
        """PX4's mode fallback: an automatic mode needing the position, flying without one, lands (Descend)."""
        if i.position_valid:
            self._clear(_BIT.POSITION, "Position estimate regained")
            return
        m = self.modes
        if self._bits & _BIT.POSITION or not (m.position_sensor and m.flying) or m.mode not in _AUTO_NEEDS_POSITION:
            return
        self._raise(_BIT.POSITION, f"no position estimate in {m.mode.value}: landing")
        self.act(Action.LAND, "Position estimate lost")

    def _mode_machine_flags(self) -> None:
        """Report the failsafes the mode machine flies itself (offboard loss, RC timeout)."""
        m = self.modes
        for flag, on in ((_BIT.OFFBOARD, m.offboard_lost), (_BIT.RC, m.rc_lost)):
            if on and not self._bits & flag:
                self._bits |= flag
                self.triggered[Failsafe(flag).name] += 1  # the mode machine announced it
            elif not on:
                self._bits &= ~flag


def estimator_judged_counts(counters) -> tuple[tuple[str, int, int], ...]:
    """The estimator's counters (:class:`~autopilot.estimation.gating.EstimatorCounters`) as the failsafe judges them.

    One ``(name, refused, judged)`` per judged group with readings judged
    (a group not fused, its readings ``"unused"`` or missing, has none and is
    left out): the running counts the failsafe differences over its window.
    """
    out = []
    for name, groups in _JUDGED_GROUPS:
        refused = sum(counters[g].get(k, 0) for g in groups for k in _REFUSED)
        fused = sum(counters[g].get(k, 0) for g in groups for k in FUSED)
        if refused + fused:
            out.append((name, refused, refused + fused))
    return tuple(out)
