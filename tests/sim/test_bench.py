"""The calibration bench: turns the vehicle to the side a calibration asks for, as the IMU then sees it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.bench import SIDES, TURN_S, CalibrationBench, side_quaternion
from sim.plant import Truth
from sim.rotations import quat_to_rotmat

G = 9.81


def truth(t: float, yaw: float = 0.0) -> Truth:
    z = np.zeros(3)
    return Truth(t, z, z, np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]), z, np.zeros(4), np.zeros(4),
                 np.array([0.0, 0.0, G]), 12.0, 0.0, 1.0, True)  # fmt: skip


@pytest.mark.parametrize("side", list(SIDES))
def test_each_side_puts_its_axis_up(side):
    up_body = quat_to_rotmat(side_quaternion(side)).T @ np.array([0.0, 0.0, 1.0])
    assert np.allclose(up_body, SIDES[side], atol=1e-12)


def test_the_bench_turns_to_the_first_pending_side_holds_it_and_puts_it_back():
    bench = CalibrationBench(G)
    assert bench.held(truth(0.0)).specific_force_m_s2[2] == G and not bench.holding  # nobody holds it
    bench.hear("[cal] pending: left right up down", 1.0)
    mid = bench.held(truth(1.0 + TURN_S / 2))
    assert np.linalg.norm(mid.omega_rad_s) > 1.0  # turning: the gyro sees it
    held = bench.held(truth(1.0 + TURN_S + 0.5, yaw=0.7))
    assert np.allclose(held.specific_force_m_s2, [0.0, -G, 0.0], atol=1e-9)  # left side down: FLU y points down
    assert np.allclose(held.omega_rad_s, 0.0)
    bench.hear("[cal] Rotate vehicle around the detected orientation", 3.0)
    spun = bench.held(truth(4.0))
    assert abs(abs(spun.omega_rad_s @ np.array(SIDES["left"])) - math.radians(90)) < 1e-9  # about the vertical
    assert np.allclose(spun.specific_force_m_s2, [0.0, -G, 0.0], atol=1e-9)
    bench.hear("[cal] calibration done: mag", 5.0)
    bench.held(truth(5.0 + TURN_S / 2))
    t_end = truth(5.0 + TURN_S + 0.01)
    assert bench.held(t_end) is t_end and not bench.holding
    assert bench.sides_turned == ["left"]


def test_bad_side_and_gravity_are_named():
    with pytest.raises(ValueError, match="side"):
        side_quaternion("sideways")
    with pytest.raises(ValueError, match="gravity_m_s2"):
        CalibrationBench(0.0)
