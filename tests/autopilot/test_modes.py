"""The flight-mode state machine, flown with a tiny fake vehicle at 500 Hz.

The fake follows carrot setpoints with a first-order lag (time constant
``TAU``), rests on the ground at ``G`` (the CG height when landed), falls when
the rotors idle, and reports the collective thrust a controller would use
(hover thrust plus a term for the altitude error), so landing detection sees
low thrust once the setpoint is below the ground.  No sockets, no simulator.
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from autopilot.control.interface import Setpoint
from autopilot.flight.modes import (
    PX4_MODES,
    Estimate,
    LandedState,
    MissionStep,
    Mode,
    ModeConfig,
    ModeMachine,
    OffboardTarget,
    Outcome,
    Result,
    Sticks,
    mode_from_px4,
    mode_from_px4_main_sub,
    px4_custom_mode,
)
from autopilot.wire import modes as wire_modes

G = 0.1  # CG height above the ground when resting, m
HOVER = 9.81  # hover thrust, N (a 1 kg vehicle)
DT = 0.002  # 500 Hz
TAU = 0.1  # fake vehicle's lag, s
EPS = 1e-9
CFG = ModeConfig(geofence_radius_m=50.0, geofence_altitude_m=30.0, spoolup_s=0.0, takeoff_ramp_s=0.0)
# (the fence is off by default (PX4), on here; no spool-up or take-off ramp: their tests set them)
FENCED = CFG  # the tests that name the fence


def wrap(a: float) -> float:
    return math.remainder(a, 2 * math.pi)


class Fake:
    """A vehicle that does what it is told, with lag, a ground and gravity."""

    def __init__(self, p=(0.0, 0.0, G), yaw=0.0):
        self.p = np.array(p, dtype=float)
        self.v = np.zeros(3)
        self.e = np.array([0.0, 0.0, yaw])
        self.thrust: float | None = None

    def estimate(self) -> Estimate:
        return Estimate(self.p.copy(), self.v.copy(), self.e.copy(), position_valid=True)

    def step(self, sp: Setpoint | None, dt: float) -> None:
        on_ground = self.p[2] <= G + 1e-9
        if sp is None:  # rotors idle: fall
            self.thrust = 0.0
            self.e[0:2] = 0.0
            self.v[2] -= 9.81 * dt
            if on_ground:
                self.v[0:2] = 0.0
        elif sp.mode == "attitude":
            thrust = HOVER if sp.thrust_n is None else sp.thrust_n
            self.thrust = thrust
            self.e[0], self.e[1] = sp.roll_rad, sp.pitch_rad
            if sp.yaw_rate_rad_s is not None:
                self.e[2] = wrap(self.e[2] + sp.yaw_rate_rad_s * dt)
            else:
                self.e[2] = wrap(self.e[2] + wrap(sp.yaw_rad - self.e[2]) * dt / TAU)
            th, ph, ps = self.e[1], self.e[0], self.e[2]
            a = 9.81 * np.array([th * math.cos(ps) + ph * math.sin(ps), th * math.sin(ps) - ph * math.cos(ps), 0.0])
            a[2] = 9.81 * (thrust / HOVER - 1.0)
            self.v = self.v + a * dt
            if on_ground and self.v[2] <= 0:
                self.v[0:2] = 0.0
        else:
            target = np.asarray(sp.position_m)
            vel = (target - self.p) / TAU  # first-order lag: v * TAU behind a moving setpoint
            if sp.mode == "altitude":
                vel[0:2] = 0.0
            self.v = vel
            self.thrust = min(max(HOVER * (1.0 + 2.0 * (target[2] - self.p[2])), 0.0), 2 * HOVER)
            self.e[0:2] = 0.0
            self.e[2] = wrap(self.e[2] + wrap(sp.yaw_rad - self.e[2]) * dt / TAU)
        self.p = self.p + self.v * dt
        if self.p[2] < G:
            self.p[2] = G
            self.v[2] = 0.0


class Sim:
    def __init__(self, position_sensor=True, config=CFG, p=(0.0, 0.0, G), yaw=0.0, t0=0.0):
        self.mm = ModeMachine(config, position_sensor, G, HOVER)
        self.fake = Fake(p, yaw)
        self.t = t0
        # (t, setpoint, mode, landed state, armed, fake position before the step, seqs reached)
        self.log: list[tuple] = []
        self.events: list[tuple[str, str]] = []
        self.reached: list[int] = []
        self.each = None  # called before every tick (e.g. an offboard stream)

    def tick(self) -> Setpoint | None:
        if self.each is not None:
            self.each(self)
        sp = self.mm.update(self.t, self.fake.estimate(), self.fake.thrust)
        reached = self.mm.drain_reached()
        self.log.append((self.t, sp, self.mm.mode, self.mm.landed_state, self.mm.armed, self.fake.p.copy(), reached))
        self.events += self.mm.drain_events()
        self.reached += reached
        self.fake.step(sp, DT)
        self.t += DT
        return sp

    def run(self, seconds: float, until=None) -> bool:
        for _ in range(round(seconds / DT)):
            self.tick()
            if until is not None and until(self):
                return True
        return False

    def texts(self) -> list[str]:
        """The STATUSTEXT texts since the last call."""
        self.events += self.mm.drain_events()
        out = [t for _, t in self.events]
        self.events.clear()
        return out

    def flying_at(self, z_above_ground: float = CFG.takeoff_altitude_m) -> Sim:
        """Arm, take off to ``z_above_ground`` and wait for LOITER."""
        self.tick()
        assert self.mm.arm([]).ok
        assert self.mm.takeoff(z_above_ground).ok
        assert self.run(30, until=lambda s: s.mm.mode == Mode.LOITER)
        self.run(0.5)
        return self

    def clone(self) -> Sim:
        """An independent copy (the log rows are never mutated: shared)."""
        sim = copy.copy(self)
        sim.mm, sim.fake = copy.deepcopy(self.mm), copy.deepcopy(self.fake)
        sim.log, sim.events, sim.reached = list(self.log), list(self.events), list(self.reached)
        sim.each = None
        return sim


_FLYING: dict = {}


def flying(z_above_ground: float = 2.0, position_sensor: bool = True, config: ModeConfig = CFG) -> Sim:
    """A vehicle armed, taken off to ``z_above_ground`` and holding (one flight, copied per test)."""
    key = (z_above_ground, position_sensor, config)
    if key not in _FLYING:
        _FLYING[key] = Sim(position_sensor=position_sensor, config=config).flying_at(z_above_ground)
    return _FLYING[key].clone()


def carrot_steps(log, start=0):
    """(dt, delta position) between consecutive carrot setpoints of the log from ``start``."""
    out = []
    for (t0, a, ma, *_), (t1, b, mb, *_) in zip(log[start:], log[start + 1 :], strict=False):
        if a is not None and b is not None and a.mode != "attitude" and b.mode != "attitude":
            d = np.subtract(b.position_m, a.position_m)
            if Mode.ALTCTL in (ma, mb):  # ALTCTL flies no horizontal position (PX4's): the estimate's, not a carrot
                d[0:2] = 0.0
            out.append((t1 - t0, d))
    return out


def assert_carrot_bounded(log, vh, vv, start=0):
    steps = carrot_steps(log, start)
    assert steps
    for dt, d in steps:
        assert math.hypot(d[0], d[1]) <= vh * dt + 1e-7, (d, dt)
        assert abs(d[2]) <= vv * dt + 1e-7, (d, dt)


def assert_carrot_accel_bounded(log, accel, start=0):
    """The carrot's horizontal speed changes by at most ``accel * dt`` from one sample to the next (MPC_ACC_HOR).

    Except the stop on the goal: the carrot lands on it from the last speed it moved at, at most
    ``2 accel dt`` (the step onto the goal is at most ``accel * dt``, and the speed before it at most that more).
    """
    rows = [(t, sp) for t, sp, *_ in log[start:] if sp is not None and sp.mode != "attitude"]
    assert len(rows) > 1
    for (t0, a), (t1, b) in zip(rows, rows[1:], strict=False):
        dv = abs(math.hypot(*b.velocity_m_s[0:2]) - math.hypot(*a.velocity_m_s[0:2]))
        stop = not any(b.velocity_m_s)
        assert dv <= (2 if stop else 1) * accel * (t1 - t0) + 1e-7, (dv, t1 - t0, stop)


def trapezoid_s(length_m, speed_m_s, accel_m_s2):
    """From rest to rest over ``length_m``: speeding up and braking at ``accel_m_s2``, cruising at ``speed_m_s``."""
    if speed_m_s**2 >= accel_m_s2 * length_m:  # never reaches the cruise speed
        return 2.0 * math.sqrt(length_m / accel_m_s2)
    return 2.0 * speed_m_s / accel_m_s2 + (length_m - speed_m_s**2 / accel_m_s2) / speed_m_s


def setpoint_now(sim: Sim) -> Setpoint | None:
    return sim.log[-1][1]


# ---------------------------------------------------------------- PX4 custom_mode
# The mode each is reported as, by the name PX4, QGroundControl and the ground station give it; the numbers are
# the one table's (autopilot.wire.modes). FIELD-NOTES: main in bits 16-23, sub in 24-31.
EXPECTED_PX4 = {
    Mode.MANUAL: wire_modes.PX4_MODES["MANUAL"],
    Mode.ALTCTL: wire_modes.PX4_MODES["ALTCTL"],
    Mode.POSCTL: wire_modes.PX4_MODES["POSCTL"],
    Mode.OFFBOARD: wire_modes.PX4_MODES["OFFBOARD"],
    Mode.TAKEOFF: wire_modes.PX4_MODES["AUTO.TAKEOFF"],
    Mode.LOITER: wire_modes.PX4_MODES["AUTO.LOITER"],
    Mode.MISSION: wire_modes.PX4_MODES["AUTO.MISSION"],
    Mode.RTL: wire_modes.PX4_MODES["AUTO.RTL"],
    Mode.LAND: wire_modes.PX4_MODES["AUTO.LAND"],
    Mode.ORBIT: wire_modes.PX4_POSCTL_ORBIT,  # PX4_CUSTOM_SUB_MODE_POSCTL_ORBIT
    Mode.FOLLOW: wire_modes.PX4_MODES["AUTO.FOLLOW_TARGET"],  # PX4_CUSTOM_SUB_MODE_AUTO_FOLLOW_TARGET
}


@pytest.mark.parametrize("mode", list(Mode))
def test_px4_custom_mode_layout(mode):
    main, sub = EXPECTED_PX4[mode]
    assert PX4_MODES[mode] == (main, sub)
    cm = px4_custom_mode(mode)
    assert cm == (main << 16) | (sub << 24)
    assert (cm >> 16) & 0xFF == main and (cm >> 24) & 0xFF == sub and cm & 0xFFFF == 0
    assert mode_from_px4(cm) == mode
    assert mode_from_px4_main_sub(main, sub) == mode


def test_every_mode_has_a_distinct_px4_number():
    assert set(PX4_MODES) == set(Mode)
    assert len({px4_custom_mode(m) for m in Mode}) == len(Mode)


def test_px4_aliases_and_unknown_modes():
    assert mode_from_px4_main_sub(7, 0) == Mode.MANUAL  # STABILIZED
    assert mode_from_px4(7 << 16) == Mode.MANUAL
    assert mode_from_px4_main_sub(4, 1) == Mode.LOITER  # AUTO/READY
    assert mode_from_px4((4 << 16) | (1 << 24)) == Mode.LOITER
    assert mode_from_px4_main_sub(5, 0) is None  # ACRO
    assert mode_from_px4_main_sub(4, 0) is None
    assert mode_from_px4_main_sub(4, 7) is None  # FOLLOW_TARGET
    assert mode_from_px4_main_sub(0, 0) is None
    assert mode_from_px4_main_sub(8, 0) is None
    # sub modes outside AUTO do not matter (PX4 ignores them), the low 16 bits neither
    assert mode_from_px4_main_sub(3, 2) == Mode.POSCTL  # POSCTL_SLOW; POSCTL sub mode 1 is ORBIT
    assert mode_from_px4_main_sub(7, 2) == Mode.MANUAL
    assert mode_from_px4(px4_custom_mode(Mode.RTL) | 0xBEEF) == Mode.RTL


@given(st.integers(min_value=0, max_value=2**32 - 1))
def test_px4_decode_law(cm):
    """Decoding never fails; what it names re-encodes to the same main mode (STABILIZED and READY aside)."""
    mode = mode_from_px4(cm)
    main, sub = (cm >> 16) & 0xFF, (cm >> 24) & 0xFF
    if mode is None:
        assert main in (0, 4, 5) or main > 7
        return
    if main == 7:
        assert mode == Mode.MANUAL
    elif (main, sub) == (4, 1):
        assert mode == Mode.LOITER
    else:
        assert PX4_MODES[mode][0] == main
        if main == 4:
            assert PX4_MODES[mode][1] == sub
        assert mode_from_px4(px4_custom_mode(mode)) == mode


@given(st.sampled_from(list(Mode)), st.integers(0, 0xFFFF))
def test_px4_round_trip(mode, low_bits):
    assert mode_from_px4(px4_custom_mode(mode) | low_bits) == mode
    assert mode_from_px4_main_sub(*PX4_MODES[mode]) == mode


# ---------------------------------------------------------------- arming
def test_arm_refused_with_preflight_problems_unless_forced():
    sim = Sim()
    sim.tick()
    out = sim.mm.arm(["Accel not calibrated", "Battery low"])
    assert out.result == Result.DENIED and not out.ok
    assert "Accel not calibrated" in out.reason and "Battery low" in out.reason
    assert not sim.mm.armed
    assert sim.mm.arm(["Accel not calibrated"], force=True).ok
    assert sim.mm.armed
    assert sim.mm.arm([]) == Outcome(Result.ACCEPTED)  # arming armed: accepted, nothing changes
    assert sim.texts() == ["Armed"]


def test_arm_refused_when_not_landed_unless_forced():
    sim = Sim(p=(0.0, 0.0, 6.0))
    sim.mm.update(0.0, sim.fake.estimate())  # disarmed, high up: not landed
    assert sim.mm.landed_state == LandedState.IN_AIR
    out = sim.mm.arm([])
    assert out.result == Result.DENIED and "not landed" in out.reason
    assert sim.mm.arm([], force=True).ok  # an in-air restart: holds where it is
    assert sim.mm.flying
    sp = sim.mm.update(DT, sim.fake.estimate())
    assert sp is not None and sp.position_m == pytest.approx((0.0, 0.0, 6.0))


def test_arm_in_manual_needs_rc():
    sim = Sim()
    sim.tick()
    assert sim.mm.set_mode(Mode.MANUAL).ok  # disarmed: allowed
    out = sim.mm.arm([])
    assert out.result == Result.DENIED and "RC" in out.reason
    sim.mm.sticks(Sticks(throttle=0.0), sim.t)
    sim.tick()
    assert sim.mm.arm([]).ok
    sim2 = Sim()
    sim2.tick()
    sim2.mm.set_mode(Mode.MANUAL)
    assert sim2.mm.arm([], force=True).ok


def test_arm_refused_when_tilted():
    sim = Sim()
    sim.mm.update(0.0, Estimate(np.array([0, 0, G]), np.zeros(3), np.array([math.radians(20), 0, 0]), True))
    out = sim.mm.arm([])
    assert out.result == Result.DENIED and "tilt" in out.reason
    assert sim.mm.arm([], force=True).ok


def test_arm_sets_home_and_heading():
    sim = Sim(p=(3.0, -2.0, G), yaw=1.2)
    sim.tick()
    assert sim.mm.arm([]).ok
    assert sim.mm.home_m == pytest.approx([3.0, -2.0, G])
    assert sim.mm.takeoff().ok
    sp = sim.tick()
    assert sp.yaw_rad == pytest.approx(1.2)  # takes off holding its heading
    assert sp.position_m[0:2] == pytest.approx((3.0, -2.0))


# ---------------------------------------------------------------- disarming
def test_disarm_refused_in_flight_unless_forced():
    sim = flying(3.0)
    out = sim.mm.disarm()
    assert out.result == Result.DENIED and "flying" in out.reason
    assert sim.mm.armed
    assert sim.mm.disarm(force=True).ok
    assert not sim.mm.armed
    assert sim.mm.landed_state == LandedState.IN_AIR  # falling, not on the ground
    assert ("WARNING", "Disarmed in flight") in sim.events + sim.mm.drain_events()
    assert sim.mm.arm([]).result == Result.DENIED  # not landed
    assert sim.run(3, until=lambda s: s.mm.landed_state == LandedState.ON_GROUND)
    assert sim.fake.p[2] == pytest.approx(G)
    assert all(sp is None for _, sp, *_ in sim.log[-10:])
    assert sim.mm.arm([]).ok


def test_disarm_on_the_ground():
    sim = Sim()
    sim.tick()
    assert sim.mm.disarm().ok  # disarmed already: accepted
    sim.mm.arm([])
    assert sim.mm.disarm().ok and not sim.mm.armed
    assert sim.texts() == ["Armed", "Disarmed"]
    assert sim.tick() is None


# ---------------------------------------------------------------- takeoff
@pytest.mark.parametrize(
    "requested, expected",
    [(None, CFG.takeoff_altitude_m), (math.nan, CFG.takeoff_altitude_m), (4.0, 4.0), (0.5, 0.5)],
)
def test_takeoff_altitude(requested, expected):
    sim = Sim()
    sim.tick()
    sim.mm.arm([])
    assert sim.mm.takeoff(requested).ok
    assert sim.mm.mode == Mode.TAKEOFF and sim.mm.landed_state == LandedState.TAKEOFF
    assert sim.run(30, until=lambda s: s.mm.mode == Mode.LOITER)
    assert sim.mm.landed_state == LandedState.IN_AIR
    sim.run(1.0)
    assert setpoint_now(sim).position_m == pytest.approx((0.0, 0.0, G + expected))  # holds the takeoff altitude
    assert sim.fake.p[2] == pytest.approx(G + expected, abs=0.02)
    assert sim.mm.flying
    texts = sim.texts()
    assert (
        texts.index("Mode POSCTL -> TAKEOFF") < texts.index("Takeoff complete") < texts.index("Mode TAKEOFF -> LOITER")
    )
    # the landed states went ON_GROUND -> TAKEOFF -> IN_AIR, nothing else
    seq = [row[3] for row in sim.log]
    changes = [seq[0]] + [b for a, b in zip(seq, seq[1:], strict=False) if a != b]
    assert changes == [LandedState.ON_GROUND, LandedState.TAKEOFF, LandedState.IN_AIR]
    assert_carrot_bounded(sim.log, CFG.cruise_speed_m_s, CFG.climb_speed_m_s)


def test_takeoff_climbs_at_takeoff_speed_from_the_ground():
    sim = Sim()
    sim.tick()
    sim.mm.arm([])
    sim.mm.takeoff()
    assert sim.mm.needs_controller_reset
    speed = CFG.takeoff_speed_m_s  # PX4's MPC_TKO_SPEED 1.5 m/s, not the 3 m/s climb limit (which overshot 0.3 m)
    assert speed < CFG.climb_speed_m_s
    sp0 = sim.tick()
    assert sp0.position_m[2] == pytest.approx(G + speed * DT)  # the carrot starts on the ground
    sim.run(0.5)
    z = setpoint_now(sim).position_m[2]
    assert z == pytest.approx(G + speed * 0.5, abs=2 * DT * speed)


def test_takeoff_refusals_and_repeats():
    sim = Sim(config=FENCED)
    sim.tick()
    out = sim.mm.takeoff()
    assert out.result == Result.DENIED and "not armed" in out.reason
    sim.mm.arm([])
    for bad in (0.1, -3.0, FENCED.geofence_altitude_m + 1):
        assert sim.mm.takeoff(bad).result == Result.DENIED
    assert sim.mm.takeoff(3.0).ok
    sim.run(0.5)
    goal_before = sim.mm._goal.copy()
    assert sim.mm.takeoff(3.0).ok  # a client re-sending it: accepted, nothing changes
    assert sim.mm.takeoff().ok
    assert sim.mm._goal == pytest.approx(goal_before)
    assert sim.mm.mode == Mode.TAKEOFF
    assert sim.run(30, until=lambda s: s.mm.mode == Mode.LOITER)


def test_takeoff_in_the_air_climbs_where_it_is_and_never_descends_as_px4():
    """PX4 accepts NAV_TAKEOFF in flight (a MAVSDK take-off re-sent after its ack was lost, a climb asked)."""
    sim = flying(2.0)
    sim.mm.reposition(3.0, -1.0, None, None)
    assert sim.run(30, until=lambda s: abs(s.fake.p[0] - 3.0) < 0.02 and abs(s.fake.p[1] + 1.0) < 0.02)
    sim.run(1.0)
    sim.texts()
    assert sim.mm.takeoff(4.0).ok  # higher: climbs over the current position, then holds
    assert sim.mm.mode == Mode.TAKEOFF and sim.mm.landed_state == LandedState.IN_AIR
    start = len(sim.log)
    assert sim.mm.takeoff(4.0).ok  # re-sent while climbing: accepted, nothing changes
    assert sim.run(30, until=lambda s: s.mm.mode == Mode.LOITER)
    sim.run(1.0)
    assert setpoint_now(sim).position_m == pytest.approx((3.0, -1.0, G + 4.0), abs=0.02)
    assert sim.texts() == ["Mode LOITER -> TAKEOFF", "Takeoff complete", "Mode TAKEOFF -> LOITER"]
    assert_carrot_bounded(sim.log, CFG.cruise_speed_m_s, min(CFG.takeoff_speed_m_s, CFG.climb_speed_m_s), start)
    assert all(row[3] == LandedState.IN_AIR for row in sim.log[start:])
    # lower than it flies (MAVSDK's default 2.5 m from 4 m; set_mode TAKEOFF the same): stays, says so, holds
    for ask in (lambda: sim.mm.takeoff(), lambda: sim.mm.set_mode(Mode.TAKEOFF)):
        z = sim.fake.p[2]
        assert ask().ok
        assert sim.run(5, until=lambda s: s.mm.mode == Mode.LOITER)
        sim.run(1.0)
        assert setpoint_now(sim).position_m[2] == pytest.approx(z, abs=0.01)
        texts = sim.texts()
        assert texts[0] == "Already higher than takeoff altitude (not descending)" and "Takeoff complete" in texts


def test_set_mode_takeoff_takes_off():
    sim = Sim()
    sim.tick()
    sim.mm.arm([])
    assert sim.mm.set_mode(Mode.TAKEOFF).ok
    assert sim.mm.mode == Mode.TAKEOFF
    assert sim.run(30, until=lambda s: s.mm.mode == Mode.LOITER)
    assert setpoint_now(sim).position_m[2] == pytest.approx(G + CFG.takeoff_altitude_m)


def test_first_update_at_time_zero_still_moves_the_carrot():
    sim = Sim()
    sim.mm.update(0.0, sim.fake.estimate())
    sim.mm.arm([])
    sim.mm.takeoff()
    z0 = sim.mm.update(0.0, sim.fake.estimate()).position_m[2]
    z1 = sim.mm.update(DT, sim.fake.estimate()).position_m[2]
    assert z1 - z0 == pytest.approx(CFG.takeoff_speed_m_s * DT)


# ---------------------------------------------------------------- landing and disarming
def test_land_detect_and_auto_disarm():
    sim = flying(2.0)
    sim.texts()
    assert sim.mm.land().ok
    assert sim.mm.mode == Mode.LAND and sim.mm.landed_state == LandedState.LANDING
    assert sim.mm.land().ok  # again: accepted
    start = len(sim.log)
    assert sim.run(20, until=lambda s: s.mm.landed_state == LandedState.ON_GROUND)
    t_landed = sim.t
    assert sim.fake.p[2] == pytest.approx(G)
    assert sim.mm.armed
    assert sim.run(5, until=lambda s: not s.mm.armed)
    assert sim.t - t_landed == pytest.approx(CFG.disarm_after_land_s, abs=2 * DT)
    texts = sim.texts()
    assert texts.index("Mode LOITER -> LAND") < texts.index("Landing detected") < texts.index("Disarmed after landing")
    assert "Disarmed: no takeoff within the pre-flight timeout" not in texts
    # descended at the land speed, straight down
    assert_carrot_bounded(sim.log, 1e-9, CFG.land_speed_m_s, start=start)
    # after touchdown the rotors idle
    i_landed = next(i for i in range(start, len(sim.log)) if sim.log[i][3] == LandedState.ON_GROUND)
    assert all(sp is None for _, sp, *_ in sim.log[i_landed:])
    assert sim.mm.landed_state == LandedState.ON_GROUND


def test_flight_longer_than_the_preflight_timeout_disarms_after_landing_time():
    sim = flying(2.0)
    sim.run(CFG.disarm_preflight_s + 1)
    sim.mm.land()
    assert sim.run(20, until=lambda s: s.mm.landed_state == LandedState.ON_GROUND)
    sim.run(CFG.disarm_after_land_s - 0.1)
    assert sim.mm.armed  # not disarmed at touchdown by the pre-flight timeout
    sim.run(0.2)
    assert not sim.mm.armed
    assert "Disarmed after landing" in sim.texts()


def test_retake_off_after_landing_before_disarm():
    sim = flying(2.0)
    sim.mm.land()
    assert sim.run(20, until=lambda s: s.mm.landed_state == LandedState.ON_GROUND)
    assert sim.mm.takeoff(1.5).ok
    assert sim.run(20, until=lambda s: s.mm.mode == Mode.LOITER)
    sim.run(CFG.disarm_after_land_s + 1)
    assert sim.mm.armed and sim.mm.flying


@pytest.mark.parametrize("t0", [0.0, 1000.0])
def test_preflight_auto_disarm(t0):
    sim = Sim(t0=t0)
    assert sim.mm.arm([]).ok  # before the first update: the timer starts with it
    sim.run(CFG.disarm_preflight_s - 0.1)
    assert sim.mm.armed
    assert all(sp is None for _, sp, *_ in sim.log)  # idling on the ground
    sim.run(0.2)
    assert not sim.mm.armed
    assert "Disarmed: no takeoff within the pre-flight timeout" in sim.texts()


def test_auto_disarm_can_be_switched_off():
    cfg = replace(CFG, disarm_preflight_s=0.0, disarm_after_land_s=0.0)
    sim = Sim(config=cfg)
    sim.tick()
    sim.mm.arm([])
    sim.run(12)
    assert sim.mm.armed


def test_no_landing_detected_while_hovering_low_or_climbing():
    sim = flying(0.5)
    sim.mm.reposition(None, None, G + 0.2, None)
    sim.run(4)
    assert sim.mm.landed_state == LandedState.IN_AIR
    # even with no thrust figure (taken as low), a setpoint above the ground keeps it flying
    for _ in range(500):
        sp = sim.mm.update(sim.t, sim.fake.estimate(), None)
        sim.fake.step(sp, DT)
        sim.t += DT
    assert sim.mm.landed_state == LandedState.IN_AIR


# ---------------------------------------------------------------- position modes without a position sensor
@pytest.mark.parametrize("mode", [Mode.POSCTL, Mode.OFFBOARD, Mode.MISSION, Mode.RTL])
def test_position_modes_need_a_position_sensor(mode):
    sim = Sim(position_sensor=False)
    assert sim.mm.mode == Mode.ALTCTL
    sim.flying_at(2.0)
    sim.mm.offboard_setpoint(OffboardTarget(position_m=(0, 0, 2)), sim.t)
    sim.mm.set_mission((MissionStep(0, "waypoint", (1.0, 0.0, 2.0)),))
    out = sim.mm.set_mode(mode)
    assert out.result == Result.DENIED and "position sensor" in out.reason
    assert sim.mm.mode == Mode.LOITER


def test_position_commands_need_a_position_sensor():
    sim = flying(2.0, position_sensor=False)
    sim.mm.set_mission((MissionStep(0, "waypoint", (1.0, 0.0, 2.0)),))
    for out in (sim.mm.start_mission(), sim.mm.return_to_launch(), sim.mm.reposition(3.0, None, None, None),
                sim.mm.reposition(None, 1.0, 2.0, None)):  # fmt: skip
        assert out.result == Result.DENIED and "position sensor" in out.reason
    # altitude alone is fine, and the setpoints never claim a position
    assert sim.mm.reposition(None, None, G + 3.0, None).ok
    assert sim.run(10, until=lambda s: abs(s.fake.p[2] - (G + 3.0)) < 0.01)
    assert all(sp.mode == "altitude" for _, sp, *_ in sim.log if sp is not None)


def test_takeoff_and_land_without_position_sensor():
    sim = flying(2.0, position_sensor=False)
    sim.mm.land()
    assert sim.run(20, until=lambda s: not s.mm.armed)


# ---------------------------------------------------------------- reposition
def test_reposition_refusals():
    sim = Sim(config=FENCED)
    sim.tick()
    sim.mm.arm([])
    assert sim.mm.reposition(1.0, 1.0, 2.0, None).result == Result.DENIED  # not flying
    sim.flying_at(2.0)
    r = FENCED.geofence_radius_m
    cases = [
        ((r + 1, 0.0, 2.0, None), "geofence"),
        ((0.0, 0.0, G + FENCED.geofence_altitude_m + 1, None), "geofence"),
        ((math.nan, 0.0, 2.0, None), "non-finite"),
        ((0.0, math.inf, 2.0, None), "non-finite"),
        ((0.0, 0.0, math.nan, None), "non-finite"),
        ((1.0, 0.0, 2.0, math.nan), "non-finite"),
        ((1.0, 0.0, G + 0.1, None), "0.2 m"),
        ((1.0, 0.0, -5.0, None), "0.2 m"),
    ]
    for args, why in cases:
        out = sim.mm.reposition(*args)
        assert out.result == Result.DENIED and why in out.reason, (args, out)
    assert sim.mm.mode == Mode.LOITER


def test_reposition_flies_there_at_bounded_speed_and_holds():
    sim = flying(2.0)
    start = len(sim.log)
    assert sim.mm.reposition(8.0, -6.0, G + 4.0, 0.7).ok
    assert sim.run(30, until=lambda s: np.allclose(setpoint_now(s).position_m, (8.0, -6.0, G + 4.0)))
    # 10 m horizontally, from rest to rest at 5 m/s speeding up and braking at 3 m/s^2: 2 v/a + (L - v^2/a)/v
    # = 3.67 s; 2 m up at 3 m/s: 0.67 s -> the horizontal trapezoid sets the pace
    a, v = CFG.horizontal_accel_m_s2, CFG.cruise_speed_m_s
    assert v**2 / a < 10.0  # (it reaches the cruise speed)
    assert sim.t - sim.log[start][0] == pytest.approx(trapezoid_s(10.0, v, a), abs=0.01)
    assert_carrot_bounded(sim.log, CFG.cruise_speed_m_s, CFG.climb_speed_m_s, start=start)
    assert_carrot_accel_bounded(sim.log, a, start=start)
    sim.run(1.0)
    assert sim.fake.p == pytest.approx([8.0, -6.0, G + 4.0], abs=0.01)
    assert setpoint_now(sim).yaw_rad == pytest.approx(0.7)
    assert sim.mm.mode == Mode.LOITER
    # feed-forward velocity along the path while moving: a * t speeding up (1 s in), then the cruise speed (2 s in)
    speed = [math.hypot(*sim.log[start + k][1].velocity_m_s[0:2]) for k in (500, 1000)]
    assert speed == pytest.approx([a * 500 * DT, CFG.cruise_speed_m_s], abs=2 * a * DT)


def test_reposition_keeps_none_coordinates():
    sim = flying(2.0)
    assert sim.mm.reposition(3.0, None, None, None).ok
    sim.run(5)
    assert setpoint_now(sim).position_m == pytest.approx((3.0, 0.0, G + 2.0))


@settings(max_examples=15, suppress_health_check=[HealthCheck.too_slow])
@given(
    x=st.floats(-30, 30),
    y=st.floats(-30, 30),
    z=st.floats(0.2, 20),
    speed=st.one_of(st.none(), st.floats(0.05, 15)),
)
def test_reposition_law(x, y, z, speed):
    """For every reachable target: the carrot goes straight there, as fast as the speed and acceleration limits allow.

    On the straight line the climb (or descent) speed caps the horizontal speed at the one that keeps the
    vertical at its limit; horizontally the carrot speeds up and brakes at MPC_ACC_HOR (the trapezoid at the
    lesser of the two caps, from rest to rest); with no horizontal distance the vertical speed alone sets the time.
    """
    sim = flying(1.0)
    if speed is not None:
        assert sim.mm.change_speed(speed).ok
    vh = speed if speed is not None else CFG.cruise_speed_m_s
    a = CFG.horizontal_accel_m_s2
    start = len(sim.log)
    p0 = np.array(setpoint_now(sim).position_m)
    goal = np.array([x, y, G + z])
    assert sim.mm.reposition(x, y, G + z, None).ok
    L, V = math.hypot(*(goal - p0)[0:2]), abs(goal[2] - p0[2])
    vv = CFG.climb_speed_m_s if goal[2] >= p0[2] else CFG.descent_speed_m_s
    if L > 1e-6:
        t_need = trapezoid_s(L, min(vh, L * vv / V) if V > 0 else vh, a)
    else:
        t_need = V / vv
    assert sim.run(t_need + 1.0, until=lambda s: np.array_equal(setpoint_now(s).position_m, goal))
    assert sim.t - sim.log[start][0] == pytest.approx(t_need, abs=3 * DT)
    line = (goal - p0) / max(np.linalg.norm(goal - p0), EPS)
    for _, sp, *_ in sim.log[start:]:
        r = np.array(sp.position_m) - p0
        assert np.linalg.norm(r - line * (r @ line)) <= 1e-6  # on the straight line
        assert 0.0 <= r @ line <= np.linalg.norm(goal - p0) + 1e-9  # between the start and the goal
    if t_need > 0:
        assert_carrot_bounded(sim.log, vh, vv, start=start)
        assert_carrot_accel_bounded(sim.log, a, start=start)


# ---------------------------------------------------------------- speed
def test_change_speed_does_not_touch_the_config():
    sim = flying(2.0)
    cfg = sim.mm.config
    for bad in (0.0, -1.0, 20.0, math.nan, math.inf):
        assert sim.mm.change_speed(bad).result == Result.DENIED
    assert sim.mm.change_speed(5.0).ok
    assert sim.mm.config is cfg and sim.mm.config.cruise_speed_m_s == CFG.cruise_speed_m_s
    assert sim.mm.cruise_speed_m_s == 5.0
    start = len(sim.log)
    sim.mm.reposition(20.0, 0.0, None, None)
    sim.run(2)
    assert_carrot_bounded(sim.log, 5.0, CFG.climb_speed_m_s, start=start)
    assert max(abs(sp.velocity_m_s[0]) for _, sp, *_ in sim.log[start:]) == pytest.approx(5.0)
    # until disarm: the next flight cruises at MPC_XY_CRUISE again
    sim.mm.land()
    assert sim.run(60, until=lambda s: not s.mm.armed)
    sim.mm.arm([])
    assert sim.mm.cruise_speed_m_s == CFG.cruise_speed_m_s


def test_change_speed_applies_to_the_move_in_progress():
    sim = flying(2.0)
    sim.mm.reposition(30.0, 0.0, None, None)
    sim.run(1)
    sim.mm.change_speed(0.5)
    start = len(sim.log)
    sim.run(1)
    assert_carrot_bounded(sim.log, 0.5, CFG.climb_speed_m_s, start=start)


# ---------------------------------------------------------------- RTL
def test_rtl_climbs_returns_lands_and_disarms():
    sim = flying(2.0)
    sim.mm.reposition(12.0, 6.0, G + 3.0, None)
    assert sim.run(20, until=lambda s: np.allclose(setpoint_now(s).position_m, (12.0, 6.0, G + 3.0)))
    sim.run(1)
    sim.texts()
    start = len(sim.log)
    assert sim.mm.return_to_launch().ok
    assert sim.mm.mode == Mode.RTL
    assert sim.mm.return_to_launch().ok  # again: accepted
    assert sim.run(60, until=lambda s: not s.mm.armed)
    rtl_alt = G + CFG.rtl_altitude_m
    carrots = [sp.position_m for _, sp, *_ in sim.log[start:] if sp is not None]
    assert max(p[2] for p in carrots) == pytest.approx(rtl_alt)
    for p in carrots:
        if p[2] < rtl_alt - 1e-9 and not np.allclose(p[0:2], (0.0, 0.0)):
            assert p[0:2] == pytest.approx((12.0, 6.0))  # below the RTL altitude only straight up or down
    assert sim.fake.p == pytest.approx([0.0, 0.0, G], abs=0.02)  # landed at home
    assert_carrot_bounded(sim.log, CFG.cruise_speed_m_s, CFG.climb_speed_m_s, start=start)
    texts = sim.texts()
    assert texts[0] == "Mode LOITER -> RTL"
    assert texts[1:] == ["Landing detected", "Disarmed after landing"]  # no "-> LAND" on the way down
    assert all(row[2] == Mode.RTL for row in sim.log[start:])


def test_rtl_above_the_rtl_altitude_returns_at_its_altitude():
    sim = flying(8.0)
    sim.mm.reposition(5.0, 0.0, None, None)
    sim.run(5)
    start = len(sim.log)
    sim.mm.return_to_launch()
    assert sim.run(10, until=lambda s: s.mm.landed_state == LandedState.LANDING)
    returning = [sp for _, sp, *_ in sim.log[start:-1]]
    assert returning[-1].position_m == pytest.approx((0.0, 0.0, G + 8.0))  # back home at 8 m, then down
    assert all(sp.position_m[2] == pytest.approx(G + 8.0) for sp in returning)


def test_rtl_refused_on_the_ground():
    sim = Sim()
    sim.tick()
    sim.mm.arm([])
    out = sim.mm.set_mode(Mode.RTL)
    assert out.result == Result.DENIED and "not flying" in out.reason


# ---------------------------------------------------------------- missions
MISSION = (
    MissionStep(0, "takeoff", (None, None, G + 2.0)),
    MissionStep(1, "waypoint", (5.0, 0.0, G + 2.0), hold_s=2.0),
    MissionStep(2, "speed", speed_m_s=4.0),
    MissionStep(3, "waypoint", (5.0, 8.0, G + 3.0), acceptance_radius_m=1.0),
    MissionStep(4, "loiter_time", (None, None, None), hold_s=1.0, yaw_rad=1.0),
    MissionStep(5, "waypoint", (0.0, 8.0, None)),
    MissionStep(6, "land", (1.0, 9.0, None)),
)


_MISSIONS: dict = {}


def run_mission(steps=MISSION):
    """Fly ``steps`` from the ground to disarming; the log index at which each seq was reached."""
    if steps not in _MISSIONS:
        _MISSIONS[steps] = _run_mission(steps)
    sim, reached_at = _MISSIONS[steps]
    return sim.clone(), dict(reached_at)


def _run_mission(steps):
    sim = Sim()
    sim.tick()
    sim.mm.set_mission(steps)
    assert sim.mm.arm([]).ok
    assert sim.mm.start_mission().ok
    assert sim.run(120, until=lambda s: not s.mm.armed)
    reached_at = {seq: i for i, row in enumerate(sim.log) for seq in row[6]}
    return sim, reached_at


def test_mission_runs_in_order_each_item_once():
    sim, reached_at = run_mission()
    assert sim.reached == [0, 1, 2, 3, 4, 5, 6]
    assert sim.fake.p == pytest.approx([1.0, 9.0, G], abs=0.02)  # landed where the land item said
    texts = sim.texts()
    assert "Mission finished" in texts
    assert texts.index("Mission finished") < texts.index("Disarmed after landing")
    assert not any("-> LAND" in t for t in texts)
    # the hold at item 1 lasted 2 s after the vehicle got there
    wp1 = (5.0, 0.0, G + 2.0)
    arrive_1 = next(
        row[0]
        for row in sim.log
        if row[1] is not None and np.allclose(row[1].position_m, wp1) and np.linalg.norm(row[5] - wp1) < 0.3
    )  # the carrot there and the vehicle within the acceptance radius
    assert sim.log[reached_at[1]][0] - arrive_1 == pytest.approx(2.0, abs=5 * DT)  # (arrival is judged a tick late)
    # the speed item applied from item 3 on: 4 m/s horizontally, never faster
    i2, i3 = reached_at[2], reached_at[3]
    assert reached_at[1] == i2  # the speed item is done as soon as it begins
    assert_carrot_bounded(sim.log[:i2], CFG.cruise_speed_m_s, CFG.climb_speed_m_s)
    assert_carrot_bounded(sim.log[i2:], 4.0, CFG.climb_speed_m_s)
    assert_carrot_accel_bounded(sim.log, CFG.horizontal_accel_m_s2)  # speeding up and braking at MPC_ACC_HOR
    assert max(math.hypot(*sp.velocity_m_s[0:2]) for _, sp, *_ in sim.log[i2:i3]) == pytest.approx(4.0)
    # loiter_time with None coordinates: held where item 3 put it, turned to its yaw
    i4 = reached_at[4]
    assert sim.log[i4 - 1][1].position_m == pytest.approx((5.0, 8.0, G + 3.0))  # (at i4 it is on its way to 5)
    assert sim.log[i4 - 1][1].yaw_rad == pytest.approx(1.0)
    assert sim.log[i4][0] - sim.log[i3][0] >= 1.0  # its hold time
    assert sim.mm.config == CFG  # DO_CHANGE_SPEED did not rewrite the parameters
    assert sim.mm.mode == Mode.MISSION


def test_mission_acceptance_radius():
    """An item is reached once the carrot is on it and the vehicle within the item's radius (else NAV_ACC_RAD)."""
    sim, reached_at = run_mission()

    def distance_when_reached(sim, reached_at, seq, target):
        p = sim.log[reached_at[seq]][5]
        return math.hypot(p[0] - target[0], p[1] - target[1])

    def carrot_there(sim, target):
        return next(i for i, row in enumerate(sim.log) if row[1] is not None and np.allclose(row[1].position_m, target))

    # braking at MPC_ACC_HOR the fake lags the carrot by about a TAU^2 = 0.03 m when the carrot gets there:
    # item 3 (1 m) and item 5 (default 0.3 m) are reached at once (within 5 samples: judged a few ticks late), ...
    wp3 = (5.0, 8.0, G + 3.0)
    assert 0.01 < distance_when_reached(sim, reached_at, 3, wp3) <= 1.0
    assert reached_at[3] - carrot_there(sim, wp3) <= 5
    assert distance_when_reached(sim, reached_at, 5, (0.0, 8.0)) <= CFG.acceptance_radius_m
    # ... item 3 with a 1 cm radius only once the vehicle has closed in
    tight = tuple(replace(s, acceptance_radius_m=0.01) if s.seq == 3 else s for s in MISSION)
    sim, reached_at = run_mission(tight)
    assert distance_when_reached(sim, reached_at, 3, wp3) <= 0.01
    assert reached_at[3] - carrot_there(sim, wp3) > 20  # (0.03 m closing at about 0.1 m/s)


