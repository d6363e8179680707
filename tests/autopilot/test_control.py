"""LQR and SDRE controllers: design, SDC factorisation, fallbacks, and closed loop on the full plant.

The closed-loop tests fly the full nonlinear simulator (``sim.plant.Plant`` at
1 kHz, DC motors, rotor limits) with the controller at 500 Hz fed the true
state.  The sweep that measures each controller's largest recoverable roll
is ``benchmarks/recovery_limits.py``, not a test.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.control import (
    Controller,
    LqrController,
    LqrWeights,
    Mixer,
    SdreController,
    Setpoint,
)
from autopilot.control.linearize import allocation_matrix, hover_linearization
from autopilot.control.lqr import (
    GAIN_MODES,
    augmented_hover_model,
    compare_continuous_discrete,
    reduce,
    wrap_angle,
)
from autopilot.control.riccati import RiccatiError
from autopilot.control.sdre import (
    sdc_matrices,
    sdc_matrices_vertical_thrust,
    tilt_scheduled_q,
    vertical_thrust_collective_n,
)
from sim.euler_model import EulerModelParams, euler_model
from sim.params import load_vehicle
from sim.plant import Plant, initial_state

VEHICLE = load_vehicle("default")
PARAMS = EulerModelParams.from_vehicle(VEHICLE)
MG = PARAMS.mass_kg * PARAMS.gravity_m_s2
GEAR_M = VEHICLE.airframe.landing_gear_height_m
CONTROL_HZ = 500
PLANT_HZ = 1000


def heavier(vehicle, factor):
    return vehicle.replace(airframe=dataclasses.replace(vehicle.airframe, mass_kg=vehicle.airframe.mass_kg * factor))


@dataclasses.dataclass
class Flight:
    t: np.ndarray  # (n,) s, at the control samples
    x: np.ndarray  # (n, 12) true state at each sample (before its command)
    cmd: np.ndarray  # (n, 4) rotor commands
    touched_ground: bool
    fallbacks: int


def fly(controller, setpoint, t_end_s, plant_vehicle=VEHICLE, euler_rad=(0.0, 0.0, 0.0), position_m=(0.0, 0.0, 2.0),
        velocity_m_s=(0.0, 0.0, 0.0), switch=None) -> Flight:  # fmt: skip
    """Fly the full plant; ``switch = (time_s, new_controller)`` hands over mid-flight."""
    plant = Plant(
        plant_vehicle,
        rate_hz=PLANT_HZ,
        state=initial_state(plant_vehicle, position_m=position_m, euler_rad=euler_rad, velocity_m_s=velocity_m_s),
    )
    truth = plant.truth()
    n = int(round(t_end_s * CONTROL_HZ))
    sub = PLANT_HZ // CONTROL_HZ
    ts, xs, cmds = np.empty(n), np.empty((n, 12)), np.empty((n, 4))
    touched, fallbacks = False, 0
    for k in range(n):
        t = k / CONTROL_HZ
        if switch is not None and t >= switch[0]:
            switch[1].handover(controller)
            controller, switch = switch[1], None
        x = truth.euler_state()
        out = controller.compute(t, x, setpoint, 1.0 / CONTROL_HZ)
        ts[k], xs[k], cmds[k] = t, x, out.rotor_speed_cmd_rad_s
        fallbacks += out.fallback is not None
        for _ in range(sub):
            truth = plant.step(out.rotor_speed_cmd_rad_s)
            touched |= truth.on_ground or truth.position_m[2] <= GEAR_M + 1e-3
    return Flight(ts, xs, cmds, touched, fallbacks)


def make(kind, vehicle=VEHICLE, **kw):
    return LqrController(vehicle, **kw) if kind == "lqr" else SdreController(vehicle, **kw)


KINDS = ["lqr", "sdre"]


# ---------------------------------------------------------------- weights
def test_bryson_weights_are_one_over_max_squared():
    w = LqrWeights()
    np.testing.assert_allclose(w.q_diagonal, 1.0 / w.state_max**2)
    np.testing.assert_allclose(w.r_diagonal, 1.0 / w.input_max**2)
    assert w.state_max[0] == w.state_max[1] == w.horizontal_position_m
    assert w.state_max[2] == w.altitude_m
    assert w.state_max[6] == w.state_max[7] == w.roll_pitch_rad and w.state_max[8] == w.yaw_rad
    assert w.state_max[12] == w.altitude_integral_m_s
    np.testing.assert_allclose(
        w.input_max, [w.collective_n, w.roll_pitch_torque_n_m, w.roll_pitch_torque_n_m, w.yaw_torque_n_m]
    )
    np.testing.assert_allclose(np.diag(w.Q), w.q_diagonal)
    np.testing.assert_allclose(np.diag(w.R), w.r_diagonal)
    with pytest.raises(dataclasses.FrozenInstanceError):
        w.altitude_m = 1.0


@pytest.mark.parametrize("field", ["altitude_m", "yaw_torque_n_m", "integral_limit_fraction"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "x"])
def test_bad_weight_is_named(field, bad):
    with pytest.raises(ValueError, match=field):
        LqrWeights(**{field: bad})


# ---------------------------------------------------------------- LQR design
@pytest.mark.parametrize("mode", GAIN_MODES)
def test_lqr_closed_loop_is_hurwitz(mode):
    ctrl = LqrController(VEHICLE)
    a, b = augmented_hover_model(PARAMS)
    ar, br, _, _ = reduce(mode, a, b, ctrl.weights.Q, ctrl.weights.R)
    k = ctrl.gain(mode)
    from autopilot.control.lqr import MODE_INPUTS, MODE_STATES

    kr = k[np.ix_(MODE_INPUTS[mode], MODE_STATES[mode])]
    assert np.linalg.eigvals(ar - br @ kr).real.max() < -0.5
    # nothing outside the mode's states and inputs is fed back
    mask = np.ones_like(k, dtype=bool)
    mask[np.ix_(MODE_INPUTS[mode], MODE_STATES[mode])] = False
    assert np.all(k[mask] == 0.0)


def test_altitude_mode_feeds_back_no_horizontal_state():
    k = LqrController(VEHICLE).gain("altitude")
    assert np.all(k[:, [0, 1, 3, 4]] == 0.0)
    assert k[0, 2] > 0 and k[0, 12] > 0  # altitude and its integral drive the collective


def test_continuous_design_is_close_to_dlqr_at_500_hz():
    r = compare_continuous_discrete(VEHICLE, rate_hz=500.0)
    assert r["gain_rel_diff_fro"] < 0.02
    assert r["pole_shift_rel_max"] < 0.05
    assert r["rho_continuous_gain"] < 1.0 and r["rho_discrete_gain"] < 1.0
    slow = compare_continuous_discrete(VEHICLE, rate_hz=100.0)
    assert slow["gain_rel_diff_fro"] > 2 * r["gain_rel_diff_fro"]  # shrinks with the interval


def test_set_weights_recomputes_gains():
    ctrl = LqrController(VEHICLE)
    k0 = ctrl.gain("position")
    ctrl.set_weights(dataclasses.replace(ctrl.weights, altitude_m=0.05))
    k1 = ctrl.gain("position")
    assert k1[0, 2] > k0[0, 2]
    with pytest.raises(TypeError, match="weights"):
        ctrl.set_weights({"altitude_m": 1.0})


def test_controllers_implement_the_protocol():
    for kind in KINDS:
        ctrl = make(kind)
        assert isinstance(ctrl, Controller)
        assert ctrl.name == kind


def test_input_checks_name_the_argument():
    ctrl = LqrController(VEHICLE)
    with pytest.raises(ValueError, match="x_hat"):
        ctrl.compute(0.0, np.zeros(11), Setpoint(), 0.002)
    with pytest.raises(ValueError, match="dt_s"):
        ctrl.compute(0.0, np.zeros(12), Setpoint(), -1.0)
    with pytest.raises(TypeError, match="setpoint"):
        ctrl.compute(0.0, np.zeros(12), "hover", 0.002)
    with pytest.raises(ValueError, match="rate_hz"):
        LqrController(VEHICLE, rate_hz=0.0)
    with pytest.raises(TypeError, match="vehicle"):
        LqrController("default")
    with pytest.raises(TypeError, match="mixer"):
        LqrController(VEHICLE, mixer=object())
    with pytest.raises(ValueError, match="factorization"):
        SdreController(VEHICLE, factorization="quaternion")
    with pytest.raises(TypeError, match="q_of_x"):
        SdreController(VEHICLE, q_of_x=3)


def test_wrap_angle_range():
    for a in np.linspace(-20, 20, 2001):
        w = wrap_angle(a)
        assert -math.pi < w <= math.pi
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)


def test_yaw_error_is_wrapped():
    ctrl = LqrController(VEHICLE)
    x = np.zeros(12)
    x[2] = 1.0
    x[8] = -math.pi + 0.05
    e = ctrl.error(x, Setpoint(mode="altitude", yaw_rad=math.pi - 0.05))
    assert e[8] == pytest.approx(0.1)


def test_error_in_every_setpoint_mode():
    ctrl = LqrController(VEHICLE)
    ctrl.altitude_integral_m_s = 0.03
    x = np.arange(1.0, 13.0) / 10.0
    sp = Setpoint(mode="position", position_m=(0.1, -0.2, 1.0), velocity_m_s=(0.3, 0.0, -0.1), yaw_rad=0.2)
    e = ctrl.error(x, sp)
    np.testing.assert_allclose(e[0:6], x[0:6] - [0.1, -0.2, 1.0, 0.3, 0.0, -0.1])
    np.testing.assert_allclose(e[6:12], [x[6], x[7], x[8] - 0.2, x[9], x[10], x[11]])
    assert e[12] == 0.03
    att = ctrl.error(x, Setpoint(mode="attitude", roll_rad=0.5, pitch_rad=-0.1, yaw_rad=0.0))
    np.testing.assert_allclose(att[6:9], [x[6] - 0.5, x[7] + 0.1, x[8]])
    rate = ctrl.error(x, Setpoint(mode="attitude", yaw_rate_rad_s=0.4))
    assert rate[8] == 0.0 and rate[11] == pytest.approx(x[11] - 0.4)


def test_a_new_setpoint_takes_effect_at_once_and_views_are_accepted():
    ctrl = LqrController(VEHICLE)
    x = np.zeros(12)
    x[2] = 2.0
    a = ctrl.compute(0.0, x, Setpoint(position_m=(0, 0, 2)), 0.0)
    b = ctrl.compute(0.0, x, Setpoint(position_m=(0, 0, 2), yaw_rad=0.3), 0.0)
    assert a.wrench_demand[3] == pytest.approx(0.0) and b.wrench_demand[3] > 0.0  # yaw error -0.3: positive torque
    c = ctrl.compute(0.0, np.stack([x, x], axis=1)[:, 0], Setpoint(position_m=(0, 0, 2), yaw_rad=0.3), 0.0)
    np.testing.assert_array_equal(c.wrench_demand, b.wrench_demand)  # a strided view gives the same


def test_heading_rotation_matches_the_hover_model_at_that_heading():
    """LQR in position mode at heading psi == an LQR designed on the psi model."""
    import control

    psi = 1.1
    ctrl = LqrController(VEHICLE)
    a, b = augmented_hover_model(PARAMS, yaw_rad=psi)
    k_psi, _, _ = control.lqr(a, b, ctrl.weights.Q, ctrl.weights.R)
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.normal(size=12) * 0.1
        x[8] = psi
        sp = Setpoint(mode="position", position_m=(0.0, 0.0, 0.0), yaw_rad=psi)
        e = ctrl.error(x, sp)
        u, _, _ = ctrl._control("position", e, x)
        np.testing.assert_allclose(u, -np.asarray(k_psi) @ e, rtol=1e-6, atol=1e-9)


def test_nan_estimate_gives_a_safe_output_and_keeps_the_integrator():
    for kind in KINDS:
        ctrl = make(kind)
        ctrl.altitude_integral_m_s = 0.01
        x = np.zeros(12)
        x[2] = math.nan
        out = ctrl.compute(0.0, x, Setpoint(position_m=(0, 0, 1)), 0.002)
        assert out.saturated and out.info["bad_estimate"]
        assert np.all(np.isfinite(out.rotor_speed_cmd_rad_s))
        np.testing.assert_allclose(out.rotor_speed_cmd_rad_s, VEHICLE.hover_rotor_speed_rad_s)
        assert ctrl.altitude_integral_m_s == 0.01


def test_integrator_is_clamped_and_frozen_in_attitude_mode():
    ctrl = LqrController(VEHICLE)
    x = np.zeros(12)
    x[2] = 11.0  # 10 m above the setpoint for a long time
    for _ in range(5000):
        ctrl.compute(0.0, x, Setpoint(position_m=(0, 0, 1)), 0.01)
    k_i = ctrl.gain("altitude")[0, 12]
    assert abs(k_i * ctrl.altitude_integral_m_s) <= ctrl.weights.integral_limit_fraction * MG * (1 + 1e-12)
    before = ctrl.altitude_integral_m_s
    ctrl.compute(0.0, x, Setpoint(mode="attitude"), 0.01)
    assert ctrl.altitude_integral_m_s == before
    ctrl.reset()
    assert ctrl.altitude_integral_m_s == 0.0


# ---------------------------------------------------------------- SDC factorisation
def _deviation_dynamics(x, speeds):
    """The Euler model's dx/dt at x with these rotor speeds (f(x_ref, hover) = 0)."""
    return euler_model(x, speeds, PARAMS)


