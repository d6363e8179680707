"""Benchmark: the warm-started CARE solver against scipy on SDC-like matrices.

Run as ``.venv/bin/python benchmarks/riccati_solvers.py``; prints JSON.

The matrices are those an SDRE controller meets along a trajectory: the
quad-rotor Euler model (``sim.euler_model``) linearised by central
differences (A 12 x 12, B 12 x 4 in rotor speed) at 2000 samples (500 Hz,
4 s) of a decaying roll oscillation from 60 deg to about 0, with the rotor
speeds that hold the altitude and produce the oscillation's roll
acceleration; Bryson weights Q = diag(1/max_dev^2) (position 1 m, velocity
1 m/s, angles 0.3 rad, rates 1 rad/s) and R = I / (50 rad/s)^2.  The same
sequence with an altitude integrator appended (n = 13) is run too.

:func:`compare` takes any list of ``(A, B, Q, R)`` so that a later benchmark
can feed the real SDRE's matrices.  It also times the Lyapunov solvers that
were considered for the Newton step (see ``lyapunov_methods``).
"""

from __future__ import annotations

import os

# One BLAS thread, as in a control loop: on these 12 x 12 to 26 x 26
# matrices OpenBLAS threads only add synchronisation, and with other
# processes competing for the cores they make scipy up to 10x slower (the
# comparison would flatter us).  Set OPENBLAS_NUM_THREADS to override.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import gc  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from autopilot.control import riccati  # noqa: E402
from autopilot.control.linearize import numerical_jacobian  # noqa: E402
from sim.euler_model import EulerModelParams, euler_model  # noqa: E402
from sim.params import load_vehicle  # noqa: E402

# Bryson weights: 1 / (largest acceptable deviation)^2.
MAX_DEV = np.array([1.0] * 3 + [1.0] * 3 + [0.3] * 3 + [1.0] * 3)
Q12 = np.diag(1.0 / MAX_DEV**2)
R4 = np.eye(4) / 50.0**2
SCHUR_FLOPS_PER_N3 = 75.0  # the paper's "Schur method ~ 75 n^3 flops"


def jacobians(x, rotor_speed, params, rel_step=1e-6):
    """Central-difference A = df/dx, B = df/d(rotor speed) of the Euler model."""
    return numerical_jacobian(lambda xx, uu: euler_model(xx, uu, params), x, rotor_speed, rel_step, rel_step,
                              relative=True)  # fmt: skip


def with_altitude_integrator(A, B, Q, q_int=1.0):
    """Append the state int(z) (d/dt = z): n = 13."""
    n = A.shape[0]
    A13 = np.zeros((n + 1, n + 1))
    A13[:n, :n] = A
    A13[n, 2] = 1.0
    B13 = np.vstack([B, np.zeros((1, B.shape[1]))])
    Q13 = np.zeros((n + 1, n + 1))
    Q13[:n, :n] = Q
    Q13[n, n] = q_int
    return A13, B13, Q13


def roll_oscillation_sequence(n_samples=2000, dt=0.002, roll0_deg=60.0, freq_hz=1.0, decay_per_s=1.5, integrator=False):
    """(A, B, Q, R) along a decaying roll oscillation phi0 e^{-s t} cos(w t).

    With the defaults phi decays to 0.25% of phi0 (0.15 deg) in the 4 s of
    the 2000 samples.  The attitude is
    (phi, 0, 0) with roll rate phi', the rotor speeds give the collective
    thrust m g / cos(phi) and the differential (rotors 2 and 4) that makes
    phi''.
    """
    p = EulerModelParams.from_vehicle(load_vehicle("default"))
    sigma = decay_per_s
    w = 2.0 * math.pi * freq_hz
    phi0 = math.radians(roll0_deg)
    dcf = p.arm_length_m * p.thrust_coeff_n_s2
    out = []
    for k in range(n_samples):
        t = k * dt
        env = phi0 * math.exp(-sigma * t)
        c, s = math.cos(w * t), math.sin(w * t)
        phi = env * c
        dphi = env * (-sigma * c - w * s)
        ddphi = env * ((sigma**2 - w**2) * c + 2.0 * sigma * w * s)
        x = np.zeros(12)
        x[4] = -9.81 * math.tan(phi) * 0.05  # a little lateral velocity
        x[6] = phi
        x[9] = dphi
        thrust = p.mass_kg * p.gravity_m_s2 / math.cos(phi)  # total, N
        base = thrust / (4.0 * p.thrust_coeff_n_s2)  # Omega^2 per rotor
        diff = p.jxx_kg_m2 * ddphi / dcf  # Omega_2^2 - Omega_4^2
        sq = np.array([base, base + diff / 2.0, base, base - diff / 2.0])
        A, B = jacobians(x, np.sqrt(sq), p)
        Q = Q12
        if integrator:
            A, B, Q = with_altitude_integrator(A, B, Q)
        out.append((A, B, Q, R4))
    return out


