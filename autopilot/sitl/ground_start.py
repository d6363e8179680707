"""The ground start of a headless flight: estimation from rest on the ground, carried up, then the throw.

:func:`carry_to_toss` runs the onboard software idle (motors off, the
estimator told the ground carries the weight, as a vehicle armed for a throw
waits) on the sensors of a vehicle that rests, then is lifted and turned to
the toss attitude by hands (:class:`sim.carry.Carry`), and then places the
plant in the toss state: the throw.  The estimator then holds whatever it
made of the carry, not the true state (``--estimator-start ground``,
:mod:`autopilot.sitl.estimator_start`).
"""

from __future__ import annotations

import numpy as np

from sim.carry import Carry
from sim.plant import POS, QUAT, initial_state

__all__ = ["carry_duration_s", "carry_to_toss", "ground_state"]


def carry_duration_s(start, control_rate_hz: float) -> float:
    """From switch-on to the throw (rest and lift, whole control periods), s: the flight's clock offset."""
    return round((start.rest_s + start.lift_s) * control_rate_hz) / control_rate_hz


def ground_state(vehicle, yaw_rad: float) -> np.ndarray:
    """The plant state at rest on the ground below the toss point, level at the toss's heading, motors off."""
    return initial_state(vehicle, position_m=(0.0, 0.0, None), euler_rad=(0.0, 0.0, yaw_rad))


def carry_to_toss(world, onboard, start, toss_state: np.ndarray, control_rate_hz: float) -> float:
    """Carry the resting vehicle of ``world`` to ``toss_state`` while ``onboard`` estimates idle, then throw.

    Parameters
    ----------
    world : sim.world.World
        Built on :func:`ground_state`; its plant rests on the ground.
    onboard : autopilot.onboard.Onboard
        Its estimator starts at the ground's true state.
    start : autopilot.sitl.estimator_start.EstimatorStart
        A ground start (``rest_s``, ``lift_s``, ``turn_s``).
    toss_state : (N,) plant state vector
        Where the throw leaves the vehicle (position, attitude, rates; rotors at hover speed).
    control_rate_hz : float

    Returns
    -------
    float
        The plant time of the throw, s.
    """
    x = world.plant.state_vector
    toss_state = np.asarray(toss_state, dtype=float)
    ground_q, toss_q = x[QUAT], toss_state[QUAT]
    climb = float(toss_state[POS][2] - x[POS][2])
    hands = Carry(ground_m=tuple(x[POS]), quaternion_from=tuple(ground_q), quaternion_to=tuple(toss_q),
                  climb_m=climb, rest_s=start.rest_s, lift_s=start.lift_s, turn_s=start.turn_s,
                  gravity_m_s2=world.vehicle.environment.gravity_m_s2)  # fmt: skip
    dt = 1.0 / control_rate_hz
    n = int(round(carry_duration_s(start, control_rate_hz) * control_rate_hz))
    off = np.zeros(4)
    world.bench = hands
    readings = None
    try:
        for k in range(n):
            onboard.step(k * dt, readings, None)  # idle: the motors stay off, the estimator runs
            readings = world.advance(off, dt)
    finally:
        world.bench = None
    world.place(toss_state)
    onboard.reset()  # armed at the throw: the integrators start from zero, as on arming
    return world.time_s