def _random_state(rng, max_pitch=1.45):
    x = np.empty(12)
    x[0:3] = rng.uniform(-5, 5, 3)
    x[3:6] = rng.uniform(-3, 3, 3)
    x[6] = rng.uniform(-math.pi, math.pi)
    x[7] = rng.uniform(-max_pitch, max_pitch)
    x[8] = rng.uniform(-math.pi, math.pi)
    x[9:12] = rng.uniform(-6, 6, 3)
    return x


@pytest.mark.parametrize("yaw", [0.0, 0.9, -2.7])
def test_sdc_at_hover_is_the_hover_linearisation(yaw):
    a0, b0 = augmented_hover_model(PARAMS, yaw_rad=yaw)
    x = np.zeros(12)
    x[8] = yaw
    for a, b in (sdc_matrices(PARAMS, x), sdc_matrices_vertical_thrust(PARAMS, x)):
        np.testing.assert_allclose(a, a0, atol=1e-15)
        np.testing.assert_allclose(b, b0, atol=1e-15)
    # and the 12-state part is linearize.py's
    a12, b12 = hover_linearization(PARAMS, "wrench", yaw)
    np.testing.assert_allclose(sdc_matrices(PARAMS, x)[0][:12, :12], a12, atol=1e-15)


def test_wrench_sdc_is_exact():
    """A(x) e + B(x) u == f(x, u) - f(0, 0) at random states (theta away from +-90 deg)."""
    rng = np.random.default_rng(11)
    m = allocation_matrix(PARAMS)
    for _ in range(300):
        x = _random_state(rng)
        speeds = rng.uniform(VEHICLE.rotors.speed_min_rad_s, VEHICLE.rotors.speed_max_rad_s, 4)
        u = m @ speeds**2 - np.array([MG, 0, 0, 0])
        omega_r = speeds[1] + speeds[3] - speeds[0] - speeds[2]
        a, b = sdc_matrices(PARAMS, x, omega_r)
        e = np.append(x, 0.37)  # any integral value; its row is e_z
        lhs = a @ e + b @ u
        f = _deviation_dynamics(x, speeds)
        scale = max(1.0, np.abs(f).max())
        np.testing.assert_allclose(lhs[:12], f, rtol=0, atol=1e-12 * scale)
        assert lhs[12] == x[2]


