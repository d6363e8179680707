"""What one warm-started Newton-Kleinman CARE solve of the SDRE costs, piece by piece.

Prints one JSON object.  The SDRE's CAREs along a 40 deg roll recovery (5 s,
altitude mode: 9 states; position mode: 13) are recorded with the solver's
warm start as each sample found it, then for each size:

* ``newton_kernel_us``: the whole compiled step (``riccati._newton_kernel``,
  as the compiled sample calls it), median over the recorded solves;
* ``iterations``: Newton steps per solve and Smith doublings per step (counts);
* ``residual_us`` / ``smith_us``: one ``_care_residual`` and one ``_lyap_smith``
  on a recorded solve's matrices, each run inside a compiled loop (no dispatch);
* ``dot_blas_us`` / ``dot_loop_us``: one n x n product as the kernels form it
  (``np.dot`` with ``out``, a BLAS call) and as a plain compiled triple loop,
  inside a compiled loop: how much of a step is the BLAS calls' overhead;
* ``tolerance``: the same solves with a looser relative residual tolerance
  than the solver's 1e-10: median us, Newton steps, and the largest gain
  difference from the 1e-10 solve relative to the gain's largest entry (a
  what-if: the controller keeps 1e-10).

No reference is compared here (nothing is changed); the load average is printed.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from autopilot.control import riccati  # noqa: E402
from autopilot.control.interface import Setpoint  # noqa: E402
from autopilot.control.sdre import SdreController, _sdc_reduced_kernel  # noqa: E402
from autopilot.sitl.headless import FlightCase, fly_traced  # noqa: E402
from sim.params import load_vehicle  # noqa: E402

DT = 0.002


@numba.njit
def _loop_residual(a, q, bl, p, reps):
    for _ in range(reps):
        riccati._care_residual(a, q, bl, p)


@numba.njit
def _loop_smith(acl, w, reps):
    d = 0
    for _ in range(reps):
        d = riccati._lyap_smith(acl, w)[2]
    return d


@numba.njit
def _loop_dot(a, b, out, reps):
    for _ in range(reps):
        np.dot(a, b, out)


@numba.njit
def _loop_triple(a, b, out, reps):
    n = a.shape[0]
    for _ in range(reps):
        for i in range(n):
            for j in range(n):
                out[i, j] = 0.0
            for k in range(n):
                aik = a[i, k]
                for j in range(n):
                    out[i, j] += aik * b[k, j]


def _per_call_us(fn, *args, reps=2000) -> float:
    fn(*args, 2)
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        fn(*args, reps)
        best = min(best, (time.perf_counter() - t0) / reps)
    return round(best * 1e6, 3)


def recorded(vehicle, position_sensor: bool):
    kw = dict(controller="sdre", estimator="kalman", position_sensor=position_sensor)
    _, trace = fly_traced(FlightCase(**kw, roll0_deg=40.0, duration_s=5.0), vehicle)
    mode = "position" if position_sensor else "altitude"
    sp = Setpoint(mode=mode, position_m=(0.0, 0.0, 1.0))
    ctrl = SdreController(vehicle, compiled=False)
    cares = []
    for k, x in enumerate(trace.est_x):
        solver = ctrl._solvers[mode]
        if solver._n_hist > 0:
            cares.append((x.copy(), solver._hist.copy(), solver._n_hist, ctrl.last_rotor_speed_rad_s.copy()))
        ctrl.compute(k * DT, x, sp, DT)
    return ctrl, mode, cares


def section(ctrl, mode, cares) -> dict:
    states, inputs = ctrl._index[mode]
    q, r = ctrl._reduced_qr[mode]
    vertical = ctrl.factorization == "vertical_thrust"
    times, iters, doublings = [], [], []
    sample = None
    for x, hist, n_hist, rotors in cares:
        a, b, _ = _sdc_reduced_kernel(x, ctrl._consts, rotors, vertical, ctrl.tilt_cos_min, states, inputs)
        h2 = hist.copy()
        solver = riccati.CareSolver()
        t0 = time.perf_counter()
        status, p, _, it, _ = riccati._newton_kernel(a, b, q, r, h2, n_hist, solver.tol, solver.max_iter, True, True)
        times.append(time.perf_counter() - t0)
        if status != riccati._OK:
            continue
        iters.append(it)
        L, _ = riccati._cholesky_lower(r)
        bl = riccati._scaled_input(b, L)
        p0 = riccati._sym_copy(hist[0])
        res, y = riccati._care_residual(a, q, bl, p0)
        acl = a - bl @ y
        doublings.append(riccati._lyap_smith(acl, res)[2])
        if sample is None and it == 1:
            sample = (a, q, bl, p0, acl, res)
    tolerance = {}
    for tol in (1e-9, 1e-8, 1e-7):
        t_tol, it_tol, dk = [], [], 0.0
        for x, hist, n_hist, rotors in cares:
            a, b, _ = _sdc_reduced_kernel(x, ctrl._consts, rotors, vertical, ctrl.tilt_cos_min, states, inputs)
            solver = riccati.CareSolver()
            st0, _, k0, _, _ = riccati._newton_kernel(a, b, q, r, hist.copy(), n_hist, solver.tol, solver.max_iter,
                                                      True, True)  # fmt: skip
            h2 = hist.copy()
            t0 = time.perf_counter()
            st, _, k, it, _ = riccati._newton_kernel(a, b, q, r, h2, n_hist, tol, solver.max_iter, True, True)
            t_tol.append(time.perf_counter() - t0)
            if st == riccati._OK and st0 == riccati._OK:
                it_tol.append(it)
                dk = max(dk, float(np.abs(k - k0).max() / np.abs(k0).max()))
        tolerance[f"{tol:g}"] = {"median_us": round(float(np.median(t_tol)) * 1e6, 2),
                                 "newton_steps": {str(k): int(v) for k, v in zip(*np.unique(it_tol, return_counts=True))},
                                 "max_rel_gain_diff": dk}  # fmt: skip
    a, q, bl, p0, acl, res = sample
    n = a.shape[0]
    m1, m2, out = np.random.default_rng(0).normal(size=(3, n, n))
    return {
        "n": int(n),
        "solves": len(times),
        "newton_kernel_us": {"median": round(float(np.median(times)) * 1e6, 2),
                             "p90": round(float(np.percentile(times, 90)) * 1e6, 2)},
        "iterations": {"newton_steps": {str(k): int(v) for k, v in zip(*np.unique(iters, return_counts=True))},
                       "smith_doublings_first_step": {str(k): int(v) for k, v in
                                                      zip(*np.unique(doublings, return_counts=True))}},
        "residual_us": _per_call_us(_loop_residual, a, q, bl, p0),
        "smith_us": _per_call_us(_loop_smith, acl, res),
        "dot_blas_us": _per_call_us(_loop_dot, m1, m2, out),
        "dot_loop_us": _per_call_us(_loop_triple, m1, m2, out),
        "tolerance": tolerance,
    }  # fmt: skip


def main() -> int:
    vehicle = load_vehicle("default")
    load_before = os.getloadavg()
    report = {"benchmark": "care_iterations"}
    for position_sensor in (False, True):
        ctrl, mode, cares = recorded(vehicle, position_sensor)
        report[mode] = section(ctrl, mode, cares)
    report["load_average"] = {"before": load_before, "after": os.getloadavg()}
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
