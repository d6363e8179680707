"""Our SE(3) controller against RotorPy's ``SE3Control``: the same law, the same gains, the same states.

A check of :mod:`autopilot.control.se3` against an independent implementation
of Lee, Leok and McClamroch (2010): RotorPy 3.0.0's
``rotorpy.controllers.quadrotor_control.SE3Control`` (install with
``pip install -e ".[compare]"``).  Prints one JSON object.

Frames and units.  Both are z-up world, body x forward / y left / z up (the
paper's K0 and K; RotorPy's ``b3 = R e3`` is its thrust axis and its rotor
positions are FLU), SI units, so no NED/FRD conversion is involved (that
would go through :mod:`sim.frames`).  What does differ, and is converted
here explicitly:

* quaternion order: ours ``(w, x, y, z)``, RotorPy's (scipy's) ``(x, y, z, w)``;
* gain convention: RotorPy's position gains are per unit mass
  (``F = m (-kp e_x - kd e_v + a_d + g e3)``) and its attitude gains per unit
  inertia (``M = J (-kp_att e_R - kd_att e_Omega) + Omega x J Omega``); ours
  are forces and moments (``F = -K_x e_x - K_v e_v + m g e3``,
  ``M = -K_R e_R - K_Omega e_Omega + Omega x J Omega``).  Identical gains:
  ``kp_pos = K_x / m``, ``kd_pos = K_v / m``, ``kp_att = K_R / diag(J)``,
  ``kd_att = K_Omega / diag(J)`` (exact for the diagonal inertia of the
  vehicles shipped; the script refuses a full one).

Part 1, ``control``: for each case (large tilts, rates, position offsets),
the thrust ``f`` (N) and body moment ``M`` (N m) of ours and of
``SE3Control.update(t, state, flat_output)`` on the same state, for our
controller as flown (``F_z >= 0.1 m g``, tilt of ``F`` within 35 deg,
``f >= 0``) and with those bounds opened (tilt limit 89.99 deg, ``F_z`` floor
1e-9 m g), the angle between our ``R_d`` and RotorPy's ``cmd_q``, and
RotorPy's desired force ``F`` (its ``cmd_acc`` times m).

Part 2, ``flights``: each case flown closed loop on our plant
(:func:`autopilot.sitl.headless.fly_prepared`, true state, position mode,
``--duration`` s), RotorPy's law behind the same mixer and rotor limits;
ours as flown, with the bounds opened, and with the bounds opened and no
altitude integral (RotorPy has none).  Per flight the settle time (the
``quad-sim fly`` criterion) and the largest attitude difference from
RotorPy's flight, deg; for RotorPy's flight the control samples whose
``F`` lies beyond even the opened bounds (``F_z`` under 1e-9 m g, or tilted
more than 89.99 deg), where the two laws must differ.

Part 3, ``roll120_bounds``: ours from 120 deg of roll with only the tilt
bound opened, with only the ``F_z`` floor opened, and as flown for twice
``--duration``: which bound costs the recovery time there.

Run: ``.venv/bin/python benchmarks/se3_vs_rotorpy.py [--duration S] [--vehicle NAME]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

import numpy as np

from autopilot.control.interface import ControlOutput, Setpoint
from autopilot.control.mixer import Mixer
from autopilot.control.se3 import Se3Controller, Se3Gains, desired_rotation, se3_control
from autopilot.sitl.headless import FlightCase, fly_prepared, prepare
from sim.params import Vehicle, load_vehicle
from sim.rotations import euler_to_quat, euler_to_rotmat

#: (name, roll, pitch, yaw deg; body rates rad/s; position offset from the setpoint m)
CASES = (
    ("roll60", (60.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ("roll120", (120.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ("roll170_spinning", (170.0, 0.0, 0.0), (3.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ("pitch45_rates", (0.0, 45.0, 0.0), (2.0, -1.0, 0.5), (0.0, 0.0, 0.0)),
    ("tilt30_30_yaw90", (30.0, 30.0, 90.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ("offset_small", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.5, -0.3, 0.2)),
    ("offset_large_roll20", (20.0, 0.0, 0.0), (0.0, 0.0, 0.0), (3.0, -2.0, 0.5)),
)
OPEN_TILT_RAD = math.radians(89.99)
OPEN_FLOOR = 1e-9


def rotorpy_params(vehicle: Vehicle) -> dict:
    """RotorPy's ``quad_params`` for our vehicle: "+" rotors 1..4 on +x, +y, -x, -y, rotors 1 and 3 one way."""
    j = vehicle.airframe.inertia
    if np.any(np.abs(j - np.diag(np.diag(j))) > 0):
        raise SystemExit("se3_vs_rotorpy: the vehicle's inertia has products of inertia; the gain map needs diagonal J")
    d = vehicle.airframe.arm_length_m
    r = vehicle.rotors
    return {
        "mass": vehicle.airframe.mass_kg, "Ixx": j[0, 0], "Iyy": j[1, 1], "Izz": j[2, 2],
        "Ixy": 0.0, "Ixz": 0.0, "Iyz": 0.0, "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0, "num_rotors": 4,
        "rotor_pos": {"r1": np.array([d, 0, 0]), "r2": np.array([0, d, 0]), "r3": np.array([-d, 0, 0]),
                      "r4": np.array([0, -d, 0])},
        "rotor_directions": np.array([1, -1, 1, -1]),
        "rotor_speed_min": r.speed_min_rad_s, "rotor_speed_max": r.speed_max_rad_s,
        "k_eta": r.thrust_coeff_n_s2, "k_m": r.drag_coeff_n_m_s2, "k_d": 0.0, "k_z": 0.0, "k_flap": 0.0,
        "tau_m": 0.01,
    }  # fmt: skip


