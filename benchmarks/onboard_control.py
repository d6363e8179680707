"""Benchmark of the onboard control (the issue's numbers), measured side by side in one run.

Run as ``.venv/bin/python benchmarks/onboard_control.py``; prints one JSON object
with three sections:

``riccati``
    The warm-started CARE solver (:class:`autopilot.control.riccati.CareSolver`)
    against ``scipy.linalg.solve_continuous_are`` on the **SDC matrices the
    real SDRE controller solved** along a large-angle recovery:
    ``autopilot.sitl.headless.fly(FlightCase(controller="sdre", roll0_deg=60,
    duration_s=5))`` on the true state, recorded by a wrapper around
    ``CareSolver.solve`` (it passes every call through unchanged; the
    flight runs the controllers' reference path, which calls it every sample), once in
    altitude mode (the 9-state reduced model) and once with the position
    sensor (position mode, 13 states).  The comparison itself is
    ``benchmarks/riccati_solvers.py``'s :func:`compare` (ours and scipy
    alternating sample by sample, then each alone): median and p99 us per
    solve, the speedup (target >= 10x), the largest relative gain
    difference (target <= 1e-6), and our median time against the paper's
    "Schur method ~ 75 n^3 flops" (the flop rate that count would imply).
``controller_per_sample``
    ``compute`` (control law + mixer) per control sample along real 5 s
    flights from 40 deg of roll, from ``fly``'s ``controller_time_us``:
    LQR on the Kalman estimate (LQG) and SDRE on the true state, altitude and
    position mode, against this work's budgets (LQR <= 10 us, SDRE <= 100 us).
``closed_loop``
    The real-time factor of ``quad-sim fly`` at 500 Hz control, 1 kHz plant,
    one core, LQG and SDRE on the Kalman estimator, a 20 s hover and a 40 deg
    roll recovery, against the targets (LQG >= 50x, SDRE >= 10x):
    ``benchmarks/closed_loop.py`` run in-process (its ``main``, whose JSON is
    embedded here as is), not a second implementation.

Options: ``--runs`` (closed loop, default 3), ``--duration`` (closed loop,
default 20 s), ``--no-closed-loop``.  BLAS is limited to one thread, as in
the control loop (set before numpy is imported).  Takes about 20 s.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import time
from pathlib import Path

_HERE = Path(__file__).resolve().parent


def _import_project() -> None:
    """The benchmark's own imports, made by ``main``: one BLAS thread, set before numpy is imported."""
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ[var] = "1"
    for p in (str(_HERE), str(_HERE.parent)):
        if p not in sys.path:
            sys.path.insert(0, p)
    global np, closed_loop, compare, riccati, reference_samples, FlightCase, fly, load_vehicle
    import closed_loop  # benchmarks/closed_loop.py
    import numpy as np
    from riccati_solvers import compare  # benchmarks/riccati_solvers.py

    from autopilot.control import riccati
    from autopilot.control.sample import reference_samples
    from autopilot.sitl.headless import FlightCase, fly
    from sim.params import load_vehicle


RICCATI_SPEEDUP_TARGET = 10.0
GAIN_REL_DIFF_TARGET = 1e-6
PER_SAMPLE_BUDGET_US = {"lqg": 10.0, "sdre": 100.0}
RECOVERY = {"roll0_deg": 60.0, "duration_s": 5.0}


@contextlib.contextmanager
def recording_care_solves():
    """Record ``(A, B, Q, R)`` of every ``CareSolver.solve`` (copies), passing the calls through."""
    calls: list = []
    original = riccati.CareSolver.solve

    def solve(self, A, B, Q, R):  # noqa: N803 - the solver's names
        calls.append((np.array(A, dtype=float), np.array(B, dtype=float), np.array(Q, dtype=float),
                      np.array(R, dtype=float)))  # fmt: skip
        return original(self, A, B, Q, R)

    riccati.CareSolver.solve = solve
    try:
        yield calls
    finally:
        riccati.CareSolver.solve = original


def sdre_sequences(vehicle) -> tuple[dict, dict]:
    """The CAREs the SDRE solved along a 60 deg recovery, per mode, and how those flights went."""
    sequences, flights = {}, {}
    for mode, position_sensor in (("altitude", False), ("position", True)):
        case = FlightCase(controller="sdre", position_sensor=position_sensor, **RECOVERY)
        # the reference path calls CareSolver.solve every sample (the compiled sample calls its kernel on the
        # solver's history, with the same matrices and results: benchmarks/control_samples.py)
        with recording_care_solves() as calls, reference_samples():
            result = fly(case, vehicle)
        sizes = sorted({a.shape[0] for a, _, _, _ in calls})
        if len(sizes) != 1:
            raise RuntimeError(f"{mode} mode: expected one model size, got {sizes}")
        sequences[mode] = calls
        flights[mode] = {
            "case": f"fly(FlightCase(controller='sdre', roll0_deg={RECOVERY['roll0_deg']:g}, "
            f"duration_s={RECOVERY['duration_s']:g}, position_sensor={position_sensor}))",
            "estimator": result.case["estimator"] or "truth",
            "recovered": result.recovered,
            "settle_time_s": result.settle_time_s,
            "fallbacks": result.fallbacks,
            "n": sizes[0],
            "samples": len(calls),
        }
    return sequences, flights


