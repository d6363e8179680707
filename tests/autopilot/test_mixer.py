"""The mixer: exact allocation, limits always held, roll/pitch before collective before yaw."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.control.mixer import Mixer, MixerResult
from sim.params import load_vehicle

VEHICLE = load_vehicle("default")
MIXER = Mixer(VEHICLE)
S_MIN, S_MAX = MIXER.speed_min_rad_s**2, MIXER.speed_max_rad_s**2
BOUND = MIXER.wrench_bound
MG = MIXER.hover_thrust_n

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
finite = st.floats(min_value=-1e9, max_value=1e9, allow_nan=False, allow_infinity=False)
# demands of a plausible size: up to 3x what the rotors can give in each component
plausible = st.tuples(*(st.floats(min_value=-3 * b, max_value=3 * b) for b in BOUND))
inside_speeds = st.tuples(
    *(st.floats(min_value=MIXER.speed_min_rad_s + 1e-6, max_value=MIXER.speed_max_rad_s - 1e-6) for _ in range(4))
)


def _check_limits(out: MixerResult):
    o = out.rotor_speed_rad_s
    assert o.shape == (4,)
    assert np.all(np.isfinite(o))
    assert np.all(o >= MIXER.speed_min_rad_s) and np.all(o <= MIXER.speed_max_rad_s)
    assert np.all(np.isfinite(out.wrench_applied))
    np.testing.assert_allclose(out.wrench_applied, MIXER.rotor_speed_to_wrench(o), rtol=1e-9, atol=1e-12)


@settings(max_examples=400, deadline=None)
@given(st.tuples(any_float, any_float, any_float, any_float))
def test_outputs_always_within_limits_and_finite(w):
    out = MIXER.mix(w)
    _check_limits(out)
    if not all(math.isfinite(c) for c in w):
        assert out.saturated


@settings(max_examples=300, deadline=None)
@given(st.tuples(finite, finite, finite, finite))
def test_huge_finite_demands_within_limits(w):
    _check_limits(MIXER.mix(w))


@settings(max_examples=300, deadline=None)
@given(inside_speeds)
def test_unsaturated_demands_are_reproduced_exactly(speeds):
    speeds = np.array(speeds)
    w = MIXER.rotor_speed_to_wrench(speeds)
    out = MIXER.mix(w)
    assert not out.saturated
    np.testing.assert_allclose(out.rotor_speed_rad_s, speeds, rtol=1e-9)
    np.testing.assert_allclose(out.wrench_applied, w, rtol=1e-9, atol=1e-12 * BOUND.max())
    assert out.yaw_scale == 1.0 and out.roll_pitch_scale == 1.0 and out.collective_shift_n == 0.0


def _roll_pitch_feasible(w) -> bool:
    s_rp = MIXER.allocation_inv[:, 1:3] @ np.asarray(w[1:3])
    return s_rp.max() - s_rp.min() <= (S_MAX - S_MIN) * (1 - 1e-9)


@settings(max_examples=500, deadline=None)
@given(plausible)
def test_roll_pitch_kept_whenever_feasible(w):
    out = MIXER.mix(w)
    _check_limits(out)
    if _roll_pitch_feasible(w):
        np.testing.assert_allclose(out.wrench_applied[1:3], w[1:3], rtol=1e-9, atol=1e-9 * BOUND[1])
        assert out.roll_pitch_scale == 1.0


@settings(max_examples=500, deadline=None)
@given(plausible)
def test_collective_yields_only_to_roll_pitch_and_yaw_goes_first(w):
    """With roll/pitch feasible, the collective is the demand clipped to what roll/pitch allow (yaw does not move it).

    A demand that fits whole is applied whole, even where roll/pitch alone would clip the collective (yaw can
    pull the rotor that roll/pitch push over its limit back inside: w = (10, 0.75, 0, 0.0625) N, N m).
    """
    out = MIXER.mix(w)
    if not _roll_pitch_feasible(w):
        return
    whole = MIXER.allocation_inv @ np.asarray(w)
    if np.all((whole >= S_MIN) & (whole <= S_MAX)):
        np.testing.assert_allclose(out.wrench_applied, w, rtol=1e-9, atol=1e-9 * BOUND.max())
        return
    s_rp = MIXER.allocation_inv[:, 1:3] @ np.asarray(w[1:3])
    col = MIXER.allocation_inv[:, 0]
    low = np.max((S_MIN - s_rp) / col)
    high = np.min((S_MAX - s_rp) / col)
    expected_u = min(max(w[0], low), high)
    assert out.wrench_applied[0] == pytest.approx(expected_u, rel=1e-9, abs=1e-9 * BOUND[0])
    # yaw is scaled, never reversed nor amplified
    assert 0.0 <= out.yaw_scale <= 1.0
    assert out.wrench_applied[3] == pytest.approx(out.yaw_scale * w[3], rel=1e-9, abs=1e-9 * BOUND[3])


@settings(max_examples=300, deadline=None)
@given(plausible)
def test_infeasible_roll_pitch_is_scaled_along_its_direction(w):
    if _roll_pitch_feasible(w):
        return
    out = MIXER.mix(w)
    assert out.saturated and out.roll_pitch_scale < 1.0 and out.yaw_scale == 0.0
    applied = out.wrench_applied[1:3]
    np.testing.assert_allclose(applied, out.roll_pitch_scale * np.asarray(w[1:3]), rtol=1e-6, atol=1e-9 * BOUND[1])
    # and it is the largest that fits: the rotors span their whole range
    s = out.rotor_speed_rad_s**2
    assert s.max() - s.min() == pytest.approx(S_MAX - S_MIN, rel=1e-6)


def test_yaw_given_up_before_collective_at_full_thrust():
    out = MIXER.mix([BOUND[0], 0.0, 0.0, 0.1])
    assert out.saturated
    assert out.wrench_applied[0] == pytest.approx(BOUND[0])
    assert out.wrench_applied[3] == pytest.approx(0.0, abs=1e-12)


def test_collective_shifted_to_make_room_for_roll():
    # near-idle collective with a large roll torque: collective goes up, roll kept
    out = MIXER.mix([0.5, 0.6, 0.0, 0.0])
    assert out.saturated and out.collective_shift_n > 0
    assert out.wrench_applied[1] == pytest.approx(0.6)


def test_nan_demand_gives_hover_and_flags_saturation():
    out = MIXER.mix([math.nan, math.nan, math.nan, math.nan])
    assert out.saturated
    np.testing.assert_allclose(out.rotor_speed_rad_s, VEHICLE.hover_rotor_speed_rad_s, rtol=1e-12)
    out = MIXER.mix([math.nan, 0.1, 0.0, 0.0])
    assert out.saturated and out.wrench_applied[0] == pytest.approx(MG)
    assert out.wrench_applied[1] == pytest.approx(0.1)


def test_zero_thrust_gives_idle():
    out = MIXER.mix([0.0, 0.0, 0.0, 0.0])
    assert out.saturated
    np.testing.assert_allclose(out.rotor_speed_rad_s, MIXER.speed_min_rad_s)


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match="wrench"):
        MIXER.mix([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="rotor_speed_rad_s"):
        MIXER.rotor_speed_to_wrench([1.0, 2.0])
    with pytest.raises(TypeError, match="vehicle"):
        Mixer("default")


def test_the_demand_array_is_left_alone_and_results_are_fresh():
    w = np.array([math.nan, 5.0, -math.inf, 0.2])
    a = MIXER.mix(w)
    np.testing.assert_array_equal(w, [math.nan, 5.0, -math.inf, 0.2])
    b = MIXER.mix(np.array([MG, 0.0, 0.0, 0.0]))
    assert a.rotor_speed_rad_s is not b.rotor_speed_rad_s and a.wrench_applied is not b.wrench_applied
    assert a.saturated and not b.saturated
    # a strided view and a list give the same as a contiguous array
    w = np.array([MG, 0.05, -0.02, 0.01])
    view = np.stack([w, w], axis=1)[:, 0]
    for other in (MIXER.mix(view), MIXER.mix(list(w))):
        np.testing.assert_array_equal(other.rotor_speed_rad_s, MIXER.mix(w).rotor_speed_rad_s)
