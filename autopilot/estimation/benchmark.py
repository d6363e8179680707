"""Per-sample cost of the estimators: ``python -m autopilot.estimation.benchmark``.

Records the sensor readings of a simulated hover (plant at 1 kHz, readings
gathered per 2 ms control period, as :class:`sim.world.World` delivers them),
then times ``predict`` + ``update`` over them for each estimator kind, with
and without the position sensor.  Reports the mean wall time per control
sample (best of ``--repeat`` passes, to shed scheduler noise).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sim.params import load_vehicle
from sim.plant import initial_state
from sim.world import World

from .kalman import KINDS, KalmanEstimator


def record(vehicle, seconds: float, rate_hz: float, position_sensor: bool, seed: int = 0):
    """Readings of an open-loop hover at 1 m, one entry per control period."""
    world = World(vehicle, np.random.default_rng(seed), state=initial_state(vehicle, position_m=(0.0, 0.0, 1.0)),
                  position_sensor=position_sensor)  # fmt: skip
    cmd = [vehicle.hover_rotor_speed_rad_s] * 4
    return [world.advance(cmd, 1.0 / rate_hz) for _ in range(round(seconds * rate_hz))]


def time_per_sample_s(estimator, readings, wrench, dt_s: float, repeat: int = 3) -> float:
    """Best-of-``repeat`` mean time of ``predict`` + ``update`` per sample, s."""
    best = float("inf")
    for _ in range(repeat):
        estimator.reset(np.r_[0.0, 0.0, 1.0, np.zeros(9)])
        t0 = time.perf_counter()
        for r in readings:
            estimator.predict(wrench, dt_s)
            estimator.update(r)
        best = min(best, (time.perf_counter() - t0) / len(readings))
    return best


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicle", default="default")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rate-hz", type=float, default=500.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    vehicle = load_vehicle(args.vehicle)
    dt = 1.0 / args.rate_hz
    for position in (False, True):
        readings = record(vehicle, args.seconds, args.rate_hz, position)
        for kind in KINDS:
            est = KalmanEstimator(vehicle, args.rate_hz, kind=kind, position_sensor=position)
            cost = time_per_sample_s(est, readings, est.model.hover_wrench, dt, args.repeat)
            print(f"{kind:13s} position_sensor={position!s:5s}: {cost * 1e6:6.1f} us per sample at {args.rate_hz:g} Hz")


if __name__ == "__main__":
    main()
