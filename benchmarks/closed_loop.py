"""Closed-loop speed of ``quad-sim fly``: real-time factor and where the time goes.

Prints one JSON object.  For LQG (LQR on the Kalman estimate) and SDRE (on
the same Kalman estimator), at a 500 Hz control rate and a 1 kHz plant, single
threaded, each of two 20 s flights:

* ``hover``: start level at 2 m, hold it;
* ``roll40``: start at 40 deg of roll (a toss), recover and hold.

``real_time_factor`` is :func:`autopilot.sitl.headless.fly`'s own figure
(simulated seconds over the wall time of its loop), the median of
``--runs`` runs, against the issue's targets (LQG >= 50x, SDRE >= 10x).

The per-stage breakdown (microseconds per control sample, means, so they add
up to the total) comes from one more run of ``fly``'s own loop
(:func:`autopilot.sitl.headless.fly_prepared`) handed a world advance with
``time.perf_counter`` around it, so the product's loop carries no probes:

* ``plant_sensors``: ``World.advance`` (plant steps, environment, sensors);
* ``estimator``: predict + update + the estimate (``Onboard.last_stats.estimator_s``);
* ``controller``: ``controller.compute``, mixer included (``Onboard.last_stats.controller_s``);
  ``mixer`` is the mixer alone, the same demands replayed through ``Mixer.mix``;
* ``other``: the rest of the sample (``Onboard.step`` outside those two, the
  flight's bookkeeping, the probes themselves).

Numba is warmed up (every kernel compiled or loaded from its cache) before
anything is timed.  Run: ``.venv/bin/python benchmarks/closed_loop.py``
(``--runs``, ``--duration``, ``--pin CPU`` to pin the process to one CPU).

``--baseline DIR`` also flies the same four flights on the source tree in DIR
(e.g. ``git archive REV | tar -x -C DIR``) and on this one, each in its own
process, alternating, ``--runs`` rounds of five flights each:
``baseline_comparison`` gives per flight the best and the median over the
rounds of each round's least CPU time a control sample
(``time.process_time`` around :func:`~autopilot.sitl.headless.fly_prepared`:
less disturbed by other processes than the wall time on a shared machine),
and whether the two trees flew the same flight bit for bit (true and
estimated states, and the result outside its timing fields).  A tree from
before the folder-per-role layout (``autopilot/headless.py``, no
``fly_prepared``) is timed over the whole ``fly_traced`` (set-up and
judgement included), and so is this one then (``timed``: ``whole``).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"  # one core: set before numpy (and its BLAS) is imported

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from autopilot.sitl.headless import FlightCase, fly, fly_prepared, plant_vehicle_of, prepare  # noqa: E402
from sim.params import load_vehicle  # noqa: E402

CONTROL_RATE_HZ = 500.0
PLANT_RATE_HZ = 1000.0
TARGETS = {"lqg": 50.0, "sdre": 10.0}
CONTROLLERS = {"lqg": dict(controller="lqg", estimator="kalman"), "sdre": dict(controller="sdre", estimator="kalman")}
FLIGHTS = {"hover": dict(roll0_deg=0.0), "roll40": dict(roll0_deg=40.0)}


def flight_case(controller: str, flight: str, duration_s: float) -> FlightCase:
    return FlightCase(**CONTROLLERS[controller], **FLIGHTS[flight], duration_s=duration_s,
                      control_rate_hz=CONTROL_RATE_HZ, plant_rate_hz=PLANT_RATE_HZ)  # fmt: skip


def instrumented(case: FlightCase, vehicle) -> dict:
    """``fly``'s loop with a clock around the world's advance; us per sample."""
    world, onboard, setpoint = prepare(case, plant_vehicle_of(case, vehicle), vehicle)
    plant_s: list[float] = []
    demands: list[np.ndarray] = []
    clock = time.perf_counter

    def timed_advance(cmd, dt):
        demands.append(onboard.last_output.wrench_demand)  # the sample's demand, replayed through the mixer below
        t_b = clock()
        readings = world.advance(cmd, dt)
        plant_s.append(clock() - t_b)
        return readings

    result, trace = fly_prepared(case, world, onboard, setpoint, advance=timed_advance)
    n = len(trace.time_s)
    wall = result.wall_s
    plant_s, est_s, ctrl_s = np.array(plant_s), trace.estimator_s, trace.controller_s
    fallbacks, touched = result.fallbacks, result.touched_ground
    mixer = onboard.mixer
    mix_s = np.empty(n)
    for k in range(n):  # the mixer alone, on the same demands
        t0 = clock()
        mixer.mix(demands[k])
        mix_s[k] = clock() - t0
    us = 1e6
    stages = {
        "plant_sensors": float(plant_s.mean() * us),
        "estimator": float(est_s.mean() * us),
        "controller": float(ctrl_s.mean() * us),
    }
    total = wall / n * us
    stages["other"] = total - sum(stages.values())
    stages["total"] = total
    return {
        "mean_us": {k: round(v, 2) for k, v in stages.items()},
        "median_us": {
            "plant_sensors": round(float(np.median(plant_s) * us), 2),
            "estimator": round(float(np.median(est_s) * us), 2),
            "controller": round(float(np.median(ctrl_s) * us), 2),
        },
        "mixer_mean_us": round(float(mix_s.mean() * us), 2),
        "instrumented_real_time_factor": round(case.duration_s / wall, 2),
        "fallbacks": int(fallbacks),
        "touched_ground": bool(touched),
    }


# one round on one tree, in a process of its own whose path starts with that tree (API common to older trees)
_ROUND = r"""
import hashlib, json, os, sys, time
sys.path.insert(0, sys.argv[1])
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"
try:
    from autopilot.sitl.headless import FlightCase, fly, fly_traced, plant_vehicle_of, prepare
    from autopilot.sitl.headless import fly_prepared
