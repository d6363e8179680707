"""Tilt-compensated collective thrust: the vertical component of the thrust held at what the law asked for.

A controller designed at hover asks for a vertical force ``m g + u_1``; tilted
by roll ``phi`` and pitch ``theta`` the rotors' thrust ``U`` gives only
``U cos phi cos theta`` of it.  Dividing by ``c = max(cos phi cos theta,
c_min)`` restores it up to ``acos(c_min)`` of tilt (78 deg for the default
0.2); beyond, and upside down, the division is capped rather than blowing up
or changing sign.  The SDRE's vertical-thrust input is this collective, and
the LQR/LQG can have it too (``LqrController(tilt_compensation=True)``) so
that the baselines differ in their feedback, not in this one line.
"""

from __future__ import annotations

import math

__all__ = ["DEFAULT_TILT_COS_MIN", "tilt_compensated_collective_n"]

DEFAULT_TILT_COS_MIN = 0.2


def tilt_compensated_collective_n(vertical_force_n: float, roll_rad: float, pitch_rad: float,
                                  tilt_cos_min: float = DEFAULT_TILT_COS_MIN) -> float:  # fmt: skip
    """``U = vertical_force_n / max(cos(roll) cos(pitch), tilt_cos_min)``, N."""
    return vertical_force_n / max(math.cos(roll_rad) * math.cos(pitch_rad), tilt_cos_min)