def test_vertical_thrust_sdc_is_exact_below_the_tilt_limit():
    rng = np.random.default_rng(12)
    c_min = 0.2
    checked = 0
    while checked < 200:
        x = _random_state(rng)
        cc = math.cos(x[6]) * math.cos(x[7])
        u1 = rng.uniform(-5, 5)
        tau = rng.uniform(-0.5, 0.5, 3)
        big_u = vertical_thrust_collective_n(PARAMS, x, u1, c_min)
        sq = np.linalg.solve(allocation_matrix(PARAMS), np.concatenate(([big_u], tau)))
        if np.any(sq < 0):
            continue
        speeds = np.sqrt(sq)
        omega_r = speeds[1] + speeds[3] - speeds[0] - speeds[2]
        a, b = sdc_matrices_vertical_thrust(PARAMS, x, omega_r, c_min)
        lhs = (a @ np.append(x, 0.0) + b @ np.concatenate(([u1], tau)))[:12]
        f = _deviation_dynamics(x, speeds)
        if cc < c_min:
            # beyond the limit the lift deficit (rho - 1) g is left out, nothing else
            f[5] -= (cc / c_min - 1.0) * PARAMS.gravity_m_s2
        np.testing.assert_allclose(lhs, f, rtol=0, atol=1e-11 * max(1.0, np.abs(f).max()))
        checked += 1


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-math.pi, math.pi),
    st.floats(-1.5, 1.5),
    st.floats(-math.pi, math.pi),
    st.tuples(*(st.floats(-10, 10) for _ in range(3))),
)
def test_wrench_sdc_exact_property(phi, theta, psi, omega):
    x = np.zeros(12)
    x[6:9] = phi, theta, psi
    x[9:12] = omega
    speeds = np.array([200.0, 260.0, 180.0, 240.0])
    u = allocation_matrix(PARAMS) @ speeds**2 - np.array([MG, 0, 0, 0])
    a, b = sdc_matrices(PARAMS, x, speeds[1] + speeds[3] - speeds[0] - speeds[2])
    f = euler_model(x, speeds, PARAMS)
    np.testing.assert_allclose((a @ np.append(x, 0) + b @ u)[:12], f, rtol=0, atol=1e-11 * max(1, np.abs(f).max()))


