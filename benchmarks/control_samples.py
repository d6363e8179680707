"""Compiled control samples against the reference path, on the same flights in the same run.

Run as ``.venv/bin/python benchmarks/control_samples.py``; prints one JSON object.
The compiled path (:mod:`autopilot.control.sample`, the default) and the
reference path (``compiled=False``; inside
:func:`autopilot.control.sample.reference_samples` for flights whose
controllers ``fly`` builds) are measured side by side:

``per_sample``
    The estimates of a real flight (``fly_traced``, 40 deg of roll, 5 s: LQG,
    SDRE in altitude mode, SDRE with the position sensor) replayed through a
    compiled and a reference controller, alternating sample by sample:
    ``compute``'s median and p99 us per sample for each, and the largest
    difference of their wrench demands, rotor commands and (SDRE) gains.
``care``
    The CARE step alone on the SDRE's matrices of the same replay: the
    reference path's ``CareSolver.solve`` and the compiled sample's call of
    the Newton kernel on the solver's history (what it does inside the
    sample), median us.
``flights``
    ``fly`` of a hover and a 40 deg roll recovery (20 s, 500 Hz control, 1 kHz
    plant, Kalman estimator) for LQG and SDRE, ``--runs`` runs of each path
    alternating: the real-time factors (median) and the largest difference of
    the true and estimated states; the outcomes must be identical.
``trials``
    roa-style trials (``quad-study roa``'s flights: 5 s from a roll of 20 to
    80 deg, two seeds each), LQG and SDRE: recovered, settle time, fallbacks
    and the largest state difference, reference against compiled; the
    outcomes must be identical (``outcomes_identical``).

BLAS is limited to one thread (set before numpy is imported), as in the
control loop.  The machine may be shared: the load average is printed; the
per-sample figures interleave the two paths so that both see the same load.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from autopilot.control import riccati  # noqa: E402
from autopilot.control.interface import Setpoint  # noqa: E402
from autopilot.control.lqr import LqrController  # noqa: E402
from autopilot.control.sample import reference_samples  # noqa: E402
from autopilot.control.sdre import SdreController  # noqa: E402
from autopilot.sitl.headless import FlightCase, fly_traced  # noqa: E402
from sim.params import load_vehicle  # noqa: E402

DT = 1.0 / 500.0
REPLAYS = {
    "lqg": dict(controller="lqg", estimator="kalman", position_sensor=False),
    "sdre_altitude": dict(controller="sdre", estimator="kalman", position_sensor=False),
    "sdre_position": dict(controller="sdre", estimator="kalman", position_sensor=True),
}
TRIAL_ROLLS_DEG = (20.0, 35.0, 50.0, 65.0, 80.0)
TRIAL_SEEDS = (0, 1)


def _us(xs) -> dict:
    a = np.asarray(xs) * 1e6
    return {"median": round(float(np.median(a)), 2), "p99": round(float(np.percentile(a, 99)), 2)}


def per_sample(vehicle, name: str, kw: dict, duration_s: float) -> tuple[dict, dict]:
    """Replay a flight's estimates through both paths; their costs and differences, and the CAREs solved."""
    _, trace = fly_traced(FlightCase(**kw, roll0_deg=40.0, duration_s=duration_s), vehicle)
    mode = "position" if kw["position_sensor"] else "altitude"
    sp = Setpoint(mode=mode, position_m=(0.0, 0.0, 1.0))
    cls = SdreController if kw["controller"] == "sdre" else LqrController
    ctrl = {c: cls(vehicle, compiled=c) for c in (True, False)}
    t = {True: [], False: []}
    d_demand = d_cmd = d_gain = 0.0
    cares = []
    clock = time.perf_counter
    for k, x in enumerate(trace.est_x):
        if cls is SdreController:  # the reference solver's warm start as this sample finds it
            solver = ctrl[False]._solvers[mode]
            if solver._n_hist > 0:
                cares.append((x.copy(), solver._hist.copy(), solver._n_hist, ctrl[False].last_rotor_speed_rad_s.copy()))
        outs = {}
        for c in ((True, False) if k % 2 else (False, True)):  # alternate which goes first
            t0 = clock()
            outs[c] = ctrl[c].compute(k * DT, x, sp, DT)
            t[c].append(clock() - t0)
        d_demand = max(d_demand, float(np.abs(outs[True].wrench_demand - outs[False].wrench_demand).max()))
        d_cmd = max(d_cmd, float(np.abs(outs[True].rotor_speed_cmd_rad_s - outs[False].rotor_speed_cmd_rad_s).max()))
        if cls is SdreController:
            g = {c: ctrl[c]._last_good.get(mode) for c in (True, False)}
            if g[True] is not None and g[False] is not None:
                d_gain = max(d_gain, float(np.abs(g[True] - g[False]).max()))
    out = {
        "samples": len(trace.est_x),
        "compiled_us": _us(t[True]),
        "reference_us": _us(t[False]),
        "speedup_median": round(float(np.median(t[False]) / np.median(t[True])), 2),
        "max_abs_diff": {"wrench_demand": d_demand, "rotor_speed_cmd_rad_s": d_cmd, "gain": d_gain},
    }
    if cls is SdreController:
        out["fallbacks"] = {"compiled": ctrl[True].fallback_counts, "reference": ctrl[False].fallback_counts}
    return out, {"ctrl": ctrl[False], "mode": mode, "cares": cares}