def test_mission_started_on_the_ground_without_takeoff_item_takes_off_first():
    steps = (MissionStep(10, "waypoint", (3.0, 0.0, G + 1.0)), MissionStep(11, "land"))
    sim, reached_at = run_mission(steps)
    assert sim.reached == [10, 11]
    zs = [sp.position_m[2] for _, sp, *_ in sim.log if sp is not None]
    assert max(zs) == pytest.approx(G + CFG.takeoff_altitude_m)  # MIS_TAKEOFF_ALT, above the item's 1 m
    assert sim.fake.p == pytest.approx([3.0, 0.0, G], abs=0.02)


def test_mission_refusals():
    sim = Sim()
    sim.tick()
    out = sim.mm.start_mission()
    assert out.result == Result.DENIED and "no mission" in out.reason
    sim.mm.set_mission(MISSION)
    out = sim.mm.start_mission()
    assert out.result == Result.DENIED and "not armed" in out.reason


def test_mission_restarts_after_it_finished():
    sim, _ = run_mission()
    assert sim.mm.mode == Mode.MISSION and not sim.mm.armed
    sim.reached.clear()
    assert sim.mm.arm([]).ok
    assert sim.mm.set_mode(Mode.MISSION).ok
    sim.run(1)
    assert sim.mm.landed_state in (LandedState.TAKEOFF, LandedState.IN_AIR)
    assert sim.mm.set_mode(Mode.MISSION).ok  # running: accepted, nothing restarts
    assert sim.run(120, until=lambda s: not s.mm.armed)
    assert sim.reached == [0, 1, 2, 3, 4, 5, 6]


