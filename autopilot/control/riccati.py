r"""A fast solver of the continuous algebraic Riccati equation (CARE).

The SDRE controller solves, at every control sample,

.. math::

    A^T P + P A + Q - P B R^{-1} B^T P = 0, \qquad K = R^{-1} B^T P,

for a system of 12 or 13 states and 4 inputs whose coefficients change little
from one sample to the next.  ``scipy.linalg.solve_continuous_are`` solves it
from scratch (a QZ decomposition of a 2n x 2n pencil) in about 0.7 ms; this
module does it in a few tens of microseconds by

1. **warm-started Newton-Kleinman iteration** on the correction: from a
   stabilising start :math:`P`, each step solves the Lyapunov equation
   :math:`A_{cl}^T \Delta + \Delta A_{cl} = -\mathcal{R}(P)` with
   :math:`A_{cl} = A - B R^{-1} B^T P` and the CARE residual
   :math:`\mathcal{R}(P)` on the right, and sets :math:`P \leftarrow P +
   \Delta`; the new residual is :math:`-\Delta B R^{-1} B^T \Delta`
   (quadratic convergence).  Solving for the (small) correction rather than
   for :math:`P` itself keeps the rounding error of the Lyapunov solve
   relative to the correction;
2. **extrapolated warm starts** (:class:`CareSolver`): the start is the
   previous sample's solution or its linear or quadratic extrapolation from
   the last three, whichever has the smallest residual for the new system.
   On the quad-rotor sampled at 500 Hz the previous solution needs 2-3
   Newton steps to reach 1e-10, the quadratic extrapolation 1;
3. **the Lyapunov equation by a Cayley transform and squared Smith
   (doubling) iteration**, compiled with numba: one n x n inverse and three
   n x n products per doubling, 7 doublings for the quad-rotor (about 9 us
   at n = 12, against 40 us for the Kronecker form on the 78 symmetric
   unknowns and 50 us for scipy's Bartels-Stewart).  It needs no Schur
   decomposition (numba cannot call scipy's) and doubles as the check that
   the start is stabilising: the powers of the Cayley transform go to zero
   if and only if :math:`A_{cl}` is Hurwitz, so a start that is not
   stabilising is detected and rejected instead of converging to a wrong
   solution;
4. **fallbacks**: the Hamiltonian Schur method (``scipy.linalg.schur`` of the
   2n x 2n Hamiltonian, ordered by the left half-plane,
   :math:`P = U_{21} U_{11}^{-1}`), refined by Newton steps, and finally
   ``scipy.linalg.solve_continuous_are`` (its result checked).

**Subnormal numbers.**  Entries of the solution that are zero in exact
arithmetic (in the SDRE's altitude mode the vertical subsystem z, v_z,
int z is decoupled from the attitude: 36 of the 81 entries of P) come out
of the Schur start as rounding noise (~1e-32), and every warm-started
Newton step shrinks them further, until after a few hundred samples they
sit in the subnormal range (below 2.2e-308), where each floating-point
operation costs ~100 cycles.  That made the 9-state solve take ~150 us
against ~17 us.  The iterates, the closed loop handed to the Lyapunov
solver and the powers of its Cayley transform are therefore flushed: an
entry below ``eps^2`` times the largest of its matrix is set to zero (a
change ~1e16 times smaller than the rounding error every entry already
carries; the residual test is made on the flushed iterate).

:func:`is_stabilizable` is the cheap pointwise check the SDRE runs on
:math:`(A(x), B(x))`: a controllability staircase, then the PBH condition on
the uncontrollable modes it isolates (a few microseconds).

``benchmarks/riccati_solvers.py`` measures all of this on the project's
quad-rotor matrices.  Small-matrix LAPACK/BLAS calls are slowed down a lot by
OpenBLAS threads when other processes compete for the cores; a control loop
should run with ``OPENBLAS_NUM_THREADS=1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from sim.kernel_cache import njit

__all__ = [
    "CareSolution",
    "CareSolver",
    "CareSolverStats",
    "RiccatiError",
    "controllable_dimension",
    "is_stabilizable",
    "solve_care",
    "solve_care_scipy",
]

_jit = njit()

_EPS = float(np.finfo(float).eps)
# Relative asymmetry accepted in Q and R (rounding of e.g. C^T C is ~eps).
_SYM_TOL = math.sqrt(_EPS)
# The squared Smith iteration stops when ||A_d^(2^j)||_F^2 <= this: the
# neglected tail of the series is then below it relative to the solution.
_SMITH_TAIL = 1e-17
_SMITH_MAX_DOUBLINGS = 50  # 2^50 terms: only a nearly marginal A_cl needs more
_SMITH_BLOWUP = 1e30  # ||A_d^(2^j)|| beyond this: A_cl is not Hurwitz
# Entries of a solution below this times its largest are set to zero (they
# are rounding noise ~1e16 times below its accuracy; see _flush_tiny).
_FLUSH_REL = _EPS * _EPS
# Newton accepts a residual above tol that is at the rounding floor of its
# evaluation only up to this.
_FLOOR_CAP = 1e-6

# Status codes of the compiled kernels.
_OK = 0
_NOT_STABILISING = 1  # A - B K is not Hurwitz (Smith diverged / trace test)
_NOT_CONVERGED = 2  # max_iter Newton steps without reaching tol
_NOT_FINITE = 3  # an iterate became non-finite
# Input errors (negative): mapped to ValueError messages naming the argument.
_INPUT_ERRORS = {
    -1: "A: must be finite (no NaN or inf)",
    -2: "B: must be finite (no NaN or inf)",
    -3: "Q: must be finite (no NaN or inf)",
    -4: "Q: must be symmetric",
    -5: "R: must be finite (no NaN or inf)",
    -6: "R: must be symmetric",
    -7: "R: must be positive-definite",
    -8: "P0: must be finite (no NaN or inf)",
}


class RiccatiError(RuntimeError):
    """The CARE has no stabilising solution, or no method could find it.

    Raised when ``(A, B)`` is not stabilisable, when the Hamiltonian has
    eigenvalues on the imaginary axis (e.g. ``(Q, A)`` has an unobservable
    mode on it), or when every method (Newton, Schur, scipy) failed.
    """


@dataclass(frozen=True)
class CareSolution:
    """A solution of the CARE.

    Attributes
    ----------
    P : ndarray, shape (n, n)
        The stabilising solution (symmetric).
    K : ndarray, shape (m, n)
        The gain ``R^{-1} B^T P``; ``A - B K`` is Hurwitz.
    iterations : int
        Newton steps (Lyapunov solves) taken, including refinement steps
        after the Schur method; 0 for the scipy fallback.
    residual : float
        Relative residual ``||A^T P + P A + Q - P B R^-1 B^T P||_F / ||Q||_F``
        (absolute if ``Q`` is zero).
    method : str
        ``"newton"`` (warm-started Newton-Kleinman), ``"schur"`` (Hamiltonian
        Schur method, refined by Newton) or ``"scipy"``
        (``scipy.linalg.solve_continuous_are``).
    """

    P: np.ndarray
    K: np.ndarray
    iterations: int
    residual: float
    method: str


# ---------------------------------------------------------------------------
# Compiled kernels
# ---------------------------------------------------------------------------


@_jit
def _check_values(A, B, Q, R):
    """0, or the negative code of the first bad argument (see _INPUT_ERRORS)."""
    n, m = B.shape
    for i in range(n):
        for j in range(n):
            if not np.isfinite(A[i, j]):
                return -1
        for j in range(m):
            if not np.isfinite(B[i, j]):
                return -2
    qmax = 0.0
    for i in range(n):
        for j in range(n):
            if not np.isfinite(Q[i, j]):
                return -3
            qmax = max(qmax, abs(Q[i, j]))
    for i in range(n):
        for j in range(i):
            if abs(Q[i, j] - Q[j, i]) > _SYM_TOL * qmax:
                return -4
    rmax = 0.0
    for i in range(m):
        for j in range(m):
            if not np.isfinite(R[i, j]):
                return -5
            rmax = max(rmax, abs(R[i, j]))
    for i in range(m):
        for j in range(i):
            if abs(R[i, j] - R[j, i]) > _SYM_TOL * rmax:
                return -6
    return 0


@_jit
def _cholesky_lower(R):
    """Lower Cholesky factor of the symmetrised R, and whether R is PD."""
    m = R.shape[0]
    L = np.zeros((m, m))
    for j in range(m):
        s = R[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return L, False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, m):
            s = 0.5 * (R[i, j] + R[j, i])
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    # Positive pivots can still hide a numerically singular R.
    dmin = L[0, 0]
    dmax = L[0, 0]
    for j in range(m):
        dmin = min(dmin, L[j, j])
        dmax = max(dmax, L[j, j])
    if dmin * dmin <= 1e-14 * dmax * dmax:
        return L, False
    return L, True


@_jit
def _scaled_input(B, L):
    """Bl = B L^-T, so that Bl Bl^T = B R^-1 B^T and K = L^-T Bl^T P."""
    n, m = B.shape
    Bl = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            s = B[i, j]
            for k in range(j):
                s -= Bl[i, k] * L[j, k]
            Bl[i, j] = s / L[j, j]
    return Bl


@_jit
def _gain(Bl, L, P):
    """K = R^-1 B^T P = L^-T (Bl^T P)."""
    m = L.shape[0]
    Y = Bl.T @ P
    n = Y.shape[1]
    for c in range(n):
        for i in range(m - 1, -1, -1):
            s = Y[i, c]
            for k in range(i + 1, m):
                s -= L[k, i] * Y[k, c]
            Y[i, c] = s / L[i, i]
    return Y


@_jit
def _fro(X):
    s = 0.0
    for v in X.flat:
        s += v * v
    return math.sqrt(s)


@_jit
def _axpy(a, X, b, Y):
    """X <- a X + b Y in place (2-D arrays of equal shape)."""
    r, c = X.shape
    for i in range(r):
        for j in range(c):
            X[i, j] = a * X[i, j] + b * Y[i, j]


@_jit
def _flush_tiny(X):
    """Set the entries of X below ``_FLUSH_REL * max|X|`` to exactly zero, in place.

    Such entries are far below the rounding error every entry of X carries
    (about eps ||X||); left alone they can decay, sample after sample, into
    the subnormal range, where each floating-point operation costs ~100
    cycles (see the module docstring).
    """
    r, c = X.shape
    xmax = 0.0
    for i in range(r):
        for j in range(c):
            xmax = max(xmax, abs(X[i, j]))
    thresh = _FLUSH_REL * xmax
    for i in range(r):
        for j in range(c):
            if abs(X[i, j]) < thresh:
                X[i, j] = 0.0


@_jit
def _symmetrise(X):
    n = X.shape[0]
    for i in range(n):
        for j in range(i):
            v = 0.5 * (X[i, j] + X[j, i])
            X[i, j] = v
            X[j, i] = v


@_jit
def _inverse(S):
    """Inverse by Gauss-Jordan elimination with partial pivoting.

    For n ~ 12 this is several times faster than LAPACK's getrf/getri, whose
    call overhead dominates at this size.  Returns (inverse, ok); ok is
    False for a (numerically) singular S.
    """
    n = S.shape[0]
    W = S.copy()
    X = np.eye(n)
    smax = 0.0
    for v in S.flat:
        smax = max(smax, abs(v))
    thresh = n * 2.220446049250313e-16 * smax
    for c in range(n):
        piv = c
        best = abs(W[c, c])
        for r in range(c + 1, n):
            if abs(W[r, c]) > best:
                best = abs(W[r, c])
                piv = r
        if not best > thresh:
            return X, False
        if piv != c:
            for j in range(n):
                t = W[c, j]
                W[c, j] = W[piv, j]
                W[piv, j] = t
                t = X[c, j]
                X[c, j] = X[piv, j]
                X[piv, j] = t
        d = 1.0 / W[c, c]
        for j in range(n):
            W[c, j] *= d
            X[c, j] *= d
        for r in range(n):
            if r != c:
                f = W[r, c]
                if f != 0.0:
                    for j in range(n):
                        W[r, j] -= f * W[c, j]
                        X[r, j] -= f * X[c, j]
    return X, True


@_jit
def _lyap_smith(Acl, W):
    """Solve Acl^T X + X Acl + W = 0 by Cayley transform + squared Smith.

    With a shift q > 0 and M = (q I - Acl)^-1, the equation becomes the Stein
    equation X = Ad^T X Ad + 2q M^T W M with Ad = (q I + Acl) M, whose
    eigenvalues (q + l)/(q - l) lie inside the unit circle exactly when those
    of Acl lie in the open left half-plane.  X is the sum of the series
    sum_k (Ad^T)^k W_d Ad^k, summed by doubling: X <- X + Ak^T X Ak,
    Ak <- Ak^2.

    Returns (X, ok, doublings); ok is False when Acl is not Hurwitz (the
    trace test fails, q I - Acl is singular, or the powers of Ad do not go to
    zero) or an iterate becomes non-finite.  The powers of Ad are flushed
    (:func:`_flush_tiny`) so that they never hold subnormal numbers.
    """
    n = Acl.shape[0]
    X = np.zeros((n, n))
    tr = 0.0
    for i in range(n):
        tr += Acl[i, i]
    # A Hurwitz matrix has a negative trace; its mean |Re(lambda)| is the
    # shift.  The doubling makes the cost depend on log(log(1/rho)) only, so a
    # rough shift is as good as the optimal sqrt(|l_min l_max|).
    q = -tr / n
    if not q > 0.0:
        return X, False, 0
    S = -Acl.copy()
    for i in range(n):
        S[i, i] += q
    # A singular q I - Acl means q > 0 is an eigenvalue: not Hurwitz.
    M, ok = _inverse(S)
    if not ok:
        return X, False, 0
    # the products go into these (np.dot with out: the same BLAS call as @, without a new array each)
    Ak = np.empty((n, n))
    Ak2 = np.empty((n, n))
    T = np.empty((n, n))
    T2 = np.empty((n, n))
    np.dot(Acl, M, Ak)
    for i in range(n):
        for j in range(n):
            Ak[i, j] += q * M[i, j]
    np.dot(W, M, T)
    X = np.empty((n, n))
    np.dot(M.T, T, X)
    _axpy(0.0, X, 2.0 * q, X)
    for j in range(_SMITH_MAX_DOUBLINGS):
        np.dot(X, Ak, T)
        np.dot(Ak.T, T, T2)
        _axpy(1.0, X, 1.0, T2)
        np.dot(Ak, Ak, Ak2)
        Ak, Ak2 = Ak2, Ak
        _flush_tiny(Ak)
        a = _fro(Ak)
        if not a < _SMITH_BLOWUP:  # also catches NaN
            return X, False, j + 1
        if a * a <= _SMITH_TAIL:
            _symmetrise(X)
            if not np.isfinite(_fro(X)):
                return X, False, j + 1
            return X, True, j + 1
    return X, False, _SMITH_MAX_DOUBLINGS


@_jit
def _care_residual(A, Q, Bl, P):
    """R(P) = A^T P + P A + Q - P G P (symmetric) with G = Bl Bl^T, and Y = Bl^T P.

    ``G P = Bl Y`` is left to the caller, who needs it only for the iterate
    it continues from (not for a rejected warm-start candidate, nor for a
    converged iterate).

    The quadratic term is formed as Y^T Y with Y = Bl^T P (m x n), like
    numpy's ``P B (R^-1 B^T P)``: forming G P and then P (G P) instead costs
    twice the flops and, when P G P is large against the residual, rounds
    it up to ~40x worse (residuals of 4e-8 where scipy's P shows 1e-9).
    """
    AtP = A.T @ P
    Y = Bl.T @ P
    Res = Y.T @ Y
    n = P.shape[0]
    for i in range(n):
        for j in range(i + 1):
            v = AtP[i, j] + AtP[j, i] + 0.5 * (Q[i, j] + Q[j, i]) - 0.5 * (Res[i, j] + Res[j, i])
            Res[i, j] = v
            Res[j, i] = v
    return Res, Y


@_jit
def _newton_core(A, Q, Bl, P0, Res, Y, tol, max_iter, qn, an):
    """Newton-Kleinman on the correction from P0 (which must be stabilising).

    Returns (status, P, iterations, relative residual).  At least one Newton
    step is taken, so that the Smith iteration has verified that the closed
    loop of the last-but-one iterate is Hurwitz: a status of _OK also means
    the start was stabilising (an anti-stabilising solution of the CARE,
    whose residual is zero, is rejected).  ``Res, Y`` are the residual of
    P0 and ``Bl^T P0`` (P0 symmetric), as :func:`_care_residual` returns them.  Each iterate (and the closed loop handed to
    the Lyapunov solver) is flushed by :func:`_flush_tiny` before its
    residual is tested.  A residual above ``tol`` but at the rounding floor
    of its evaluation is accepted once a further step no longer halves it
    (or at ``max_iter``), with the better of the last two iterates; each
    returned iterate came out of a step whose Smith iteration converged.
    """
    P = P0.copy()
    status = _NOT_CONVERGED
    iters = 0
    rel = np.inf
    # the last iterate found at the rounding floor (see below), if any
    floor_P = P0
    floor_rel = np.inf
    for it in range(max_iter + 1):
        if it > 0:
            Res, Y = _care_residual(A, Q, Bl, P)
        rel = _fro(Res) / qn
        if not np.isfinite(rel):
            status = _NOT_FINITE
            break
        if it > 0 and rel <= tol:
            status = _OK
            break
        GP = Bl @ Y
        if it > 0:
            # The residual cannot be computed more accurately than the
            # rounding of its largest terms; accept it at that floor (if
            # that is below _FLOOR_CAP: beyond, the fallbacks decide) once
            # Newton stops improving on it (less than halving it).
            pn = _fro(P)
            floor = 32.0 * _EPS * (2.0 * an * pn + pn * _fro(GP) + qn) / qn
            if rel <= floor and rel <= _FLOOR_CAP:
                if floor_rel < np.inf and not rel < 0.5 * floor_rel:
                    if floor_rel < rel:
                        P, rel = floor_P, floor_rel
                    status = _OK
                    break
                floor_P, floor_rel = P.copy(), rel
        if it == max_iter:
            if floor_rel < np.inf:  # the best iterate seen at the floor
                if floor_rel < rel:
                    P, rel = floor_P, floor_rel
                status = _OK
            break
        Acl = A.copy()
        _axpy(1.0, Acl, -1.0, GP)
        _flush_tiny(Acl)
        D, ok, _ = _lyap_smith(Acl, Res)
        if not ok:
            status = _NOT_STABILISING
            break
        _axpy(1.0, P, 1.0, D)
        _flush_tiny(P)
        iters += 1
    return status, P, iters, rel


@_jit
def _sym_copy(X):
    n = X.shape[0]
    Y = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            Y[i, j] = 0.5 * (X[i, j] + X[j, i])
    return Y


@_jit
def _newton_kernel(A, B, Q, R, history, n_hist, tol, max_iter, check_inputs, update_history):
    """Warm-started Newton from the previous solutions ``history[:n_hist]``.

    ``history[0]`` is the most recent solution.  With more than one, the
    linear (2 P0 - P1) and quadratic (3 P0 - 3 P1 + P2) extrapolations are
    candidate starts too; the candidate of smallest CARE residual is used,
    and if Newton fails from an extrapolation it is restarted from
    ``history[0]``.  With ``update_history``, on success the history is
    shifted by one and the solution written to ``history[0]``.

    Returns (status, P, K, iterations, relative residual); a negative status
    is an input error (see _INPUT_ERRORS).
    """
    n, m = B.shape
    K = np.zeros((m, n))
    if check_inputs:
        code = _check_values(A, B, Q, R)
        if code != 0:
            return code, np.empty((n, n)), K, 0, np.inf
        for h in range(n_hist):
            for i in range(n):
                for j in range(n):
                    if not np.isfinite(history[h, i, j]):
                        return -8, np.empty((n, n)), K, 0, np.inf
    L, pd = _cholesky_lower(R)
    if not pd:
        return -7, np.empty((n, n)), K, 0, np.inf
    Bl = _scaled_input(B, L)
    qn = _fro(Q)
    if not qn > 0.0:
        qn = 1.0
    an = _fro(A)
    P0 = _sym_copy(history[0])
    Res0, Y0 = _care_residual(A, Q, Bl, P0)
    start, Res, Y = P0, Res0, Y0
    extrapolated = False
    if n_hist >= 2:
        best = _fro(Res0)
        c1 = _sym_copy(history[0])
        _axpy(2.0, c1, -1.0, _sym_copy(history[1]))
        Res1, Y1 = _care_residual(A, Q, Bl, c1)
        r1 = _fro(Res1)
        if r1 < best:
            best = r1
            start, Res, Y = c1, Res1, Y1
            extrapolated = True
        if n_hist >= 3:
            c2 = _sym_copy(history[2])
            _axpy(1.0, c2, 3.0, P0)
            _axpy(1.0, c2, -3.0, _sym_copy(history[1]))
            Res2, Y2 = _care_residual(A, Q, Bl, c2)
            if _fro(Res2) < best:
                start, Res, Y = c2, Res2, Y2
                extrapolated = True
    status, P, iters, rel = _newton_core(A, Q, Bl, start, Res, Y, tol, max_iter, qn, an)
    if status != _OK and extrapolated:
        # A bad extrapolation (or a bad pick): retry from the last solution.
        status, P, it2, rel = _newton_core(A, Q, Bl, P0, Res0, Y0, tol, max_iter, qn, an)
        iters += it2
    K = _gain(Bl, L, P)
    if update_history and status == _OK:
        for h in range(history.shape[0] - 1, 0, -1):
            for i in range(n):
                for j in range(n):
                    history[h, i, j] = history[h - 1, i, j]
        for i in range(n):
            for j in range(n):
                history[0, i, j] = P[i, j]
    return status, P, K, iters, rel


# ---------------------------------------------------------------------------
# Input handling
# ---------------------------------------------------------------------------


def _as_matrix(x, name):
    """x as a C-contiguous float64 2-D array, or ValueError naming it."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.flags.c_contiguous and x.ndim == 2:
        return x
    try:
        arr = np.asarray(x)
    except Exception as exc:  # noqa: BLE001 - any conversion failure
        raise ValueError(f"{name}: cannot be read as a real matrix ({exc})") from None
    if arr.dtype.kind == "c":
        raise ValueError(f"{name}: must be real, got a complex array")
    if arr.dtype.kind not in "fiub":
        raise ValueError(f"{name}: must be a real numeric matrix, got dtype {arr.dtype}")
    if arr.ndim != 2:
        raise ValueError(f"{name}: must be a 2-D matrix, got shape {arr.shape}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def _prepare(A, B, Q, R, P0=None):
    """Convert and check the shapes; values are checked by the kernels."""
    A = _as_matrix(A, "A")
    n = A.shape[0]
    if n == 0 or A.shape[1] != n:
        raise ValueError(f"A: must be square and non-empty, got shape {A.shape}")
    B = _as_matrix(B, "B")
    if B.shape[0] != n or B.shape[1] == 0:
        raise ValueError(f"B: must have shape ({n}, m) with m >= 1, got {B.shape}")
    m = B.shape[1]
    Q = _as_matrix(Q, "Q")
    if Q.shape != (n, n):
        raise ValueError(f"Q: must have shape ({n}, {n}), got {Q.shape}")
    R = _as_matrix(R, "R")
    if R.shape != (m, m):
        raise ValueError(f"R: must have shape ({m}, {m}), got {R.shape}")
    if P0 is not None:
        P0 = _as_matrix(P0, "P0")
        if P0.shape != (n, n):
            raise ValueError(f"P0: must have shape ({n}, {n}), got {P0.shape}")
    return A, B, Q, R, P0


def _raise_input_error(code):
    raise ValueError(_INPUT_ERRORS[code])


def _check_inputs(A, B, Q, R, P0=None):
    code = _check_values(A, B, Q, R)
    if code == 0 and P0 is not None and not np.isfinite(P0).all():
        code = -8
    if code == 0 and not _cholesky_lower(R)[1]:
        code = -7
    if code != 0:
        _raise_input_error(code)


# ---------------------------------------------------------------------------
# Methods
# ---------------------------------------------------------------------------


def _residual(A, B, Q, R, P):
    """Relative CARE residual of P (Python, for the fallbacks)."""
    K = np.linalg.solve(R, B.T @ P)
    res = A.T @ P + P @ A + Q - P @ B @ K
    qn = np.linalg.norm(Q)
    return float(np.linalg.norm(res) / (qn if qn > 0 else 1.0)), K


def _newton(A, B, Q, R, P0, tol, max_iter, check_inputs=True, history=None, n_hist=1, update=False):
    """Run the Newton kernel from P0, or from ``history[:n_hist]`` if given."""
    if history is None:
        history = P0.reshape((1,) + P0.shape)
    status, P, K, iters, rel = _newton_kernel(
        A, B, Q, R, history, n_hist, float(tol), int(max_iter), check_inputs, update
    )
    if status < 0:
        _raise_input_error(status)
    return status, P, K, iters, rel


def _schur_initial(A, B, Q, R):
    """P from the stable invariant subspace of the Hamiltonian, or None."""
    n = A.shape[0]
    G = B @ np.linalg.solve(R, B.T)
    G = 0.5 * (G + G.T)
    H = np.block([[A, -G], [-Q, -A.T]])
    try:
        _, U, sdim = scipy.linalg.schur(H, output="real", sort="lhp")
    except (np.linalg.LinAlgError, ValueError):
        return None
    if sdim != n:  # eigenvalues on (or numerically at) the imaginary axis
        return None
    U11 = U[:n, :n]
    U21 = U[n:, :n]
    if not np.all(np.isfinite(U11)) or np.linalg.cond(U11) > 1.0 / (1e3 * _EPS):
        return None
    P = np.linalg.solve(U11.T, U21.T).T
    return 0.5 * (P + P.T)


def _solve_schur(A, B, Q, R, tol, max_iter):
    """Hamiltonian Schur method refined by Newton; a CareSolution or None."""
    P = _schur_initial(A, B, Q, R)
    if P is None:
        return None
    status, P, K, iters, rel = _newton(A, B, Q, R, P, tol, max_iter, check_inputs=False)
    if status != _OK:
        return None
    return CareSolution(P=P, K=K, iterations=iters, residual=float(rel), method="schur")


def _is_hurwitz(M):
    return bool(np.all(np.linalg.eigvals(M).real < 0.0))


def _solve_scipy(A, B, Q, R, tol):
    """scipy.linalg.solve_continuous_are, checked; a CareSolution or None.

    scipy's result is accepted if its closed loop is Hurwitz and its
    residual is within ``max(tol, 1000 x the rounding floor)``: on problems
    without a stabilising solution scipy can return a finite but meaningless
    P (residual 1e24) whose computed closed-loop eigenvalues look stable.
    """
    try:
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(P)):
        return None
    P = 0.5 * (P + P.T)
    rel, K = _residual(A, B, Q, R, P)
    qn = float(np.linalg.norm(Q)) or 1.0
    pn = float(np.linalg.norm(P))
    floor = 32.0 * _EPS * (2.0 * np.linalg.norm(A) * pn + pn * np.linalg.norm(B @ K) + qn) / qn
    if not rel <= max(tol, 1e3 * floor):
        return None
    if not _is_hurwitz(A - B @ K):
        return None
    return CareSolution(P=P, K=K, iterations=0, residual=rel, method="scipy")


def _fallbacks(A, B, Q, R, tol, max_iter):
    sol = _solve_schur(A, B, Q, R, tol, max_iter)
    if sol is None:
        sol = _solve_scipy(A, B, Q, R, tol)
    return sol


def solve_care(A, B, Q, R, P0=None, *, tol=1e-10, max_iter=20) -> CareSolution:
    """Solve the CARE ``A^T P + P A + Q - P B R^-1 B^T P = 0``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix.
    Q : array_like, shape (n, n)
        State weight, symmetric (to a relative 1.5e-8; it is symmetrised).
        For the Newton iteration's convergence guarantee it should be
        positive semi-definite with ``(Q, A)`` detectable.
    R : array_like, shape (m, m)
        Input weight, symmetric positive-definite.
    P0 : array_like, shape (n, n), optional
        Warm start, e.g. the solution for a neighbouring system.  It must be
        stabilising (``A - B R^-1 B^T P0`` Hurwitz); if it is not, the
        Newton iteration detects it (its Lyapunov solver does not converge)
        and the Schur method is used instead.  Without it the Schur method
        is used.
    tol : float, optional
        Target relative residual ``||res||_F / ||Q||_F``.  A residual at the
        rounding floor of its own evaluation (about
        ``eps (2||A|| ||P|| + ||P|| ||G P||) / ||Q||``, ``G = B R^-1 B^T``) is
        accepted too, if below 1e-6, once a further Newton step no longer
        halves it: on badly scaled problems ``tol`` may be out of reach of
        any method in double precision.
    max_iter : int, optional
        Maximum Newton steps.

    Returns
    -------
    CareSolution
        ``P``, ``K = R^-1 B^T P``, the Newton steps taken, the relative
        residual and the method that succeeded (``"newton"``, ``"schur"`` or
        ``"scipy"``).

    Raises
    ------
    ValueError
        If an argument has the wrong shape, is not finite, ``Q`` or ``R`` is
        not symmetric, or ``R`` is not positive-definite; the message starts
        with the argument's name.
    RiccatiError
        If there is no stabilising solution (``(A, B)`` not stabilisable, or
        Hamiltonian eigenvalues on the imaginary axis) or no method found it.
    """
    if not (isinstance(tol, (int, float)) and tol > 0 and math.isfinite(tol)):
        raise ValueError(f"tol: must be a positive finite number, got {tol!r}")
    if not (isinstance(max_iter, (int, np.integer)) and max_iter >= 1):
        raise ValueError(f"max_iter: must be an integer >= 1, got {max_iter!r}")
    A, B, Q, R, P0 = _prepare(A, B, Q, R, P0)
    if P0 is not None:
        status, P, K, iters, rel = _newton(A, B, Q, R, P0, tol, max_iter)
        if status == _OK:
            return CareSolution(P=P, K=K, iterations=iters, residual=float(rel), method="newton")
    else:
        _check_inputs(A, B, Q, R)
    sol = _fallbacks(A, B, Q, R, tol, max_iter)
    if sol is None:
        raise RiccatiError(
            "no stabilising solution found: (A, B) may not be stabilisable, or the "
            "Hamiltonian has eigenvalues on the imaginary axis"
        )
    return sol


def solve_care_scipy(A, B, Q, R) -> CareSolution:
    """``scipy.linalg.solve_continuous_are`` as it comes: no warm start, no residual, no closed-loop check.

    The baseline the SDRE can be run on (``SdreController(care_solver=solve_care_scipy)``,
    ``quad-study cost``): every sample solves from scratch by scipy's QZ method.  Being a
    ``care_solver`` hook, its gain is checked by the controller (finite, ``A - B K`` Hurwitz
    by its eigenvalues), as a user of scipy would have to.

    Parameters
    ----------
    A, B, Q, R : array_like
        As for :func:`solve_care`.

    Returns
    -------
    CareSolution
        ``method="scipy"``, ``iterations=0``, ``residual`` NaN (not computed).

    Raises
    ------
    RiccatiError
        When scipy fails (it raises ``LinAlgError`` or ``ValueError``).
    """
    try:
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as err:
        raise RiccatiError(f"scipy.linalg.solve_continuous_are failed: {err}") from err
    K = np.linalg.solve(R, B.T @ P)
    return CareSolution(P=P, K=K, iterations=0, residual=math.nan, method="scipy")


@dataclass
class CareSolverStats:
    """What :class:`CareSolver` has done so far.

    Attributes
    ----------
    newton, schur, scipy : int
        Solves that succeeded with each method.
    warm_start_rejected : int
        Warm-started Newton attempts that failed (warm start not
        stabilising, no convergence in ``max_iter``) and fell back.
    failures : int
        Solves that raised :class:`RiccatiError`.
    """

    newton: int = 0
    schur: int = 0
    scipy: int = 0
    warm_start_rejected: int = 0
    failures: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


class CareSolver:
    """CARE solver that warm-starts each solve from the last solutions.

    Parameters
    ----------
    tol : float, optional
        Target relative residual (see :func:`solve_care`).
    max_iter : int, optional
        Maximum Newton steps per solve.
    extrapolation : {0, 1, 2}, optional
        Order of the polynomial extrapolation of the warm start from the
        last ``extrapolation + 1`` solutions: 0 uses the last ``P`` as is,
        1 also tries ``2 P[k-1] - P[k-2]``, 2 also ``3 P[k-1] - 3 P[k-2] +
        P[k-3]``.  Of the candidates, the one with the smallest CARE residual
        for the new system starts the Newton iteration (if it fails, Newton is
        restarted from ``P[k-1]``).  Along a smooth trajectory sampled at
        500 Hz this cuts the Newton steps from 2-3 to 1; on a jumpy sequence
        the residual test picks the plain last ``P``, so it costs only the
        residual evaluations (about 1 us each).

    Attributes
    ----------
    stats : CareSolverStats
        Counts of the methods used, rejected warm starts and failures.

    Notes
    -----
    The first solve (and any after :meth:`reset`, or after a change of
    dimensions) uses the Hamiltonian Schur method; later ones the Newton
    iteration from the previous solutions, falling back to Schur and then
    scipy when it fails.  A fallback restarts the extrapolation history from
    its solution; a failed solve (RiccatiError) keeps the previous history.
    """

    def __init__(self, tol=1e-10, max_iter=20, *, extrapolation=2):
        if not (isinstance(tol, (int, float)) and tol > 0 and math.isfinite(tol)):
            raise ValueError(f"tol: must be a positive finite number, got {tol!r}")
        if not (isinstance(max_iter, (int, np.integer)) and max_iter >= 1):
            raise ValueError(f"max_iter: must be an integer >= 1, got {max_iter!r}")
        if extrapolation not in (0, 1, 2):
            raise ValueError(f"extrapolation: must be 0, 1 or 2, got {extrapolation!r}")
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self.extrapolation = int(extrapolation)
        self.stats = CareSolverStats()
        self._hist = None  # (extrapolation + 1, n, n), most recent first
        self._n_hist = 0

    def __repr__(self):
        return (
            f"CareSolver(tol={self.tol!r}, max_iter={self.max_iter!r}, "
            f"extrapolation={self.extrapolation!r}, stats={self.stats!r})"
        )

    @property
    def last_solution(self) -> np.ndarray | None:
        """The last solution (a copy), or None."""
        return None if self._n_hist == 0 else self._hist[0].copy()

    def _remember(self, P, restart):
        n = P.shape[0]
        if restart or self._hist is None or self._hist.shape[1] != n:
            self._hist = np.empty((self.extrapolation + 1, n, n))
            self._n_hist = 0
        h = self._hist
        if h.shape[0] > 1:
            h[1:] = h[:-1]
        h[0] = P
        self._n_hist = min(self._n_hist + 1, h.shape[0])

    def solve(self, A, B, Q, R) -> CareSolution:
        """Solve the CARE, warm-started from the last good solutions.

        Parameters
        ----------
        A, B, Q, R : array_like
            As for :func:`solve_care`.

        Returns
        -------
        CareSolution

        Raises
        ------
        ValueError
            On bad inputs (the message names the argument).
        RiccatiError
            If no method finds a stabilising solution.
        """
        A, B, Q, R, _ = _prepare(A, B, Q, R)
        if self._n_hist > 0 and self._hist.shape[1] == A.shape[0]:
            status, P, K, iters, rel = _newton(
                A, B, Q, R, None, self.tol, self.max_iter, history=self._hist, n_hist=self._n_hist, update=True
            )
            if status == _OK:  # the kernel has pushed P onto the history
                if self._n_hist < self._hist.shape[0]:
                    self._n_hist += 1
                self.stats.newton += 1
                return CareSolution(P=P, K=K, iterations=iters, residual=float(rel), method="newton")
            self.stats.warm_start_rejected += 1
        else:
            _check_inputs(A, B, Q, R)
        sol = _fallbacks(A, B, Q, R, self.tol, self.max_iter)
        if sol is None:
            self.stats.failures += 1
            raise RiccatiError(
                "no stabilising solution found: (A, B) may not be stabilisable, or the "
                "Hamiltonian has eigenvalues on the imaginary axis"
            )
        setattr(self.stats, sol.method, getattr(self.stats, sol.method) + 1)
        self._remember(sol.P, restart=True)
        return sol

    def reset(self) -> None:
        """Forget the warm starts (the next solve starts cold)."""
        self._hist = None
        self._n_hist = 0

    def count_compiled_newton(self) -> None:
        """Count a warm-started Newton solve a compiled caller made on this solver's history.

        ``autopilot.control.sample`` calls the Newton kernel on the history in
        place (as :meth:`solve` does, with ``update=True``); this is the rest of
        what :meth:`solve` does after a success.
        """
        if self._n_hist < self._hist.shape[0]:
            self._n_hist += 1
        self.stats.newton += 1


def _prepare_pair(A, B, tol):
    A = _as_matrix(A, "A")
    n = A.shape[0]
    if n == 0 or A.shape[1] != n:
        raise ValueError(f"A: must be square and non-empty, got shape {A.shape}")
    B = _as_matrix(B, "B")
    if B.shape[0] != n or B.shape[1] == 0:
        raise ValueError(f"B: must have shape ({n}, m) with m >= 1, got {B.shape}")
    if not (isinstance(tol, (int, float)) and 0 < tol < 1):
        raise ValueError(f"tol: must be a number in (0, 1), got {tol!r}")
    return A, B


def is_stabilizable(A, B, tol=1e-8) -> bool:
    """Whether ``(A, B)`` is stabilisable (numerically, to ``tol``).

    ``(A, B)`` is stabilisable iff every eigenvalue ``lambda`` of ``A`` with
    ``Re(lambda) >= 0`` passes the PBH test ``rank [A - lambda I, B] = n``,
    i.e. iff every uncontrollable mode is stable.  Rather than computing the
    eigenvalues of ``A`` and one SVD per unstable one (about 25 us each at
    n = 12 with LAPACK), the uncontrollable modes are isolated directly by the
    orthogonal controllability staircase (Van Dooren): Householder QR with
    column pivoting of ``B``, then of the coupling block to the remaining
    states, and so on, which brings ``A`` to ``[[A_c, *], [0, A_u]]``.  A
    controllable pair (the usual case) costs a few microseconds and no
    eigenvalue at all; otherwise the eigenvalues of ``A_u`` (the
    uncontrollable modes, the eigenvalues that fail the PBH test) must all
    satisfy ``Re(lambda) < -sqrt(tol) max(1, ||A||_F)``; the margin covers the
    scatter of computed eigenvalues of integrator chains around 0.

    A rank is deficient where the pivot is ``<= tol * ||[A, B']||_F``, with
    ``B' = B ||A||_F / ||B||_F`` (scaling ``B`` does not change the rank).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    tol : float, optional
        Relative rank tolerance.

    Returns
    -------
    bool

    Raises
    ------
    ValueError
        On wrong shapes or non-finite entries (the message names the
        argument).
    """
    A, B = _prepare_pair(A, B, tol)
    n = A.shape[0]
    code, k, T = _stabilizable_kernel(A, B, float(tol))
    if code < 0:
        raise ValueError(("A", "B")[-code - 1] + ": must be finite (no NaN or inf)")
    if k == n:
        return True
    # The uncontrollable modes: all must be stable (with a margin).
    lam = np.linalg.eigvals(T[k:, k:])
    margin = math.sqrt(tol) * max(1.0, float(np.linalg.norm(A)))
    return bool(np.all(lam.real < -margin))


def controllable_dimension(A, B, tol=1e-8) -> int:
    """Dimension of the controllable subspace of ``(A, B)`` (staircase).

    Parameters, tolerance and errors as for :func:`is_stabilizable`.
    """
    A, B = _prepare_pair(A, B, tol)
    code, k, _ = _stabilizable_kernel(A, B, float(tol))
    if code < 0:
        raise ValueError(("A", "B")[-code - 1] + ": must be finite (no NaN or inf)")
    return int(k)


@_jit
def _scaled_b(A, B):
    an = _fro(A)
    bn = _fro(B)
    Bs = B.copy()
    if bn > 0.0:
        f = max(an, 1.0) / bn
        for i in range(B.shape[0]):
            for j in range(B.shape[1]):
                Bs[i, j] *= f
    return Bs


@_jit
def _staircase(A, Bs, tol):
    """Orthogonal controllability staircase; (controllable dim k, T^T A T).

    The trailing (n-k) x (n-k) block of the returned matrix is the
    uncontrollable part.
    """
    n = A.shape[0]
    A = A.copy()
    thresh = tol * math.sqrt(_fro(A) ** 2 + _fro(Bs) ** 2)
    Z = Bs.copy()  # current input block; its rows are the states k..n-1
    v = np.empty(n)
    k = 0
    while k < n:
        rows = n - k
        p = Z.shape[1]
        r = 0
        for j in range(min(rows, p)):
            # Pivot: the remaining column of largest norm.
            piv = -1
            best = -1.0
            for c in range(j, p):
                s = 0.0
                for i in range(j, rows):
                    s += Z[i, c] * Z[i, c]
                if s > best:
                    best = s
                    piv = c
            nrm = math.sqrt(best)
            if not nrm > thresh:
                break
            if piv != j:
                for i in range(rows):
                    t = Z[i, j]
                    Z[i, j] = Z[i, piv]
                    Z[i, piv] = t
            # Householder reflector H = I - 2 v v^T / (v^T v) taking
            # Z[j:, j] to -sign(x0) ||x|| e_1.
            x0 = Z[j, j]
            alpha = -nrm if x0 >= 0.0 else nrm
            nv = rows - j
            for i in range(nv):
                v[i] = Z[j + i, j]
            v[0] -= alpha
            beta = 0.0
            for i in range(nv):
                beta += v[i] * v[i]
            if beta == 0.0:
                r += 1
                continue
            f = 2.0 / beta
            # Z[j:, j:] <- H Z[j:, j:]
            for c in range(j, p):
                s = 0.0
                for i in range(nv):
                    s += v[i] * Z[j + i, c]
                s *= f
                for i in range(nv):
                    Z[j + i, c] -= s * v[i]
            # A <- H A H on the global rows/columns k+j..n-1.
            o = k + j
            for c in range(n):
                s = 0.0
                for i in range(nv):
                    s += v[i] * A[o + i, c]
                s *= f
                for i in range(nv):
                    A[o + i, c] -= s * v[i]
            for rr in range(n):
                s = 0.0
                for i in range(nv):
                    s += A[rr, o + i] * v[i]
                s *= f
                for i in range(nv):
                    A[rr, o + i] -= s * v[i]
            r += 1
        if r == 0:
            break
        k += r
        Z = A[k:, k - r : k].copy()
    return k, A


@_jit
def _stabilizable_kernel(A, B, tol):
    """(code, k, T): code -1/-2 if A/B is not finite, else 0; k and T as
    returned by _staircase."""
    for v in A.flat:
        if not np.isfinite(v):
            return -1, 0, A
    for v in B.flat:
        if not np.isfinite(v):
            return -2, 0, A
    k, T = _staircase(A, _scaled_b(A, B), tol)
    return 0, k, T
