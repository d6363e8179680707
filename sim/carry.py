"""The hands that carry the vehicle from the ground up to a toss, as the sensors see it.

A vehicle switched on where it stands starts its estimation there, at rest
on the ground; someone then lifts it to the height of the toss and turns it
to the attitude it leaves the hands with, and throws.  :class:`Carry` is
that person: from rest on the ground (for ``rest_s``) it lifts the vehicle
straight up by ``climb_m`` in ``lift_s`` and, in the last ``turn_s`` of
the lift, turns it from level (at the ground's heading) to the toss
attitude about one axis, each on a minimum-jerk profile
``s = 10 u^3 - 15 u^4 + 6 u^5`` of its own ``u`` (zero velocity and
acceleration at both ends), and holds it there.  While it
holds the vehicle the IMU sees the carried attitude, body rate and the
specific force ``R^T (a + g e3)`` of the carried motion, the range finder
the carried height (:meth:`Carry.held`); the plant itself rests on the
ground with its motors off, as :class:`sim.bench.CalibrationBench` does.
The throw is :meth:`sim.world.World.place`: the vehicle is then in the toss
state (the rates the throw gives it).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .rotations import quat_axis_angle, quat_conjugate, quat_multiply, quat_to_rotmat

__all__ = ["Carry"]


def _min_jerk(t: float, duration: float) -> tuple[float, float, float]:
    """``(s, ds/dt, d2s/dt2)`` of the minimum-jerk profile from 0 to 1 over ``[0, duration]`` at ``t``."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t >= duration:
        return 1.0, 0.0, 0.0
    u = t / duration
    return (u**3 * (10.0 - 15.0 * u + 6.0 * u * u), 30.0 * u * u * (1.0 - u) ** 2 / duration,
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / duration**2)  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Carry:
    """From rest at ``ground_m`` (K0, z up) to ``climb_m`` above it at attitude ``quaternion_to``.

    Attributes
    ----------
    ground_m : (3,) the vehicle's resting position, K0, m.
    quaternion_from, quaternion_to : (4,) w, x, y, z, body FLU to K0: resting and toss attitude.
    climb_m : float
        How far the hands lift the vehicle (K0 z), m.
    rest_s, lift_s, turn_s : float
        Time at rest before the lift, the lift's duration, and the turn's (the end of the lift), s.
    gravity_m_s2 : float
    """

    ground_m: tuple[float, float, float]
    quaternion_from: tuple[float, float, float, float]
    quaternion_to: tuple[float, float, float, float]
    climb_m: float
    rest_s: float = 1.0
    lift_s: float = 2.0
    turn_s: float = 0.5
    gravity_m_s2: float = 9.81

    def __post_init__(self):
        for name in ("climb_m", "rest_s", "lift_s", "turn_s", "gravity_m_s2"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {v!r}")
        if self.lift_s <= 0:
            raise ValueError(f"lift_s: must be > 0, got {self.lift_s!r}")
        if not 0 < self.turn_s <= self.lift_s:
            raise ValueError(f"turn_s: must be > 0 and <= lift_s ({self.lift_s}), got {self.turn_s!r}")
        for name in ("quaternion_from", "quaternion_to"):
            q = np.asarray(getattr(self, name), dtype=float)
            if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 0.5:
                raise ValueError(f"{name}: must be a quaternion (4 finite numbers), got {getattr(self, name)!r}")
            object.__setattr__(self, name, tuple(float(c) for c in q / np.linalg.norm(q)))

    @property
    def duration_s(self) -> float:
        """From the start until the vehicle is at the toss state (rest and lift), s."""
        return self.rest_s + self.lift_s

    def state_at(self, time_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(position_m, velocity_m_s, quaternion, omega_rad_s (body), specific_force_m_s2 (body))`` at ``time_s``."""
        s, ds, dds = _min_jerk(time_s - self.rest_s, self.lift_s)
        a, da, _ = _min_jerk(time_s - self.rest_s - (self.lift_s - self.turn_s), self.turn_s)
        q0 = np.asarray(self.quaternion_from)
        axis, angle = quat_axis_angle(quat_multiply(quat_conjugate(q0), np.asarray(self.quaternion_to)))  # body frame
        half = 0.5 * angle * a
        q = quat_multiply(q0, np.concatenate(([math.cos(half)], math.sin(half) * axis)))
        omega = axis * angle * da  # a turn about a body-fixed axis: the body rate is along it
        position = np.asarray(self.ground_m, dtype=float) + np.array([0.0, 0.0, self.climb_m * s])
        velocity = np.array([0.0, 0.0, self.climb_m * ds])
        accel = np.array([0.0, 0.0, self.climb_m * dds])
        force = quat_to_rotmat(q).T @ (accel + np.array([0.0, 0.0, self.gravity_m_s2]))
        return position, velocity, q, omega, force

    def held(self, truth):
        """``truth`` (the plant resting on the ground) as the sensors see it while the hands carry the vehicle."""
        position, velocity, q, omega, force = self.state_at(truth.time_s)
        return dataclasses.replace(truth, position_m=position, velocity_m_s=velocity, quaternion=q,
                                   omega_rad_s=omega, specific_force_m_s2=force,
                                   on_ground=truth.time_s <= self.rest_s)  # fmt: skip
