"""Benchmark: CARE solve time against the state size n (4 to 80), beside the paper's "Schur method ~ 75 n^3 flops".

Run as ``.venv/bin/python benchmarks/riccati_scaling.py [--sizes 4,6,...] [--min-time 0.2]``; prints JSON.

For each n a random system (``A`` with entries N(0, 0.25/n), so its
spectrum has radius about 0.5 with unstable eigenvalues; ``B`` n x m with
``m = max(1, n // 3)``, the quad-rotor's 12 x 4 ratio; ``Q = I``, ``R = I``;
seed n) is solved by

* ``scipy``: ``scipy.linalg.solve_continuous_are`` from scratch (QZ of the
  2n+m pencil): what the paper's SDRE would call every sample;
* ``ours_cold``: :func:`autopilot.control.riccati.solve_care` without a
  start: the Hamiltonian Schur method (the one the 75 n^3 count is for),
  refined by Newton steps;
* ``ours_warm``: :class:`autopilot.control.riccati.CareSolver` along a
  sequence ``A + k dA`` whose step changes ``A`` by 0.1 % a sample (as
  an SDRE's A(x) changes between samples at 500 Hz): the warm-started
  Newton-Kleinman iteration the SDRE runs.

Each time is the median per call over at least ``--min-time`` seconds
(one BLAS thread), in CPU time of the calling thread (``time.thread_time``):
the machine is shared, and wall time would count the waits for a core too
(``wall_us`` beside it is the wall-clock median, for comparison).  Beside it: ``75 n^3`` flops divided by this machine's
measured flop rate (a 256 x 256 double matrix product on one thread, the
best a dense kernel does here), and the log-log slopes between successive
sizes and fitted over the small (n <= 12) and large (n >= 24) sizes.  The
flop count "starts to predict" a method's time from the smallest n after
which every local slope stays within [2.5, 3.5] (the cubic term dominates);
below it the time is overhead (calls, checks, allocation), not flops.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as in a control loop; see riccati_solvers.py

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from autopilot.control import riccati  # noqa: E402

SCHUR_FLOPS_PER_N3 = 75.0  # the paper's count for the Schur method
SIZES = (4, 6, 8, 12, 16, 24, 32, 48, 64, 80)
METHODS = ("scipy", "ours_cold", "ours_warm")


def system(n: int):
    """The benchmark's system of size ``n`` (seeded by n) and the per-sample drift of its A."""
    rng = np.random.default_rng(n)
    m = max(1, n // 3)
    A = rng.normal(0.0, 0.5 / np.sqrt(n), (n, n))
    B = rng.normal(0.0, 1.0 / np.sqrt(n), (n, m))
    dA = 1e-3 * np.linalg.norm(A) * rng.normal(0.0, 1.0 / n, (n, n))
    return A, B, np.eye(n), np.eye(m), dA


def _median_call_s(fn, min_time_s: float, min_reps: int = 5, clock=time.thread_time) -> tuple[float, int]:
    """Median seconds per call of ``fn`` by ``clock`` (default this thread's CPU time: on a loaded machine the
    wall time also counts the waits for a core, which grow with the call's length), and the calls made."""
    fn()  # warm-up (numba compilation, caches)
    times = []
    t_end = time.perf_counter() + min_time_s
    while len(times) < min_reps or time.perf_counter() < t_end:
        t0 = clock()
        fn()
        times.append(clock() - t0)
        if len(times) >= 20000:
            break
    return float(np.median(times)), len(times)


def machine_flop_rate(size: int = 256, min_time_s: float = 0.5) -> float:
    """Flop/s of a ``size`` x ``size`` double matrix product (2 size^3 flops) on this machine, median."""
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(size, size)), rng.normal(size=(size, size))
    t, _ = _median_call_s(lambda: a @ b, min_time_s)  # CPU time: the core's rate while it runs this thread
    return 2.0 * size**3 / t