def care_section(rec: dict) -> dict:
    """The CARE step alone, reference (CareSolver.solve) and compiled (the Newton kernel as the sample calls it)."""
    from autopilot.control.sdre import _sdc_reduced_kernel

    ctrl, mode = rec["ctrl"], rec["mode"]
    states, inputs = ctrl._index[mode]
    q, r = ctrl._reduced_qr[mode]
    vertical = ctrl.factorization == "vertical_thrust"
    t_ref, t_new, d_gain = [], [], 0.0
    clock = time.perf_counter
    for x, hist, n_hist, rotors in rec["cares"]:
        a, b, _ = _sdc_reduced_kernel(x, ctrl._consts, rotors, vertical, ctrl.tilt_cos_min, states, inputs)
        solver = riccati.CareSolver()
        solver._hist, solver._n_hist = hist.copy(), n_hist
        h2 = hist.copy()
        t0 = clock()
        sol = solver.solve(a, b, q, r)
        t1 = clock()
        status, _, k, _, _ = riccati._newton_kernel(a, b, q, r, h2, n_hist, solver.tol, solver.max_iter, True, True)
        t2 = clock()
        if status == riccati._OK and sol.method == "newton":
            t_ref.append(t1 - t0)
            t_new.append(t2 - t1)
            d_gain = max(d_gain, float(np.abs(k - sol.K).max()))
    return {"n": int(states.shape[0]), "solves": len(t_new), "reference_solve_us": _us(t_ref),
            "compiled_newton_us": _us(t_new), "max_abs_gain_diff": d_gain}  # fmt: skip


def _fly(case, vehicle, compiled: bool):
    if compiled:
        return fly_traced(case, vehicle)
    with reference_samples():
        return fly_traced(case, vehicle)


