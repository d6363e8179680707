"""The one place where the paper's z-up frames meet MAVLink's NED/FRD.

Paper frames (used everywhere inside ``sim`` and the controllers):

* inertial K0: x north, y west, z up;
* body K: x forward, y left, z up (FLU).

MAVLink frames (used only by the MAVLink layer, through this module):

* local NED: x north, y east, z down;
* body FRD: x forward, y right, z down.

Both conversions are a rotation by 180 deg about x, ``T = diag(1, -1, -1)``,
which is its own inverse.  For a rotation matrix ``R`` (body to inertial)
``R_ned_frd = T R_k0_flu T``; in ZYX Euler angles this keeps roll and negates
pitch and yaw.  Quaternions are scalar-first ``(w, x, y, z)``.
"""

from __future__ import annotations

import math

import numpy as np

_T = np.diag([1.0, -1.0, -1.0])


def zup_to_ned(vec_zup) -> np.ndarray:
    """A vector in K0 (x north, y west, z up) expressed in NED; m, m/s, ..."""
    v = np.asarray(vec_zup, dtype=float)
    return v * np.array([1.0, -1.0, -1.0])


def zup_to_ned_xyz(x: float, y: float, z: float) -> tuple[float, float, float]:
    """:func:`zup_to_ned` of the vector ``(x, y, z)`` as three floats, the same numbers (no array built).

    The per-message telemetry path; the multiplication by -1 is the array
    path's own arithmetic (a NaN keeps its sign bit, as it does there).
    """
    return x * 1.0, y * -1.0, z * -1.0


def flu_to_frd_xyz(x: float, y: float, z: float) -> tuple[float, float, float]:
    """:func:`flu_to_frd` of the body vector ``(x, y, z)`` as three floats (see :func:`zup_to_ned_xyz`)."""
    return x * 1.0, y * -1.0, z * -1.0


def ned_to_zup(vec_ned) -> np.ndarray:
    """A vector in NED expressed in K0 (x north, y west, z up)."""
    return zup_to_ned(vec_ned)  # T is its own inverse


def flu_to_frd(vec_flu) -> np.ndarray:
    """A body vector in FLU expressed in FRD (rates, forces, ...)."""
    return zup_to_ned(vec_flu)


def frd_to_flu(vec_frd) -> np.ndarray:
    """A body vector in FRD expressed in FLU."""
    return zup_to_ned(vec_frd)


def rotation_zup_to_ned(r_k0_flu) -> np.ndarray:
    """Body-to-inertial rotation matrix, K0/FLU to NED/FRD."""
    return _T @ np.asarray(r_k0_flu, dtype=float) @ _T


def quaternion_zup_to_ned(q_k0_flu) -> np.ndarray:
    """Attitude quaternion (w, x, y, z), K0/FLU to NED/FRD.

    Conjugating by a rotation of pi about x maps (w, x, y, z) to
    (w, x, -y, -z).
    """
    q = np.asarray(q_k0_flu, dtype=float)
    return q * np.array([1.0, 1.0, -1.0, -1.0])


def quaternion_zup_to_ned_wxyz(w: float, x: float, y: float, z: float) -> tuple[float, float, float, float]:
    """:func:`quaternion_zup_to_ned` of ``(w, x, y, z)`` as four floats, the same numbers (no array built)."""
    return w * 1.0, x * 1.0, y * -1.0, z * -1.0


def quaternion_ned_to_zup(q_ned_frd) -> np.ndarray:
    """Attitude quaternion (w, x, y, z), NED/FRD to K0/FLU."""
    return quaternion_zup_to_ned(q_ned_frd)


def euler_zup_to_ned(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, float, float]:
    """ZYX Euler angles, paper (K0/FLU) to MAVLink (NED/FRD), rad.

    Roll is unchanged; pitch and yaw change sign (nose-up is positive in NED,
    and the paper's positive pitch about +y-left is nose-down).  Yaw is
    wrapped to (-pi, pi].
    """
    return roll_rad, -pitch_rad, wrap_pi(-yaw_rad)


def euler_rows_zup_to_ned(euler_rad) -> np.ndarray:
    """:func:`euler_zup_to_ned` on every row of an (n, 3) array of (roll, pitch, yaw), rad (logs, plots)."""
    e = np.array(euler_rad, dtype=float) * np.array([1.0, -1.0, -1.0])
    yaw = np.fmod(e[..., 2] + math.pi, 2.0 * math.pi)  # wrap_pi's arithmetic, elementwise
    e[..., 2] = np.where(yaw <= 0.0, yaw + 2.0 * math.pi, yaw) - math.pi
    return e


def euler_ned_to_zup(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, float, float]:
    """ZYX Euler angles, MAVLink (NED/FRD) to paper (K0/FLU), rad."""
    return euler_zup_to_ned(roll_rad, pitch_rad, yaw_rad)


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    a = math.fmod(angle_rad + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


# ---------------------------------------------------------------- geodetic
EARTH_RADIUS_M = 6378137.0  # WGS-84 equatorial radius


def ned_to_geodetic(north_m: float, east_m: float, down_m: float, lat0_deg: float, lon0_deg: float,
                    alt0_m: float) -> tuple[float, float, float]:  # fmt: skip
    """Latitude, longitude (deg) and altitude (m, AMSL) of a local NED offset from a home point.

    A flat-earth (equirectangular) approximation about home: good to
    centimetres within a few kilometres, which is all a small vehicle flies.
    """
    lat = lat0_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon = lon0_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))))
    if abs(lon) > 180.0:
        lon = math.remainder(lon, 360.0)
    return lat, lon, alt0_m - down_m


def geodetic_to_ned(lat_deg: float, lon_deg: float, alt_m: float, lat0_deg: float, lon0_deg: float,
                    alt0_m: float) -> tuple[float, float, float]:  # fmt: skip
    """The inverse of :func:`ned_to_geodetic`: local NED metres from home."""
    north = math.radians(lat_deg - lat0_deg) * EARTH_RADIUS_M
    dlon = math.remainder(lon_deg - lon0_deg, 360.0)
    east = math.radians(dlon) * EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))
    return north, east, alt0_m - alt_m
