"""Plant step cost: quadpilot's against RotorPy's ``Multirotor.step``, in one run.

Prints one JSON object.  Ours: one 1 kHz step of the rigid body, the DC
motors, the battery and the sensor suite (IMU with its fusion filter at
100 Hz, ultrasonic at 20 Hz), hovering.  RotorPy's: ``Multirotor.step`` of
its Hummingbird hovering at its trim rotor speeds with the same 1 ms step,
measured in its own virtual environment (created on first use under
``benchmarks/.rotorpy-venv``; RotorPy pins its own numpy/scipy) at the same
time on the same machine.

Run: ``python benchmarks/plant.py [--steps N] [--no-rotorpy]``.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
import venv
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROTORPY_VENV = HERE / ".rotorpy-venv"
ROTORPY_VERSION = "3.0.0"
TARGET_SPEEDUP = 30.0

ROTORPY_SCRIPT = r"""
import json, sys, time
import numpy as np
from rotorpy.vehicles.multirotor import Multirotor
from rotorpy.vehicles.hummingbird_params import quad_params
steps = int(sys.argv[1])
# hover trim of the Hummingbird: thrust = k_eta omega^2 per rotor carries m g
omega_h = float(np.sqrt(quad_params['mass'] * 9.81 / (4 * quad_params['k_eta'])))
state = {'x': np.array([0.0, 0.0, 2.0]), 'v': np.zeros(3), 'q': np.array([0, 0, 0, 1.0]),
         'w': np.zeros(3), 'wind': np.zeros(3), 'rotor_speeds': np.full(4, omega_h)}
vehicle = Multirotor(quad_params, initial_state=state)
control = {'cmd_motor_speeds': np.full(4, omega_h)}
for _ in range(50):
    state = vehicle.step(state, control, 0.001)
times = np.empty(steps)
for i in range(steps):
    t0 = time.perf_counter()
    state = vehicle.step(state, control, 0.001)
    times[i] = time.perf_counter() - t0
print(json.dumps({"median_us": float(np.median(times) * 1e6), "p99_us": float(np.percentile(times, 99) * 1e6),
                  "steps": steps, "final_altitude_m": float(state['x'][2])}))
"""


def ensure_rotorpy_env() -> Path:
    """The RotorPy virtual environment's python, created and filled on first use."""
    python = ROTORPY_VENV / "bin" / "python"
    if not python.exists():
        venv.create(ROTORPY_VENV, with_pip=True)
    check = subprocess.run([str(python), "-c", "import rotorpy"], capture_output=True)
    if check.returncode != 0:
        subprocess.run(
            [str(python), "-m", "pip", "install", "-q", f"rotorpy=={ROTORPY_VERSION}"],
            check=True,
            stdout=sys.stderr,
        )
    return python


def measure_rotorpy(steps: int) -> dict:
    python = ensure_rotorpy_env()
    out = subprocess.run([str(python), "-c", ROTORPY_SCRIPT, str(steps)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def measure_ours(steps: int) -> dict:
    from sim.params import load_vehicle
    from sim.plant import Plant, initial_state
    from sim.sensors import SensorSuite

    vehicle = load_vehicle("default")
    plant = Plant(vehicle, rate_hz=1000.0, state=initial_state(vehicle, position_m=(0.0, 0.0, 2.0)))
    sensors = SensorSuite(vehicle.sensors, vehicle.environment.gravity_m_s2, np.random.default_rng(1))
    cmd = np.full(4, vehicle.hover_rotor_speed_rad_s)
    for _ in range(2000):  # compile and warm up
        sensors.sample(plant.step(cmd))
    plant_only = np.empty(steps)
    total = np.empty(steps)
    for i in range(steps):
        t0 = time.perf_counter()
        truth = plant.step(cmd)
        t1 = time.perf_counter()
        sensors.sample(truth)
        t2 = time.perf_counter()
        plant_only[i] = t1 - t0
        total[i] = t2 - t0
    return {
        "median_us": float(np.median(total) * 1e6),
        "p99_us": float(np.percentile(total, 99) * 1e6),
        "mean_us": float(np.mean(total) * 1e6),
        "plant_without_sensors_median_us": float(np.median(plant_only) * 1e6),
        "steps": steps,
        "final_altitude_m": float(truth.position_m[2]),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="timed steps for ours (RotorPy gets a tenth)")
    parser.add_argument("--no-rotorpy", action="store_true", help="skip the baseline")
    args = parser.parse_args(argv)
    result = {
        "benchmark": "plant_step",
        "plant_rate_hz": 1000.0,
        "machine": {"python": platform.python_version(), "processor": platform.machine()},
        "ours": measure_ours(args.steps),
    }
    if not args.no_rotorpy:
        result["rotorpy"] = measure_rotorpy(max(args.steps // 10, 200))
        result["rotorpy"]["version"] = ROTORPY_VERSION
        result["speedup"] = result["rotorpy"]["median_us"] / result["ours"]["median_us"]
        result["target_speedup"] = TARGET_SPEEDUP
        result["meets_target"] = result["speedup"] >= TARGET_SPEEDUP
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
