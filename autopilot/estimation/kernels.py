"""The Kalman filter's compiled products (numba), and the scalar angle wrap they share.

On 16 states a numpy call costs more than its arithmetic, and ``Phi``, ``H``
and ``K H`` are mostly zeros: predict, innovation, gate statistic and update
are compiled loops that skip the zeros.  They give filterpy's and numpy's
results to rounding (``tests/autopilot/test_estimation_kernels.py``).
"""

from __future__ import annotations

import math

import numpy as np

from .model import YAW
from sim.kernel_cache import njit

_TWO_PI = 2.0 * math.pi
YAW_INDEX = YAW  # (a plain int the kernels can read)

__all__ = ["YAW_INDEX", "estimate_kernel", "fuse_kernel", "group_update", "imu_measurement", "innovation_kernel",
           "joseph_fixed_kernel", "predict_kernel", "sandwich", "sandwich_csr", "sandwich_inplace", "solve",
           "csr_pattern", "csr_size", "predict_csr", "scratch_size", "wrap_nb", "wrap_scalar"]


def wrap_scalar(angle_rad: float) -> float:
    """Scalar :func:`~autopilot.estimation.model.wrap_angle` (cheaper than the numpy one)."""
    return math.pi - (math.pi - float(angle_rad)) % _TWO_PI


_jit = njit()


@_jit
def wrap_nb(angle_rad):
    """:func:`wrap_scalar`, bit for bit (numba's float ``%`` is CPython's: ``fmod`` moved to the divisor's sign)."""
    return math.pi - (math.pi - angle_rad) % _TWO_PI


@_jit
def csr_size(n: int) -> int:
    """Floats :func:`csr_pattern` writes for an (n, n) matrix."""
    return n + 1 + n * n


@_jit
def csr_pattern(a, csr):
    """Where the nonzeros of the square ``a`` are, by rows, into ``csr`` (:func:`csr_size` floats).

    ``csr[i]`` is where row ``i``'s column indices begin in ``csr[n + 1:]``
    (``csr[n]`` where they end), in ascending order: the order the dense
    loops that skip zeros visit them.
    """
    n = a.shape[0]
    c = 0
    for i in range(n):
        csr[i] = c
        for k in range(n):
            if a[i, k] != 0.0:
                csr[n + 1 + c] = k
                c += 1
    csr[n] = c


@_jit
def scratch_size(n: int) -> int:
    """Floats of the scratch :func:`predict_csr` works in for an ``n``-state filter."""
    return n + (2 * n + 1) * n


@_jit
def sandwich_csr(a, csr, p, q, work):
    """In place: ``p <- a @ p @ a.T + q`` (square, C-contiguous), over the nonzeros of ``a`` (``csr``, its
    :func:`csr_pattern`).

    The operations of :func:`sandwich` in its order (``M = a p``, ``W = a M^T``,
    ``p = W^T + q``, each sum from 0 over the nonzeros of ``a`` in column
    order), so the same bits, in ``work`` ((2 n + 1, n), C-contiguous) instead of four temporaries.
    """
    n = p.shape[0]
    m = work[:n]
    mt = work[n : 2 * n]
    row = work[2 * n]
    for i in range(n):
        for j in range(n):
            m[i, j] = 0.0
        for c in range(int(csr[i]), int(csr[i + 1])):
            k = int(csr[n + 1 + c])
            aik = a[i, k]
            for j in range(n):
                m[i, j] += aik * p[k, j]
    for i in range(n):
        for j in range(n):
            mt[j, i] = m[i, j]
    for i in range(n):  # row i of W = a M^T is column i of the result
        for j in range(n):
            row[j] = 0.0
        for c in range(int(csr[i]), int(csr[i + 1])):
            k = int(csr[n + 1 + c])
            aik = a[i, k]
            for j in range(n):
                row[j] += aik * mt[k, j]
        for j in range(n):
            p[j, i] = row[j] + q[j, i]


@_jit
def sandwich_inplace(a, p, q):
    """In place: ``p <- a @ p @ a.T + q`` (:func:`sandwich_csr` on the pattern of ``a`` found here)."""
    n = a.shape[0]
    csr = np.empty(csr_size(n))
    csr_pattern(a, csr)
    sandwich_csr(a, csr, p, q, np.empty((2 * n + 1, n)))


@_jit
def sandwich(a, p, q):
    """``a @ p @ a.T + q`` (square, C-contiguous), skipping the zeros of ``a`` (a new array).

    ``W = a (a p)^T = (a p a^T)^T``, so the result is ``W^T + q``: both
    products run along contiguous rows (:func:`sandwich_inplace` on a copy).
    """
    out = p.copy()
    sandwich_inplace(a, out, q)
    return out


