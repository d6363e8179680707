"""The z-up <-> NED/FRD conversion, the one place it happens."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim import frames
from sim.rotations import euler_to_quat, quat_to_euler, quat_to_rotmat

angle = st.floats(-math.pi, math.pi)
small_pitch = st.floats(-1.5, 1.5)


def test_vectors():
    assert np.allclose(frames.zup_to_ned([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])
    assert np.allclose(frames.ned_to_zup([1.0, -2.0, -3.0]), [1.0, 2.0, 3.0])
    # up in K0 is -down in NED; left in FLU is -right in FRD
    assert np.allclose(frames.zup_to_ned([0, 0, 1]), [0, 0, -1])
    assert np.allclose(frames.flu_to_frd([0, 1, 0]), [0, -1, 0])


def test_nose_down_pitch_in_paper_is_negative_pitch_in_ned():
    # paper: positive theta about +y (left) tips the nose down, v_x' = g theta > 0
    r = quat_to_rotmat(euler_to_quat(0.0, 0.2, 0.0))
    nose = r @ np.array([1.0, 0.0, 0.0])
    assert nose[2] < 0  # nose points below the horizon (z up)
    roll, pitch, yaw = frames.euler_zup_to_ned(0.0, 0.2, 0.0)
    assert pitch == -0.2  # NED pitch is positive nose-up


@given(angle, small_pitch, angle)
def test_rotation_matrix_and_quaternion_and_euler_agree(roll, pitch, yaw):
    q = euler_to_quat(roll, pitch, yaw)
    r_ned = frames.rotation_zup_to_ned(quat_to_rotmat(q))
    q_ned = frames.quaternion_zup_to_ned(q)
    assert np.allclose(quat_to_rotmat(q_ned), r_ned, atol=1e-12)
    e_ned = frames.euler_zup_to_ned(roll, pitch, yaw)
    assert np.allclose(quat_to_rotmat(euler_to_quat(*e_ned)), r_ned, atol=1e-9)
    # a body vector mapped either way gives the same NED vector
    v_flu = np.array([0.3, -1.2, 2.0])
    assert np.allclose(r_ned @ frames.flu_to_frd(v_flu), frames.zup_to_ned(quat_to_rotmat(q) @ v_flu))


@given(angle, small_pitch, angle)
def test_round_trips(roll, pitch, yaw):
    back = frames.euler_ned_to_zup(*frames.euler_zup_to_ned(roll, pitch, yaw))
    assert np.allclose(back[:2], (roll, pitch))
    assert abs(frames.wrap_pi(back[2] - yaw)) < 1e-12
    q = euler_to_quat(roll, pitch, yaw)
    assert np.allclose(frames.quaternion_ned_to_zup(frames.quaternion_zup_to_ned(q)), q)
    e = quat_to_euler(q)
    assert np.allclose(e[:2], (roll, pitch), atol=1e-9)
    assert abs(frames.wrap_pi(e[2] - yaw)) < 1e-9


@given(st.floats(-100, 100))
def test_wrap_pi(a):
    w = frames.wrap_pi(a)
    assert -math.pi < w <= math.pi
    assert abs(math.remainder(w - a, 2 * math.pi)) < 1e-9


@given(st.floats(-5000, 5000), st.floats(-5000, 5000), st.floats(-100, 100), st.floats(-80, 80), st.floats(-180, 180))
def test_geodetic_round_trip(n, e, d, lat0, lon0):
    lat, lon, alt = frames.ned_to_geodetic(n, e, d, lat0, lon0, 100.0)
    assert -180.0 <= lon <= 180.0
    back = frames.geodetic_to_ned(lat, lon, alt, lat0, lon0, 100.0)
    assert np.allclose(back, (n, e, d), atol=1e-6)


def test_geodetic_scale():
    # one degree of latitude is about 111.3 km
    lat, _, _ = frames.ned_to_geodetic(111_319.49, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert lat == pytest.approx(1.0, abs=1e-6)


def test_euler_rows_match_the_scalar_conversion_bit_for_bit():
    rng = np.random.default_rng(4)
    rows = rng.uniform(-7.0, 7.0, size=(200, 3))
    rows[0] = (0.0, 0.0, math.pi)  # the wrap's edges
    rows[1] = (0.0, 0.0, -math.pi)
    got = frames.euler_rows_zup_to_ned(rows)
    want = np.array([frames.euler_zup_to_ned(*r) for r in rows])
    assert np.array_equal(got, want)


any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)


@given(st.tuples(any_float, any_float, any_float), st.tuples(any_float, any_float, any_float, any_float))
def test_float_conversions_give_the_array_conversions_numbers_bit_for_bit(v, q):
    """The telemetry's float path (no arrays) packs the same bytes as the array path, NaN signs and -0 included."""
    assert np.array(frames.zup_to_ned_xyz(*v)).tobytes() == frames.zup_to_ned(v).tobytes()
    assert np.array(frames.flu_to_frd_xyz(*v)).tobytes() == frames.flu_to_frd(v).tobytes()
    assert np.array(frames.quaternion_zup_to_ned_wxyz(*q)).tobytes() == frames.quaternion_zup_to_ned(q).tobytes()
