"""The largest initial roll each controller recovers from, with the true state.

Run as ``.venv/bin/python benchmarks/recovery_limits.py``; prints JSON.

The full nonlinear plant (``sim.plant.Plant`` at 1 kHz: DC motors, rotor
limits) is flown from hover at 2 m with an initial roll of 10, 15, 20, ...
deg and no rates, the controller at 500 Hz fed the true state, for 5 s.
Criterion (the same as the closed-loop tests in
``tests/autopilot/test_control.py``): at the end, roll, pitch and yaw within
2 deg of level and the altitude within 0.1 m of 2 m, and the vehicle never
touched the ground.  The limit is the largest roll with every smaller one
recovered (the sweep stops at the first failure, which is reported too).

Controllers: the LQR and the SDRE variants of the table in
:mod:`autopilot.control.sdre` (vertical-thrust or wrench factorisation,
constant or tilt-scheduled Q); modes ``altitude`` (no horizontal feedback)
and ``position``.  ``documented_deg`` repeats that table, so that a change in
the plant or the controllers that moves a limit shows up here.

Options: ``--controllers lqr sdre`` (default: all), ``--modes altitude``,
``--step 5``, ``--max 180``, ``--duration 5``.  The whole sweep takes about
a minute.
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

from autopilot.control import LqrController, LqrWeights, SdreController, Setpoint, tilt_scheduled_q  # noqa: E402
from sim.params import load_vehicle  # noqa: E402
from sim.plant import Plant, initial_state  # noqa: E402

CONTROL_HZ = 500
PLANT_HZ = 1000
ALT0_M = 2.0
ATTITUDE_TOL_DEG = 2.0
ALTITUDE_TOL_M = 0.1
CRITERION = (
    "after the flight: roll, pitch and yaw within 2 deg of level, altitude within 0.1 m of the 2 m start, "
    "never touched the ground; limit = largest roll with every smaller one recovered"
)

CONTROLLERS = {
    "lqr": lambda v: LqrController(v),
    "sdre": lambda v: SdreController(v),
    "sdre_tilt_q": lambda v: SdreController(v, q_of_x=tilt_scheduled_q(LqrWeights())),
    "sdre_wrench": lambda v: SdreController(v, factorization="wrench"),
    "sdre_wrench_tilt_q": lambda v: SdreController(v, factorization="wrench", q_of_x=tilt_scheduled_q(LqrWeights())),
}
MODES = ("altitude", "position")
# the table of autopilot/control/sdre.py (LQR: lqr.py's weights discussion)
DOCUMENTED_DEG = {
    "lqr": {"altitude": 155, "position": 115},
    "sdre": {"altitude": 160, "position": 70},
    "sdre_tilt_q": {"altitude": 150, "position": 145},
    "sdre_wrench": {"altitude": 75, "position": 60},
    "sdre_wrench_tilt_q": {"altitude": 80, "position": 65},
}


def fly_roll(ctrl, mode: str, roll_deg: float, vehicle, duration_s: float) -> dict:
    """One flight from ``roll_deg`` of roll; the criterion's figures at the last control sample."""
    plant = Plant(vehicle, rate_hz=PLANT_HZ,
                  state=initial_state(vehicle, position_m=(0.0, 0.0, ALT0_M), euler_rad=(math.radians(roll_deg), 0, 0)))  # fmt: skip
    setpoint = Setpoint(mode=mode, position_m=(0.0, 0.0, ALT0_M))
    gear = vehicle.airframe.landing_gear_height_m
    truth = plant.truth()
    sub = PLANT_HZ // CONTROL_HZ
    touched = False
    x = None
    for k in range(int(round(duration_s * CONTROL_HZ))):
        x = truth.euler_state()
        cmd = ctrl.compute(k / CONTROL_HZ, x, setpoint, 1.0 / CONTROL_HZ).rotor_speed_cmd_rad_s
        for _ in range(sub):
            truth = plant.step(cmd)
            touched |= truth.on_ground or truth.position_m[2] <= gear + 1e-3
    att = float(np.degrees(np.abs(x[6:9])).max())
    alt = float(abs(x[2] - ALT0_M))
    return {
        "recovered": bool(att < ATTITUDE_TOL_DEG and alt < ALTITUDE_TOL_M and not touched),
        "final_attitude_err_deg": round(att, 3),
        "final_altitude_err_m": round(alt, 4),
        "touched_ground": bool(touched),
    }


def recovery_limit(make, mode: str, vehicle, angles, duration_s: float) -> dict:
    """Sweep ``angles`` (deg) in order until the first failure."""
    limit = 0
    first_failure = None
    flights = 0
    for deg in angles:
        flights += 1
        r = fly_roll(make(vehicle), mode, deg, vehicle, duration_s)
        if not r["recovered"]:
            first_failure = {"roll_deg": deg, **r}
            break
        limit = deg
    return {"largest_recovered_roll_deg": limit, "first_failure": first_failure, "flights": flights}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controllers", nargs="+", choices=sorted(CONTROLLERS), default=list(CONTROLLERS))
    ap.add_argument("--modes", nargs="+", choices=MODES, default=list(MODES))
    ap.add_argument("--step", type=int, default=5, help="roll step, deg (the sweep starts at 10)")
    ap.add_argument("--max", type=int, default=180, help="largest roll tried, deg")
    ap.add_argument("--duration", type=float, default=5.0, help="flight length, s")
    args = ap.parse_args(argv)
    vehicle = load_vehicle("default")
    angles = list(range(10, args.max + 1, args.step))
    t0 = time.perf_counter()
    results = {}
    for name in args.controllers:
        results[name] = {}
        for mode in args.modes:
            r = recovery_limit(CONTROLLERS[name], mode, vehicle, angles, args.duration)
            r["documented_deg"] = DOCUMENTED_DEG[name][mode]
            results[name][mode] = r
    report = {
        "criterion": CRITERION,
        "setup": f"sim.plant.Plant at {PLANT_HZ} Hz, controller at {CONTROL_HZ} Hz on the true state, "
        f"start level at {ALT0_M} m with roll only, {args.duration} s flights, default vehicle and weights",
        "angles_deg": {"first": angles[0], "step": args.step, "last": angles[-1]},
        "largest_recovered_roll_deg": {
            n: {m: r["largest_recovered_roll_deg"] for m, r in v.items()} for n, v in results.items()
        },  # fmt: skip
        "details": results,
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