@pytest.mark.parametrize("factorization", ["vertical_thrust", "wrench"])
@pytest.mark.parametrize("mode", GAIN_MODES)
def test_sdre_gain_at_hover_equals_lqr(factorization, mode):
    ctrl = SdreController(VEHICLE, factorization=factorization)
    k, info = ctrl.sdre_gain(mode, np.zeros(12))
    assert k is not None, info
    np.testing.assert_allclose(k, ctrl.gain(mode), rtol=1e-8, atol=1e-10)


def test_sdre_gain_at_a_heading_equals_the_rotated_lqr_gain():
    psi = -2.2
    ctrl = SdreController(VEHICLE)
    x = np.zeros(12)
    x[8] = psi
    k, _ = ctrl.sdre_gain("position", x)
    c, s = math.cos(psi), math.sin(psi)
    t = np.eye(13)
    for i in (0, 3):  # the heading-frame rotation R_z(psi)^T of the LQR
        t[i : i + 2, i : i + 2] = [[c, s], [-s, c]]
    np.testing.assert_allclose(k, ctrl.gain("position") @ t, rtol=1e-7, atol=1e-9)


def test_sdre_away_from_hover_differs_from_lqr_but_stays_stabilising():
    ctrl = SdreController(VEHICLE)
    x = np.zeros(12)
    x[6], x[7], x[9] = 0.9, -0.4, 3.0
    k, _ = ctrl.sdre_gain("position", x)
    assert not np.allclose(k, ctrl.gain("position"), rtol=1e-3)
    a, b = ctrl.sdc(x)
    assert np.linalg.eigvals(a - b @ k).real.max() < 0


