"""The take-off's spool-up and climb ramp (PX4's COM_SPOOLUP_TIME and MPC_TKO_RAMP_T), and its ablation.

Taking off at arming used to ask the stopped rotors for full thrust: the
estimator, which then predicted with the commanded thrust (``-accel_thrust``
now), climbed ahead of the vehicle while the motors spun up, and a 1.5 m
take-off overshot by 0.4-0.9 m (seeds 0-4).  The flights below take off as a
MAVSDK script does (arm, then take off at once) with PX4's defaults and with
both set to 0, on the default filter (which predicts with the measured thrust)
and on the commanded-thrust one.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pytest

from autopilot.autopilot import AutopilotOptions
from autopilot.flight.mode_types import LandedState
from autopilot.flight.takeoff_ramp import TakeoffRamp, TakeoffState
from autopilot.sitl.simulated_vehicle import SimulatedVehicle, SimulatorOptions

DT = 0.002


def test_spool_up_then_ready_then_a_linear_ramp_then_flight():
    ramp = TakeoffRamp(spoolup_s=1.0, ramp_s=3.0, takeoff_speed_m_s=1.5)
    ramp.update(0.0, DT, False, LandedState.ON_GROUND)
    assert ramp.state == TakeoffState.DISARMED
    ramp.update(10.0, DT, True, LandedState.TAKEOFF)  # armed, a take-off asked at once
    assert ramp.spooling_up and ramp.climb_limit_m_s() == 0.0
    t = 10.0
    while ramp.spooling_up:
        t += DT
        ramp.update(t, DT, True, LandedState.TAKEOFF)
    assert t - 10.0 == pytest.approx(1.0, abs=1.5 * DT)
    assert ramp.state == TakeoffState.RAMPUP
    for _ in range(int(1.5 / DT)):  # half way up the ramp: half the take-off speed
        ramp.update(t, DT, True, LandedState.TAKEOFF)
    assert ramp.climb_limit_m_s() == pytest.approx(0.75, abs=0.01)
    for _ in range(int(1.6 / DT)):
        ramp.update(t, DT, True, LandedState.IN_AIR)
    assert ramp.state == TakeoffState.FLIGHT and ramp.climb_limit_m_s() == math.inf
    ramp.update(t, DT, True, LandedState.ON_GROUND)  # landed: the next take-off ramps again, without a spool-up
    assert ramp.state == TakeoffState.READY_FOR_TAKEOFF
    ramp.update(t, DT, True, LandedState.TAKEOFF)
    assert ramp.state == TakeoffState.RAMPUP and ramp.climb_limit_m_s() == pytest.approx(1.5 * DT / 3.0)


def test_armed_in_the_air_skips_the_take_off_and_no_ramp_is_the_whole_speed_at_once():
    ramp = TakeoffRamp()
    ramp.update(0.0, DT, True, LandedState.IN_AIR)  # PX4's skip_takeoff: a vehicle armed in flight flies
    assert ramp.state == TakeoffState.FLIGHT and not ramp.spooling_up
    ramp = TakeoffRamp(spoolup_s=0.0, ramp_s=0.0)
    ramp.update(0.0, DT, True, LandedState.TAKEOFF)
    assert ramp.state == TakeoffState.FLIGHT


COMMANDED = "default-accel_thrust"  # the filter predicting with the commanded thrust


class TakeOff(NamedTuple):
    error_m: float  # the worst |estimated - true height| from arming on
    overshoot_m: float  # the highest true height above the 1.5 m asked
    dz_at_arming_m_s2: float  # the filter's vertical disturbance after the rest


def take_off(vehicle, seed: int, spoolup_s: float = 1.0, ramp_s: float = 3.0, estimator: str | None = None) -> TakeOff:
    """Rest 8 s, arm, take off to 1.5 m at once (a MAVSDK script's habit), fly 10 s: what the take-off left."""
    sv = SimulatedVehicle(vehicle, AutopilotOptions(estimator=estimator), simulator=SimulatorOptions(seed=seed))
    ap = sv.autopilot
    est = ap.onboard.estimator
    assert est.compiled  # the compiled sample predicts with the measured thrust too
    ap.params.set("COM_SPOOLUP_TIME", spoolup_s)
    ap.params.set("MPC_TKO_RAMP_T", ramp_s)
    for _ in range(int(8.0 / ap.dt_s)):
        sv.step()
    dz = math.nan if est.layout.dz is None else float(est.x[est.layout.dz])
    assert ap.modes.arm(ap.preflight_problems()).ok and ap.modes.takeoff(1.5).ok
    ground, worst, top = ap.ground_z_m, 0.0, 0.0
    idle_until = ap.time_s + spoolup_s
    for _ in range(int(10.0 / ap.dt_s)):
        sv.step()
        z = float(sv.world.truth.position_m[2])
        if ap.time_s < idle_until - 1e-9:  # spooling up: idle on the ground, and telemetered so (PX4)
            assert ap.setpoint is None and z == pytest.approx(ground)
            assert ap.snapshot().landed_state == LandedState.ON_GROUND
        worst = max(worst, abs(float(ap.onboard.last_x_hat[2]) - z))
        top = max(top, z - ground)
    return TakeOff(worst, top - 1.5, dz)


@pytest.mark.parametrize("seed", [0, 2, 3])
def test_the_ramp_keeps_the_take_off_from_overshooting_and_the_estimate_with_the_vehicle(vehicle, seed):
    ramped_error, ramped_over, _ = take_off(vehicle, seed, 1.0, 3.0)
    abrupt_error, abrupt_over, _ = take_off(vehicle, seed, 0.0, 0.0)
    assert ramped_over < abrupt_over - 0.07  # measured 0.13 m over against 0.23 m
    assert ramped_error < 0.05 and abrupt_error < 0.05  # measured 0.012-0.016 m and 0.010-0.015 m off
    # predicting with the commanded thrust the abrupt take-off's estimate ran ahead: the ramp alone keeps it close
    commanded_error, commanded_over, _ = take_off(vehicle, seed, 0.0, 0.0, COMMANDED)
    assert commanded_over > 0.6 and commanded_error > 0.3  # measured 0.70-0.88 m over, 0.33-0.39 m off
    ramped_error, ramped_over, _ = take_off(vehicle, seed, 1.0, 3.0, COMMANDED)
    assert ramped_over < 0.25 and ramped_error < 0.25  # measured 0.08-0.20 m over, 0.09-0.22 m off


def _offboard_take_off(vehicle, ramp: bool, estimator: str | None = None) -> float:
    """MAVSDK's offboard habit from the ground: stream a position 3 m up, OFFBOARD, arm; the worst height error, m."""
    from tests.autopilot.flight import Flight, M
    from tests.autopilot.test_limits import offboard_position

    f = Flight(vehicle, AutopilotOptions(position_sensor=True, estimator=estimator))
    if not ramp:
        f.ap.params.set("COM_SPOOLUP_TIME", 0.0)
        f.ap.params.set("MPC_TKO_RAMP_T", 0.0)
    f.run(8.0)
    n0, e0, d0 = (float(c) for c in (f.world.truth.position_m - f.ap.protocol.origin_m) * np.array([1, -1, -1]))
    acks, texts = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    for _ in range(10):
        offboard_position(f, n0, e0, d0 - 3.0)
        f.run(0.05)
    acks, texts = f.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    worst = 0.0
    for _ in range(int(8.0 / 0.05)):
        offboard_position(f, n0, e0, d0 - 3.0)
        for _ in range(int(0.05 * f.ap.rate_hz)):
            f.step()
            worst = max(worst, abs(float(f.ap.onboard.last_x_hat[2]) - float(f.world.truth.position_m[2])))
    assert float(f.world.truth.position_m[2]) - f.ap.ground_z_m == pytest.approx(3.0, abs=0.2)  # it got there
    return worst


def test_an_offboard_take_off_is_ramped_too(vehicle):
    """PX4's position controller ramps every setpoint's climb at a take-off, offboard ones included."""
    assert _offboard_take_off(vehicle, ramp=True) < 0.1  # measured 0.013 m (0.014 m without the ramp)
    assert _offboard_take_off(vehicle, ramp=True, estimator=COMMANDED) < 0.1  # measured 0.016 m
    assert _offboard_take_off(vehicle, ramp=False, estimator=COMMANDED) > 0.5  # 0.81 m: the spin-up's estimate lead