except ImportError:  # a tree before the folder-per-role layout: only the whole flight is timed (sys.argv[5])
    from autopilot.headless import FlightCase, fly, fly_traced
from sim.params import load_vehicle
cases = json.loads(sys.argv[2])
whole = sys.argv[5] == "whole"
vehicle = load_vehicle(sys.argv[3])
for c in cases:
    fly(FlightCase(**dict(c, duration_s=0.5)), vehicle)
out = []
timing = {"controller_time_us", "estimator_time_us", "wall_s", "real_time_factor"}
for c in cases:
    case = FlightCase(**c)
    cpu = []
    for _ in range(int(sys.argv[4])):  # the same flight again: the quietest run is the code's cost
        if whole:
            t0 = time.process_time()
            result, trace = fly_traced(case, vehicle)
        else:
            world, onboard, setpoint = prepare(case, plant_vehicle_of(case, vehicle), vehicle)
            t0 = time.process_time()
            result, trace = fly_prepared(case, world, onboard, setpoint)
        cpu.append(time.process_time() - t0)
    cpu = min(cpu)
    digest = hashlib.sha256(trace.time_s.tobytes() + trace.true_x.tobytes() + trace.est_x.tobytes())
    digest.update(repr({k: v for k, v in result.to_dict().items() if k not in timing}).encode())
    out.append({"cpu_us_per_sample": cpu / len(trace.time_s) * 1e6,
                "wall_us_per_sample": result.wall_s / len(trace.time_s) * 1e6, "digest": digest.hexdigest()})