def _gain_scipy(A, B, Q, R):
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def _percentiles(ns):
    us = np.asarray(ns, dtype=float) / 1e3
    return float(np.median(us)), float(np.percentile(us, 99))


def compare(sequence, warmup=True, extrapolation=2):
    """Time the warm-started solver and scipy on a sequence of CAREs.

    Parameters
    ----------
    sequence : list of (A, B, Q, R)
        Successive systems, solved in order (the warm start of each is the
        previous solution, as in the SDRE loop).
    warmup : bool, optional
        Solve the first system a few times first (numba compilation or cache
        load, LAPACK first-call costs).
    extrapolation : int, optional
        Passed to :class:`~autopilot.control.riccati.CareSolver` (0: the
        previous P as warm start; 2: the best of it and its linear and
        quadratic extrapolations).

    Returns
    -------
    dict
        ``interleaved`` (ours and scipy alternating sample by sample) and
        ``alone`` (each over the whole sequence by itself): median and p99
        wall time per solve (us) and the speedups (scipy / ours); our first
        (cold) solve is left out of our statistics;
        ``max_rel_gain_diff`` (max over samples of ||K - K_scipy||_F /
        ||K_scipy||_F) and ``max_elementwise_gain_diff`` (max |K - K_scipy| /
        max |K_scipy|); our residuals, Newton steps and methods used; and
        ``flops``: the paper's 75 n^3 flop count for the Schur method, our
        median time and the flop rate that count would imply.
    """
    if not sequence:
        raise ValueError("sequence: must not be empty")
    n = sequence[0][0].shape[0]
    if warmup:
        A, B, Q, R = sequence[0]
        sol = riccati.solve_care(A, B, Q, R)
        for _ in range(20):
            riccati.solve_care(A, B, Q, R, P0=sol.P)
            scipy.linalg.solve_continuous_are(A, B, Q, R)
    solver = riccati.CareSolver(extrapolation=extrapolation)
    # Ours and scipy alternate sample by sample, so that both see the same
    # machine load.  Our first solve is a cold (Schur) start.
    ours_ns, gains, residuals, iterations, methods = [], [], [], [], {}
    scipy_ns, scipy_gains = [], []
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for A, B, Q, R in sequence:
            t0 = time.perf_counter_ns()
            sol = solver.solve(A, B, Q, R)
            t1 = time.perf_counter_ns()
            P = scipy.linalg.solve_continuous_are(A, B, Q, R)
            t2 = time.perf_counter_ns()
            ours_ns.append(t1 - t0)
            scipy_ns.append(t2 - t1)
            gains.append(sol.K)
            residuals.append(sol.residual)
            iterations.append(sol.iterations)
            methods[sol.method] = methods.get(sol.method, 0) + 1
            scipy_gains.append(np.linalg.solve(R, B.T @ P))
    finally:
        if gc_was:
            gc.enable()
    # Each alone, back to back: the loop's code and data stay in the caches.
    alone_solver = riccati.CareSolver(extrapolation=extrapolation)
    alone_solver.solve(*sequence[0])
    ours_alone_ns, scipy_alone_ns = [], []
    gc.disable()
    try:
        for A, B, Q, R in sequence[1:]:
            t0 = time.perf_counter_ns()
            alone_solver.solve(A, B, Q, R)
            ours_alone_ns.append(time.perf_counter_ns() - t0)
        for A, B, Q, R in sequence:
            t0 = time.perf_counter_ns()
            scipy.linalg.solve_continuous_are(A, B, Q, R)
            scipy_alone_ns.append(time.perf_counter_ns() - t0)
    finally:
        if gc_was:
            gc.enable()
    rel = [np.linalg.norm(k - ks) / np.linalg.norm(ks) for k, ks in zip(gains, scipy_gains, strict=True)]
    elem = [np.max(np.abs(k - ks)) / np.max(np.abs(ks)) for k, ks in zip(gains, scipy_gains, strict=True)]
    # Steady state: without the first (cold, Schur) solve.
    o_med, o_p99 = _percentiles(ours_ns[1:] if len(ours_ns) > 1 else ours_ns)
    s_med, s_p99 = _percentiles(scipy_ns)
    oa_med, oa_p99 = _percentiles(ours_alone_ns or ours_ns)
    sa_med, sa_p99 = _percentiles(scipy_alone_ns)
    flops = SCHUR_FLOPS_PER_N3 * n**3
    return {
        "samples": len(sequence),
        "extrapolation": extrapolation,
        "n": int(n),
        "m": int(sequence[0][1].shape[1]),
        "interleaved": {
            "note": "ours and scipy alternate sample by sample (same machine load; "
            "scipy's call evicts ours from the caches, as other work in a control loop would)",
            "ours_median_us": round(o_med, 2),
            "ours_p99_us": round(o_p99, 2),
            "scipy_median_us": round(s_med, 2),
            "scipy_p99_us": round(s_p99, 2),
            "speedup_median": round(s_med / o_med, 2),
            "speedup_p99": round(s_p99 / o_p99, 2),
        },
        "alone": {
            "note": "each solver alone over the whole sequence (warm caches)",
            "ours_median_us": round(oa_med, 2),
            "ours_p99_us": round(oa_p99, 2),
            "scipy_median_us": round(sa_med, 2),
            "scipy_p99_us": round(sa_p99, 2),
            "speedup_median": round(sa_med / oa_med, 2),
            "speedup_p99": round(sa_p99 / oa_p99, 2),
        },
        "ours": {
            "cold_first_solve_us": round(ours_ns[0] / 1e3, 2),
            "max_us": round(max(ours_ns) / 1e3, 2),
            "methods": methods,
            "newton_steps_histogram": {str(k): int(v) for k, v in enumerate(np.bincount(iterations)) if v},
            "max_residual": float(max(residuals)),
            "stats": solver.stats.as_dict(),
        },
        "max_rel_gain_diff": float(max(rel)),
        "max_elementwise_gain_diff": float(max(elem)),
        "flops": {
            "schur_75n3": int(flops),
            "ours_median_us": round(o_med, 2),
            "implied_gflop_s": round(flops / (o_med * 1e-6) / 1e9, 3),
            "ours_alone_median_us": round(oa_med, 2),
            "implied_gflop_s_alone": round(flops / (oa_med * 1e-6) / 1e9, 3),
            "scipy_median_us": round(s_med, 2),
            "scipy_implied_gflop_s": round(flops / (s_med * 1e-6) / 1e9, 3),
        },
    }