def test_set_mission_current_skips_ahead():
    sim = Sim()
    sim.tick()
    sim.mm.set_mission(MISSION)
    sim.mm.arm([])
    sim.mm.start_mission()
    assert sim.run(20, until=lambda s: 0 in s.reached)
    sim.mm.set_mission_current(5)
    assert sim.mm.mission_index == 5
    assert sim.run(60, until=lambda s: not s.mm.armed)
    assert sim.reached == [0, 5, 6]


def test_set_mission_current_past_the_end_finishes_and_holds():
    sim = Sim()
    sim.tick()
    sim.mm.set_mission(MISSION)
    sim.mm.arm([])
    sim.mm.start_mission()
    assert sim.run(20, until=lambda s: 0 in s.reached)
    sim.mm.set_mission_current(99)
    assert sim.mm.mission_index == len(MISSION)
    assert sim.mm.mode == Mode.LOITER and "Mission finished" in sim.texts()
    sim.mm.set_mission_current(-4)
    assert sim.mm.mission_index == 0


def test_set_mission_current_during_a_land_item_gives_up_the_landing():
    steps = (MissionStep(0, "takeoff", (None, None, G + 2.0)), MissionStep(1, "land"),
             MissionStep(2, "waypoint", (2.0, 0.0, G + 2.0)))  # fmt: skip
    sim = Sim()
    sim.tick()
    sim.mm.set_mission(steps)
    sim.mm.arm([])
    sim.mm.start_mission()
    assert sim.run(30, until=lambda s: s.mm.landed_state == LandedState.LANDING)
    sim.run(0.5)
    sim.mm.set_mission_current(2)
    assert sim.mm.landed_state == LandedState.IN_AIR
    start = len(sim.log)
    assert sim.run(30, until=lambda s: 2 in s.reached)
    assert_carrot_bounded(sim.log, CFG.cruise_speed_m_s, CFG.climb_speed_m_s, start=start)
    assert sim.mm.mode == Mode.LOITER and sim.mm.flying