def rotorpy_controller(vehicle: Vehicle, gains: Se3Gains):
    """RotorPy's ``SE3Control`` with our gains in its convention (module docstring)."""
    from rotorpy.controllers.quadrotor_control import SE3Control

    ctrl = SE3Control(rotorpy_params(vehicle))
    m, jd = vehicle.airframe.mass_kg, np.diag(vehicle.airframe.inertia)
    ctrl.kp_pos = gains.position_n_m / m
    ctrl.kd_pos = gains.velocity_n_s_m / m
    ctrl.kp_att = gains.attitude_n_m_rad / jd
    ctrl.kd_att = gains.rate_n_m_s_rad / jd
    ctrl.g = vehicle.environment.gravity_m_s2
    return ctrl


def rotorpy_state(x: np.ndarray) -> dict:
    """Our 12-state (x, v, roll/pitch/yaw, body rates; z up) as RotorPy's state dict (quaternion x, y, z, w)."""
    w, qx, qy, qz = euler_to_quat(float(x[6]), float(x[7]), float(x[8]))
    return {"x": np.array(x[0:3]), "v": np.array(x[3:6]), "q": np.array([qx, qy, qz, w]), "w": np.array(x[9:12])}


def rotorpy_flat_output(setpoint: Setpoint) -> dict:
    """Regulation to ``setpoint`` (position mode): no feed-forward acceleration, jerk, snap or yaw rate."""
    z3 = np.zeros(3)
    return {"x": np.array(setpoint.position_m), "x_dot": np.array(setpoint.velocity_m_s), "x_ddot": z3,
            "x_dddot": z3, "x_ddddot": z3, "yaw": setpoint.yaw_rad, "yaw_dot": 0.0}  # fmt: skip


class RotorPyLaw:
    """RotorPy's law behind our mixer and rotor limits, as a controller of the common interface."""

    name = "rotorpy-se3"

    def __init__(self, vehicle: Vehicle, gains: Se3Gains):
        self.law = rotorpy_controller(vehicle, gains)
        self.mixer = Mixer(vehicle)
        self._floor_n = OPEN_FLOOR * vehicle.airframe.mass_kg * vehicle.environment.gravity_m_s2
        self.samples_beyond_open_bounds = 0  # F_des_z below our opened floor, or tilted beyond OPEN_TILT_RAD

    def reset(self) -> None:
        pass

    def compute(self, time_s, x_hat, setpoint, dt_s) -> ControlOutput:
        t0 = time.perf_counter()
        out = self.law.update(time_s, rotorpy_state(np.asarray(x_hat)), rotorpy_flat_output(setpoint))
        force = np.asarray(out["cmd_acc"]) * self.law.mass
        if force[2] < self._floor_n or math.hypot(force[0], force[1]) > force[2] * math.tan(OPEN_TILT_RAD):
            self.samples_beyond_open_bounds += 1
        demand = np.array([max(0.0, float(out["cmd_thrust"])), *out["cmd_moment"]])  # rotors do not reverse
        mix = self.mixer.mix(demand)
        return ControlOutput(rotor_speed_cmd_rad_s=mix.rotor_speed_rad_s, wrench_demand=demand,
                             wrench_applied=mix.wrench_applied, saturated=mix.saturated,
                             compute_time_s=time.perf_counter() - t0)  # fmt: skip


