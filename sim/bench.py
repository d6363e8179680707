"""The calibration bench: the hands that turn the vehicle while the autopilot calibrates.

PX4's accelerometer and magnetometer calibrations ask a person to hold the
vehicle still on each of its six sides (and, for the magnetometer, to turn
it about the vertical on each); PX4 tells them which sides are left in its
``[cal]`` STATUSTEXTs.  ArduPilot's SITL has a calibration vehicle model
for the same job; this is ours.  :class:`CalibrationBench` reads the texts
a person reads (:meth:`CalibrationBench.hear`), turns the vehicle to the
first pending side in `TURN_S`, holds it there, spins it about the vertical
at `SPIN_RAD_S` when told to rotate, and puts it back level when the
calibration ends.  While it holds the vehicle, the IMU sees the bench's
attitude, rate and the specific force of a body at rest in it
(:meth:`CalibrationBench.held`); the plant itself stays on the ground.

The sides are PX4's (``detect_orientation_str``): the body axis that points
up, in FRD terms: back = tail down (x up), front = nose down, left = left
side down (y up), right, up = upside down, down = right side up.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np

from .rotations import quat_axis_angle as _axis_angle
from .rotations import quat_conjugate as _conj
from .rotations import quat_multiply, quat_to_rotmat

__all__ = ["SIDES", "CalibrationBench", "side_quaternion"]

TURN_S = 1.0  # from one side to the next (or back to level)
SPIN_RAD_S = math.radians(90.0)  # the turn about the vertical a magnetometer calibration asks for

#: PX4's side names, and for each the FLU body vector that points up when the vehicle rests on it.
SIDES: dict[str, tuple[float, float, float]] = {
    "back": (1.0, 0.0, 0.0),  # tail down: FRD accel (+g, 0, 0)
    "front": (-1.0, 0.0, 0.0),  # nose down
    "left": (0.0, -1.0, 0.0),  # left side down: FRD accel (0, +g, 0), FLU y = -FRD y
    "right": (0.0, 1.0, 0.0),
    "up": (0.0, 0.0, -1.0),  # upside down
    "down": (0.0, 0.0, 1.0),  # right side up (level)
}

_PENDING = re.compile(r"^\[cal\] pending:((?: \w+)+)\s*$")
_ENDED = ("[cal] calibration done", "[cal] calibration failed", "[cal] calibration cancelled")


def side_quaternion(side: str) -> np.ndarray:
    """The attitude (w, x, y, z, body FLU to K0 z-up, heading north) of the vehicle resting on ``side``."""
    if side not in SIDES:
        raise ValueError(f"side: must be one of {', '.join(SIDES)}, got {side!r}")
    up = np.array(SIDES[side])
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(up, z)
    if np.linalg.norm(axis) < 1e-9:  # up or down: a roll of pi, or nothing
        return np.array([1.0, 0.0, 0.0, 0.0]) if up[2] > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    axis /= np.linalg.norm(axis)
    angle = math.acos(float(np.clip(up @ z, -1.0, 1.0)))
    return np.concatenate(([math.cos(angle / 2)], math.sin(angle / 2) * axis))


class CalibrationBench:
    """Turns the vehicle to the sides a calibration asks for (see the module docstring).

    Parameters
    ----------
    gravity_m_s2 : float
        g, for the specific force of the held vehicle.
    """

    def __init__(self, gravity_m_s2: float):
        if not (math.isfinite(gravity_m_s2) and gravity_m_s2 > 0):
            raise ValueError(f"gravity_m_s2: must be > 0, got {gravity_m_s2!r}")
        self._g = float(gravity_m_s2)
        self._q_from: np.ndarray | None = None  # the turn in progress: from, to, start time
        self._q_to = np.array([1.0, 0.0, 0.0, 0.0])
        self._t0 = 0.0
        self._spin_from_s: float | None = None  # spinning about the vertical since
        self._releasing = False
        self.holding = False
        self.sides_turned: list[str] = []  # every side the bench turned to, in order

    def hear(self, text: str, time_s: float) -> None:
        """A calibration text, as the person at the bench reads it."""
        m = _PENDING.match(text)
        if m:
            side = m.group(1).split()[0]
            if side in SIDES:
                self._turn_to(side_quaternion(side), time_s)
                self.sides_turned.append(side)
                self._releasing = False
        elif text.startswith("[cal] Rotate vehicle"):
            if self.holding and self._spin_from_s is None:
                self._spin_from_s = time_s
        elif text.startswith("[cal]") and text.endswith("side done, rotate to a different side"):
            self._stop_spin(time_s)
        elif text.startswith(_ENDED) and self.holding:
            self._stop_spin(time_s)
            self._turn_to(np.array([1.0, 0.0, 0.0, 0.0]), time_s)
            self._releasing = True

    def _turn_to(self, q: np.ndarray, time_s: float) -> None:
        now = self._attitude(time_s)[0] if self.holding else np.array([1.0, 0.0, 0.0, 0.0])
        self._stop_spin(time_s)
        self._q_from, self._q_to, self._t0 = now, q, time_s
        self.holding = True

    def _stop_spin(self, time_s: float) -> None:
        if self._spin_from_s is not None:
            self._q_to = self._attitude(time_s)[0]
            self._q_from = None
            self._spin_from_s = None

    def _attitude(self, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The bench's attitude and body rate (FLU, rad/s) at ``time_s``."""
        if self._q_from is not None:
            s = (time_s - self._t0) / TURN_S
            if s < 1.0:
                axis, angle = _axis_angle(quat_multiply(_conj(self._q_from), self._q_to))  # body-frame turn
                half = 0.5 * angle * max(s, 0.0)
                q = quat_multiply(self._q_from, np.concatenate(([math.cos(half)], math.sin(half) * axis)))
                return q, axis * angle / TURN_S
            self._q_from = None
        if self._spin_from_s is not None:
            psi = SPIN_RAD_S * (time_s - self._spin_from_s)
            qz = np.array([math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2)])
            q = quat_multiply(qz, self._q_to)
            return q, quat_to_rotmat(q).T @ np.array([0.0, 0.0, SPIN_RAD_S])
        return self._q_to, np.zeros(3)

    def held(self, truth):
        """``truth`` as the IMU sees it while the bench holds the vehicle (``truth`` itself when it does not)."""
        if not self.holding:
            return truth
        q, omega = self._attitude(truth.time_s)
        if self._releasing and self._q_from is None:
            self.holding = self._releasing = False
            return truth
        force = quat_to_rotmat(q).T @ np.array([0.0, 0.0, self._g])  # at rest: the push of the hands, up
        # relative to the vehicle's own heading on the ground (its truth there is a pure yaw)
        q = quat_multiply(np.asarray(truth.quaternion, dtype=float), q)
        return dataclasses.replace(truth, quaternion=q, omega_rad_s=omega, specific_force_m_s2=force)
