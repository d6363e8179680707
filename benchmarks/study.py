"""quad-study throughput: trials per second for LQG and SDRE, on a process pool and through Dask.

Prints one JSON object.  For each controller (LQG, and SDRE on the same
Kalman estimator), a ``quad-study roa`` sweep of ``--trials`` trials (default
1000: initial roll 0, 5, ..., 95 deg with 50 trials per angle, 5 s flights at
500 Hz control and 1 kHz plant, the paper's sensors) is run

* ``baseline``: a sample of ``--baseline-trials`` of the same trials flown one
  after the other by :func:`autopilot.sitl.headless.fly` in this process (what a
  loop over ``quad-sim fly`` cases would do, without its start-up);
* ``pool``: by the study's process pool of ``--workers`` workers;
* ``dask``: on a Dask ``LocalCluster`` of ``--workers`` single-threaded worker
  processes (started for the run; its start-up is counted);

each into a fresh resume store (nothing is reused), with the wall time, trials
per second, the speedup over the baseline, and the issue's targets (1000 LQG
trials in under 60 s, 1000 SDRE trials in under 5 minutes, on two cores;
scaled in proportion for another ``--trials``).  ``identical_results`` checks
that the pool and Dask runs gave the same results trial by trial (wall-time
fields aside).  The load average before and after each run is recorded: the
machine may be shared.

Run: ``.venv/bin/python benchmarks/study.py`` (``--trials``, ``--workers``,
``--controllers lqg sdre``, ``--no-dask``).  Takes about 3-5 minutes at the
defaults on two free cores.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy, as quad-study does

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from autopilot.sitl.headless import fly  # noqa: E402
from autopilot.study.execution import Backend, run_plan, warm_up  # noqa: E402
from autopilot.study.roa import RoaParams, RoaStudy  # noqa: E402
from autopilot.study.settings import FlightSettings  # noqa: E402
from autopilot.study.trials import deterministic  # noqa: E402
from sim.params import load_vehicle  # noqa: E402

TARGET_S_PER_1000 = {"lqg": 60.0, "sdre": 300.0}
ANGLES_DEG = tuple(float(a) for a in range(0, 96, 5))  # 20 angles


def sweep(controller: str, trials: int, vehicle):
    per_angle = max(1, math.ceil(trials / len(ANGLES_DEG)))
    study = RoaStudy(RoaParams(controllers=(controller,), angles_deg=ANGLES_DEG,
                               flight=FlightSettings(trials_per_point=per_angle)), vehicle)
    return study.plan()[:trials]


def _load():
    return [round(x, 2) for x in os.getloadavg()]


def timed_run(plan, vehicle, backend) -> tuple[dict, dict]:
    load0 = _load()
    with tempfile.TemporaryDirectory(prefix="quad-study-bench-") as store:
        t0 = time.perf_counter()
        results, stats = run_plan(plan, vehicle, backend, store)
        wall = time.perf_counter() - t0
    return {
        "backend": stats.backend,
        "trials": len(results),
        "wall_s": round(wall, 2),
        "trials_per_s": round(len(results) / wall, 2),
        "recovered": sum(1 for r in results.values() if r["recovered"]),
        "errors": stats.errors,
        "load_average_before": load0,
        "load_average_after": _load(),
    }, results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--baseline-trials", type=int, default=40)
    ap.add_argument("--controllers", nargs="+", choices=("lqg", "sdre"), default=["lqg", "sdre"])
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args(argv)
    vehicle = load_vehicle("default")
    report = {
        "benchmark": "study",
        "sweep": f"quad-study roa: roll 0..95 deg in 5 deg steps, {args.trials} trials, 5 s at 500 Hz / 1 kHz, "
        "Kalman estimator (the paper's sensors)",
        "workers": args.workers,
        "results": {},
    }
    for controller in args.controllers:
        plan = sweep(controller, args.trials, vehicle)
        warm_up(vehicle, plan)
        # baseline: the same trials, spread over the angles, one after the other here
        step = max(1, len(plan) // args.baseline_trials)
        sample = plan[::step][: args.baseline_trials]
        t0 = time.perf_counter()
        for t in sample:
            fly(t.case, vehicle)
        base_wall = time.perf_counter() - t0
        base_rate = len(sample) / base_wall
        target_s = TARGET_S_PER_1000[controller] * len(plan) / 1000.0
        entry = {
            "baseline": {
                "backend": "fly() in a loop, this process",
                "trials": len(sample),
                "wall_s": round(base_wall, 2),
                "trials_per_s": round(base_rate, 2),
            },  # fmt: skip
            "target_wall_s": target_s,
        }
        pool, pool_results = timed_run(plan, vehicle, Backend("pool", workers=args.workers))
        pool["speedup_over_baseline"] = round(pool["trials_per_s"] / base_rate, 2)
        pool["pass"] = pool["wall_s"] < target_s
        entry["pool"] = pool
        if not args.no_dask:
            dask, dask_results = timed_run(plan, vehicle, Backend("dask", workers=args.workers, address="local"))
            dask["speedup_over_baseline"] = round(dask["trials_per_s"] / base_rate, 2)
            dask["pass"] = dask["wall_s"] < target_s
            entry["dask"] = dask
            entry["identical_results"] = {k: deterministic(v) for k, v in pool_results.items()} == {
                k: deterministic(v) for k, v in dask_results.items()
            }
        report["results"][controller] = entry
    report["pass"] = all(e["pool"]["pass"] for e in report["results"].values())
    report["machine"] = {
        "python": platform.python_version(),
        "processor": platform.machine(),
        "cpus_visible": os.cpu_count(),
        "load_average_end": _load(),
    }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