# ---------------------------------------------------------------- fallbacks
class FlakySolver:
    """Solves with scipy except on the calls listed in ``fail_on``."""

    def __init__(self, fail_on):
        import scipy.linalg

        self._care = scipy.linalg.solve_continuous_are
        self.fail_on = set(fail_on)
        self.calls = 0

    def __call__(self, a, b, q, r):
        self.calls += 1
        if self.calls in self.fail_on:
            raise RiccatiError("no solution today")
        p = self._care(a, b, q, r)
        return p, np.linalg.solve(r, b.T @ p)


def test_failed_solve_falls_back_to_lqr_then_to_the_last_good_gain():
    solver = FlakySolver(fail_on={1, 3, 4})
    ctrl = SdreController(VEHICLE, care_solver=solver)
    x = np.zeros(12)
    x[2], x[6] = 1.0, 0.2
    sp = Setpoint(mode="altitude", position_m=(0, 0, 1))
    outs = [ctrl.compute(0.002 * k, x, sp, 0.002) for k in range(5)]
    assert [o.fallback for o in outs] == ["lqr", None, "last_good", "last_good", None]
    assert ctrl.fallback_counts == {"last_good": 2, "lqr": 1}
    assert ctrl.failure_counts["care_failed"] == 3
    # the fallback sample used the LQR gain
    lqr = LqrController(VEHICLE).compute(0.0, x, sp, 0.002)
    np.testing.assert_allclose(outs[0].wrench_demand[1:], lqr.wrench_demand[1:], rtol=1e-12)
    np.testing.assert_allclose(outs[2].wrench_demand, outs[1].wrench_demand, rtol=1e-12)
    # the last good gain is per mode: a new mode starts from the LQR again
    solver.fail_on = {6}
    out = ctrl.compute(0.0, x, Setpoint(mode="position", position_m=(0, 0, 1)), 0.002)
    assert out.fallback == "lqr"


def _ctrl_c_in_numba():
    """What CPython raises when Ctrl-C lands in a numba kernel's call: a SystemError caused by it."""
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt as cause:
        err = SystemError("CPUDispatcher(<function _smith>) returned a result with an exception set")
        err.__cause__ = cause
        return err


@pytest.mark.parametrize("solver", ["hook", "ours"])
@pytest.mark.parametrize("raised", ["KeyboardInterrupt", "SystemError from it"])
def test_a_ctrl_c_in_the_sdre_solve_stops_the_controller_and_is_never_a_fallback(solver, raised, monkeypatch):
    def interrupted(*args):
        raise KeyboardInterrupt if raised == "KeyboardInterrupt" else _ctrl_c_in_numba()

    ctrl = SdreController(VEHICLE, care_solver=interrupted if solver == "hook" else None)
    if solver == "ours":
        for s in ctrl._solvers.values():
            monkeypatch.setattr(s, "solve", interrupted)
    x = np.zeros(12)
    x[2], x[6] = 1.0, 0.2
    with pytest.raises(KeyboardInterrupt):
        ctrl.compute(0.0, x, Setpoint(mode="altitude", position_m=(0, 0, 1)), 0.002)
    assert ctrl.fallback_counts == {"last_good": 0, "lqr": 0} and ctrl.failure_counts["care_failed"] == 0


