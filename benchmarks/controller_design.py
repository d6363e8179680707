"""Figures the controllers' design argues from (the README's *The controllers' design, measured*); prints JSON.

Run as ``.venv/bin/python benchmarks/controller_design.py`` (``--parts continuous_discrete stiff_lqr certified
handover`` for some).

``continuous_discrete``
    :func:`autopilot.control.lqr.compare_continuous_discrete` at 100, 250, 500
    and 1000 Hz (default vehicle and weights: the continuous LQR gain against
    ``dlqr`` on the ZOH model), and the continuous closed loop's hover poles.

``stiff_lqr``
    The recovery limit (roll swept in 5 deg steps, as ``benchmarks/recovery_limits.py``
    flies it) of the LQR with stiffer Bryson weights than the defaults: 0.5 m
    horizontal position, 1 m/s horizontal velocity, 0.25 rad roll/pitch,
    0.8 N m roll/pitch torque (``autopilot/control/lqr.py``'s Weights section),
    against the defaults, in position and altitude mode.
``certified``
    The SDRE skips the eigenvalue check of ``A(x) - B(x) K(x)`` when its
    Newton-Kleinman solver certifies the gain (``SdreController._gain_reduced``).
    Along SDRE recoveries from 10 to 170 deg of roll (true state, 500 Hz, both
    modes) a second controller recomputes each sample's gain at the same state
    and rotor speeds, and the closed loop's eigenvalues are computed and timed:
    the largest real part seen (negative: every certified gain was Hurwitz) and
    the median cost of the check that is skipped.
``handover``
    LQR to SDRE on the same sample (``SdreController.handover``): the LQR hovers
    a plant 10 % heavier than its model until its altitude integral has taken
    up the difference, then the SDRE takes over at that state and at the same
    state rolled by 5 and 20 deg; the jump is the largest difference between
    the two controllers' rotor-speed commands, rad/s.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from recovery_limits import ALT0_M, CONTROL_HZ, PLANT_HZ, recovery_limit  # noqa: E402

from autopilot.control import LqrController, LqrWeights, SdreController, Setpoint  # noqa: E402
from autopilot.control.lqr import MODE_INPUTS, MODE_STATES  # noqa: E402
from sim.params import load_vehicle  # noqa: E402
from sim.plant import Plant, initial_state  # noqa: E402
from sim.plant_error import parse_plant_error  # noqa: E402

PARTS = ("continuous_discrete", "stiff_lqr", "certified", "handover")
STIFF = LqrWeights(horizontal_position_m=0.5, horizontal_velocity_m_s=1.0, roll_pitch_rad=0.25,
                   roll_pitch_torque_n_m=0.8)  # fmt: skip


def continuous_discrete(vehicle) -> dict:
    """The continuous against the discrete LQR design at four rates, and the hover poles (rad/s)."""
    from autopilot.control.lqr import compare_continuous_discrete

    rows = [compare_continuous_discrete(vehicle, rate_hz=hz) for hz in (100.0, 250.0, 500.0, 1000.0)]
    poles = sorted(rows[0]["continuous_poles"], key=lambda z: (z.real, z.imag))
    keys = ("rate_hz", "gain_rel_diff_fro", "pole_shift_rel_max", "rho_discrete_gain", "rho_continuous_gain")
    return {"rates": [{k: r[k] for k in keys} for r in rows],
            "hover_poles_rad_s": [[float(z.real), float(z.imag)] for z in poles]}  # fmt: skip


def stiff_lqr(vehicle, step_deg: int) -> dict:
    """Recovery limits of the default and the stiff LQR weights, position and altitude mode."""
    angles = list(range(10, 181, step_deg))
    out = {"stiff_weights": {"horizontal_position_m": 0.5, "horizontal_velocity_m_s": 1.0, "roll_pitch_rad": 0.25,
                             "roll_pitch_torque_n_m": 0.8}}  # fmt: skip
    for name, weights in (("default", LqrWeights()), ("stiff", STIFF)):
        out[name] = {mode: recovery_limit(lambda v, w=weights: LqrController(v, weights=w), mode, vehicle, angles, 5.0)
                     for mode in ("position", "altitude")}  # fmt: skip
    return out


def certified(vehicle, angles_deg, duration_s: float) -> dict:
    """Largest closed-loop real part of the SDRE's certified gains along recoveries, and the check's cost."""
    dt = 1.0 / CONTROL_HZ
    sub = PLANT_HZ // CONTROL_HZ
    worst = -math.inf
    worst_at = None
    check_s = []
    samples = skipped = 0
    for mode in ("altitude", "position"):
        setpoint = Setpoint(mode=mode, position_m=(0.0, 0.0, ALT0_M))
        states, inputs = list(MODE_STATES[mode]), list(MODE_INPUTS[mode])
        for roll in angles_deg:
            ctrl, probe = SdreController(vehicle), SdreController(vehicle)
            plant = Plant(vehicle, rate_hz=PLANT_HZ, state=initial_state(
                vehicle, position_m=(0.0, 0.0, ALT0_M), euler_rad=(math.radians(roll), 0.0, 0.0)))  # fmt: skip
            truth = plant.truth()
            for k in range(int(round(duration_s * CONTROL_HZ))):
                x = truth.euler_state()
                probe.last_rotor_speed_rad_s = ctrl.last_rotor_speed_rad_s.copy()  # the gyroscopic term's speeds
                k_full, info = probe.sdre_gain(mode, x)
                samples += 1
                if k_full is None:  # the controller falls back on this sample: no certified gain to check
                    skipped += 1
                else:
                    a, b = probe.sdc(x)
                    a_cl = a[np.ix_(states, states)] - b[np.ix_(states, inputs)] @ k_full[np.ix_(inputs, states)]
                    t0 = time.perf_counter()
                    re = float(np.linalg.eigvals(a_cl).real.max())
                    check_s.append(time.perf_counter() - t0)
                    if re > worst:
                        worst, worst_at = re, {"mode": mode, "start_roll_deg": roll, "time_s": k * dt}
                cmd = ctrl.compute(k * dt, x, setpoint, dt).rotor_speed_cmd_rad_s
                for _ in range(sub):
                    truth = plant.step(cmd)
    return {"samples": samples, "samples_without_a_gain": skipped, "largest_closed_loop_real_part_rad_s": worst,
            "largest_at": worst_at, "eigenvalue_check_median_us": float(np.median(check_s) * 1e6),
            "start_rolls_deg": list(angles_deg), "flight_s": duration_s, "modes": ["altitude", "position"]}  # fmt: skip


def handover(vehicle, settle_s: float) -> dict:
    """Rotor-speed jumps of an LQR-to-SDRE handover after hovering a 10 % heavier plant, rad/s."""
    heavy = parse_plant_error("mass=+0.1").apply(vehicle)
    dt = 1.0 / CONTROL_HZ
    sub = PLANT_HZ // CONTROL_HZ
    setpoint = Setpoint(mode="altitude", position_m=(0.0, 0.0, ALT0_M))
    lqr = LqrController(vehicle)
    plant = Plant(heavy, rate_hz=PLANT_HZ, state=initial_state(heavy, position_m=(0.0, 0.0, ALT0_M)))
    truth = plant.truth()
    n = int(round(settle_s * CONTROL_HZ))
    for k in range(n):
        cmd = lqr.compute(k * dt, truth.euler_state(), setpoint, dt).rotor_speed_cmd_rad_s
        for _ in range(sub):
            truth = plant.step(cmd)
    x_hover = truth.euler_state()
    out = {"plant_mass_error": 0.1, "settle_s": settle_s, "altitude_integral_m_s": lqr.altitude_integral_m_s,
           "hover_rotor_speed_rad_s": float(lqr.params.hover_rotor_speed_rad_s),
           "jump_rad_s": {}}  # fmt: skip
    for roll_deg in (0.0, 5.0, 20.0):
        x = x_hover.copy()
        x[6] += math.radians(roll_deg)
        before, after = LqrController(vehicle), SdreController(vehicle)
        before.handover(lqr)
        after.handover(lqr)
        t = n * dt
        u_lqr = before.compute(t, x, setpoint, dt).rotor_speed_cmd_rad_s
        u_sdre = after.compute(t, x, setpoint, dt).rotor_speed_cmd_rad_s
        out["jump_rad_s"][f"roll_{roll_deg:g}_deg"] = float(np.abs(u_sdre - u_lqr).max())
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS))
    ap.add_argument("--step", type=int, default=5, help="stiff_lqr: roll step, deg (the sweep starts at 10)")
    ap.add_argument("--certified-flight", type=float, default=2.0, help="certified: each recovery's length, s")
    ap.add_argument("--handover-settle", type=float, default=20.0, help="handover: the LQR's hover before it, s")
    args = ap.parse_args(argv)
    vehicle = load_vehicle("default")
    t0 = time.perf_counter()
    report = {}
    if "continuous_discrete" in args.parts:
        report["continuous_discrete"] = continuous_discrete(vehicle)
    if "stiff_lqr" in args.parts:
        report["stiff_lqr"] = stiff_lqr(vehicle, args.step)
    if "certified" in args.parts:
        report["certified"] = certified(vehicle, list(range(10, 171, 10)), args.certified_flight)
    if "handover" in args.parts:
        report["handover"] = handover(vehicle, args.handover_settle)
    report["setup"] = (f"sim.plant.Plant at {PLANT_HZ} Hz, controllers at {CONTROL_HZ} Hz on the true state, "
                       f"default vehicle, start at {ALT0_M} m")  # fmt: skip
    report["wall_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