@_jit
def solve(s, b):
    """``s^-1 b`` for a small square ``s`` (Gaussian elimination, partial pivoting); ``ok`` False when singular."""
    m = s.shape[0]
    a = s.copy()
    x = b.copy()
    cols = x.shape[1]
    for c in range(m):
        piv = c
        big = abs(a[c, c])
        for r in range(c + 1, m):
            if abs(a[r, c]) > big:
                big = abs(a[r, c])
                piv = r
        if big == 0.0 or not math.isfinite(big):
            return False, x
        if piv != c:
            for j in range(m):
                a[c, j], a[piv, j] = a[piv, j], a[c, j]
            for j in range(cols):
                x[c, j], x[piv, j] = x[piv, j], x[c, j]
        d = a[c, c]
        for r in range(c + 1, m):
            f = a[r, c] / d
            if f != 0.0:
                for j in range(c, m):
                    a[r, j] -= f * a[c, j]
                for j in range(cols):
                    x[r, j] -= f * x[c, j]
    for c in range(m - 1, -1, -1):
        d = a[c, c]
        for j in range(cols):
            acc = x[c, j]
            for k in range(c + 1, m):
                acc -= a[c, k] * x[k, j]
            x[c, j] = acc / d
    return True, x


@_jit
def predict_kernel(x, p, phi, gamma, qd, w, hover, yaw, propagate):
    """In place: ``x <- Phi x + Gamma (w - hover)`` (yaw wrapped), ``P <- Phi P Phi^T + Q`` when ``propagate``.

    False, and nothing changed, when ``w`` is not finite (:func:`predict_csr` on the pattern of ``Phi`` found here).
    """
    n = x.size
    csr = np.empty(csr_size(n))
    csr_pattern(phi, csr)
    return predict_csr(x, p, phi, csr, gamma, qd, w, hover, yaw, propagate, np.empty(scratch_size(n)))


@_jit
def predict_csr(x, p, phi, csr, gamma, qd, w, hover, yaw, propagate, scratch):
    """:func:`predict_kernel` with the nonzeros of ``Phi`` given (``csr``, its :func:`csr_pattern`), working
    in ``scratch`` (:func:`scratch_size` floats)."""
    for j in range(4):
        if not math.isfinite(w[j]):
            return False
    n = x.size
    xo = scratch[:n]
    for i in range(n):
        acc = 0.0
        for c in range(int(csr[i]), int(csr[i + 1])):
            k = int(csr[n + 1 + c])
            acc += phi[i, k] * x[k]
        xo[i] = acc
    for i in range(n):
        acc = 0.0
        for j in range(4):
            g = gamma[i, j]
            if g != 0.0:
                acc += g * (w[j] - hover[j])
        x[i] = xo[i] + acc
    x[yaw] = wrap_nb(x[yaw])
    if propagate:
        sandwich_csr(phi, csr, p, qd, scratch[n:].reshape((2 * n + 1, n)))
    return True


@_jit
def innovation_kernel(z, x, p, h, r, wrap_index):
    """Innovation ``nu = z - H x`` (``nu[wrap_index]`` wrapped when >= 0), ``P H^T``, ``S = H P H^T + R``
    and the NIS ``nu^T S^-1 nu`` (inf when ``S`` is singular or the NIS not finite, as :meth:`ChiSquareGate.nis`)."""
    m, n = h.shape
    nu = np.empty(m)
    for a in range(m):
        acc = 0.0
        for k in range(n):
            hk = h[a, k]
            if hk != 0.0:
                acc += hk * x[k]
        nu[a] = z[a] - acc
    if wrap_index >= 0:
        nu[wrap_index] = wrap_nb(nu[wrap_index])
    pht = np.zeros((n, m))
    for a in range(m):
        for k in range(n):
            hk = h[a, k]
            if hk != 0.0:
                for i in range(n):
                    pht[i, a] += p[i, k] * hk
    s = np.zeros((m, m))
    for a in range(m):
        for k in range(n):
            hk = h[a, k]
            if hk != 0.0:
                for b in range(m):
                    s[a, b] += hk * pht[k, b]
    for a in range(m):
        for b in range(m):
            s[a, b] += r[a, b]
    ok, sol = solve(s, nu.reshape(m, 1))
    nis = math.inf
    if ok:
        v = 0.0
        for a in range(m):
            v += nu[a] * sol[a, 0]
        if math.isfinite(v):
            nis = v
    return nu, pht, s, nis