def test_only_numerical_failures_of_the_solve_are_fallbacks():
    """A bug in a solver hook (here a TypeError) propagates; a LinAlgError falls back."""

    def buggy(a, b, q, r):
        raise TypeError("unsupported operand")

    x = np.zeros(12)
    x[2] = 1.0
    sp = Setpoint(mode="altitude", position_m=(0, 0, 1))
    with pytest.raises(TypeError):
        SdreController(VEHICLE, care_solver=buggy).compute(0.0, x, sp, 0.002)

    def singular(a, b, q, r):
        raise np.linalg.LinAlgError("Singular matrix")

    ctrl = SdreController(VEHICLE, care_solver=singular)
    assert ctrl.compute(0.0, x, sp, 0.002).fallback == "lqr" and ctrl.failure_counts["care_failed"] == 1


def test_gain_from_a_solver_hook_is_checked_for_stability():
    """A ``care_solver`` hook's gain is checked (eigenvalues); K = 0 leaves the integrators marginal."""

    def no_feedback(a, b, q, r):
        return np.zeros_like(a), np.zeros((b.shape[1], a.shape[0]))

    ctrl = SdreController(VEHICLE, care_solver=no_feedback)
    x = np.zeros(12)
    x[2] = 1.0
    out = ctrl.compute(0.0, x, Setpoint(mode="altitude", position_m=(0, 0, 1)), 0.002)
    assert out.fallback == "lqr" and out.info["failure"] == "not_hurwitz"
    assert ctrl.failure_counts["not_hurwitz"] == 1


class CheckedSdre(SdreController):
    """Checks every gain the SDRE accepts: ``A(x) - B(x) K`` Hurwitz (the controller itself does not compute it)."""

    worst = -math.inf

    def _gain_reduced(self, mode, x_hat, e):
        k, info = super()._gain_reduced(mode, x_hat, e)
        if k is not None:
            a, b = self.sdc(x_hat)
            ar, br, _, _ = reduce(mode, a, b, self.weights.Q, self.weights.R)
            self.worst = max(self.worst, np.linalg.eigvals(ar - br @ k).real.max())
        return k, info


@pytest.mark.parametrize("mode", ["altitude", "position"])
def test_accepted_sdre_gains_are_stabilising_along_a_large_upset(mode):
    ctrl = CheckedSdre(VEHICLE)
    f = fly(ctrl, Setpoint(mode=mode, position_m=(0, 0, 2)), 1.5, euler_rad=(math.radians(120), math.radians(30), 0))
    assert f.fallbacks == 0
    assert ctrl.worst < 0.0


def test_warm_start_history_never_goes_subnormal():
    """Altitude mode: the vertical subsystem is decoupled, so P has exact zeros that Newton must not
    shrink into subnormal numbers (each operation on one costs ~100 cycles: the solve took 9x longer)."""
    ctrl = SdreController(VEHICLE)
    for k in range(400):
        t = 0.002 * k
        x = np.zeros(12)
        x[6] = math.radians(60) * math.exp(-2 * t) * math.cos(3 * t)
        x[7], x[9] = 0.1 * x[6], -2 * x[6]
        assert ctrl.sdre_gain("altitude", x)[0] is not None
    p = ctrl._solvers["altitude"].last_solution
    assert not np.any((p != 0) & (np.abs(p) < np.finfo(float).tiny))
    assert np.count_nonzero(p == 0) == 36  # (z, v_z, int z) x (attitude, rates), both triangles


def test_pitch_at_90_deg_is_singular_and_falls_back():
    ctrl = SdreController(VEHICLE)
    x = np.zeros(12)
    x[2], x[7] = 1.0, math.pi / 2
    out = ctrl.compute(0.0, x, Setpoint(position_m=(0, 0, 1)), 0.002)
    assert out.fallback == "lqr" and out.info["failure"] == "singular"
    assert np.all(np.isfinite(out.rotor_speed_cmd_rad_s))


