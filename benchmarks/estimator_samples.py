"""The compiled estimator against its reference path, on the same flights in the same run.

Run as ``.venv/bin/python benchmarks/estimator_samples.py``; prints one JSON object.
The compiled path (:mod:`autopilot.estimation.compiled`, the default) and the
reference path (``compiled=False``; inside
:func:`autopilot.estimation.compiled.reference_estimators` for flights whose
estimators ``fly`` builds) side by side:

``per_call``
    The estimator's inputs of a real flight (LQG, 5 s from 40 deg of roll at
    2 m: the applied wrench and the readings of every sample, taken from
    ``fly``'s own loop) replayed through a compiled and a reference estimator
    built by the flight's own code, for several switch specs, whole replays
    taking turns (interleaving call by call would let one path warm the
    other's caches): the best repetition's median us of ``predict``, of an
    ``update`` (with ``current_x``) with and without an IMU reading and of a
    whole sample, CPU us a sample (``time.process_time`` over each replay),
    the largest difference of their states and covariances over every
    sample, and whether their counters are identical.
``flights``
    ``fly_traced`` of a hover and a 40 deg roll recovery (20 s, 500 Hz
    control, 1 kHz plant) for LQG and SDRE, with each path: real-time factor,
    the estimator's median us a sample, the largest difference of the true
    and estimated states, and whether the outcomes are identical.
``trials``
    roa-style trials (5 s from a roll of 20 to 80 deg, LQG and SDRE):
    recovered, settle time, fallbacks, the largest state difference.

BLAS is limited to one thread; the load average is printed (the machine may be shared).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from autopilot.estimation.compiled import reference_estimators  # noqa: E402
from autopilot.sitl.headless import FlightCase, fly_prepared, fly_traced, plant_vehicle_of, prepare  # noqa: E402
from sim.params import load_vehicle  # noqa: E402

SPECS = ("kalman", "paper", "ekf", "default-gate-gyro_bias", "paper+covariance+gate")
CONTROL_RATE_HZ, PLANT_RATE_HZ = 500.0, 1000.0


def recorded_inputs(case: FlightCase, vehicle) -> list:
    """``(wrench_applied, dt, readings)`` of every sample of ``case``'s flight, as its estimator got them."""
    world, onboard, setpoint = prepare(case, plant_vehicle_of(case, vehicle), vehicle)
    calls = [(onboard._wrench_applied.copy(), onboard.dt_s, None)]

    def advance(cmd, dt):
        readings = world.advance(cmd, dt)
        calls.append((np.array(onboard._wrench_applied), onboard.dt_s, readings))  # what the next sample fuses
        return readings

    fly_prepared(case, world, onboard, setpoint, advance=advance)
    return calls[:-1]


def estimator_of(case: FlightCase, vehicle, reference: bool):
    """The estimator ``case``'s flight builds, on the compiled or the reference path."""
    if reference:
        with reference_estimators():
            return prepare(case, plant_vehicle_of(case, vehicle), vehicle)[1].estimator
    return prepare(case, plant_vehicle_of(case, vehicle), vehicle)[1].estimator


def replay(est, calls) -> dict:
    """Feed ``calls`` to ``est``: per-call wall times, the CPU seconds, every sample's ``x`` and ``P``."""
    clock, cpu = time.perf_counter, time.process_time
    n = len(calls)
    t = {"predict": np.empty(n), "update": np.empty(n), "sample": np.empty(n)}
    xs = np.empty((n, est.x.size))
    ps = np.empty((n, *est.covariance.shape))
    c0 = cpu()
    for i, (w, dt, readings) in enumerate(calls):
        t0 = clock()
        est.predict(w, dt)
        t1 = clock()
        est.update(readings)
        est.current_x()
        t2 = clock()
        t["predict"][i], t["update"][i], t["sample"][i] = t1 - t0, t2 - t1, t2 - t0
        xs[i], ps[i] = est.x, est.covariance
    return {"times": t, "cpu_s": cpu() - c0, "x": xs, "P": ps, "counters": est.counters}


def _max_diff(a: np.ndarray, b: np.ndarray) -> float:
    """Largest ``|a - b|``, equal infinities (a fixed covariance's unobserved states) counted as 0."""
    same = a == b
    with np.errstate(invalid="ignore"):
        d = np.where(same, 0.0, np.abs(a - b))
    return float(np.nan_to_num(d, nan=np.inf).max())