def test_mission_rtl_item():
    steps = (MissionStep(0, "takeoff", (None, None, G + 2.0)), MissionStep(1, "waypoint", (6.0, 0.0, G + 2.0)),
             MissionStep(2, "rtl"))  # fmt: skip
    sim, _ = run_mission(steps)
    assert sim.reached == [0, 1, 2]
    assert sim.fake.p == pytest.approx([0.0, 0.0, G], abs=0.02)
    zs = [sp.position_m[2] for _, sp, *_ in sim.log if sp is not None]
    assert max(zs) == pytest.approx(G + CFG.rtl_altitude_m)


def test_new_mission_while_flying_one_holds():
    sim = Sim()
    sim.tick()
    sim.mm.set_mission(MISSION)
    sim.mm.arm([])
    sim.mm.start_mission()
    assert sim.run(20, until=lambda s: 0 in s.reached)
    sim.mm.set_mission(MISSION[:2])
    assert sim.mm.mode == Mode.LOITER and sim.mm.mission_index == 0


# ---------------------------------------------------------------- offboard
def test_offboard_needs_a_stream():
    sim = flying(2.0)
    out = sim.mm.set_mode(Mode.OFFBOARD)
    assert out.result == Result.DENIED and "stream" in out.reason
    sim.mm.offboard_setpoint(OffboardTarget(position_m=(1.0, 2.0, G + 3.0), yaw_rad=0.5), sim.t)
    assert sim.mm.set_mode(Mode.OFFBOARD).ok
    sim.each = lambda s: s.mm.offboard_setpoint(OffboardTarget(position_m=(1.0, 2.0, G + 3.0), yaw_rad=0.5), s.t)
    sim.run(2)
    sp = setpoint_now(sim)
    assert sp.mode == "position" and sp.position_m == (1.0, 2.0, G + 3.0) and sp.yaw_rad == 0.5
    assert sim.fake.p == pytest.approx([1.0, 2.0, G + 3.0], abs=0.01)