@_jit
def fuse_kernel(x, p, h, r, nu, pht, s, yaw):
    """Kalman update with ``K = P H^T S^-1``: ``x+ = x + K nu`` (yaw wrapped) and the Joseph form
    ``P+ = (I - K H) P (I - K H)^T + K R K^T`` (filterpy's ``KalmanFilter.update``).  ``ok`` False when ``S`` is singular.

    The Joseph form is evaluated as ``T = P - K (H P)``, ``P+ = T - (T H^T - K R) K^T``
    (the same products, grouped so that every loop runs along contiguous rows).
    """
    m, n = h.shape
    hp = np.ascontiguousarray(pht.T)  # H P (P symmetric)
    ok, kt = solve(s, hp)  # K^T = S^-1 H P (S symmetric)
    if not ok:
        return False, x, p, np.ascontiguousarray(kt.T)
    k = np.ascontiguousarray(kt.T)
    xo = x.copy()
    for i in range(n):
        acc = 0.0
        for a in range(m):
            acc += k[i, a] * nu[a]
        xo[i] += acc
    xo[yaw] = wrap_nb(xo[yaw])
    t = p.copy()
    for i in range(n):
        for a in range(m):
            kia = k[i, a]
            if kia != 0.0:
                for j in range(n):
                    t[i, j] -= kia * hp[a, j]
    v = np.zeros((n, m))  # T H^T - K R
    for a in range(m):
        for c in range(n):
            hc = h[a, c]
            if hc != 0.0:
                for i in range(n):
                    v[i, a] += t[i, c] * hc
    for i in range(n):
        for a in range(m):
            acc = 0.0
            for b in range(m):
                acc += k[i, b] * r[b, a]
            v[i, a] -= acc
    for i in range(n):
        for a in range(m):
            via = v[i, a]
            if via != 0.0:
                for j in range(n):
                    t[i, j] -= via * kt[a, j]
    return True, xo, t, k


@_jit
def imu_measurement(euler, gyro, gyro_limit):
    """``z = [euler, gyro]`` and 0, or 1 (not finite), or 2 (a gyro axis at ``gyro_limit``)."""
    z = np.empty(6)
    for i in range(3):
        z[i] = euler[i]
        z[3 + i] = gyro[i]
    for i in range(6):
        if not math.isfinite(z[i]):
            return 1, z
    for i in range(3, 6):
        if abs(z[i]) >= gyro_limit:
            return 2, z
    return 0, z


@_jit
def group_update(z, x, p, h, r, wrap_index, gate, fuse, nu, k):
    """One measurement group: innovation, gate statistic and (``fuse``) the Kalman update, in place.

    Writes ``nu = z - H x`` (``nu[wrap_index]`` wrapped when >= 0) into
    ``nu`` and returns the NIS ``nu^T S^-1 nu``, ``S = H P H^T + R`` (inf
    when ``S`` is singular or the NIS not finite, as :meth:`ChiSquareGate.nis`).
    When ``fuse`` and ``NIS <= gate``: ``x`` and ``P`` are updated
    (:func:`fuse_kernel`) and the gain written into ``k`` (n, m).
    """
    nu_, pht, s, nis = innovation_kernel(z, x, p, h, r, wrap_index)
    m, n = h.shape
    for a in range(m):  # (element loops: numba compiles a shape-mismatch message for an array assignment)
        nu[a] = nu_[a]
    if fuse and nis <= gate:
        ok, xo, po, ko = fuse_kernel(x, p, h, r, nu_, pht, s, YAW_INDEX)
        if ok:
            for i in range(n):
                x[i] = xo[i]
                for j in range(n):
                    p[i, j] = po[i, j]
                for a in range(m):
                    k[i, a] = ko[i, a]
    return nis


@_jit
def joseph_fixed_kernel(p, kh, noise):
    """In place: ``P <- (I - KH) P (I - KH)^T + noise`` for a fixed gain (``noise`` = the summed ``K R K^T``)."""
    n = p.shape[0]
    i_kh = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            i_kh[i, j] = (1.0 if i == j else 0.0) - kh[i, j]
    sandwich_inplace(i_kh, p, noise)


@_jit
def estimate_kernel(x, p, dz, bias):
    """One buffer (32,): ``x[:12]``, its std, gyro bias and std (NaN without), ``dz`` and std (NaN without)."""
    out = np.empty(32)
    for i in range(12):
        out[i] = x[i]
        out[12 + i] = math.sqrt(max(p[i, i], 0.0))
    for i in range(3):
        if bias >= 0:
            out[24 + i] = x[bias + i]
            out[27 + i] = math.sqrt(max(p[bias + i, bias + i], 0.0))
        else:
            out[24 + i] = math.nan
            out[27 + i] = math.nan
    if dz >= 0:
        out[30] = x[dz]
        out[31] = math.sqrt(max(p[dz, dz], 0.0))
    else:
        out[30] = math.nan
        out[31] = math.nan
    return out
