"""The conditions a recovery sweep is flown in: the plant's error from the model, and the wind.

The onboard estimator and controllers always keep the nominal vehicle (the
model); each condition changes only the simulated plant
(:mod:`sim.plant_error`) or its environment (a mean wind from the south with
turbulence of 0.2 times its speed, as ``quad-sim fly --wind``).  A sweep
flies every condition of ``plant_errors × winds_m_s``; the nominal condition
(``none``, 0 m/s) is left out of a trial's grid point, so the trial ids of
sweeps flown before conditions existed still hold.
"""

from __future__ import annotations

import math

from sim.plant_error import parse_plant_error

__all__ = ["NOMINAL", "check_conditions", "condition_of", "condition_point", "describe", "summary_fields"]

NOMINAL = ("none", 0.0)


def check_conditions(plant_errors, winds_m_s) -> tuple[tuple[str, ...], tuple[float, ...]]:
    """The canonical, de-duplicated plant-error specs and winds; ValueError naming ``--plant-error``/``--wind``."""
    specs = []
    for text in plant_errors:
        try:
            specs.append(parse_plant_error(text).spec())
        except ValueError as err:
            raise ValueError(f"--plant-error: {str(err).removeprefix('plant_error: ')}") from None
    if not specs:
        raise ValueError("--plant-error: at least one")
    winds = []
    for w in winds_m_s:
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not (math.isfinite(w) and abs(w) <= 30.0):
            raise ValueError(f"--wind: each wind must lie within [-30, 30] m/s (negative: from the north), got {w!r}")
        winds.append(float(w) + 0.0)
    if not winds:
        raise ValueError("--wind: at least one")
    return tuple(dict.fromkeys(specs)), tuple(dict.fromkeys(winds))


def condition_point(plant_error: str, wind_m_s: float) -> dict:
    """What a trial's grid point records of its condition: only what differs from the nominal one."""
    point = {}
    if plant_error != NOMINAL[0]:
        point["plant_error"] = plant_error
    if wind_m_s != NOMINAL[1]:
        point["wind_m_s"] = wind_m_s
    return point


def condition_of(coords: dict) -> tuple[str, float]:
    """``(plant_error, wind_m_s)`` of a trial's grid point."""
    return coords.get("plant_error", NOMINAL[0]), coords.get("wind_m_s", NOMINAL[1])


def describe(plant_error: str, wind_m_s: float) -> str:
    """A condition in a few words: ``nominal``, ``mass=+0.2``, ``wind 3 m/s``, ``thrust=-0.2, wind 6 m/s``."""
    words = [] if plant_error == NOMINAL[0] else [plant_error]
    if wind_m_s != NOMINAL[1]:
        words.append(f"wind {wind_m_s:g} m/s")
    return ", ".join(words) or "nominal"


def summary_fields(plant_error: str, wind_m_s: float) -> dict:
    """The condition as a summary row records it: the spec, the plant's factors on the model, the wind."""
    return {"plant_error": plant_error, "plant_error_factors": parse_plant_error(plant_error).factors(),
            "wind_m_s": wind_m_s}  # fmt: skip
