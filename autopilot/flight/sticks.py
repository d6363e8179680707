"""What the RC sticks command in each flight mode, as PX4's multicopter modes read them.

Pure functions of the normalised sticks (:class:`autopilot.flight.mode_types.Sticks`:
roll, pitch, yaw in [-1, 1], throttle in [0, 1]) and the mode configuration,
so the mode machine only decides *which* mapping a mode flies:

=========  ======================================  ===============================
mode       roll / pitch sticks                     throttle stick / yaw stick
=========  ======================================  ===============================
MANUAL     attitude (up to MPC_MAN_TILT_MAX)       collective thrust (0.5 = hover)
                                                   / yaw rate (MPC_MAN_Y_MAX)
ALTCTL     attitude (up to MPC_MAN_TILT_MAX and    climb rate with a deadband
           inside the ultrasonic's beam),          (MPC_HOLD_DZ) / yaw rate
           horizontal position free
POSCTL     horizontal velocity in the heading      climb rate with a deadband
           frame (up to MPC_VEL_MANUAL)            / yaw rate
auto       ignored (PX4's COM_RC_OVERRIDE 0)       ignored
=========  ======================================  ===============================

ALTCTL holds the altitude on the ultrasonic range finder: tilted beyond its
beam's half angle it gets no echo, the estimator predicts the height with the
hover model (which reads the tilt's extra collective as a climb, so the
vehicle sinks while the estimate holds) and after QP_SONAR_LOSS_T the
ultrasonic failsafe lands.  Its full stick therefore tilts no further than
:func:`range_tilt_max_rad`, a margin inside the beam.

Frames: K0 (x north, y west, z up); stick forward is nose down (+theta in
the paper's convention), stick right is roll right (+phi), yaw stick right
turns clockwise seen from above (psi decreasing in K0).
"""

from __future__ import annotations

import math

__all__ = ["HOLD_DEADBAND", "RANGE_TILT_MARGIN_RAD", "climb_rate_m_s", "horizontal_velocity_m_s",
           "range_tilt_max_rad", "tilt_rad", "yaw_rate_rad_s"]  # fmt: skip

#: How far inside the ultrasonic's beam ALTCTL's full stick stays (tracking overshoot, turbulence).
RANGE_TILT_MARGIN_RAD = math.radians(3.0)

#: Throttle stick deflection from centre (fraction of half travel) read as "hold the altitude" (PX4's MPC_HOLD_DZ).
HOLD_DEADBAND = 0.1


def _deadband(v: float, band: float) -> float:
    """``v`` in [-1, 1] with ``band`` around zero cut out and the rest rescaled to full range."""
    if abs(v) <= band:
        return 0.0
    return math.copysign((abs(v) - band) / (1.0 - band), v)


def climb_rate_m_s(sticks, config) -> float:
    """ALTCTL/POSCTL: the throttle stick's climb rate (m/s, up), zero inside the deadband around centre.

    Full up is MPC_Z_VEL_MAX_UP, full down MPC_Z_VEL_MAX_DN, as PX4's.
    """
    deflection = _deadband(max(-1.0, min(1.0, 2.0 * (sticks.throttle - 0.5))), HOLD_DEADBAND)
    return deflection * (config.climb_speed_m_s if deflection >= 0.0 else config.descent_speed_m_s)


def range_tilt_max_rad(beam_half_angle_rad: float) -> float:
    """The tilt (rad) up to which a range finder of this beam half angle keeps its echo, less the margin."""
    if not (math.isfinite(beam_half_angle_rad) and beam_half_angle_rad > 0.0):
        raise ValueError(f"beam_half_angle_rad: must be a finite number > 0, got {beam_half_angle_rad!r}")
    return max(beam_half_angle_rad - RANGE_TILT_MARGIN_RAD, 0.5 * beam_half_angle_rad)


def tilt_rad(sticks, config, altitude_hold: bool = False) -> tuple[float, float]:
    """MANUAL/ALTCTL: (roll, pitch) setpoints from the sticks, bounded by MPC_MAN_TILT_MAX.

    With ``altitude_hold`` (ALTCTL) also by ``config.altitude_tilt_max_rad``,
    the tilt that keeps the height sensor's echo (module docstring).
    """
    limit = config.manual_tilt_max_rad
    if altitude_hold:
        limit = min(limit, config.altitude_tilt_max_rad)
    roll, pitch = sticks.roll, sticks.pitch
    n = math.hypot(roll, pitch)
    if n > 1.0:  # diagonal full stick tilts no further than straight full stick
        roll, pitch = roll / n, pitch / n
    return roll * limit, pitch * limit


def yaw_rate_rad_s(sticks, config) -> float:
    """Every stick mode: the yaw stick's rate, K0 (stick right: clockwise from above, psi decreasing)."""
    return -sticks.yaw * config.manual_yaw_rate_max_rad_s


def horizontal_velocity_m_s(sticks, yaw_rad: float, config) -> tuple[float, float]:
    """POSCTL: the (x, y) velocity in K0 the roll/pitch sticks ask for, in the heading frame of ``yaw_rad``."""
    fwd, right = sticks.pitch, sticks.roll
    n = math.hypot(fwd, right)
    if n > 1.0:
        fwd, right = fwd / n, right / n
    fwd, right = fwd * config.manual_speed_max_m_s, right * config.manual_speed_max_m_s
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return fwd * cy + right * sy, fwd * sy - right * cy