def test_offboard_stream_loss_holds():
    sim = flying(2.0)
    target = OffboardTarget(position_m=(1.0, 0.0, G + 2.0))
    sim.each = lambda s: s.mm.offboard_setpoint(target, s.t)
    sim.mm.offboard_setpoint(target, sim.t)
    sim.mm.set_mode(Mode.OFFBOARD)
    sim.run(1)
    sim.each = None
    t_last = sim.t
    start = len(sim.log)
    assert sim.run(2, until=lambda s: s.mm.mode == Mode.LOITER)
    assert sim.t - t_last == pytest.approx(CFG.offboard_timeout_s, abs=3 * DT)
    assert ("WARNING", "Offboard setpoints lost: holding") in sim.events
    assert "Mode OFFBOARD -> LOITER" in sim.texts()
    sim.run(1)
    assert_carrot_bounded(sim.log, CFG.cruise_speed_m_s, CFG.climb_speed_m_s, start=start)
    assert setpoint_now(sim).position_m == pytest.approx((1.0, 0.0, G + 2.0))


def test_offboard_velocity_only_integrates_the_carrot():
    sim = flying(2.0)
    target = OffboardTarget(velocity_m_s=(1.0, -0.5, 0.25))
    sim.each = lambda s: s.mm.offboard_setpoint(target, s.t)
    sim.mm.offboard_setpoint(target, sim.t)
    p0 = np.array(setpoint_now(sim).position_m)
    assert sim.mm.set_mode(Mode.OFFBOARD).ok
    sim.run(2.0)
    sp = setpoint_now(sim)
    assert sp.velocity_m_s == pytest.approx((1.0, -0.5, 0.25))
    assert np.array(sp.position_m) - p0 == pytest.approx([2.0, -1.0, 0.5], abs=2e-3)
    assert sim.fake.p - p0 == pytest.approx(np.array([1.0, -0.5, 0.25]) * (2.0 - TAU), abs=0.01)  # lags v * TAU
    # stopping: velocity zero holds the carrot where it got to
    stop = OffboardTarget(velocity_m_s=(0.0, 0.0, 0.0))
    sim.each = lambda s: s.mm.offboard_setpoint(stop, s.t)
    sim.run(0.1)
    p1 = setpoint_now(sim).position_m
    sim.run(1.0)
    assert setpoint_now(sim).position_m == pytest.approx(p1)