def per_call(spec: str, vehicle, duration_s: float, reps: int) -> dict:
    """Whole replays of one flight's inputs, the two paths taking turns (order swapped each repetition)."""
    case = FlightCase(controller="lqg", estimator=spec, roll0_deg=40.0, duration_s=duration_s,
                      control_rate_hz=CONTROL_RATE_HZ, plant_rate_hz=PLANT_RATE_HZ)  # fmt: skip
    calls = recorded_inputs(case, vehicle)
    imu = np.array([r is not None and r.imu is not None for _, _, r in calls])
    runs = {"compiled": [], "reference": []}
    for rep in range(reps):
        for path in ("compiled", "reference") if rep % 2 == 0 else ("reference", "compiled"):
            est = estimator_of(case, vehicle, path == "reference")
            assert est.compiled == (path == "compiled")
            runs[path].append(replay(est, calls))
    a, b = runs["compiled"][0], runs["reference"][0]

    def med(path, key, mask=None):  # the best repetition's median (the least disturbed by the machine's load)
        return round(min(float(np.median(r["times"][key] if mask is None else r["times"][key][mask]))
                         for r in runs[path]) * 1e6, 2)  # fmt: skip

    return {
        "spec": spec, "samples": len(calls), "reps": reps,
        "median_us": {p: {"predict": med(p, "predict"), "update_imu": med(p, "update", imu),
                          "update_none": med(p, "update", ~imu), "sample": med(p, "sample")} for p in runs},
        "cpu_us_per_sample": {p: round(min(r["cpu_s"] for r in runs[p]) / len(calls) * 1e6, 2) for p in runs},
        "max_abs_diff_x": _max_diff(a["x"], b["x"]), "max_abs_diff_P": _max_diff(a["P"], b["P"]),
        "counters_identical": a["counters"] == b["counters"],
    }  # fmt: skip


def outcome(r) -> tuple:
    return (r.recovered, r.touched_ground, r.settle_time_s, r.fallbacks, r.criterion)


def compare_flight(case: FlightCase, vehicle) -> dict:
    new, tn = fly_traced(case, vehicle)
    with reference_estimators():
        old, to = fly_traced(case, vehicle)
    return {
        "real_time_factor": {"compiled": round(new.real_time_factor, 2), "reference": round(old.real_time_factor, 2)},
        "estimator_us_median": {"compiled": round(float(np.median(tn.estimator_s)) * 1e6, 2),
                                "reference": round(float(np.median(to.estimator_s)) * 1e6, 2)},
        "max_abs_diff_true_x": float(np.abs(tn.true_x - to.true_x).max()),
        "max_abs_diff_est_x": float(np.abs(tn.est_x - to.est_x).max()),
        "outcomes_identical": outcome(new) == outcome(old),
        "recovered": new.recovered,
    }  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds per flight")
    parser.add_argument("--replay-duration", type=float, default=5.0, help="simulated seconds of the replayed flight")
    parser.add_argument("--reps", type=int, default=3, help="replays per spec")
    parser.add_argument("--vehicle", default="default")
    args = parser.parse_args(argv)
    if not (args.duration > 0 and args.replay_duration > 0 and args.reps >= 1):
        parser.error("--duration and --replay-duration must be > 0, --reps >= 1")
    vehicle = load_vehicle(args.vehicle)
    from autopilot.sitl.warmup import warm_up

    warm_up(vehicle)
    with reference_estimators():  # the reference path's kernels, called from Python, loaded too
        for spec in SPECS:
            estimator_of(FlightCase(controller="lqg", estimator=spec), vehicle, True)
            fly_traced(FlightCase(controller="lqg", estimator=spec, roll0_deg=40.0, duration_s=0.05), vehicle)
    load_before = os.getloadavg()
    replay = [per_call(spec, vehicle, args.replay_duration, args.reps) for spec in SPECS]
    flights = {}
    for ctrl in ("lqg", "sdre"):
        for name, roll in (("hover", 0.0), ("roll40", 40.0)):
            case = FlightCase(controller=ctrl, estimator="kalman", roll0_deg=roll, duration_s=args.duration,
                              control_rate_hz=CONTROL_RATE_HZ, plant_rate_hz=PLANT_RATE_HZ)  # fmt: skip
            flights[f"{ctrl}_{name}"] = compare_flight(case, vehicle)
    trials = []
    for ctrl in ("lqg", "sdre"):
        for roll in (20.0, 40.0, 60.0, 80.0):
            case = FlightCase(controller=ctrl, estimator="kalman", roll0_deg=roll, duration_s=5.0)
            r = compare_flight(case, vehicle)
            trials.append({"controller": ctrl, "roll0_deg": roll, **r})
    report = {
        "benchmark": "estimator_samples",
        "per_call": replay,
        "flights": flights,
        "trials": trials,
        "max_abs_diff_states": max(max(f["max_abs_diff_true_x"], f["max_abs_diff_est_x"])
                                   for f in [*flights.values(), *trials]),
        "outcomes_identical": all(f["outcomes_identical"] for f in [*flights.values(), *trials]),
        "load_average": {"before": load_before, "after": os.getloadavg()},
        "cpus_visible": os.cpu_count(),
    }  # fmt: skip
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