def test_unstabilisable_pair_is_detected():
    # position mode at 90 deg of roll: thrust and both tilt columns of A_v_eta are dependent
    ctrl = SdreController(VEHICLE, factorization="wrench")
    x = np.zeros(12)
    x[6] = math.pi / 2
    k, why = ctrl.sdre_gain("position", x)
    assert k is None and why == "not_stabilizable"
    out = ctrl.compute(0.0, x, Setpoint(mode="position", position_m=(0, 0, 0)), 0.002)
    assert out.fallback == "lqr" and ctrl.failure_counts["not_stabilizable"] == 1  # counted by compute()


def test_state_dependent_weights_hooks_are_used():
    calls = []

    def q_of_x(x, e):
        calls.append("q")
        return LqrWeights().Q * 2.0

    def r_of_x(x, e):
        calls.append("r")
        return LqrWeights().R * 2.0

    ctrl = SdreController(VEHICLE, q_of_x=q_of_x, r_of_x=r_of_x)
    k, _ = ctrl.sdre_gain("position", np.zeros(12))
    np.testing.assert_allclose(k, ctrl.gain("position"), rtol=1e-8, atol=1e-10)  # Q, R scaled alike
    assert calls == ["q", "r"]
    bad = SdreController(VEHICLE, q_of_x=lambda x, e: np.eye(3))
    with pytest.raises(ValueError, match="q_of_x"):
        bad.sdre_gain("position", np.zeros(12))


def test_tilt_scheduled_q():
    w = LqrWeights()
    q_of_x = tilt_scheduled_q(w)
    x = np.zeros(12)
    np.testing.assert_allclose(q_of_x(x), w.Q)
    x[6] = math.radians(60)
    q = q_of_x(x)
    k = (0.5 / math.cos(math.radians(20))) ** 2
    assert q[2, 2] == pytest.approx(w.Q[2, 2] * k) and q[12, 12] == pytest.approx(w.Q[12, 12] * k)
    assert q[6, 6] == w.Q[6, 6] and q[9, 9] == w.Q[9, 9]
    x[6] = math.radians(150)
    assert q_of_x(x)[0, 0] == pytest.approx(w.Q[0, 0] * 1e-3)
    with pytest.raises(ValueError, match="floor"):
        tilt_scheduled_q(w, floor=0.0)


# ---------------------------------------------------------------- closed loop on the full plant
def _final_errors(f: Flight, z_ref=2.0, last_s=0.5):
    tail = f.t >= f.t[-1] - last_s
    att = np.degrees(np.abs(f.x[tail, 6:9])).max()
    alt = np.abs(f.x[tail, 2] - z_ref).max()
    return att, alt


@pytest.mark.parametrize("kind", KINDS)
def test_holds_hover(kind):
    ctrl = make(kind)
    f = fly(ctrl, Setpoint(mode="altitude", position_m=(0, 0, 2)), 2.0)
    assert np.abs(f.x[:, 2] - 2.0).max() < 1e-3
    assert np.degrees(np.abs(f.x[:, 6:9])).max() < 0.01
    assert np.abs(f.x[:, 0:2]).max() < 1e-3
    assert not f.touched_ground and f.fallbacks == 0


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("mode", ["altitude", "position"])
def test_recovers_from_20_deg_roll(kind, mode):
    f = fly(make(kind), Setpoint(mode=mode, position_m=(0, 0, 2)), 3.0, euler_rad=(math.radians(20), 0, 0))
    att, alt = _final_errors(f)
    assert att < 0.5 and alt < 0.02
    assert f.x[:, 2].min() > 1.9
    assert not f.touched_ground and f.fallbacks == 0


@pytest.mark.parametrize("kind", KINDS)
def test_heavier_vehicle_holds_altitude_without_steady_error(kind):
    """Plant 10 % heavier than the controller's model: the altitude integral takes it up."""
    f = fly(make(kind), Setpoint(mode="altitude", position_m=(0, 0, 2)), 7.0, plant_vehicle=heavier(VEHICLE, 1.1))
    sag = 2.0 - f.x[:, 2].min()
    assert 0.005 < sag < 0.3  # it does sag at first ...
    tail = f.t >= 5.0
    assert np.abs(f.x[tail, 2] - 2.0).max() < 0.02  # ... and is back within 2 cm after settling
    assert np.abs(f.x[-50:, 2] - 2.0).max() < 0.005


@pytest.mark.parametrize("kind", KINDS)
def test_position_mode_returns_to_the_setpoint(kind):
    sp = Setpoint(mode="position", position_m=(0.5, -0.3, 2.0), yaw_rad=0.6)
    f = fly(make(kind), sp, 7.0, position_m=(-0.5, 0.7, 2.4), euler_rad=(0.0, 0.0, -0.4))
    err = np.linalg.norm(f.x[-1, 0:3] - np.array(sp.position_m))
    assert err < 0.03
    assert abs(wrap_angle(f.x[-1, 8] - 0.6)) < math.radians(1)
    assert np.linalg.norm(f.x[-1, 3:6]) < 0.05
    assert not f.touched_ground