def test_offboard_from_the_ground_takes_off_and_lands():
    """As MAVSDK's offboard examples do: arm, stream setpoints, start offboard without a takeoff."""
    sim = Sim()
    up = OffboardTarget(velocity_m_s=(0.0, 0.0, 0.5))
    sim.each = lambda s: s.mm.offboard_setpoint(up, s.t)
    sim.tick()
    assert sim.mm.arm([]).ok
    assert sim.mm.set_mode(Mode.OFFBOARD).ok
    sim.run(3)
    assert sim.mm.landed_state == LandedState.IN_AIR
    assert sim.fake.p[2] == pytest.approx(G + 1.5, abs=0.1)
    down = OffboardTarget(velocity_m_s=(0.0, 0.0, -0.5))
    sim.each = lambda s: s.mm.offboard_setpoint(down, s.t)
    assert sim.run(10, until=lambda s: s.mm.landed_state == LandedState.ON_GROUND)
    assert min(sp.position_m[2] for _, sp, *_ in sim.log if sp is not None) >= G - 0.5 - 1e-9
    assert sim.run(CFG.disarm_after_land_s + 0.1, until=lambda s: not s.mm.armed)


def test_offboard_attitude_target():
    sim = flying(2.0)
    target = OffboardTarget(attitude=(0.1, -0.05, 0.3), thrust_n=HOVER)
    sim.each = lambda s: s.mm.offboard_setpoint(target, s.t)
    sim.mm.offboard_setpoint(target, sim.t)
    sim.mm.set_mode(Mode.OFFBOARD)
    sp = sim.tick()
    assert sp.mode == "attitude" and (sp.roll_rad, sp.pitch_rad, sp.yaw_rad) == (0.1, -0.05, 0.3)
    assert sp.thrust_n == HOVER
    sim.run(0.5)
    # back to position targets: the carrot restarts where the vehicle is
    pos = OffboardTarget(velocity_m_s=(0.0, 0.0, 0.0))
    sim.each = lambda s: s.mm.offboard_setpoint(pos, s.t)
    here = sim.fake.p.copy()
    sp = sim.tick()
    assert sp.mode == "position" and sp.position_m == pytest.approx(here, abs=0.01)


