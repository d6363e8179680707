"""Tests of autopilot.control.riccati against scipy.linalg.solve_continuous_are.

The representative matrices are the quad-rotor Euler model (sim.euler_model)
linearised by central differences at tilted states, with rotor speeds as
inputs, Bryson Q and R = I / (50 rad/s)^2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from autopilot.control.linearize import numerical_jacobian
from autopilot.control.riccati import (
    CareSolution,
    CareSolver,
    RiccatiError,
    _lyap_smith,
    controllable_dimension,
    is_stabilizable,
    solve_care,
)
from sim.euler_model import EulerModelParams, euler_model
from sim.params import load_vehicle

GAIN_RTOL = 1e-6

PARAMS = EulerModelParams.from_vehicle(load_vehicle("default"))
W_HOVER = PARAMS.hover_rotor_speed_rad_s
MAX_DEV = np.array([1.0] * 3 + [1.0] * 3 + [0.3] * 3 + [1.0] * 3)
Q12 = np.diag(1.0 / MAX_DEV**2)
R4 = np.eye(4) / 50.0**2


def jacobians(x, rotor_speed, rel_step=1e-6):
    """Central-difference A = df/dx (12 x 12), B = df/dOmega (12 x 4)."""
    return numerical_jacobian(lambda xx, uu: euler_model(xx, uu, PARAMS), x, rotor_speed, rel_step, rel_step,
                              relative=True)  # fmt: skip


def tilted_state(roll_deg, pitch_deg, yaw_deg=0.0, rates=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0)):
    x = np.zeros(12)
    x[3:6] = velocity
    x[6:9] = np.radians([roll_deg, pitch_deg, yaw_deg])
    x[9:12] = rates
    return x


def near_hover_speeds(x, delta=(0.0, 0.0, 0.0, 0.0)):
    """Rotor speeds holding altitude at the tilt of x, plus delta (rad/s)."""
    c = math.cos(x[6]) * math.cos(x[7])
    return np.full(4, W_HOVER / math.sqrt(c)) + np.asarray(delta)


def with_altitude_integrator(A, B, Q):
    A13 = np.zeros((13, 13))
    A13[:12, :12] = A
    A13[12, 2] = 1.0
    B13 = np.vstack([B, np.zeros((1, 4))])
    Q13 = np.zeros((13, 13))
    Q13[:12, :12] = Q
    Q13[12, 12] = 1.0
    return A13, B13, Q13


def scipy_gain(A, B, Q, R):
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return P, np.linalg.solve(R, B.T @ P)


def rel_diff(X, Y):
    return np.linalg.norm(X - Y) / np.linalg.norm(Y)


def rel_residual(A, B, Q, R, P):
    res = A.T @ P + P @ A + Q - P @ B @ np.linalg.solve(R, B.T @ P)
    return np.linalg.norm(res) / np.linalg.norm(Q)


def reference_pbh_margin(A, B):
    """min over eigenvalues with Re >= -1e-6 of sigma_min([A - l I, B]) / ||[A, B]||."""
    n = A.shape[0]
    scale = np.linalg.norm(np.hstack([A, B]))
    worst = np.inf
    for lam in np.linalg.eigvals(A):
        if lam.real >= -1e-6:
            s = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)[-1]
            worst = min(worst, s / scale)
    return worst


def assert_matches_scipy(sol, A, B, Q, R):
    P_ref, K_ref = scipy_gain(A, B, Q, R)
    assert isinstance(sol, CareSolution)
    assert rel_diff(sol.K, K_ref) < GAIN_RTOL
    assert rel_diff(sol.P, P_ref) < GAIN_RTOL
    np.testing.assert_allclose(sol.P, sol.P.T, rtol=0, atol=1e-12 * np.abs(sol.P).max())
    assert np.all(np.linalg.eigvals(A - B @ sol.K).real < 0)
    # The residual is small: at the tolerance, or (ill-conditioned problems,
    # where the residual is rounding noise of large terms) not much above
    # scipy's own.
    floor = max(1e-9, 10 * rel_residual(A, B, Q, R, P_ref))
    assert sol.residual < floor
    assert rel_residual(A, B, Q, R, sol.P) < floor


TILTS = [(0, 0), (30, 0), (0, 30), (60, 0), (0, 60), (-60, 0), (45, -45), (60, 20), (-20, -60)]


@pytest.fixture(scope="module")
def tilted_systems():
    rng = np.random.default_rng(7)
    systems = []
    for roll, pitch in TILTS:
        x = tilted_state(roll, pitch, yaw_deg=rng.uniform(-180, 180), rates=rng.uniform(-1, 1, 3))
        du = rng.uniform(-10, 10, 4)
        A, B = jacobians(x, near_hover_speeds(x, du))
        systems.append(((roll, pitch), A, B, x, du))
    return systems


# ---------------------------------------------------------------------------
# The quad-rotor
# ---------------------------------------------------------------------------


def test_hover_linearisation_cold_and_warm():
    x = np.zeros(12)
    A, B = jacobians(x, np.full(4, W_HOVER))
    # Hover: the classic structure (g into the horizontal accelerations).
    assert A[3, 7] == pytest.approx(PARAMS.gravity_m_s2, rel=1e-6)
    assert A[4, 6] == pytest.approx(-PARAMS.gravity_m_s2, rel=1e-6)
    assert is_stabilizable(A, B)
    assert controllable_dimension(A, B) == 12
    cold = solve_care(A, B, Q12, R4)
    assert cold.method == "schur"
    assert_matches_scipy(cold, A, B, Q12, R4)
    warm = solve_care(A, B, Q12, R4, P0=cold.P)
    assert warm.method == "newton"
    assert warm.iterations >= 1
    assert_matches_scipy(warm, A, B, Q12, R4)


def test_tilted_linearisations(tilted_systems):
    for tilt, A, B, *_ in tilted_systems:
        assert reference_pbh_margin(A, B) > 1e-6, tilt
        assert is_stabilizable(A, B), tilt
        sol = solve_care(A, B, Q12, R4)
        assert_matches_scipy(sol, A, B, Q12, R4)


def test_tilted_linearisations_warm_started_from_neighbour(tilted_systems):
    for tilt, A, B, x, du in tilted_systems:
        # The solution 2 degrees of roll away as the warm start.
        x = x.copy()
        x[6] -= math.radians(2.0)
        A0, B0 = jacobians(x, near_hover_speeds(x, du))
        P0 = scipy.linalg.solve_continuous_are(A0, B0, Q12, R4)
        sol = solve_care(A, B, Q12, R4, P0=P0)
        assert sol.method == "newton", tilt
        assert sol.iterations <= 8
        assert_matches_scipy(sol, A, B, Q12, R4)


def test_reported_residual_is_relative_frobenius_residual(tilted_systems):
    _, A, B, x, du = tilted_systems[3]
    x = x.copy()
    x[6] -= math.radians(2.0)
    A0, B0 = jacobians(x, near_hover_speeds(x, du))
    P0 = scipy.linalg.solve_continuous_are(A0, B0, Q12, R4)
    # One step with a loose tolerance: the residual is far above rounding.
    sol = solve_care(A, B, Q12, R4, P0=P0, tol=0.1, max_iter=1)
    assert sol.method == "newton"
    assert sol.iterations == 1
    assert 1e-8 < sol.residual < 0.1
    assert sol.residual == pytest.approx(rel_residual(A, B, Q12, R4, sol.P), rel=1e-6)
    np.testing.assert_allclose(sol.K, np.linalg.solve(R4, B.T @ sol.P), rtol=1e-12, atol=1e-12)


def test_altitude_integrator_13_states(tilted_systems):
    solver = CareSolver()
    for tilt, A, B, *_ in tilted_systems:
        A13, B13, Q13 = with_altitude_integrator(A, B, Q12)
        assert is_stabilizable(A13, B13), tilt
        assert_matches_scipy(solver.solve(A13, B13, Q13, R4), A13, B13, Q13, R4)
        assert_matches_scipy(solve_care(A13, B13, Q13, R4), A13, B13, Q13, R4)


def roll_oscillation(n_samples, dt=0.002, roll0_deg=60.0):
    """Slowly varying systems along a decaying roll oscillation."""
    sigma, w = 1.5, 2 * math.pi
    dcf = PARAMS.arm_length_m * PARAMS.thrust_coeff_n_s2
    out = []
    for k in range(n_samples):
        t = k * dt
        env = math.radians(roll0_deg) * math.exp(-sigma * t)
        c, s = math.cos(w * t), math.sin(w * t)
        phi, dphi = env * c, env * (-sigma * c - w * s)
        ddphi = env * ((sigma**2 - w**2) * c + 2 * sigma * w * s)
        x = tilted_state(math.degrees(phi), 5.0, rates=(dphi, 0.1, -0.05))
        base = PARAMS.mass_kg * PARAMS.gravity_m_s2 / (math.cos(phi) * math.cos(x[7])) / (4 * PARAMS.thrust_coeff_n_s2)
        diff = PARAMS.jxx_kg_m2 * ddphi / dcf
        speeds = np.sqrt([base, base + diff / 2, base, base - diff / 2])
        out.append(jacobians(x, speeds))
    return out


def test_slowly_varying_sequence_with_warm_starts():
    solver = CareSolver()
    seq = roll_oscillation(150)
    methods = []
    for k, (A, B) in enumerate(seq):
        sol = solver.solve(A, B, Q12, R4)
        methods.append(sol.method)
        assert sol.residual <= 1e-10
        if k % 5 == 0 or k < 5:
            assert_matches_scipy(sol, A, B, Q12, R4)
    assert methods[0] == "schur"
    assert set(methods[1:]) == {"newton"}
    assert solver.stats.newton == len(seq) - 1
    assert solver.stats.schur == 1
    assert solver.stats.failures == 0
    assert solver.stats.warm_start_rejected == 0
    np.testing.assert_array_equal(solver.last_solution, sol.P)


@pytest.mark.parametrize("extrapolation", [0, 1, 2])
def test_jumpy_sequence_with_extrapolation(tilted_systems, extrapolation):
    """Alternating systems: extrapolated starts are poor and must not hurt."""
    solver = CareSolver(extrapolation=extrapolation)
    systems = [sys_[1:3] for sys_ in tilted_systems[:3]]
    seq = [systems[k % 3] for k in range(3)] + [systems[(k * 2) % 3] for k in range(6)]
    for A, B in seq:
        sol = solver.solve(A, B, Q12, R4)
        assert_matches_scipy(sol, A, B, Q12, R4)
    assert solver.stats.failures == 0


def test_extrapolation_reduces_newton_steps():
    seq = roll_oscillation(60)
    steps = {}
    for order in (0, 2):
        solver = CareSolver(extrapolation=order)
        steps[order] = [solver.solve(A, B, Q12, R4).iterations for A, B in seq][3:]
    assert sum(steps[2]) < sum(steps[0])


def test_scipy_fallback(monkeypatch, tilted_systems):
    import autopilot.control.riccati as riccati

    monkeypatch.setattr(riccati, "_solve_schur", lambda *args: None)
    _, A, B, *_ = tilted_systems[4]
    sol = solve_care(A, B, Q12, R4)
    assert sol.method == "scipy"
    assert sol.iterations == 0
    assert_matches_scipy(sol, A, B, Q12, R4)
    solver = CareSolver()
    assert solver.solve(A, B, Q12, R4).method == "scipy"
    assert solver.solve(A, B, Q12, R4).method == "newton"
    assert solver.stats.scipy == 1


def test_solver_reset_and_dimension_change(tilted_systems):
    _, A, B, *_ = tilted_systems[3]
    solver = CareSolver()
    assert solver.solve(A, B, Q12, R4).method == "schur"
    assert solver.solve(A, B, Q12, R4).method == "newton"
    A13, B13, Q13 = with_altitude_integrator(A, B, Q12)
    sol = solver.solve(A13, B13, Q13, R4)  # new dimension: cold start
    assert sol.method == "schur"
    assert_matches_scipy(sol, A13, B13, Q13, R4)
    solver.reset()
    assert solver.last_solution is None
    assert solver.solve(A13, B13, Q13, R4).method == "schur"
    assert solver.stats.as_dict() == {
        "newton": 1,
        "schur": 3,
        "scipy": 0,
        "warm_start_rejected": 0,
        "failures": 0,
    }


# ---------------------------------------------------------------------------
# Warm starts that are not stabilising
# ---------------------------------------------------------------------------


def test_non_stabilising_warm_start_falls_back_to_schur(tilted_systems):
    _, A, B, *_ = tilted_systems[1]
    # P0 = 0 leaves the open loop, which is not Hurwitz (double integrators).
    sol = solve_care(A, B, Q12, R4, P0=np.zeros((12, 12)))
    assert sol.method == "schur"
    assert_matches_scipy(sol, A, B, Q12, R4)


def test_anti_stabilising_solution_as_warm_start_is_rejected():
    rng = np.random.default_rng(3)
    n, m = 5, 2
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    Q = np.eye(n)
    R = np.eye(m)
    # The anti-stabilising solution -P_stab of the CARE of (-A, B) solves the
    # same CARE but leaves A - B K anti-Hurwitz: Newton must not accept it.
    P_anti = -scipy.linalg.solve_continuous_are(-A, B, Q, R)
    assert rel_residual(A, B, Q, R, P_anti) < 1e-10
    sol = solve_care(A, B, Q, R, P0=P_anti)
    assert sol.method == "schur"
    assert_matches_scipy(sol, A, B, Q, R)


def test_bad_extrapolation_is_retried_from_last_solution():
    rng = np.random.default_rng(5)
    n, m = 5, 2
    A0 = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    Q, R = np.eye(n), np.eye(m)
    A = A0 + 0.01 * rng.standard_normal((n, n))
    P_star = scipy.linalg.solve_continuous_are(A0, B, Q, R)  # neighbour's solution
    P_anti = -scipy.linalg.solve_continuous_are(-A, B, Q, R)  # solves this CARE exactly
    solver = CareSolver(extrapolation=2)
    solver.solve(A0, B, Q, R)
    # History (newest first) whose quadratic extrapolation 3 P0 - 3 P1 + P2
    # is the anti-stabilising solution: the smallest residual, the wrong start.
    solver._hist[:] = np.stack([P_star, P_star, P_anti])
    solver._n_hist = 3
    sol = solver.solve(A, B, Q, R)
    assert sol.method == "newton"
    assert_matches_scipy(sol, A, B, Q, R)


def test_solver_counts_rejected_warm_start():
    rng = np.random.default_rng(11)
    A1 = rng.standard_normal((4, 4))
    B = rng.standard_normal((4, 2))
    solver = CareSolver()
    solver.solve(A1, B, np.eye(4), np.eye(2))
    # A jump to a far-away system: the old P does not stabilise it.
    A2 = A1 + 2 * np.eye(4)
    K1 = B.T @ solver.last_solution
    assert np.linalg.eigvals(A2 - B @ K1).real.max() > 0
    sol = solver.solve(A2, B, np.eye(4), np.eye(2))
    assert_matches_scipy(sol, A2, B, np.eye(4), np.eye(2))
    assert sol.method == "schur"
    assert solver.stats.warm_start_rejected == 1


def test_lyapunov_kernel_detects_non_hurwitz():
    Acl = np.diag([-1.0, -2.0, 0.5])
    _, ok, _ = _lyap_smith(Acl, np.eye(3))
    assert not ok
    Acl = np.array([[-0.1, 10.0, 0.0], [-10.0, -0.1, 0.0], [0.0, 0.0, 30.0]])  # trace < 0
    _, ok, _ = _lyap_smith(Acl, np.eye(3))
    assert not ok
    Acl = np.array([[-0.1, 10.0], [-10.0, -0.1]])
    X, ok, _ = _lyap_smith(Acl, np.eye(2))
    assert ok
    np.testing.assert_allclose(Acl.T @ X + X @ Acl, -np.eye(2), atol=1e-12)


# ---------------------------------------------------------------------------
# Random stabilisable systems
# ---------------------------------------------------------------------------


def random_system(seed, n, m):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((n, n))
    Q = C @ C.T / n + 0.1 * np.eye(n)
    D = rng.standard_normal((m, m))
    R = D @ D.T / m + 0.1 * np.eye(m)
    return A, B, 0.5 * (Q + Q.T), 0.5 * (R + R.T)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 9), m=st.integers(1, 4))
# ||P|| = 1.3e4: with P G P formed as P (G P) the residual stalled at 4e-8, scipy's is 1.1e-9
@example(seed=708, n=8, m=1)
def test_random_stabilisable_systems(seed, n, m):
    A, B, Q, R = random_system(seed, n, m)
    assume(reference_pbh_margin(A, B) > 1e-2)
    assert is_stabilizable(A, B)
    P_ref, K_ref = scipy_gain(A, B, Q, R)
    assume(np.linalg.cond(P_ref) < 1e8)
    cold = solve_care(A, B, Q, R)
    assert_matches_scipy(cold, A, B, Q, R)
    # Warm start from the solution of a perturbed system.
    rng = np.random.default_rng(seed + 1)
    A1 = A + 1e-2 * rng.standard_normal((n, n))
    P0 = scipy.linalg.solve_continuous_are(A1, B, Q, R)
    warm = solve_care(A, B, Q, R, P0=P0)
    assert_matches_scipy(warm, A, B, Q, R)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    nc=st.integers(1, 5),
    nu=st.integers(1, 3),
    m=st.integers(1, 3),
    stable=st.booleans(),
)
def test_is_stabilizable_hidden_uncontrollable_modes(seed, nc, nu, m, stable):
    """A controllable part plus nu uncontrollable modes, hidden by a rotation."""
    rng = np.random.default_rng(seed)
    n = nc + nu
    Ac = rng.standard_normal((nc, nc))
    Bc = rng.standard_normal((nc, m))
    assume(reference_pbh_margin(Ac, Bc) > 1e-2)
    re = -rng.uniform(0.2, 2.0, nu) if stable else rng.uniform(-2.0, 2.0, nu)
    if not stable:
        re[0] = rng.uniform(0.01, 2.0)  # at least one unstable mode
    Au = np.diag(re) + np.triu(rng.standard_normal((nu, nu)), 1)
    A = np.zeros((n, n))
    A[:nc, :nc] = Ac
    A[nc:, nc:] = Au
    A[:nc, nc:] = rng.standard_normal((nc, nu))
    B = np.vstack([Bc, np.zeros((nu, m))])
    T, _ = np.linalg.qr(rng.standard_normal((n, n)))
    A, B = T @ A @ T.T, T @ B
    assert controllable_dimension(A, B) == nc
    assert is_stabilizable(A, B) == stable
    if not stable:
        with pytest.raises(RiccatiError):
            solve_care(A, B, np.eye(n), np.eye(m))


# ---------------------------------------------------------------------------
# Not stabilisable
# ---------------------------------------------------------------------------


def test_not_stabilisable_quad_without_yaw_torque_raises():
    A, B = jacobians(np.zeros(12), np.full(4, W_HOVER))
    B = B.copy()
    B[11, :] = 0.0  # no yaw torque: the yaw double integrator is uncontrollable
    assert not is_stabilizable(A, B)
    assert controllable_dimension(A, B) == 10
    with pytest.raises(RiccatiError):
        solve_care(A, B, Q12, R4)
    solver = CareSolver()
    with pytest.raises(RiccatiError):
        solver.solve(A, B, Q12, R4)
    assert solver.stats.failures == 1
    # A warm start from the good system does not help: still an error.
    A_ok, B_ok = jacobians(np.zeros(12), np.full(4, W_HOVER))
    good = solver.solve(A_ok, B_ok, Q12, R4)
    with pytest.raises(RiccatiError):
        solver.solve(A, B, Q12, R4)
    assert solver.stats.failures == 2
    assert solver.stats.warm_start_rejected == 1
    np.testing.assert_array_equal(solver.last_solution, good.P)  # kept


def test_unstable_uncontrollable_mode_raises():
    A = np.array([[1.0, 0.0], [0.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    assert not is_stabilizable(A, B)
    with pytest.raises(RiccatiError):
        solve_care(A, B, np.eye(2), np.eye(1))
    # Stable and uncontrollable is fine.
    A = np.array([[-1.0, 0.0], [0.0, 1.0]])
    assert is_stabilizable(A, B)
    assert_matches_scipy(solve_care(A, B, np.eye(2), np.eye(1)), A, B, np.eye(2), np.eye(1))


# ---------------------------------------------------------------------------
# Bad inputs
# ---------------------------------------------------------------------------


def _good():
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    return A, B, np.eye(2), np.eye(1)


@pytest.mark.parametrize("name", ["A", "B", "Q", "R", "P0"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_inputs_name_the_argument(name, bad):
    A, B, Q, R = _good()
    args = {"A": A, "B": B, "Q": Q, "R": R, "P0": np.eye(2)}
    args[name] = args[name].copy()
    args[name][0, 0] = bad
    with pytest.raises(ValueError, match=rf"^{name}: must be finite"):
        solve_care(args["A"], args["B"], args["Q"], args["R"], P0=args["P0"])
    if name != "P0":
        with pytest.raises(ValueError, match=rf"^{name}: must be finite"):
            solve_care(args["A"], args["B"], args["Q"], args["R"])
        with pytest.raises(ValueError, match=rf"^{name}: must be finite"):
            CareSolver().solve(args["A"], args["B"], args["Q"], args["R"])
    if name in ("A", "B"):
        with pytest.raises(ValueError, match=rf"^{name}: must be finite"):
            is_stabilizable(args["A"], args["B"])


@pytest.mark.parametrize(
    "name, value",
    [
        ("A", np.zeros((2, 3))),
        ("A", np.zeros(4)),
        ("B", np.zeros((3, 1))),
        ("B", np.zeros((2, 0))),
        ("Q", np.eye(3)),
        ("R", np.eye(2)),
        ("R", np.ones(1)),
        ("P0", np.eye(3)),
    ],
)
def test_wrong_shapes_name_the_argument(name, value):
    A, B, Q, R = _good()
    args = {"A": A, "B": B, "Q": Q, "R": R, "P0": np.eye(2)}
    args[name] = value
    with pytest.raises(ValueError, match=rf"^{name}:"):
        solve_care(args["A"], args["B"], args["Q"], args["R"], P0=args["P0"])


@pytest.mark.parametrize(
    "R, what",
    [
        (np.array([[1.0, 0.5], [0.0, 1.0]]), "symmetric"),
        (np.array([[1.0, 0.0], [0.0, -1.0]]), "positive-definite"),
        (np.array([[1.0, 2.0], [2.0, 1.0]]), "positive-definite"),
        (np.zeros((2, 2)), "positive-definite"),
    ],
)
def test_R_not_spd(R, what):
    A, _, Q, _ = _good()
    B = np.eye(2)
    with pytest.raises(ValueError, match=rf"^R: must be {what}"):
        solve_care(A, B, Q, R)
    with pytest.raises(ValueError, match=rf"^R: must be {what}"):
        solve_care(A, B, Q, R, P0=np.eye(2))
    with pytest.raises(ValueError, match=rf"^R: must be {what}"):
        CareSolver().solve(A, B, Q, R)


def test_other_bad_inputs():
    A, B, Q, R = _good()
    with pytest.raises(ValueError, match=r"^Q: must be symmetric"):
        solve_care(A, B, np.array([[1.0, 1.0], [0.0, 1.0]]), R)
    with pytest.raises(ValueError, match=r"^A: must be real"):
        solve_care(A + 1j, B, Q, R)
    with pytest.raises(ValueError, match=r"^B:"):
        solve_care(A, [["a"], ["b"]], Q, R)
    with pytest.raises(ValueError, match=r"^tol:"):
        solve_care(A, B, Q, R, tol=-1.0)
    with pytest.raises(ValueError, match=r"^max_iter:"):
        solve_care(A, B, Q, R, max_iter=0)
    with pytest.raises(ValueError, match=r"^tol:"):
        CareSolver(tol=0.0)
    with pytest.raises(ValueError, match=r"^tol:"):
        is_stabilizable(A, B, tol=2.0)
    with pytest.raises(ValueError, match=r"^extrapolation:"):
        CareSolver(extrapolation=3)
    with pytest.raises(ValueError, match=r"^max_iter:"):
        CareSolver(max_iter=0)


def test_accepts_lists_ints_and_fortran_order():
    A, B, Q, R = _good()
    sol = solve_care(A.tolist(), np.asfortranarray(B), np.eye(2, dtype=int), [[1]])
    assert_matches_scipy(sol, A, B, Q, R)
    # Asymmetry at rounding level in Q is accepted (and symmetrised).
    Qr = Q.copy()
    Qr[0, 1] = 1e-17
    assert_matches_scipy(solve_care(A, B, Qr, R, P0=sol.P), A, B, Q, R)