def _compare(case, vehicle, runs: int) -> dict:
    rtf = {True: [], False: []}
    res = {}
    for i in range(runs):
        for c in ((True, False) if i % 2 else (False, True)):
            res[c] = _fly(case, vehicle, c)
            rtf[c].append(res[c][0].real_time_factor)
    (r_new, tr_new), (r_ref, tr_ref) = res[True], res[False]
    return {
        "real_time_factor": {"compiled": round(statistics.median(rtf[True]), 2),
                             "reference": round(statistics.median(rtf[False]), 2)},  # fmt: skip
        "controller_us_median": {"compiled": round(r_new.controller_time_us["median"], 2),
                                 "reference": round(r_ref.controller_time_us["median"], 2)},  # fmt: skip
        "recovered": {"compiled": r_new.recovered, "reference": r_ref.recovered},
        "settle_time_s": {"compiled": r_new.settle_time_s, "reference": r_ref.settle_time_s},
        "fallbacks": {"compiled": r_new.fallbacks, "reference": r_ref.fallbacks},
        "max_abs_diff_true_state": float(np.abs(tr_new.true_x - tr_ref.true_x).max()),
        "max_abs_diff_estimate": float(np.abs(tr_new.est_x - tr_ref.est_x).max()),
        "outcome_identical": bool(r_new.recovered == r_ref.recovered and r_new.settle_time_s == r_ref.settle_time_s
                                  and r_new.fallbacks == r_ref.fallbacks),  # fmt: skip
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="flights: runs of each path (median)")
    parser.add_argument("--duration", type=float, default=20.0, help="flights: simulated seconds")
    parser.add_argument("--replay", type=float, default=5.0, help="per-sample replay: simulated seconds")
    parser.add_argument("--no-trials", action="store_true", help="skip the roa-style trials")
    args = parser.parse_args(argv)
    vehicle = load_vehicle("default")
    for c in ("lqg", "sdre"):  # warm-up: every kernel compiled or loaded from its cache
        for p in (False, True):
            for compiled in (True, False):
                _fly(FlightCase(controller=c, estimator="kalman", roll0_deg=40.0, duration_s=0.3, position_sensor=p),
                     vehicle, compiled)  # fmt: skip
    t0 = time.perf_counter()
    report: dict = {"benchmark": "control_samples", "per_sample": {}, "care": {}}
    for name, kw in REPLAYS.items():
        report["per_sample"][name], rec = per_sample(vehicle, name, kw, args.replay)
        if name.startswith("sdre"):
            report["care"][name] = care_section(rec)
    report["flights"] = {
        f"{c}_{flight}": _compare(FlightCase(controller=c, estimator="kalman", roll0_deg=roll, duration_s=args.duration,
                                             control_rate_hz=500.0, plant_rate_hz=1000.0), vehicle, args.runs)
        for c in ("lqg", "sdre") for flight, roll in (("hover", 0.0), ("roll40", 40.0))
    }  # fmt: skip
    if not args.no_trials:
        trials = []
        for c in ("lqg", "sdre"):
            for roll in TRIAL_ROLLS_DEG:
                for seed in TRIAL_SEEDS:
                    case = FlightCase(controller=c, estimator="kalman", roll0_deg=roll, seed=seed, duration_s=5.0)
                    r = _compare(case, vehicle, 1)
                    trials.append({"controller": c, "roll0_deg": roll, "seed": seed, **{
                        k: r[k] for k in ("recovered", "settle_time_s", "fallbacks", "max_abs_diff_true_state",
                                          "outcome_identical")}})  # fmt: skip
        report["trials"] = {
            "n": len(trials),
            "outcomes_identical": all(t["outcome_identical"] for t in trials),
            "recovered": {"compiled": sum(t["recovered"]["compiled"] for t in trials),
                          "reference": sum(t["recovered"]["reference"] for t in trials)},  # fmt: skip
            "max_abs_diff_true_state": max(t["max_abs_diff_true_state"] for t in trials),
            "each": trials,
        }
    report["max_abs_diff"] = {
        "states": max(f["max_abs_diff_true_state"] for f in report["flights"].values()),
        "estimates": max(f["max_abs_diff_estimate"] for f in report["flights"].values()),
        "gains": max(p["max_abs_diff"]["gain"] for p in report["per_sample"].values()),
        "wrench_demand": max(p["max_abs_diff"]["wrench_demand"] for p in report["per_sample"].values()),
    }
    report["outcomes_identical"] = all(f["outcome_identical"] for f in report["flights"].values()) and (
        args.no_trials or report["trials"]["outcomes_identical"])  # fmt: skip
    report["wall_s"] = round(time.perf_counter() - t0, 1)
    report["load_average"] = [round(x, 2) for x in os.getloadavg()]
    report["cpus_visible"] = os.cpu_count()
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