# ---------------------------------------------------------------------------
# The Lyapunov solvers considered for the Newton step
# ---------------------------------------------------------------------------


@numba.njit(cache=False)
def _lyap_kronecker(Acl, W):
    """Acl^T X + X Acl + W = 0 on the n(n+1)/2 unknowns X_ij, i <= j."""
    n = Acl.shape[0]
    N = n * (n + 1) // 2
    idx = np.empty((n, n), dtype=np.int64)
    c = 0
    for i in range(n):
        for j in range(i, n):
            idx[i, j] = c
            idx[j, i] = c
            c += 1
    M = np.zeros((N, N))
    rhs = np.empty(N)
    for i in range(n):
        for j in range(i, n):
            r = idx[i, j]
            rhs[r] = -W[i, j]
            # (Acl^T X)_ij = sum_k Acl[k, i] X[k, j]; (X Acl)_ij = sum_k X[i, k] Acl[k, j]
            for k in range(n):
                M[r, idx[k, j]] += Acl[k, i]
                M[r, idx[i, k]] += Acl[k, j]
    x = np.linalg.solve(M, rhs)
    X = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            X[i, j] = x[idx[i, j]]
    return X


def _time_us(fn, reps):
    fn()
    t = []
    for _ in range(reps):
        t0 = time.perf_counter_ns()
        fn()
        t.append(time.perf_counter_ns() - t0)
    return round(float(np.median(t)) / 1e3, 2)


def lyapunov_methods(A, B, Q, R, reps=300):
    """Median us of one Lyapunov solve (the Newton step's) by each method."""
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    Acl = np.ascontiguousarray(A - B @ K)
    W = np.ascontiguousarray(Q + K.T @ R @ K)
    X_ref = scipy.linalg.solve_continuous_lyapunov(Acl.T, -W)
    X_s, ok, doublings = riccati._lyap_smith(Acl, W)
    X_k = _lyap_kronecker(Acl, W)
    err = lambda X: float(np.linalg.norm(X - X_ref) / np.linalg.norm(X_ref))  # noqa: E731
    return {
        "cayley_smith_numba_us": _time_us(lambda: riccati._lyap_smith(Acl, W), reps),
        "cayley_smith_doublings": int(doublings),
        "cayley_smith_rel_diff_vs_scipy": err(X_s),
        "kronecker_numba_us": _time_us(lambda: _lyap_kronecker(Acl, W), reps),
        "kronecker_rel_diff_vs_scipy": err(X_k),
        "scipy_bartels_stewart_us": _time_us(lambda: scipy.linalg.solve_continuous_lyapunov(Acl.T, -W), reps),
    }


def main():
    seq12 = roll_oscillation_sequence()
    seq13 = roll_oscillation_sequence(integrator=True)
    A, B, Q, R = seq12[len(seq12) // 10]
    report = {
        "sequence": "decaying roll oscillation 60 deg -> ~0, 2000 samples at 500 Hz, "
        "Jacobians of sim.euler_model (rotor-speed inputs), Bryson Q, R = I/50^2",
        "n12": compare(seq12),
        "n12_no_extrapolation": compare(seq12, extrapolation=0),
        "n13_altitude_integrator": compare(seq13),
        "lyapunov_methods_n12": lyapunov_methods(A, B, Q, R),
        "is_stabilizable_us": _time_us(lambda: riccati.is_stabilizable(A, B), 2000),
        "threads": {
            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
            "cpu_count": os.cpu_count(),
            "load_average_1min": round(os.getloadavg()[0], 2),
        },
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