def ours(vehicle: Vehicle, variant: str) -> Se3Controller:
    """Our controller ``as_flown``, with its bounds ``opened``, or ``opened_no_integral``."""
    if variant == "as_flown":
        return Se3Controller(vehicle)
    gains = Se3Gains.from_lqr(vehicle)
    if variant == "opened_no_integral":
        gains = Se3Gains(gains.position_n_m, gains.velocity_n_s_m, gains.attitude_n_m_rad, gains.rate_n_m_s_rad, 0.0)
    return Se3Controller(vehicle, gains=gains, max_tilt_rad=OPEN_TILT_RAD, min_thrust_fraction=OPEN_FLOOR)


def case_state(euler_deg, rates, offset, setpoint: Setpoint) -> np.ndarray:
    x = np.zeros(12)
    x[0:3] = np.asarray(setpoint.position_m) + np.asarray(offset)
    x[6:9] = np.radians(euler_deg)
    x[9:12] = rates
    return x


def our_control(ctrl: Se3Controller, x: np.ndarray, setpoint: Setpoint) -> tuple[float, np.ndarray, np.ndarray]:
    """``(f, M, R_d)`` of our law on ``x`` before the mixer (the integrator at zero, as after arming)."""
    force = ctrl.desired_force_n(x, setpoint)
    rot_d = desired_rotation(force, setpoint.yaw_rad)
    f, moment, _ = se3_control(euler_to_rotmat(*map(float, x[6:9])), x[9:12], force, rot_d, ctrl.gains,
                               ctrl.inertia_kg_m2)  # fmt: skip
    return f, moment, rot_d


def compare_control(vehicle: Vehicle, setpoint: Setpoint) -> list[dict]:
    from scipy.spatial.transform import Rotation

    ref = rotorpy_controller(vehicle, Se3Gains.from_lqr(vehicle))
    rows = []
    for name, euler_deg, rates, offset in CASES:
        x = case_state(euler_deg, rates, offset, setpoint)
        out = ref.update(0.0, rotorpy_state(x), rotorpy_flat_output(setpoint))
        rp_q = Rotation.from_quat(out["cmd_q"]).as_matrix()
        rp = {"thrust_n": float(out["cmd_thrust"]), "moment_n_m": [float(v) for v in out["cmd_moment"]],
              "desired_force_n": (np.asarray(out["cmd_acc"]) * ref.mass).tolist()}
        row = {"case": name, "rotorpy": rp}
        for variant in ("as_flown", "opened"):
            f, moment, rot_d = our_control(ours(vehicle, variant), x, setpoint)
            cos = (np.trace(rot_d.T @ rp_q) - 1.0) / 2.0
            row[variant] = {
                "thrust_n": f, "moment_n_m": moment.tolist(),
                "max_abs_thrust_diff_n": abs(f - float(out["cmd_thrust"])),
                "max_abs_moment_diff_n_m": float(np.max(np.abs(moment - out["cmd_moment"]))),
                "desired_attitude_diff_deg": math.degrees(math.acos(min(1.0, max(-1.0, cos)))),
            }  # fmt: skip
        rows.append(row)
    return rows


def _attitudes(trace) -> np.ndarray:
    return np.array([euler_to_rotmat(*map(float, e)) for e in trace.true_x[:, 6:9]])


def fly_law(vehicle: Vehicle, law, euler_deg, rates, offset, duration_s: float):
    """One closed-loop flight on our plant with ``law``, the true state, position mode."""
    case = FlightCase(controller="se3", estimator="truth", roll0_deg=euler_deg[0], pitch0_deg=euler_deg[1],
                      yaw0_deg=euler_deg[2], rates0_rad_s=tuple(rates), duration_s=duration_s,
                      position_sensor=True, seed=1)  # fmt: skip
    world, onboard, setpoint = prepare(case, vehicle, vehicle)
    onboard.controller = law
    # the vehicle starts `offset` away from the point it must hold: the setpoint is moved, the start is the case's
    setpoint = Setpoint(mode="position", position_m=tuple(np.asarray(setpoint.position_m) - np.asarray(offset)))
    return fly_prepared(case, world, onboard, setpoint)


