"""The full nonlinear rigid-body model (paper eq. 1-4).

State (13): position r (m, K0 z-up), velocity v (m/s, K0), attitude quaternion
q (body FLU to K0), body rates omega (rad/s, FLU).  The inertia tensor is a
full symmetric 3x3 matrix.  Pure, compiled functions: the plant kernel calls
them inside its RK4 stages.
"""

from __future__ import annotations

import numpy as np

from .rotations import quat_derivative, quat_to_rotmat
from sim.kernel_cache import njit

_jit = njit()

# Spin direction of each rotor about body +z: rotors 2 and 4 turn
# counter-clockwise seen from above, 1 and 3 clockwise.  This is what makes
# the paper's gyroscopic term (eq. 4) use Omega_r = O2 + O4 - O1 - O3 and its
# yaw torque C_r (O1^2 + O3^2 - O2^2 - O4^2): a rotor's drag reaction turns
# the body against the rotor's spin.
SPIN = np.array([-1.0, 1.0, -1.0, 1.0])


@_jit
def rotor_wrench(omega_rotor, omega_body, rotor_accel, c_f, c_r, arm, j_r):
    """Thrust and body torque of the four rotors (paper eq. 3 and 4).

    Parameters
    ----------
    omega_rotor : (4,) rotor speeds, rad/s (>= 0).
    omega_body : (3,) body rates, rad/s, FLU.
    rotor_accel : (4,) rotor angular accelerations, rad/s^2; their reaction
        torque about z is the part of the motor torque that is not drag (the
        paper leaves it out; pass zeros to match it).
    c_f, c_r : thrust (N s^2) and drag (N m s^2) coefficients.
    arm : rotor arm d, m.  j_r : rotor inertia about its axis, kg m^2.

    Returns
    -------
    thrust : float, N along body +z.
    torque : (3,) N m, body FLU: aerodynamic minus gyroscopic (eq. 2).
    """
    o1, o2, o3, o4 = omega_rotor[0], omega_rotor[1], omega_rotor[2], omega_rotor[3]
    s1, s2, s3, s4 = o1 * o1, o2 * o2, o3 * o3, o4 * o4
    thrust = c_f * (s1 + s2 + s3 + s4)
    omega_r = o2 + o4 - o1 - o3
    torque = np.empty(3)
    # M_aero - M_G with M_G = J_r [w_y Omega_r, -w_x Omega_r, 0]
    torque[0] = arm * c_f * (s2 - s4) - j_r * omega_body[1] * omega_r
    torque[1] = arm * c_f * (s3 - s1) + j_r * omega_body[0] * omega_r
    spin_accel = rotor_accel[1] + rotor_accel[3] - rotor_accel[0] - rotor_accel[2]
    torque[2] = c_r * (s1 + s3 - s2 - s4) - j_r * spin_accel
    return thrust, torque


@_jit
def rigid_body_derivative(state, thrust, torque_body, force_inertial, mass, inertia, inertia_inv, gravity):
    """Time derivative of the 13-element rigid-body state (paper eq. 2).

    ``force_inertial`` (N, K0) holds every external force besides thrust and
    gravity (drag, wind, tosses); ``torque_body`` (N m, FLU) every torque.
    """
    q = state[6:10]
    w = state[10:13]
    rot = quat_to_rotmat(q)
    out = np.empty(13)
    out[0:3] = state[3:6]
    acc = (rot[:, 2] * thrust + force_inertial) / mass
    acc[2] -= gravity
    out[3:6] = acc
    out[6:10] = quat_derivative(q, w)
    jw = inertia @ w
    gyro = np.empty(3)  # omega x J omega
    gyro[0] = w[1] * jw[2] - w[2] * jw[1]
    gyro[1] = w[2] * jw[0] - w[0] * jw[2]
    gyro[2] = w[0] * jw[1] - w[1] * jw[0]
    out[10:13] = inertia_inv @ (torque_body - gyro)
    return out


@_jit
def kinetic_energy(state, mass, inertia):
    """Translational plus rotational kinetic energy, J."""
    v = state[3:6]
    w = state[10:13]
    return 0.5 * mass * (v @ v) + 0.5 * (w @ (inertia @ w))


@_jit
def angular_momentum_inertial(state, inertia):
    """Angular momentum about the CG in K0, kg m^2/s."""
    rot = quat_to_rotmat(state[6:10])
    return rot @ (inertia @ state[10:13])