def test_offboard_ignores_non_finite_fields():
    sim = flying(2.0)
    bad = OffboardTarget(position_m=(math.nan, 0.0, 3.0), velocity_m_s=(math.inf, 0, 0), yaw_rad=math.nan)
    sim.each = lambda s: s.mm.offboard_setpoint(bad, s.t)
    sim.mm.offboard_setpoint(bad, sim.t)
    assert sim.mm.set_mode(Mode.OFFBOARD).ok
    before = setpoint_now(sim).position_m
    sim.run(1)
    assert setpoint_now(sim).position_m == pytest.approx(before)  # nothing usable: hold


# ---------------------------------------------------------------- RC
def test_manual_attitude_from_sticks():
    sim = flying(2.0)
    sim.mm.sticks(Sticks(roll=0.5, pitch=-0.25, yaw=1.0, throttle=0.5), sim.t)
    sim.tick()
    assert sim.mm.set_mode(Mode.MANUAL).ok
    sp = sim.tick()
    assert sp.mode == "attitude"
    assert sp.roll_rad == pytest.approx(0.5 * CFG.manual_tilt_max_rad)
    assert sp.pitch_rad == pytest.approx(-0.25 * CFG.manual_tilt_max_rad)
    assert sp.yaw_rate_rad_s == pytest.approx(-CFG.manual_yaw_rate_max_rad_s)  # stick right: clockwise
    assert sp.thrust_n == pytest.approx(HOVER)  # mid throttle: hover
    for thr, thrust in ((0.0, 0.0), (1.0, 2 * HOVER), (0.75, 1.5 * HOVER), (7.0, 2 * HOVER), (math.nan, HOVER)):
        sim.mm.sticks(Sticks(throttle=thr), sim.t)
        assert sim.tick().thrust_n == pytest.approx(thrust)
    sim.mm.sticks(Sticks(roll=5.0, pitch=-math.inf), sim.t)
    sp = sim.tick()
    assert sp.roll_rad == pytest.approx(CFG.manual_tilt_max_rad) and sp.pitch_rad == 0.0


def test_manual_denied_without_rc_when_armed():
    sim = flying(2.0)
    out = sim.mm.set_mode(Mode.MANUAL)
    assert out.result == Result.DENIED and "RC" in out.reason


def test_rc_loss_in_manual_holds_altitude_and_heading():
    sim = flying(2.0)
    sim.each = lambda s: s.mm.sticks(Sticks(yaw=0.5, throttle=0.5), s.t)
    sim.tick()
    sim.mm.set_mode(Mode.MANUAL)
    sim.run(1.0)
    sim.each = None
    yaw = sim.fake.e[2]
    assert yaw < -0.5  # it turned clockwise
    assert sim.run(2, until=lambda s: s.mm.mode == Mode.ALTCTL)
    assert ("WARNING", "RC lost in manual: holding altitude") in sim.events
    sp = setpoint_now(sim)
    # ALTCTL as PX4's: the altitude held, level, the horizontal position free (even with a position sensor)
    assert sp.mode == "altitude" and sp.position_m[2] == pytest.approx(sim.fake.p[2], abs=0.01)
    assert sp.roll_rad == 0.0 and sp.pitch_rad == 0.0
    assert sp.yaw_rad == pytest.approx(sim.fake.e[2], abs=0.01)  # holds the heading it had, not the old one


def test_manual_landing_is_detected_in_manual_and_disarms():
    sim = flying(1.0)
    sim.each = lambda s: s.mm.sticks(Sticks(throttle=0.3), s.t)  # below hover: sinks
    sim.tick()
    assert sim.mm.set_mode(Mode.MANUAL).ok
    assert sim.run(10, until=lambda s: s.mm.landed_state == LandedState.ON_GROUND)
    assert sim.mm.mode == Mode.MANUAL and "Landing detected" in sim.texts()
    assert sim.tick().mode == "attitude"  # the pilot keeps the rotors
    sim.each = lambda s: s.mm.sticks(Sticks(throttle=0.8), s.t)  # and can lift off again
    assert sim.run(2, until=lambda s: s.mm.landed_state == LandedState.IN_AIR)
    sim.each = lambda s: s.mm.sticks(Sticks(throttle=0.0), s.t)
    assert sim.run(10, until=lambda s: s.mm.landed_state == LandedState.ON_GROUND)
    assert sim.run(CFG.disarm_after_land_s + 0.1, until=lambda s: not s.mm.armed)
    assert "Disarmed after landing" in sim.texts()


def test_altctl_throttle_moves_the_altitude_goal():
    sim = flying(2.0, position_sensor=False)
    assert sim.mm.set_mode(Mode.ALTCTL).ok
    sim.each = lambda s: s.mm.sticks(Sticks(throttle=1.0, pitch=1.0), s.t)
    sim.run(0.01)
    z0 = setpoint_now(sim).position_m[2]
    sim.run(1.0)
    assert setpoint_now(sim).position_m[2] - z0 == pytest.approx(CFG.climb_speed_m_s * 1.0, abs=0.01)
    sim.each = lambda s: s.mm.sticks(Sticks(throttle=0.52), s.t)  # inside the dead band: hold
    sim.run(0.01)
    z1 = setpoint_now(sim).position_m[2]
    sim.run(1.0)
    assert setpoint_now(sim).position_m[2] == pytest.approx(z1)
    assert sim.mm.mode == Mode.ALTCTL


def test_altctl_stick_landing_is_detected_and_stick_takeoff_works():
    sim = flying(1.0, position_sensor=False)
    assert sim.mm.set_mode(Mode.ALTCTL).ok
    sim.each = lambda s: s.mm.sticks(Sticks(throttle=0.0), s.t)
    assert sim.run(10, until=lambda s: s.mm.landed_state == LandedState.ON_GROUND)
    assert sim.mm.mode == Mode.ALTCTL and "Landing detected" in sim.texts()
    assert sim.tick() is None
    sim.each = lambda s: s.mm.sticks(Sticks(throttle=0.9), s.t)  # throttle up again before the auto-disarm
    assert sim.run(1, until=lambda s: s.mm.landed_state == LandedState.IN_AIR)
    sim.run(1)
    assert sim.fake.p[2] > G + 0.5 and sim.mm.armed
    sim.each = lambda s: s.mm.sticks(Sticks(throttle=0.0), s.t)
    assert sim.run(10, until=lambda s: s.mm.landed_state == LandedState.ON_GROUND)
    assert sim.run(CFG.disarm_after_land_s + 0.1, until=lambda s: not s.mm.armed)


def test_posctl_sticks_move_the_goal_in_the_heading_frame():
    sim = flying(2.0)
    sim.mm.reposition(None, None, None, math.pi / 2)  # face +y (west)
    sim.run(2)
    sim.mm.set_mode(Mode.POSCTL)
    p0 = np.array(setpoint_now(sim).position_m)
    sim.each = lambda s: s.mm.sticks(Sticks(pitch=1.0), s.t)  # forward
    sim.run(1.0)
    d = np.array(setpoint_now(sim).position_m) - p0
    assert d == pytest.approx([0.0, CFG.manual_speed_max_m_s, 0.0], abs=0.01)
    p1 = np.array(setpoint_now(sim).position_m)
    sim.each = lambda s: s.mm.sticks(Sticks(roll=1.0), s.t)  # right, facing west: north
    sim.run(1.0)
    d = np.array(setpoint_now(sim).position_m) - p1
    assert d == pytest.approx([CFG.manual_speed_max_m_s, 0.0, 0.0], abs=0.01)
    sim.each = lambda s: s.mm.sticks(Sticks(roll=1.0, pitch=1.0), s.t)  # diagonal: no faster
    start = len(sim.log)
    sim.run(0.5)
    assert_carrot_bounded(sim.log, CFG.manual_speed_max_m_s, CFG.climb_speed_m_s, start=start)
    yaw0 = setpoint_now(sim).yaw_rad
    sim.each = lambda s: s.mm.sticks(Sticks(yaw=1.0), s.t)
    sim.run(0.5)
    assert setpoint_now(sim).yaw_rad == pytest.approx(yaw0 - 0.5 * CFG.manual_yaw_rate_max_rad_s, abs=0.01)


def test_posctl_sticks_stop_at_the_geofence():
    cfg = replace(CFG, geofence_radius_m=5.0, geofence_altitude_m=4.0)
    sim = flying(2.0, config=cfg)
    sim.mm.set_mode(Mode.POSCTL)
    sim.each = lambda s: s.mm.sticks(Sticks(pitch=1.0, throttle=1.0), s.t)
    sim.run(6)
    p = setpoint_now(sim).position_m
    assert math.hypot(p[0], p[1]) <= 5.0 + 1e-9 and p[2] <= G + 4.0 + 1e-9


def test_stick_takeoff_in_posctl_from_the_ground():
    sim = Sim()
    sim.tick()
    sim.mm.arm([])
    sim.each = lambda s: s.mm.sticks(Sticks(throttle=0.5), s.t)
    sim.run(1)
    assert sim.mm.landed_state == LandedState.ON_GROUND  # mid stick: stays on the ground
    sim.each = lambda s: s.mm.sticks(Sticks(throttle=1.0), s.t)
    assert sim.run(2, until=lambda s: s.mm.landed_state == LandedState.IN_AIR)
    assert sim.mm.mode == Mode.POSCTL