def compare_flights(vehicle: Vehicle, duration_s: float) -> list[dict]:
    rows = []
    for name, euler_deg, rates, offset in CASES:
        law = RotorPyLaw(vehicle, Se3Gains.from_lqr(vehicle))
        ref_result, ref_trace = fly_law(vehicle, law, euler_deg, rates, offset, duration_s)
        ref_rot = _attitudes(ref_trace)
        row = {"case": name, "rotorpy": {"recovered": ref_result.recovered, "settle_time_s": ref_result.settle_time_s,
                                         "saturated_fraction": ref_result.saturated_fraction,
                                         "samples_beyond_open_bounds": law.samples_beyond_open_bounds}}  # fmt: skip
        for variant in ("as_flown", "opened", "opened_no_integral"):
            result, trace = fly_law(vehicle, ours(vehicle, variant), euler_deg, rates, offset, duration_s)
            rot = _attitudes(trace)
            cos = (np.einsum("nij,nij->n", rot, ref_rot) - 1.0) / 2.0  # trace(R1^T R2)
            diff = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
            row[variant] = {"recovered": result.recovered, "settle_time_s": result.settle_time_s,
                            "saturated_fraction": result.saturated_fraction,
                            "max_attitude_diff_from_rotorpy_deg": float(diff.max()),
                            "max_position_diff_from_rotorpy_m": float(np.max(np.linalg.norm(
                                trace.true_x[:, 0:3] - ref_trace.true_x[:, 0:3], axis=1)))}  # fmt: skip
        rows.append(row)
    return rows


def bound_experiment(vehicle: Vehicle, duration_s: float) -> dict:
    """Which of our bounds slows the recovery from 120 deg: each opened alone, and ours as flown for twice as long."""
    out = {}
    for name, kw, length in (("tilt_opened", {"max_tilt_rad": OPEN_TILT_RAD}, duration_s),
                             ("floor_opened", {"min_thrust_fraction": OPEN_FLOOR}, duration_s),
                             ("as_flown_twice_as_long", {}, 2.0 * duration_s)):  # fmt: skip
        result, _ = fly_law(vehicle, Se3Controller(vehicle, **kw), (120.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                            (0.0, 0.0, 0.0), length)  # fmt: skip
        out[name] = {"duration_s": length, "recovered": result.recovered, "settle_time_s": result.settle_time_s}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="closed-loop flight length, s (default 5)")
    ap.add_argument("--vehicle", default="default", help="shipped vehicle name or .toml (default: default)")
    args = ap.parse_args(argv)
    if not (math.isfinite(args.duration) and args.duration > 0):
        print(f"--duration: must be a number > 0, got {args.duration}", file=sys.stderr)
        return 2
    from importlib.metadata import version
    from importlib.util import find_spec

    if find_spec("rotorpy") is None:
        print("se3_vs_rotorpy: needs rotorpy (pip install -e '.[compare]')", file=sys.stderr)
        return 2
    vehicle = load_vehicle(args.vehicle)
    setpoint = Setpoint(mode="position", position_m=(0.0, 0.0, 2.0))
    t0 = time.perf_counter()
    control = compare_control(vehicle, setpoint)
    flights = compare_flights(vehicle, args.duration)
    bounds = bound_experiment(vehicle, args.duration)
    summary = {
        "as_flown_max_thrust_diff_n": max(r["as_flown"]["max_abs_thrust_diff_n"] for r in control),
        "as_flown_max_moment_diff_n_m": max(r["as_flown"]["max_abs_moment_diff_n_m"] for r in control),
        "opened_max_thrust_diff_n": max(r["opened"]["max_abs_thrust_diff_n"] for r in control),
        "opened_max_moment_diff_n_m": max(r["opened"]["max_abs_moment_diff_n_m"] for r in control),
        "flights_max_attitude_diff_deg": {v: max(r[v]["max_attitude_diff_from_rotorpy_deg"] for r in flights)
                                          for v in ("as_flown", "opened", "opened_no_integral")},  # fmt: skip
    }
    print(json.dumps({"rotorpy": version("rotorpy"), "vehicle": args.vehicle, "duration_s": args.duration,
                      "python": platform.python_version(), "load_average": os.getloadavg(),
                      "wall_s": time.perf_counter() - t0, "summary": summary, "control": control,
                      "flights": flights, "roll120_bounds": bounds}, indent=1))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