print(json.dumps(out))
"""


def baseline_comparison(baseline: Path, rounds: int, duration_s: float, vehicle: str, repeats: int = 5) -> dict:
    """The four flights on this tree and on ``baseline``, alternating rounds, each round in a new process
    flying each flight ``repeats`` times (its least CPU time a sample counts)."""
    names = [(c, f) for c in CONTROLLERS for f in FLIGHTS]
    cases = [dict(**CONTROLLERS[c], **FLIGHTS[f], duration_s=duration_s, control_rate_hz=CONTROL_RATE_HZ,
                  plant_rate_hz=PLANT_RATE_HZ) for c, f in names]  # fmt: skip
    trees = {"this": Path(__file__).resolve().parent.parent, "baseline": baseline.resolve()}
    timed = "loop" if _has_layout(trees["baseline"]) else "whole"  # the same span on both trees
    runs: dict[str, list] = {k: [] for k in trees}
    for _ in range(rounds):
        for key, tree in trees.items():
            done = subprocess.run([sys.executable, "-c", _ROUND, str(tree), json.dumps(cases), vehicle, str(repeats),
                                   timed], capture_output=True, text=True, check=True)  # fmt: skip
            runs[key].append(json.loads(done.stdout.strip().splitlines()[-1]))
    flights = {}
    for i, (c, f) in enumerate(names):
        row = {}
        for key in trees:
            cpu = [r[i]["cpu_us_per_sample"] for r in runs[key]]
            row[f"{key}_cpu_us_per_sample"] = {"best": round(min(cpu), 2), "median": round(statistics.median(cpu), 2)}
        digests = {r[i]["digest"] for key in trees for r in runs[key]}
        row["identical_flights"] = len(digests) == 1
        row["cpu_speedup_best"] = round(row["baseline_cpu_us_per_sample"]["best"]
                                        / row["this_cpu_us_per_sample"]["best"], 3)  # fmt: skip
        flights[f"{c}_{f}"] = row
    return {"baseline": str(trees["baseline"]), "rounds": rounds, "timed": timed, "flights": flights,
            "all_identical": all(r["identical_flights"] for r in flights.values())}  # fmt: skip


def _has_layout(tree: Path) -> bool:
    """Whether ``tree`` has the folder-per-role layout (``autopilot/sitl/headless.py``, with ``fly_prepared``)."""
    return (tree / "autopilot" / "sitl" / "headless.py").is_file()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="runs of fly() per flight (median)")
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds per flight")
    parser.add_argument("--pin", type=int, default=None, metavar="CPU", help="pin the process to this CPU")
    parser.add_argument("--vehicle", default="default")
    parser.add_argument("--baseline", type=Path, default=None, metavar="DIR",
                        help="also fly the same flights on the source tree in DIR, alternating (see above)")
    args = parser.parse_args(argv)
    if args.baseline is not None and not (_has_layout(args.baseline)
                                          or (args.baseline / "autopilot" / "headless.py").is_file()):
        parser.error(f"--baseline: {args.baseline} is not a quadpilot source tree")
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})
    vehicle = load_vehicle(args.vehicle)

    for controller in CONTROLLERS:  # warm-up: compile (or load) every numba kernel on the path
        for flight in FLIGHTS:
            fly(flight_case(controller, flight, 0.5), vehicle)

    results = []
    breakdown: dict[str, dict] = {}
    for controller in CONTROLLERS:
        breakdown[controller] = {}
        for flight in FLIGHTS:
            case = flight_case(controller, flight, args.duration)
            runs = [fly(case, vehicle) for _ in range(args.runs)]
            rtf = [r.real_time_factor for r in runs]
            median = statistics.median(rtf)
            results.append({
                "controller": controller,
                "estimator": case.estimator,
                "flight": flight,
                "real_time_factor_runs": [round(x, 2) for x in rtf],
                "real_time_factor": round(median, 2),
                "target": TARGETS[controller],
                "pass": bool(median >= TARGETS[controller]),
                "recovered": all(r.recovered for r in runs),
                "controller_time_us_median": round(statistics.median(r.controller_time_us["median"] for r in runs), 2),
                "estimator_time_us_median": round(statistics.median(r.estimator_time_us["median"] for r in runs), 2),
            })  # fmt: skip
            breakdown[controller][flight] = instrumented(case, vehicle)

    try:
        load = os.getloadavg()
    except OSError:
        load = None
    report = {
        "benchmark": "closed_loop",
        "control_rate_hz": CONTROL_RATE_HZ,
        "plant_rate_hz": PLANT_RATE_HZ,
        "duration_s": args.duration,
        "runs": args.runs,
        "targets": {"lqg_min_real_time_factor": TARGETS["lqg"], "sdre_min_real_time_factor": TARGETS["sdre"]},
        "pass": all(r["pass"] for r in results),
        "results": results,
        "breakdown_us_per_sample": breakdown,
        "machine": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "numba": __import__("numba").__version__,
            "processor": platform.machine(),
            "cpus_visible": os.cpu_count(),
            "pinned_cpu": args.pin,
            "load_average": load,
        },
    }
    if args.baseline is not None:
        report["baseline_comparison"] = baseline_comparison(args.baseline, args.runs, args.duration, args.vehicle)
        try:
            report["machine"]["load_average_after"] = os.getloadavg()
        except OSError:
            pass
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
