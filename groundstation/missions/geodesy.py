"""Local NED items to global ones about a home and back: the flat-earth conversions of `sim.frames`."""

from __future__ import annotations

import math

from groundstation.missions.model import (
    AMSL_FRAMES,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_LOCAL_NED,
    GLOBAL_FRAMES,
    Home,
    Mission,
    MissionItem,
)
from sim.frames import EARTH_RADIUS_M as _EARTH_RADIUS_M
from sim.frames import geodetic_to_ned, ned_to_geodetic

__all__ = ["EARTH_RADIUS_M", "global_to_local", "local_to_global"]


#: Equatorial radius of the WGS-84 ellipsoid, used by the flat-earth conversions
#: :func:`local_to_global` and :func:`global_to_local` (those of :mod:`sim.frames`).
EARTH_RADIUS_M = _EARTH_RADIUS_M


def _resolve_home(mission: Mission, home: Home | None) -> Home:
    home = home if home is not None else mission.home
    if home is None:
        raise ValueError("a home position is needed: pass home= or set mission.home")
    if not (math.isfinite(home.latitude_deg) and math.isfinite(home.longitude_deg) and math.isfinite(home.altitude_m)):
        raise ValueError(f"home must be finite, got {home}")
    if abs(home.latitude_deg) >= 89.0:
        raise ValueError(f"flat-earth conversion is not usable near the poles (home latitude {home.latitude_deg})")
    return home


def local_to_global(mission: Mission, home: Home | None = None) -> Mission:
    """Convert ``MAV_FRAME_LOCAL_NED`` items to ``MAV_FRAME_GLOBAL_RELATIVE_ALT``.

    Parameters
    ----------
    mission : Mission
        The mission; only positional items in ``MAV_FRAME_LOCAL_NED`` are
        converted, the others are kept as they are.
    home : Home, optional
        Origin of the local frame (default ``mission.home``).

    Returns
    -------
    Mission
        With ``home`` as its home.

    Raises
    ------
    ValueError
        Without a home, or with one within 1 degree of a pole.

    Notes
    -----
    Flat-earth (equirectangular) approximation about home on a sphere of
    radius :data:`EARTH_RADIUS_M` (:func:`sim.ned_to_geodetic`)::

        lat = lat0 + degrees(north / R)
        lon = lon0 + degrees(east / (R cos(lat0)))
        alt_rel = -down

    The error grows with the square of the distance from home: it is below a
    metre within about 10 km at mid latitudes, which is what a quad-rotor
    mission spans.  Longitude is wrapped into [-180, 180].
    """
    home = _resolve_home(mission, home)
    out = []
    for it in mission.items:
        if it.frame == FRAME_LOCAL_NED and it.is_positional:
            lat, lon, _ = ned_to_geodetic(it.x, it.y, 0.0, home.latitude_deg, home.longitude_deg, 0.0)
            it = MissionItem(
                it.command, FRAME_GLOBAL_RELATIVE_ALT, it.param1, it.param2, it.param3, it.param4,
                lat, lon, -it.z, it.autocontinue,
            )  # fmt: skip
        out.append(it)
    return Mission(tuple(out), home)


def global_to_local(mission: Mission, home: Home | None = None) -> Mission:
    """Convert global-frame positional items to ``MAV_FRAME_LOCAL_NED``.

    Parameters
    ----------
    mission : Mission
        The mission; positional items in ``GLOBAL_RELATIVE_ALT`` (and its
        ``_INT`` variant) and ``GLOBAL`` are converted, the others are kept.
    home : Home, optional
        Origin of the local frame (default ``mission.home``).

    Returns
    -------
    Mission
        With ``home`` as its home.

    Raises
    ------
    ValueError
        Without a home, or with one within 1 degree of a pole.

    Notes
    -----
    The inverse of :func:`local_to_global` (:func:`sim.geodetic_to_ned`)::

        north = radians(lat - lat0) R
        east = radians(lon - lon0) R cos(lat0)
        down = -alt_rel      (or home altitude - alt for MAV_FRAME_GLOBAL, _INT)

    The longitude difference is wrapped into [-180, 180) first.
    """
    home = _resolve_home(mission, home)
    out = []
    for it in mission.items:
        if it.frame in GLOBAL_FRAMES and it.is_positional:
            origin_alt = home.altitude_m if it.frame in AMSL_FRAMES else 0.0  # AMSL, or above home
            north, east, down = geodetic_to_ned(it.x, it.y, it.z, home.latitude_deg, home.longitude_deg,
                                                       origin_alt)  # fmt: skip
            it = MissionItem(
                it.command, FRAME_LOCAL_NED, it.param1, it.param2, it.param3, it.param4,
                north, east, down, it.autocontinue,
            )  # fmt: skip
        out.append(it)
    return Mission(tuple(out), home)
