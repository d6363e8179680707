"""The hover linearisation: analytic (A, B) against a numerical Jacobian of the Euler model."""

import math

import numpy as np
import pytest

from autopilot.control.linearize import (
    allocation_matrix,
    hover_linearization,
    hover_wrench,
    numerical_hover_linearization,
    wrench_to_rotor_speed,
)
from sim.euler_model import EulerModelParams, euler_model
from sim.params import load_vehicle


@pytest.fixture(scope="module", params=["default", "luukkonen"])
def params(request):
    return EulerModelParams.from_vehicle(load_vehicle(request.param))


@pytest.mark.parametrize("inputs", ["wrench", "rotor_speed"])
@pytest.mark.parametrize("yaw_rad", [0.0, 0.7, -2.5, math.pi])
def test_analytic_equals_numerical(params, inputs, yaw_rad):
    a, b = hover_linearization(params, inputs, yaw_rad)
    an, bn = numerical_hover_linearization(params, inputs, yaw_rad)
    assert a.shape == (12, 12) and b.shape == (12, 4)
    np.testing.assert_allclose(a, an, rtol=1e-6, atol=1e-6 * np.abs(a).max())
    np.testing.assert_allclose(b, bn, rtol=1e-6, atol=1e-6 * np.abs(b).max())


def test_hover_is_an_equilibrium(params):
    x = np.zeros(12)
    x[2] = 3.0
    x[8] = 1.2
    dx = euler_model(x, np.full(4, params.hover_rotor_speed_rad_s), params)
    np.testing.assert_allclose(dx, 0.0, atol=1e-12)


def test_errata_coefficients(params):
    """ERRATA.md eq. 16: v_x = g theta, v_y = -g phi, and the 2 Omega_h factors."""
    g, oh = params.gravity_m_s2, params.hover_rotor_speed_rad_s
    a, b = hover_linearization(params, "rotor_speed")
    assert a[3, 7] == pytest.approx(g) and a[4, 6] == pytest.approx(-g)
    cf, dcf = params.thrust_coeff_n_s2, params.arm_length_m * params.thrust_coeff_n_s2
    np.testing.assert_allclose(b[5], 2 * cf * oh / params.mass_kg * np.ones(4))
    np.testing.assert_allclose(b[9], 2 * dcf * oh / params.jxx_kg_m2 * np.array([0, 1, 0, -1]))
    np.testing.assert_allclose(b[10], 2 * dcf * oh / params.jyy_kg_m2 * np.array([-1, 0, 1, 0]))
    cr = params.drag_coeff_n_m_s2
    np.testing.assert_allclose(b[11], 2 * cr * oh / params.jzz_kg_m2 * np.array([1, -1, 1, -1]))


def test_wrench_round_trip(params):
    speeds = np.array([200.0, 230.0, 250.0, 210.0])
    w = allocation_matrix(params) @ speeds**2
    np.testing.assert_allclose(wrench_to_rotor_speed(params, w), speeds, rtol=1e-12)
    np.testing.assert_allclose(
        wrench_to_rotor_speed(params, hover_wrench(params)), params.hover_rotor_speed_rad_s, rtol=1e-12
    )


def test_bad_input_kind_is_named(params):
    with pytest.raises(ValueError, match="inputs"):
        hover_linearization(params, "voltage")
    with pytest.raises(ValueError, match="inputs"):
        numerical_hover_linearization(params, "voltage")