@pytest.mark.parametrize("kind", KINDS)
def test_attitude_mode_tracks_a_roll_setpoint(kind):
    roll = math.radians(10)
    sp = Setpoint(mode="attitude", roll_rad=roll, yaw_rad=0.0, thrust_n=MG / math.cos(roll))
    f = fly(make(kind), sp, 1.5)
    tail = f.t >= 1.0
    np.testing.assert_allclose(f.x[tail, 6], roll, atol=math.radians(0.3))
    assert np.degrees(np.abs(f.x[tail, 7:9])).max() < 0.3
    assert np.abs(f.x[:, 5]).max() < 0.1  # tilt-compensated thrust: about level flight
    assert f.x[-1, 4] < -0.5  # rolled right (+x forward, +y left): it accelerates to -y


def test_attitude_mode_tracks_a_yaw_rate():
    sp = Setpoint(mode="attitude", yaw_rate_rad_s=0.8)
    f = fly(LqrController(VEHICLE), sp, 4.0)
    assert f.x[-1, 11] == pytest.approx(0.8, abs=0.01)  # yaw-rate loop: ~0.5 s time constant
    assert np.degrees(np.abs(f.x[:, 6:8])).max() < 0.5


@pytest.mark.parametrize("kind", KINDS)
def test_recovers_from_60_deg_roll(kind):
    """Far beyond the paper's 30 deg, with true state (the full sweep: benchmarks/recovery_limits.py)."""
    f = fly(make(kind), Setpoint(mode="altitude", position_m=(0, 0, 2)), 5.0, euler_rad=(math.radians(60), 0, 0))
    att, alt = _final_errors(f)
    assert att < 2.0 and alt < 0.1 and not f.touched_ground


# ---------------------------------------------------------------- bumpless switching
def _jump_at_switch(first, second, t_switch, **flight):
    f = fly(first, flight.pop("setpoint"), t_switch + 0.1, switch=(t_switch, second), **flight)
    k = int(round(t_switch * CONTROL_HZ))
    return np.abs(f.cmd[k] - f.cmd[k - 1]).max(), f


@pytest.mark.parametrize("order", [("lqr", "sdre"), ("sdre", "lqr")])
def test_switching_at_hover_is_bumpless(order):
    heavy = heavier(VEHICLE, 1.1)  # so that the integrator holds something worth handing over
    first, second = make(order[0]), make(order[1])
    jump, f = _jump_at_switch(first, second, 3.0, setpoint=Setpoint(position_m=(0, 0, 2)), plant_vehicle=heavy)
    assert abs(second.altitude_integral_m_s) > 0.01
    assert second.altitude_integral_m_s == pytest.approx(first.altitude_integral_m_s, abs=0.01)
    assert jump < 1.0  # rad/s
    # without the handover the integrator's share (10 % of the weight) would be lost
    cold = make(order[1])
    x = f.x[int(3.0 * CONTROL_HZ)]
    u_cold = cold.compute(0.0, x, Setpoint(position_m=(0, 0, 2)), 0.002).rotor_speed_cmd_rad_s
    assert np.abs(u_cold - f.cmd[int(3.0 * CONTROL_HZ) - 1]).max() > 5.0


@pytest.mark.parametrize("order", [("lqr", "sdre"), ("sdre", "lqr")])
def test_switching_during_a_small_upset_is_smooth(order):
    first, second = make(order[0]), make(order[1])
    jump, _ = _jump_at_switch(
        first, second, 0.1, setpoint=Setpoint(position_m=(0, 0, 2)), euler_rad=(math.radians(5), 0, 0)
    )
    assert jump < 3.0  # rad/s, on rotors at ~226 rad/s


def test_handover_rejects_foreign_objects():
    with pytest.raises(TypeError, match="other"):
        LqrController(VEHICLE).handover(object())


def test_mixer_is_shared_and_reported():
    mixer = Mixer(VEHICLE)
    ctrl = SdreController(VEHICLE, mixer=mixer)
    assert ctrl.mixer is mixer
    out = ctrl.compute(0.0, np.zeros(12), Setpoint(position_m=(0, 0, 0)), 0.002)
    np.testing.assert_allclose(out.wrench_applied, mixer.rotor_speed_to_wrench(out.rotor_speed_cmd_rad_s), atol=1e-12)
    assert out.compute_time_s > 0 and "care_method" in out.info
