"""PX4's motion limits on every setpoint: tilt, horizontal speed, climb and descent rates.

The LQR (and the SDRE near hover) is one state feedback; it has no attitude
setpoint to clamp.  Its horizontal law in position mode is, per axis,

``tau = -(k_p (p - p_ref) + k_v (v - v_ref) + k_att att + k_rate rate)``
``    = -(k_v (v - v_cmd) + k_att att + k_rate rate)``,
``v_cmd = v_ref + (k_p / k_v) (p_ref - p)``,

so it flies PX4's cascade in one step: a position error is a velocity
command of gain ``k_p / k_v`` (PX4's MPC_XY_P), and a velocity error ``dv``
asks for the attitude ``(k_v / k_att) dv``.  :func:`limit_setpoint`
saturates that cascade as PX4's position controller does: the velocity
command within MPC_XY_VEL_MAX horizontally and MPC_Z_VEL_MAX_UP/DN
vertically, and within the velocity error whose attitude demand is
MPC_TILTMAX_AIR of the vehicle's velocity.  A saturated command is handed to
the controller in velocity form (position reference at the estimate,
velocity reference the command), which is the same feedback, and which
stops the altitude integrator from winding up through a long climb.  An
unsaturated setpoint passes unchanged.  Attitude setpoints (manual, offboard
attitude) are tilted at most MPC_TILTMAX_AIR.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control.interface import Setpoint, position_setpoint

__all__ = ["FeedbackRatios", "MotionLimits", "limit_setpoint"]


@dataclass(frozen=True)
class MotionLimits:
    """The limits, PX4's defaults (parameter names in comments)."""

    tilt_max_rad: float = math.radians(45.0)  # MPC_TILTMAX_AIR
    xy_speed_max_m_s: float = 12.0  # MPC_XY_VEL_MAX
    climb_max_m_s: float = 3.0  # MPC_Z_VEL_MAX_UP
    descent_max_m_s: float = 1.5  # MPC_Z_VEL_MAX_DN

    def __post_init__(self):
        for name in ("tilt_max_rad", "xy_speed_max_m_s", "climb_max_m_s", "descent_max_m_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")
        if self.tilt_max_rad >= math.pi / 2:
            raise ValueError(f"tilt_max_rad: must be below 90 deg, got {math.degrees(self.tilt_max_rad):g}")


@dataclass(frozen=True)
class FeedbackRatios:
    """The cascade inside a hover state-feedback gain (module docstring).

    Attributes
    ----------
    xy_position_to_velocity_1_s : float
        ``k_p / k_v`` of the horizontal channels (the smaller of x and y).
    xy_velocity_to_tilt_rad_s_m : float
        ``k_v / k_att``: attitude asked per m/s of velocity error (the larger of x and y).
    z_position_to_velocity_1_s : float
        ``k_z / k_vz`` of the vertical channel.
    """

    xy_position_to_velocity_1_s: float
    xy_velocity_to_tilt_rad_s_m: float
    z_position_to_velocity_1_s: float

    @classmethod
    def from_gain(cls, k) -> FeedbackRatios:
        """From a (4, 13) position-mode hover gain (rows U, tau_x, tau_y, tau_z; states r, v, att, omega, ...)."""
        k = np.asarray(k, dtype=float)
        if k.ndim != 2 or k.shape[0] != 4 or k.shape[1] < 12:
            raise ValueError(f"k: must be a (4, >=12) hover gain, got shape {k.shape}")
        # tau_y acts on x, vx, pitch; tau_x on y, vy, roll (signs differ with the frame: take magnitudes)
        px, vx, ax = abs(k[2, 0]), abs(k[2, 3]), abs(k[2, 7])
        py, vy, ay = abs(k[1, 1]), abs(k[1, 4]), abs(k[1, 6])
        pz, vz = abs(k[0, 2]), abs(k[0, 5])
        if min(vx, vy, ax, ay, vz) <= 0 or min(px, py, pz) <= 0:
            raise ValueError("k: a horizontal or vertical channel has no position, velocity or attitude feedback")
        return cls(min(px / vx, py / vy), max(vx / ax, vy / ay), pz / vz)


def limit_setpoint(sp: Setpoint, x_hat, limits: MotionLimits, ratios: FeedbackRatios) -> Setpoint:
    """``sp`` with PX4's limits applied, given the estimate ``x_hat`` (12 numbers: an array or a list), K0 z-up.

    Returns ``sp`` itself when no limit acts (so a held setpoint stays the same object).  Every control
    sample calls it: the arithmetic is on Python floats (the same IEEE operations, element by element, as
    on arrays, at a tenth of the cost for five numbers).
    """
    if sp.mode == "attitude":
        roll, pitch = sp.roll_rad, sp.pitch_rad
        tilt = math.acos(max(-1.0, min(1.0, math.cos(roll) * math.cos(pitch))))
        if tilt <= limits.tilt_max_rad:
            return sp
        s = limits.tilt_max_rad / tilt
        return Setpoint(mode="attitude", roll_rad=roll * s, pitch_rad=pitch * s, yaw_rad=sp.yaw_rad,
                        thrust_n=sp.thrust_n, yaw_rate_rad_s=sp.yaw_rate_rad_s)  # fmt: skip
    px, py, pz = map(float, sp.position_m)
    vx, vy, vz = map(float, sp.velocity_m_s)
    p_out, v_out = [px, py, pz], [vx, vy, vz]
    changed = False
    # vertical: the command within [-descent, climb]
    z = float(x_hat[2])
    vz_cmd = vz + ratios.z_position_to_velocity_1_s * (pz - z)
    low, high = -limits.descent_max_m_s, limits.climb_max_m_s
    vz_lim = low if low > vz_cmd else vz_cmd  # min(max(vz_cmd, low), high), spelled out (every sample)
    vz_lim = high if high < vz_lim else vz_lim
    if vz_lim != vz_cmd:
        p_out[2], v_out[2], changed = z, vz_lim, True
    if sp.mode == "position":
        x, y, xv, yv = float(x_hat[0]), float(x_hat[1]), float(x_hat[3]), float(x_hat[4])
        k = ratios.xy_position_to_velocity_1_s
        cx, cy = vx + k * (px - x), vy + k * (py - y)
        # clipped to the speed limit (its norm); below, the tilt's velocity error clipped the same way
        lx, ly, n, top = cx, cy, math.hypot(cx, cy), limits.xy_speed_max_m_s
        if n > top:
            lx, ly = cx * (top / n), cy * (top / n)
        # the velocity error asking for the tilt limit
        dv_max = limits.tilt_max_rad / ratios.xy_velocity_to_tilt_rad_s_m
        ex, ey = lx - xv, ly - yv
        n = math.hypot(ex, ey)
        if n > dv_max:
            ex, ey = ex * (dv_max / n), ey * (dv_max / n)
        lx, ly = xv + ex, yv + ey
        # unchanged: np.isclose(l, c, rtol=0, atol=1e-9) of each (equal infinities close, NaN never)
        if not ((lx == cx or abs(lx - cx) <= 1e-9) and (ly == cy or abs(ly - cy) <= 1e-9)):
            p_out[0], p_out[1], v_out[0], v_out[1], changed = x, y, lx, ly, True
    if not changed:
        return sp
    return position_setpoint(sp.mode, tuple(p_out), tuple(v_out), sp.yaw_rad)