def time_size(n: int, min_time_s: float) -> dict:
    A, B, Q, R, dA = system(n)
    ref = scipy.linalg.solve_continuous_are(A, B, Q, R)
    out: dict = {"n": n, "m": B.shape[1]}
    def scipy_solve():
        return scipy.linalg.solve_continuous_are(A, B, Q, R)

    def cold():
        return riccati.solve_care(A, B, Q, R)

    t, reps = _median_call_s(scipy_solve, min_time_s)
    out["scipy"] = {"median_us": t * 1e6, "calls": reps,
                    "wall_us": _median_call_s(scipy_solve, min_time_s / 4, clock=time.perf_counter)[0] * 1e6}  # fmt: skip
    t, reps = _median_call_s(cold, min_time_s)
    sol = cold()
    out["ours_cold"] = {"median_us": t * 1e6, "calls": reps, "method": sol.method,
                        "wall_us": _median_call_s(cold, min_time_s / 4, clock=time.perf_counter)[0] * 1e6,
                        "max_rel_diff_from_scipy": float(np.max(np.abs(sol.P - ref)) / np.max(np.abs(ref)))}  # fmt: skip
    solver = riccati.CareSolver()
    k = [0]

    def warm():
        k[0] += 1
        return solver.solve(A + k[0] * dA, B, Q, R)

    for _ in range(3):  # a history to extrapolate from
        warm()
    t, reps = _median_call_s(warm, min_time_s)
    last = warm()
    check = scipy.linalg.solve_continuous_are(A + k[0] * dA, B, Q, R)
    out["ours_warm"] = {"median_us": t * 1e6, "calls": reps, "stats": solver.stats.as_dict(),
                        "newton_steps_last": last.iterations,
                        "max_rel_diff_from_scipy": float(np.max(np.abs(last.P - check)) / np.max(np.abs(check)))}  # fmt: skip
    return out


def _slope(ns, ts) -> float:
    return float(np.polyfit(np.log(ns), np.log(ts), 1)[0])


def scaling(rows: list[dict], flop_rate: float) -> dict:
    """Per method: local and fitted log-log slopes, 75 n^3 / flop rate beside the time, where the flops predict."""
    ns = np.array([r["n"] for r in rows], dtype=float)
    out = {}
    for method in METHODS:
        ts = np.array([r[method]["median_us"] for r in rows]) * 1e-6
        local = [_slope(ns[i:i + 2], ts[i:i + 2]) for i in range(len(ns) - 1)]
        cubic_from = None
        for i in range(len(local)):
            if all(2.5 <= s <= 3.5 for s in local[i:]):
                cubic_from = int(ns[i])
                break
        small, large = ns <= 12, ns >= 24
        predicted = SCHUR_FLOPS_PER_N3 * ns**3 / flop_rate
        out[method] = {
            "local_slopes": {f"{int(ns[i])}-{int(ns[i + 1])}": round(s, 2) for i, s in enumerate(local)},
            "slope_n_le_12": round(_slope(ns[small], ts[small]), 2) if small.sum() >= 2 else None,
            "slope_n_ge_24": round(_slope(ns[large], ts[large]), 2) if large.sum() >= 2 else None,
            "cubic_from_n": cubic_from,
            "time_over_75n3_prediction": {int(n): round(float(t / p), 2) for n, t, p in zip(ns, ts, predicted)},
            "effective_gflop_s_at_75n3": {int(n): round(float(SCHUR_FLOPS_PER_N3 * n**3 / t / 1e9), 3)
                                           for n, t in zip(ns, ts)},  # fmt: skip
        }
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=",".join(map(str, SIZES)), help="state sizes n, comma-separated")
    parser.add_argument("--min-time", type=float, default=0.2, help="seconds of calls per method and size")
    args = parser.parse_args(argv)
    try:
        sizes = [int(s) for s in args.sizes.split(",")]
    except ValueError:
        parser.error(f"--sizes: integers, comma-separated, got {args.sizes!r}")
    if any(n < 2 for n in sizes) or len(sizes) < 2:
        parser.error("--sizes: at least two sizes, each >= 2")
    if not args.min_time > 0:
        parser.error("--min-time: must be > 0")
    load0 = os.getloadavg()[0]
    flop_rate = machine_flop_rate()
    rows = [time_size(n, args.min_time) for n in sorted(sizes)]
    report = {
        "what": "CARE solve time against n; random A (N(0, 0.25/n)), B n x max(1, n//3), Q = I, R = I; "
                "ours_warm along A + k dA (0.1 % of A per sample)",
        "machine_flop_rate_gflop_s": round(flop_rate / 1e9, 3),
        "flop_rate_from": "median 256 x 256 double matrix product, one BLAS thread",
        "rows": rows,
        "scaling": scaling(rows, flop_rate),
        "threads": {"OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"), "cpu_count": os.cpu_count(),
                    "load_average_1min_start": round(load0, 2),
                    "load_average_1min_end": round(os.getloadavg()[0], 2)},  # fmt: skip
    }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