# ---------------------------------------------------------------- events
def test_events_for_a_flight():
    sim = Sim()
    sim.tick()
    sim.mm.arm([])
    sim.mm.takeoff()
    sim.run(30, until=lambda s: s.mm.mode == Mode.LOITER)
    sim.mm.land()
    sim.run(30, until=lambda s: not s.mm.armed)
    assert sim.texts() == [
        "Armed",
        "Mode POSCTL -> TAKEOFF",
        "Takeoff complete",
        "Mode TAKEOFF -> LOITER",
        "Mode LOITER -> LAND",
        "Landing detected",
        "Disarmed after landing",
    ]
    assert all(sev == "INFO" for sev, _ in sim.events)
    assert sim.mm.drain_events() == []


def test_mode_switch_same_mode_says_nothing():
    sim = Sim()
    sim.tick()
    assert sim.mm.set_mode(Mode.POSCTL).ok
    assert sim.texts() == []
    assert sim.mm.set_mode(Mode.ALTCTL).ok
    assert sim.texts() == ["Mode POSCTL -> ALTCTL"]


def test_non_finite_estimate_is_ignored():
    sim = flying(2.0)
    good = setpoint_now(sim)
    bad = Estimate(np.array([math.nan, 0.0, 2.0]), np.zeros(3), np.zeros(3), True)
    for _ in range(10):
        sp = sim.mm.update(sim.t, bad, HOVER)
        sim.t += DT
    assert sp.position_m == pytest.approx(good.position_m)
    assert sim.mm.flying
    fresh = ModeMachine(CFG, True, G, HOVER)
    assert fresh.update(0.0, bad) is None  # nothing to go on yet: on the ground, at home
    refused = fresh.arm([])  # ...and no valid position estimate for POSCTL
    assert refused.result == Result.DENIED and "needs a valid position estimate" in refused.reason
    assert fresh.set_mode(Mode.ALTCTL).ok
    assert fresh.arm([]).ok and fresh.takeoff().ok
    assert all(math.isfinite(v) for v in fresh.update(DT, bad).position_m)


# ---------------------------------------------------------------- laws over command sequences
FLOAT = st.floats(allow_nan=True, allow_infinity=True)
COORD = st.one_of(st.none(), FLOAT, st.floats(-60, 60))
COMMANDS = st.one_of(
    st.tuples(st.just("arm"), st.booleans()),
    st.tuples(st.just("disarm"), st.booleans()),
    st.tuples(st.just("takeoff"), st.one_of(st.none(), FLOAT, st.floats(0, 10))),
    st.tuples(st.just("land")),
    st.tuples(st.just("rtl")),
    st.tuples(st.just("hold")),
    st.tuples(st.just("mode"), st.sampled_from(list(Mode))),
    st.tuples(st.just("reposition"), COORD, COORD, COORD, st.one_of(st.none(), FLOAT)),
    st.tuples(st.just("speed"), FLOAT),
    st.tuples(st.just("sticks"), FLOAT, FLOAT, FLOAT, FLOAT),
    st.tuples(st.just("nosticks")),
    st.tuples(st.just("offboard"), st.tuples(FLOAT, FLOAT, FLOAT), st.tuples(FLOAT, FLOAT, FLOAT), FLOAT),
    st.tuples(st.just("offboard_att"), st.tuples(FLOAT, FLOAT, FLOAT), FLOAT),
    st.tuples(st.just("mission")),
    st.tuples(st.just("current"), st.integers(-3, 12)),
    st.tuples(st.just("wait"), st.floats(0.0, 3.0)),
)


def apply(sim: Sim, cmd) -> Outcome | None:
    mm, name = sim.mm, cmd[0]
    if name == "arm":
        return mm.arm([], force=cmd[1])
    elif name == "disarm":
        return mm.disarm(force=cmd[1])
    elif name == "takeoff":
        return mm.takeoff(cmd[1])
    elif name == "land":
        return mm.land()
    elif name == "rtl":
        return mm.return_to_launch()
    elif name == "hold":
        return mm.hold()
    elif name == "mode":
        return mm.set_mode(cmd[1])
    elif name == "reposition":
        return mm.reposition(*cmd[1:])
    elif name == "speed":
        return mm.change_speed(cmd[1])
    elif name == "sticks":
        mm.sticks(Sticks(*cmd[1:]), sim.t)
    elif name == "nosticks":
        mm.sticks(None, sim.t)
    elif name == "offboard":
        mm.offboard_setpoint(OffboardTarget(position_m=cmd[1], velocity_m_s=cmd[2], yaw_rad=cmd[3]), sim.t)
    elif name == "offboard_att":
        mm.offboard_setpoint(OffboardTarget(attitude=cmd[1], thrust_n=cmd[2]), sim.t)
    elif name == "mission":
        mm.set_mission(MISSION)
        return mm.start_mission()
    elif name == "current":
        mm.set_mission_current(cmd[1])
    elif name == "wait":
        sim.run(cmd[1])
    return None


@settings(max_examples=40, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(COMMANDS, max_size=14), st.booleans())
def test_setpoints_always_finite(commands, position_sensor):
    """Whatever is commanded (NaN, inf, nonsense), update never raises and the setpoint is a valid Setpoint."""
    sim = Sim(position_sensor=position_sensor)
    sim.tick()
    for cmd in commands:
        out = apply(sim, cmd)
        assert out is None or (isinstance(out, Outcome) and (out.ok or out.reason))  # refusals say why
        sim.run(0.05)
    sim.run(0.2)
    for _, sp, mode, landed, armed, *_ in sim.log:
        if sp is not None:
            assert isinstance(sp, Setpoint)  # its constructor checks every number is finite
            assert all(math.isfinite(v) for v in (*sp.position_m, *sp.velocity_m_s, sp.yaw_rad))
            assert sp.mode == "attitude" or sp.mode == ("position" if position_sensor else "altitude")
        if not armed or (landed == LandedState.ON_GROUND and mode != Mode.MANUAL):
            assert sp is None  # disarmed, or waiting on the ground: the rotors idle
        if not position_sensor:
            assert mode not in (Mode.POSCTL, Mode.OFFBOARD, Mode.MISSION, Mode.RTL)
    assert sim.mm.landed_state in set(LandedState)


FLYING_COMMANDS = st.one_of(
    st.tuples(st.just("land")),
    st.tuples(st.just("rtl")),
    st.tuples(st.just("hold")),
    st.tuples(st.just("mode"), st.sampled_from([Mode.ALTCTL, Mode.POSCTL, Mode.LOITER, Mode.RTL, Mode.LAND])),
    st.tuples(st.just("reposition"), st.floats(-40, 40), st.floats(-40, 40), st.floats(0.3, 25), st.none()),
    st.tuples(st.just("reposition"), st.none(), st.none(), st.floats(0.3, 25), st.none()),
    st.tuples(st.just("speed"), st.floats(0.05, 15)),
    st.tuples(st.just("mission")),
    st.tuples(st.just("current"), st.integers(0, 8)),
    st.tuples(st.just("takeoff"), st.none()),
    st.tuples(st.just("wait"), st.floats(0.0, 2.0)),
)


@settings(max_examples=20, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(FLYING_COMMANDS, min_size=1, max_size=8))
def test_carrot_never_jumps(commands):
    """Flying automatic modes, the setpoint moves at most speed * dt per sample, across mode changes too."""
    sim = flying(2.0)
    start = len(sim.log) - 1
    vh = CFG.cruise_speed_m_s
    mission_speeds = [step.speed_m_s for step in MISSION if step.kind == "speed"]
    for cmd in commands:
        apply(sim, cmd)
        if cmd[0] == "speed":
            vh = max(vh, cmd[1])
        elif cmd[0] in ("mission", "current"):  # the mission's own speed change may be run (or jumped to)
            vh = max(vh, *mission_speeds)
        sim.run(0.1)
    sim.run(0.5)
    vv = max(CFG.climb_speed_m_s, CFG.land_speed_m_s)
    assert_carrot_bounded(sim.log, vh, vv, start=start)


def test_all_finite_agrees_with_finite_of_each():
    """The mode machine's one test of an estimate's three vectors: finite() of each, including a sum that overflows."""
    from autopilot.flight.pilot_inputs import all_finite, finite

    big = np.array([1e308, 1e308, 0.0])  # each finite, their sum is not
    cases = [(np.zeros(3), np.ones(3), np.full(3, -2.0)), (big, big, np.zeros(3)),
             (np.zeros(3), np.array([0.0, math.nan, 0.0]), np.zeros(3)), (big, np.array([math.inf, 0, 0]), big),
             (np.zeros(3), (0.0, 1.0, 2.0), np.zeros(3)), (np.zeros(3), (0.0, math.nan, 2.0), np.zeros(3))]  # fmt: skip
    for vs in cases:
        assert all_finite(*vs) == all(finite(v) for v in vs), vs
    assert all_finite(big, big, np.zeros(3)) and not all_finite(big, np.array([-math.inf, 0.0, 0.0]), big)
