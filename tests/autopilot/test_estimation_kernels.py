"""The Kalman estimator's compiled kernels against filterpy and numpy (the equations they replace)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from autopilot.estimation import kalman as kal
from autopilot.estimation import kernels as kern
from autopilot.estimation.gating import ChiSquareGate
from sim.params import load_vehicle

VEHICLE = load_vehicle("default")


def _spd(rng, n):
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n) * 1e-2


@pytest.fixture(scope="module")
def estimator():
    est = kal.KalmanEstimator(VEHICLE, kind="time_varying", initial_state=np.r_[0.0, 0.0, 1.0, np.zeros(9)])
    x = est.x.copy()
    x[kal.YAW] = 0.9  # a rotated model: Phi has its heading terms
    est._kf.x = x
    est._schedule(0.002)
    return est


def test_wrap_kernel_is_the_python_wrap_bit_for_bit():
    rng = np.random.default_rng(0)
    values = np.concatenate([rng.normal(scale=s, size=2000) for s in (1e-9, 1.0, 4.0, 1e4)])
    values = np.concatenate((values, [0.0, -0.0, math.pi, -math.pi, 3 * math.pi, np.nextafter(-math.pi, 0.0)]))
    for v in values:
        assert np.float64(kern.wrap_nb(v)).tobytes() == np.float64(kern.wrap_scalar(v)).tobytes(), v


def test_sandwich_is_a_p_a_transpose_plus_q(estimator):
    rng = np.random.default_rng(1)
    n = estimator.layout.n
    p, q = _spd(rng, n), _spd(rng, n)
    for a in (estimator._prediction.phi, rng.normal(size=(n, n)), np.zeros((n, n))):
        np.testing.assert_allclose(kern.sandwich(np.ascontiguousarray(a), p, q), a @ p @ a.T + q, rtol=1e-12, atol=1e-12)


def test_predict_kernel_is_filterpys_predict(estimator):
    pr = estimator._prediction
    mats = pr.phi, pr.gamma, pr.qd
    rng = np.random.default_rng(2)
    n = estimator.layout.n
    kf = KalmanFilter(dim_x=n, dim_z=6)
    kf.x, kf.P = rng.normal(size=n), _spd(rng, n)
    w = estimator.model.hover_wrench + rng.normal(size=4)
    x, p = kf.x.copy(), kf.P.copy()
    before_p = p.copy()
    x_fixed, p_fixed = x.copy(), p.copy()
    ok = kern.predict_kernel(x, p, *mats, w, estimator.model.hover_wrench,
                             kal.YAW, True)  # fmt: skip  (in place)
    kf.predict(u=w - estimator.model.hover_wrench, B=pr.gamma, F=pr.phi, Q=pr.qd)
    assert ok
    want = kf.x.copy()
    want[kal.YAW] = kern.wrap_scalar(want[kal.YAW])
    np.testing.assert_allclose(x, want, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(p, kf.P, rtol=1e-12, atol=1e-14)
    # without propagation (a fixed covariance: the paper's LQE) the state moves the same and P does not
    assert kern.predict_kernel(x_fixed, p_fixed, *mats, w,
                               estimator.model.hover_wrench, kal.YAW, False)  # fmt: skip
    np.testing.assert_array_equal(x_fixed, x)
    np.testing.assert_array_equal(p_fixed, before_p)
    bad = w.copy()
    bad[2] = np.nan
    before = x.copy(), p.copy()
    assert not kern.predict_kernel(x, p, *mats, bad,
                                   estimator.model.hover_wrench, kal.YAW, True)  # fmt: skip
    assert np.array_equal(x, before[0]) and np.array_equal(p, before[1])  # nothing changed


@pytest.mark.parametrize("group", ["imu", "ultrasonic", "position"])
def test_innovation_and_fuse_kernels_are_filterpys_update(estimator, group):
    rng = np.random.default_rng(3)
    n = estimator.layout.n
    h, r = estimator._h[group], estimator._r[group]
    gate = ChiSquareGate()
    for _ in range(5):
        kf = KalmanFilter(dim_x=n, dim_z=h.shape[0])
        kf.x, kf.P = rng.normal(size=n), _spd(rng, n) * 1e-2
        z = h @ kf.x + rng.normal(size=h.shape[0]) * 0.1
        nu, pht, s, nis = kern.innovation_kernel(z, kf.x, kf.P, h, r, 2 if group == "imu" else -1)
        want_nu = z - h @ kf.x
        if group == "imu":
            want_nu[2] = kern.wrap_scalar(want_nu[2])
        np.testing.assert_allclose(nu, want_nu, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(s, h @ kf.P @ h.T + r, rtol=1e-12)
        np.testing.assert_allclose(pht, kf.P @ h.T, rtol=1e-12)
        assert nis == pytest.approx(gate.nis(nu, h @ kf.P @ h.T + r), rel=1e-10)
        ok, x, p, k = kern.fuse_kernel(kf.x, kf.P, h, r, nu, pht, s, kal.YAW)
        kf.update(h @ kf.x + nu, R=r, H=h)  # filterpy: Joseph form
        assert ok
        want_x = kf.x.copy()
        want_x[kal.YAW] = kern.wrap_scalar(want_x[kal.YAW])
        np.testing.assert_allclose(x, want_x, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(k, kf.K, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(p, kf.P, rtol=1e-9, atol=1e-13)


@pytest.mark.parametrize("group", ["imu", "ultrasonic"])
def test_group_update_fuses_in_place_only_what_passes_the_gate(estimator, group):
    rng = np.random.default_rng(5)
    n = estimator.layout.n
    h, r = estimator._h[group], estimator._r[group]
    m = h.shape[0]
    x0, p0 = rng.normal(size=n), _spd(rng, n) * 1e-2
    z = h @ x0 + rng.normal(size=m) * 0.1
    wrap = 2 if group == "imu" else -1
    nu_ref, pht, s, nis_ref = kern.innovation_kernel(z, x0, p0, h, r, wrap)
    ok, x_ref, p_ref, k_ref = kern.fuse_kernel(x0, p0, h, r, nu_ref, pht, s, kal.YAW)
    for fuse, gate, fused in ((True, nis_ref, True), (False, np.inf, False), (True, 0.5 * nis_ref, False)):
        x, p, nu, k = x0.copy(), p0.copy(), np.empty(m), np.zeros((n, m))
        nis = kern.group_update(z, x, p, h, r, wrap, gate, fuse, nu, k)
        assert nis == nis_ref and np.array_equal(nu, nu_ref)
        if fused:
            assert np.array_equal(x, x_ref) and np.array_equal(p, p_ref) and np.array_equal(k, k_ref)
        else:
            assert np.array_equal(x, x0) and np.array_equal(p, p0)


def test_a_singular_innovation_covariance_gives_an_infinite_nis():
    h = np.zeros((2, 4))
    h[0, 0] = h[1, 0] = 1.0  # two rows reading the same state, no noise: S singular
    p = np.eye(4)
    nu, pht, s, nis = kern.innovation_kernel(np.array([1.0, 2.0]), np.zeros(4), p, h, np.zeros((2, 2)), -1)
    assert nis == math.inf
    assert not kern.fuse_kernel(np.zeros(4), p, h, np.zeros((2, 2)), nu, pht, s, 2)[0]


def test_fixed_gain_joseph_kernel(estimator):
    rng = np.random.default_rng(4)
    n = estimator.layout.n
    p, noise = _spd(rng, n), _spd(rng, n)
    kh = np.zeros((n, n))
    kh[:, 6:12] = rng.normal(size=(n, 6)) * 0.1
    i_kh = np.eye(n) - kh
    want = i_kh @ p @ i_kh.T + noise
    kern.joseph_fixed_kernel(p, kh, noise)  # in place
    np.testing.assert_allclose(p, want, rtol=1e-12)


def test_estimate_arrays_are_read_only_and_match_the_covariance(estimator):
    e = estimator.estimate
    np.testing.assert_array_equal(e.x, estimator.x[:12])
    np.testing.assert_allclose(e.std, np.sqrt(np.diag(estimator.covariance)[:12]), rtol=1e-15)
    b = estimator.layout.gyro_bias_slice
    np.testing.assert_array_equal(e.gyro_bias_rad_s, estimator.x[b])
    assert e.vertical_disturbance_m_s2 == estimator.x[estimator.layout.dz]
    for a in (e.x, e.std, e.gyro_bias_rad_s, e.gyro_bias_std_rad_s):
        assert not a.flags.writeable
    assert estimator.estimate is e  # built once per change
