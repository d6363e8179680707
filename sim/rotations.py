"""Attitude maths: unit quaternions (w, x, y, z), rotation matrices, ZYX Euler.

All functions are pure and compiled with numba so the plant kernel can call
them; they are equally callable from Python with numpy arrays.  A quaternion
``q`` rotates body vectors into the inertial frame: ``v_i = R(q) v_b``.
"""

from __future__ import annotations

import math

import numpy as np
from sim.kernel_cache import njit

_jit = njit(fastmath=False)


@_jit
def quat_to_rotmat(q):
    """Rotation matrix (body to inertial) of the unit quaternion ``q``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    r = np.empty((3, 3))
    r[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    r[0, 1] = 2.0 * (x * y - w * z)
    r[0, 2] = 2.0 * (x * z + w * y)
    r[1, 0] = 2.0 * (x * y + w * z)
    r[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    r[1, 2] = 2.0 * (y * z - w * x)
    r[2, 0] = 2.0 * (x * z - w * y)
    r[2, 1] = 2.0 * (y * z + w * x)
    r[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return r


@_jit
def quat_multiply(a, b):
    """Hamilton product ``a * b``."""
    out = np.empty(4)
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    return out


@_jit
def quat_to_euler(q):
    """ZYX Euler angles (roll phi, pitch theta, yaw psi), rad, of ``q``.

    Pitch is clamped to [-pi/2, pi/2] where rounding pushes ``asin`` past 1.
    """
    w, x, y, z = q[0], q[1], q[2], q[3]
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    pitch = math.asin(s)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    out = np.empty(3)
    out[0] = roll
    out[1] = pitch
    out[2] = yaw
    return out


@_jit
def euler_to_quat(roll, pitch, yaw):
    """Unit quaternion of ZYX Euler angles, rad: ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    q = np.empty(4)
    q[0] = cr * cp * cy + sr * sp * sy
    q[1] = sr * cp * cy - cr * sp * sy
    q[2] = cr * sp * cy + sr * cp * sy
    q[3] = cr * cp * sy - sr * sp * cy
    return q


@_jit
def euler_to_rotmat(roll, pitch, yaw):
    """Rotation matrix ``Rz(yaw) Ry(pitch) Rx(roll)`` (body to inertial)."""
    return quat_to_rotmat(euler_to_quat(roll, pitch, yaw))


@_jit
def quat_derivative(q, omega_body):
    """dq/dt = 0.5 q * (0, omega) for body rates ``omega_body``, rad/s."""
    p, qq, r = omega_body[0], omega_body[1], omega_body[2]
    w, x, y, z = q[0], q[1], q[2], q[3]
    out = np.empty(4)
    out[0] = 0.5 * (-x * p - y * qq - z * r)
    out[1] = 0.5 * (w * p + y * r - z * qq)
    out[2] = 0.5 * (w * qq + z * p - x * r)
    out[3] = 0.5 * (w * r + x * qq - y * p)
    return out


@_jit
def tilt_angle(q):
    """Angle between body z and inertial z (up), rad: 0 when level."""
    r22 = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2])
    if r22 > 1.0:
        r22 = 1.0
    elif r22 < -1.0:
        r22 = -1.0
    return math.acos(r22)


def quat_conjugate(q) -> np.ndarray:
    """The conjugate (inverse, for a unit quaternion) of ``q`` (w, x, y, z)."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_axis_angle(q) -> tuple[np.ndarray, float]:
    """``(axis, angle)`` of the unit quaternion ``q``: the shorter turn, angle in [0, pi]; (x, 0) for none."""
    q = np.asarray(q, dtype=float)
    if q[0] < 0:
        q = -q
    s = float(np.linalg.norm(q[1:]))
    if s < 1e-12:
        return np.array([1.0, 0.0, 0.0]), 0.0
    return q[1:] / s, 2.0 * math.atan2(s, q[0])
