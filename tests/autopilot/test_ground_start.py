"""``--estimator-start ground``: estimation from rest on the ground, carried up to the toss by hands, then thrown.

The hands' kinematics (:class:`sim.carry.Carry`) are checked against their own
integrals; a ground-start flight begins at the same plant state as the
true-state start, with the estimate the carry left (not the truth); the spec
parses, and bad ones are refused naming the option.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from autopilot.sitl.cli import quad_sim_main
from autopilot.sitl.estimator_start import EstimatorStart, parse_estimator_start
from autopilot.sitl.ground_start import carry_duration_s
from autopilot.sitl.headless import FlightCase, fly_prepared, prepare
from sim.carry import Carry
from sim.environment import Toss
from sim.rotations import euler_to_quat, quat_to_euler, quat_to_rotmat


def test_ground_specs_parse_to_their_canonical_form():
    g = parse_estimator_start(" GROUND ")
    assert g == EstimatorStart(ground=True) and g.spec() == "ground" and not g.is_truth
    s = parse_estimator_start("ground:lift_s=3:gyro_bias=unlearnt:turn_s=1:rest_s=0.5")
    assert (s.rest_s, s.lift_s, s.turn_s, s.gyro_bias) == (0.5, 3.0, 1.0, "unlearnt")
    assert s.spec() == "ground:rest_s=0.5:lift_s=3:turn_s=1:gyro_bias=unlearnt" and parse_estimator_start(s.spec()) == s
    assert carry_duration_s(g, 500.0) == 3.0


@pytest.mark.parametrize(
    ("text", "words"),
    [("ground:", "KEY=VALUE"), ("ground:roll_deg=5", "unknown key 'roll_deg'"), ("error:lift_s=3", "unknown key"),
     ("ground:lift_s=0", "lift_s must be a number within [0.1, 60]"), ("ground:rest_s=-1", "rest_s"),
     ("ground:lift_s=1:turn_s=2", "turn_s (2) must not exceed lift_s (1)"), ("grounded", "truth or error")],
)  # fmt: skip
def test_bad_ground_specs_are_refused_with_the_reason(text, words):
    with pytest.raises(ValueError, match="estimator_start") as exc:
        parse_estimator_start(text)
    assert words in str(exc.value)


def test_the_carry_s_rates_and_velocity_integrate_to_its_attitude_and_height():
    q_to = euler_to_quat(math.radians(50.0), math.radians(-20.0), math.radians(30.0))
    hands = Carry(ground_m=(0.0, 0.0, 0.05), quaternion_from=tuple(euler_to_quat(0.0, 0.0, math.radians(30.0))),
                  quaternion_to=tuple(q_to), climb_m=1.95, rest_s=1.0, lift_s=2.0, turn_s=0.7)  # fmt: skip
    dt = 1e-4
    q = np.array(hands.quaternion_from)
    z, vz = 0.05, 0.0
    for k in range(int(round(3.5 / dt))):  # integrate the body rate and the specific force the IMU would see
        t = (k + 0.5) * dt
        _, _, qm, w, f = hands.state_at(t)
        rot = quat_to_rotmat(qm)
        vz += ((rot @ f)[2] - hands.gravity_m_s2) * dt
        z += vz * dt
        dq = 0.5 * np.array([-q[1:] @ w, *(q[0] * w + np.cross(q[1:], w))])
        q = q + dq * dt
        q /= np.linalg.norm(q)
    position, velocity, q_end, w_end, f_end = hands.state_at(3.5)
    assert position[2] == pytest.approx(2.0) and z == pytest.approx(2.0, abs=1e-3) and abs(vz) < 1e-3
    np.testing.assert_allclose(quat_to_euler(q), quat_to_euler(q_to), atol=1e-4)
    np.testing.assert_allclose(q_end, q_to, atol=1e-12)
    np.testing.assert_array_equal(hands.state_at(2.3)[2], hands.quaternion_from)  # level until the turn
    assert np.all(w_end == 0.0) and np.all(velocity == 0.0)
    np.testing.assert_allclose(f_end, quat_to_rotmat(q_to).T @ [0.0, 0.0, hands.gravity_m_s2], atol=1e-12)  # at rest


def test_a_ground_start_throws_the_true_start_s_plant_state_with_the_carry_s_estimate(vehicle):
    kw = dict(controller="lqg", roll0_deg=50.0, rates0_rad_s=(1.0, 0.0, 0.0), alt0_m=2.0, seed=4)
    world_t, onboard_t, _ = prepare(FlightCase(**kw), vehicle, vehicle)
    world_g, onboard_g, _ = prepare(FlightCase(**kw, estimator_start="ground"), vehicle, vehicle)
    assert world_t.time_s == 0.0 and world_g.time_s == pytest.approx(3.0)
    a, b = world_t.plant.state_vector, world_g.plant.state_vector
    np.testing.assert_allclose(b[:13], a[:13], atol=1e-12)  # position, velocity, attitude, rates: the same throw
    x_true, x_est = world_g.truth.euler_state(), onboard_g.estimator.x[:12]
    np.testing.assert_array_equal(onboard_t.estimator.x[:12], x_true)  # the true start: the truth
    assert not np.array_equal(x_est, x_true)  # the ground start: what the filter made of the carry
    assert abs(math.degrees(x_est[6] - x_true[6])) < 10.0  # it followed the carry's turn to 50 deg
    # tilted beyond the range finder's cone at the end of the lift, the filter (its prediction: the idle hover
    # wrench, no acceleration) has no height reading there
    assert onboard_g.estimator.estimate.counters.counts["ultrasonic"].get("beyond_cone", 0) > 0
    _, level, _ = prepare(FlightCase(**{**kw, "roll0_deg": 0.0, "rates0_rad_s": (0.0, 0.0, 0.0)},
                                     estimator_start="ground"), vehicle, vehicle)  # fmt: skip
    assert abs(level.estimator.x[2] - 2.0) < 0.05  # carried level, the range finder gives the height back
    assert onboard_g.estimator_name == onboard_t.estimator_name


def test_quad_sim_fly_records_the_ground_start_and_refuses_it_on_the_true_state(capsys):
    code = quad_sim_main(["fly", "--controller", "lqg", "--roll0", "20", "--duration", "1", "--estimator-start",
                          "ground:lift_s=1.5", "--json"])  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert code in (0, 1) and out["case"]["estimator_start"] == "ground:lift_s=1.5"
    assert out["simulated_s"] == pytest.approx(1.0)  # the flight counts from the throw
    assert out["estimator_error_at_start"]["altitude_m"] != 0.0  # what the carry left in the filter
    code = quad_sim_main(["fly", "--controller", "lqg", "--roll0", "20", "--duration", "0.1", "--json"])
    truth_start = json.loads(capsys.readouterr().out)["estimator_error_at_start"]
    assert truth_start == {"altitude_m": 0.0, "vz_m_s": 0.0, "roll_deg": 0.0, "pitch_deg": 0.0, "yaw_deg": 0.0}
    code = quad_sim_main(["fly", "--controller", "sdre", "--estimator", "truth", "--estimator-start", "ground"])
    err = capsys.readouterr().err
    assert code == 2 and "--estimator-start" in err and "true-state estimator" in err and "Traceback" not in err


def test_a_scheduled_toss_counts_from_the_throw_not_from_switch_on(vehicle):
    toss = Toss(time_s=0.5, torque_n_m=(0.2, 0.0, 0.0), duration_s=0.05)
    case = FlightCase(controller="lqg", roll0_deg=10.0, duration_s=1.0, seed=2, estimator_start="ground",
                      tosses=(toss,))  # fmt: skip
    world, onboard, setpoint = prepare(case, vehicle, vehicle)
    assert world.environment.tosses_applied == 0  # not during the 3 s carry, though it is past 0.5 s
    _, trace = fly_prepared(case, world, onboard, setpoint)
    assert world.environment.tosses_applied == 1
    p = trace.true_x[:, 9]
    k = int(np.argmax(np.abs(np.diff(p)) > 0.05))  # the roll rate's first jump: the toss
    assert trace.time_s[k] - trace.time_s[0] == pytest.approx(0.5, abs=0.01)