def riccati_section(vehicle) -> dict:
    sequences, flights = sdre_sequences(vehicle)
    out = {}
    for mode, seq in sequences.items():
        full = compare(seq)
        inter = full["interleaved"]
        ok_speed = inter["speedup_median"] >= RICCATI_SPEEDUP_TARGET
        ok_gain = full["max_rel_gain_diff"] <= GAIN_REL_DIFF_TARGET
        out[mode] = {
            "flight": flights[mode],
            "n": full["n"],
            "m": full["m"],
            "ours_median_us": inter["ours_median_us"],
            "ours_p99_us": inter["ours_p99_us"],
            "scipy_median_us": inter["scipy_median_us"],
            "scipy_p99_us": inter["scipy_p99_us"],
            "speedup_median": inter["speedup_median"],
            "speedup_p99": inter["speedup_p99"],
            "speedup_target": RICCATI_SPEEDUP_TARGET,
            "max_rel_gain_diff": full["max_rel_gain_diff"],
            "gain_diff_target": GAIN_REL_DIFF_TARGET,
            "flops_vs_paper": {
                "schur_75n3_flops": full["flops"]["schur_75n3"],
                "ours_median_us": full["flops"]["ours_median_us"],
                "implied_gflop_s": full["flops"]["implied_gflop_s"],
                "scipy_median_us": full["flops"]["scipy_median_us"],
                "scipy_implied_gflop_s": full["flops"]["scipy_implied_gflop_s"],
            },
            "pass": bool(ok_speed and ok_gain),
            "compare": full,  # everything riccati_solvers.compare measured
        }
    return out


def controller_section(vehicle, duration_s: float = 5.0) -> dict:
    """``compute`` per control sample along real flights (``fly``'s own ``controller_time_us``)."""
    kinds = {"lqg": dict(controller="lqg"), "sdre": dict(controller="sdre")}
    out = {}
    for name, kw in kinds.items():
        out[name] = {}
        for mode, position_sensor in (("altitude", False), ("position", True)):
            case = FlightCase(**kw, roll0_deg=40.0, duration_s=duration_s, position_sensor=position_sensor)
            fly(FlightCase(**kw, roll0_deg=40.0, duration_s=0.2, position_sensor=position_sensor), vehicle)  # warm
            r = fly(case, vehicle)
            med = r.controller_time_us["median"]
            out[name][mode] = {
                "estimator": r.case["estimator"] or ("kalman" if name == "lqg" else "truth"),
                "median_us": round(med, 2),
                "p99_us": round(r.controller_time_us["p99"], 2),
                "budget_us": PER_SAMPLE_BUDGET_US[name],
                "pass": bool(med <= PER_SAMPLE_BUDGET_US[name]),
                "recovered": r.recovered,
            }
    return out


def closed_loop_section(runs: int, duration_s: float) -> dict:
    """``benchmarks/closed_loop.py``'s report (its ``main``, in this process)."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        closed_loop.main(["--runs", str(runs), "--duration", str(duration_s)])
    return json.loads(buf.getvalue())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="closed loop: runs of fly() per flight (median)")
    parser.add_argument("--duration", type=float, default=20.0, help="closed loop: simulated seconds per flight")
    parser.add_argument("--no-closed-loop", action="store_true", help="skip the closed-loop section")
    args = parser.parse_args(argv)
    _import_project()
    vehicle = load_vehicle("default")
    t0 = time.perf_counter()
    report: dict = {"benchmark": "control"}
    report["riccati"] = riccati_section(vehicle)
    report["controller_per_sample"] = controller_section(vehicle)
    if not args.no_closed_loop:
        cl = closed_loop_section(args.runs, args.duration)
        report["closed_loop"] = {
            "source": "benchmarks/closed_loop.py (imported; its report below, unchanged)",
            "summary": [
                {k: r[k] for k in ("controller", "estimator", "flight", "real_time_factor", "target", "pass")}
                for r in cl["results"]
            ],
            "report": cl,
        }
    passes = [r["pass"] for r in report["riccati"].values()]
    passes += [m["pass"] for c in report["controller_per_sample"].values() for m in c.values()]
    if "closed_loop" in report:
        passes.append(report["closed_loop"]["report"]["pass"])
    report["pass"] = all(passes)
    report["wall_s"] = round(time.perf_counter() - t0, 1)
    try:
        report["load_average"] = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        pass
    report["cpus_visible"] = os.cpu_count()
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
