"""The simulated quad-rotor: ``Plant.step(rotor commands) -> Truth``.

One step reads like a recipe (after ArduPilot SITL's ``update()``):

1. the environment gives wind, toss force and torque;
2. the power stage turns rotor-speed commands into motor voltages from the
   battery's terminal voltage, and the motor currents advance;
3. rotors, motors and rigid body are integrated together with fixed-step RK4
   (thrust, drag torque, gyroscopic torque, translational drag);
4. the quaternion is renormalised and the ground pushes back;
5. the battery gives up the charge the motors drew.

The arithmetic of 2-5 is one compiled kernel (numba), written on scalars:
on 13 + 8 states the cost of a numpy call, or even of a small temporary
array, dwarfs the arithmetic.  :meth:`Plant.advance` runs many steps as one
compiled loop (:func:`plant_run`) while the environment is calm, and builds
no :class:`Truth` for them; the steps are the same, bit for bit, as one
:meth:`Plant.step` at a time.
The physics knows nothing of MAVLink, controllers or the wall clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import battery as _battery
from .environment import Calm
from .frozen import positional_constructor
from .motors import equivalent_inertia_kg_m2
from .params import Vehicle
from .rotations import euler_to_quat, quat_to_euler, quat_to_rotmat
from sim.kernel_cache import njit

_jit = njit()

_F8 = np.dtype(np.float64)

# --- layout of the plant state vector
POS, VEL, QUAT, RATE, ROTOR, CURRENT, SOC = (
    slice(0, 3),
    slice(3, 6),
    slice(6, 10),
    slice(10, 13),
    slice(13, 17),
    slice(17, 21),
    21,
)
N_STATE = 22

# --- layout of the flat parameter vector the kernel reads
(
    P_MASS,
    P_G,
    P_ARM,
    P_CF,
    P_CR,
    P_JR,
    P_DX,
    P_DY,
    P_DZ,
    P_DC_MODEL,
    P_R,
    P_L,
    P_KT,
    P_KB,
    P_ETA,
    P_GEAR,
    P_BEQ,
    P_JEQ,
    P_IMAX,
    P_KP,
    P_TAU,
    P_CELLS,
    P_RINT,
    P_CAP,
    P_GEAR_H,
) = range(25)
N_PARAM = 25

# --- layout of the auxiliary outputs of one step
A_FSP = slice(0, 3)  # specific force, body FLU, m/s^2 (what an accelerometer reads)
A_VBUS, A_IBAT, A_GROUND = 3, 4, 5
N_AUX = 6


def pack_parameters(vehicle: Vehicle) -> np.ndarray:
    """Flatten the vehicle into the kernel's parameter vector."""
    a, r, m, b, e = vehicle.airframe, vehicle.rotors, vehicle.motors, vehicle.battery, vehicle.environment
    p = np.zeros(N_PARAM)
    p[P_MASS] = a.mass_kg
    p[P_G] = e.gravity_m_s2
    p[P_ARM] = a.arm_length_m
    p[P_CF] = r.thrust_coeff_n_s2
    p[P_CR] = r.drag_coeff_n_m_s2
    p[P_JR] = r.inertia_kg_m2
    p[P_DX], p[P_DY], p[P_DZ] = a.linear_drag_n_s_m
    p[P_DC_MODEL] = 1.0 if m.model == "dc" else 0.0
    p[P_R] = m.resistance_ohm
    p[P_L] = m.inductance_h
    p[P_KT] = m.torque_constant_n_m_a
    p[P_KB] = m.back_emf_v_s_rad
    p[P_ETA] = m.gear_efficiency
    p[P_GEAR] = m.gear_ratio
    p[P_BEQ] = m.gear_ratio**2 * m.friction_n_m_s
    p[P_JEQ] = equivalent_inertia_kg_m2(m, r)
    p[P_IMAX] = m.current_max_a
    p[P_KP] = m.speed_loop_gain_v_s_rad
    p[P_TAU] = m.time_constant_s
    p[P_CELLS] = b.cells
    p[P_RINT] = b.internal_resistance_ohm
    p[P_CAP] = b.capacity_ah
    p[P_GEAR_H] = a.landing_gear_height_m
    return p


@njit(inline="always")
def _derivative(y, current, omega_cmd, f_ext, tau_ext, wind, p, inertia, inertia_inv, out):
    """d/dt of [rigid body (13), rotor speeds (4)] with motor currents held, into ``out`` (17,).

    The arithmetic of :func:`sim.rigid_body.rotor_wrench`,
    :func:`sim.rigid_body.rigid_body_derivative` and the rotor models of
    :mod:`sim.motors`, written out on scalars: it runs four times per
    step, and small temporary arrays cost more than the arithmetic.
    """
    o1, o2, o3, o4 = y[13], y[14], y[15], y[16]
    if p[P_DC_MODEL] > 0.5:
        k_t, eta, r_gear, b_eq, c_r, j_eq = p[P_KT], p[P_ETA], p[P_GEAR], p[P_BEQ], p[P_CR], p[P_JEQ]
        a1 = (eta * r_gear * k_t * current[0] - b_eq * o1 - c_r * o1 * o1) / j_eq
        a2 = (eta * r_gear * k_t * current[1] - b_eq * o2 - c_r * o2 * o2) / j_eq
        a3 = (eta * r_gear * k_t * current[2] - b_eq * o3 - c_r * o3 * o3) / j_eq
        a4 = (eta * r_gear * k_t * current[3] - b_eq * o4 - c_r * o4 * o4) / j_eq
    else:
        tau = p[P_TAU]
        a1 = (omega_cmd[0] - o1) / tau
        a2 = (omega_cmd[1] - o2) / tau
        a3 = (omega_cmd[2] - o3) / tau
        a4 = (omega_cmd[3] - o4) / tau
    # rotor wrench (paper eq. 3 and 4), as rigid_body.rotor_wrench
    c_f, c_r, arm, j_r = p[P_CF], p[P_CR], p[P_ARM], p[P_JR]
    s1, s2, s3, s4 = o1 * o1, o2 * o2, o3 * o3, o4 * o4
    thrust = c_f * (s1 + s2 + s3 + s4)
    omega_r = o2 + o4 - o1 - o3
    wx, wy, wz = y[10], y[11], y[12]
    t0 = arm * c_f * (s2 - s4) - j_r * wy * omega_r
    t1 = arm * c_f * (s3 - s1) + j_r * wx * omega_r
    spin_accel = a2 + a4 - a1 - a3
    t2 = c_r * (s1 + s3 - s2 - s4) - j_r * spin_accel
    t0 += tau_ext[0]
    t1 += tau_ext[1]
    t2 += tau_ext[2]
    # external force: tosses plus translational drag against the air
    f0 = f_ext[0] - p[P_DX] * (y[3] - wind[0])
    f1 = f_ext[1] - p[P_DY] * (y[4] - wind[1])
    f2 = f_ext[2] - p[P_DZ] * (y[5] - wind[2])
    # rigid body (paper eq. 2), as rigid_body.rigid_body_derivative
    qw, qx, qy, qz = y[6], y[7], y[8], y[9]
    mass = p[P_MASS]
    out[0] = y[3]
    out[1] = y[4]
    out[2] = y[5]
    out[3] = (2.0 * (qx * qz + qw * qy) * thrust + f0) / mass
    out[4] = (2.0 * (qy * qz - qw * qx) * thrust + f1) / mass
    out[5] = ((1.0 - 2.0 * (qx * qx + qy * qy)) * thrust + f2) / mass - p[P_G]
    out[6] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    out[7] = 0.5 * (qw * wx + qy * wz - qz * wy)
    out[8] = 0.5 * (qw * wy + qz * wx - qx * wz)
    out[9] = 0.5 * (qw * wz + qx * wy - qy * wx)
    jw0 = inertia[0] * wx + inertia[1] * wy + inertia[2] * wz
    jw1 = inertia[3] * wx + inertia[4] * wy + inertia[5] * wz
    jw2 = inertia[6] * wx + inertia[7] * wy + inertia[8] * wz
    m0 = t0 - (wy * jw2 - wz * jw1)  # torque minus omega x J omega
    m1 = t1 - (wz * jw0 - wx * jw2)
    m2 = t2 - (wx * jw1 - wy * jw0)
    out[10] = inertia_inv[0] * m0 + inertia_inv[1] * m1 + inertia_inv[2] * m2
    out[11] = inertia_inv[3] * m0 + inertia_inv[4] * m1 + inertia_inv[5] * m2
    out[12] = inertia_inv[6] * m0 + inertia_inv[7] * m1 + inertia_inv[8] * m2
    out[13] = a1
    out[14] = a2
    out[15] = a3
    out[16] = a4


@_jit
def _step(x, omega_cmd, f_ext, tau_ext, wind, dt, p, inertia, inertia_inv, soc_points, ocv_points, aux, work):
    """One plant step in place: the state ``x`` advanced by ``dt`` seconds, ``aux`` given the specific force
    (body), bus voltage, pack current and ground contact of the new state; ``inertia`` and its inverse flat (9,),
    row by row, and ``work`` a (7 x 17,) scratch array (flat: numba's reshape costs more than the slices)."""
    cmd = work[102:106]
    for i in range(4):
        c = omega_cmd[i]
        cmd[i] = c if c > 0.0 else 0.0
    current = work[106:110]
    i_bat = 0.0
    if p[P_DC_MODEL] > 0.5:
        v_bus = _battery.terminal_voltage(x[21], aux[A_IBAT], soc_points, ocv_points, p[P_CELLS], p[P_RINT])
        # the power stage and the motor current: motors.esc_voltage and motors.advance_current on scalars
        r, k_t, k_b, eta, r_gear = p[P_R], p[P_KT], p[P_KB], p[P_ETA], p[P_GEAR]
        b_eq, c_r, kp, i_max = p[P_BEQ], p[P_CR], p[P_KP], p[P_IMAX]
        decay = math.exp(-dt * r / p[P_L])
        for i in range(4):
            oc = cmd[i]
            o = x[13 + i]
            i_ff = (c_r * oc * oc + b_eq * oc) / (eta * r_gear * k_t)
            u = r * i_ff + k_b * r_gear * oc + kp * (oc - o)
            if u < 0.0:
                u = 0.0
            elif u > v_bus:
                u = v_bus
            i_ss = (u - k_b * r_gear * o) / r
            c = i_ss + (x[17 + i] - i_ss) * decay
            if c > i_max:
                c = i_max
            elif c < -i_max:
                c = -i_max
            current[i] = c
            if v_bus > 0.0:
                i_bat += max(u / v_bus * c, 0.0)  # PWM stage: duty x motor current
    else:
        v_bus = _battery.open_circuit_voltage(x[21], soc_points, ocv_points, p[P_CELLS])
        for i in range(4):
            current[i] = x[17 + i]

    # RK4 on rigid body + rotor speeds
    y, k1, k2, k3, k4, yt = work[0:17], work[17:34], work[34:51], work[51:68], work[68:85], work[85:102]
    # (element loops, not slice assignments: numba compiles a shape-mismatch message for each of those, seconds)
    for i in range(17):
        y[i] = x[i]
    h = 0.5 * dt
    _derivative(y, current, cmd, f_ext, tau_ext, wind, p, inertia, inertia_inv, k1)
    for i in range(17):
        yt[i] = y[i] + h * k1[i]
    _derivative(yt, current, cmd, f_ext, tau_ext, wind, p, inertia, inertia_inv, k2)
    for i in range(17):
        yt[i] = y[i] + h * k2[i]
    _derivative(yt, current, cmd, f_ext, tau_ext, wind, p, inertia, inertia_inv, k3)
    for i in range(17):
        yt[i] = y[i] + dt * k3[i]
    _derivative(yt, current, cmd, f_ext, tau_ext, wind, p, inertia, inertia_inv, k4)
    sixth = dt / 6.0
    for i in range(17):
        y[i] = y[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])

    qn = math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
    for i in range(6, 10):
        y[i] /= qn
    for i in range(13, 17):
        if y[i] < 0.0:
            y[i] = 0.0

    # specific force at the new state: non-gravitational forces over mass, body axes
    thrust = p[P_CF] * (y[13] * y[13] + y[14] * y[14] + y[15] * y[15] + y[16] * y[16])
    qw, qx, qy, qz = y[6], y[7], y[8], y[9]
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r01 = 2.0 * (qx * qy - qw * qz)
    r02 = 2.0 * (qx * qz + qw * qy)
    r10 = 2.0 * (qx * qy + qw * qz)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    r12 = 2.0 * (qy * qz - qw * qx)
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    f0 = f_ext[0] - p[P_DX] * (y[3] - wind[0])
    f1 = f_ext[1] - p[P_DY] * (y[4] - wind[1])
    f2 = f_ext[2] - p[P_DZ] * (y[5] - wind[2])
    mass = p[P_MASS]
    fb0 = (r00 * f0 + r10 * f1 + r20 * f2) / mass  # R^T f
    fb1 = (r01 * f0 + r11 * f1 + r21 * f2) / mass
    fb2 = (r02 * f0 + r12 * f1 + r22 * f2 + thrust) / mass

    # ground: the CG rests landing-gear height above z = 0 and never sinks below it
    on_ground = 0.0
    rest = p[P_GEAR_H]
    if y[2] <= rest:
        y[2] = rest
        if y[5] < 0.0:
            y[5] = 0.0
        lift = r22 * thrust + f_ext[2]
        if lift < mass * p[P_G]:
            # pressed onto the ground: it stops and sits level on its gear, yaw kept
            on_ground = 1.0
            y[3] = 0.0
            y[4] = 0.0
            y[5] = 0.0
            y[10] = 0.0
            y[11] = 0.0
            y[12] = 0.0
            yaw = math.atan2(r10, r00)
            y[6] = math.cos(0.5 * yaw)
            y[7] = 0.0
            y[8] = 0.0
            y[9] = math.sin(0.5 * yaw)
            # resting: the accelerometer reads the ground's push, +g along body z
            fb0 = 0.0
            fb1 = 0.0
            fb2 = p[P_G]

    for i in range(17):
        x[i] = y[i]
    for i in range(4):
        x[17 + i] = current[i]
    x[21] = _battery.soc_after(x[21], i_bat, dt, p[P_CAP])
    aux[0] = fb0
    aux[1] = fb1
    aux[2] = fb2
    aux[A_VBUS] = v_bus
    aux[A_IBAT] = i_bat
    aux[A_GROUND] = on_ground


# the packed run parameters (:func:`pack_run_parameters`): the parameter vector, the inertia and its inverse (9
# each), the disturbance of the next step (toss force K0, toss torque body, wind K0: 3 each), the steps' scratch
# (7 x 17), then the battery's state-of-charge points and open-circuit voltages per cell
_R_INERTIA = N_PARAM
_R_INERTIA_INV = _R_INERTIA + 9
_R_DIST = _R_INERTIA_INV + 9
_R_WORK = _R_DIST + 9
_R_BATTERY = _R_WORK + 7 * 17


@_jit
def plant_run(state, omega_cmd, packed, dt, time_s, n_steps, until_s, calm):
    """Up to ``n_steps`` of :func:`_step` on a held command and a held disturbance.

    The arguments are packed (a compiled call costs per argument): ``state``
    is the state vector followed by the auxiliary outputs (``N_STATE +
    N_AUX``), ``packed`` what :func:`pack_run_parameters` makes, its
    disturbance region the toss force (K0), toss torque (body) and wind
    (K0), zeroed first when ``calm``.  The clock advances as in
    :meth:`Plant.step` (``time_s += dt`` per step, so the times are
    bit-identical to stepping one at a time); the run stops after the first
    step whose end time reaches ``until_s``.

    Returns
    -------
    steps : int
        Steps taken; -1 (and no step) when a command is not finite.
    time_s : float
        The clock after them.
    """
    for i in range(4):
        if not math.isfinite(omega_cmd[i]):
            return -1, time_s
    x = state[0:N_STATE]
    aux = state[N_STATE : N_STATE + N_AUX]
    disturbance = packed[_R_DIST : _R_DIST + 9]
    if calm:
        for i in range(9):
            disturbance[i] = 0.0
    f_ext, tau_ext, wind = disturbance[0:3], disturbance[3:6], disturbance[6:9]
    p = packed[0:N_PARAM]
    inertia = packed[_R_INERTIA : _R_INERTIA + 9]  # (row by row)
    inertia_inv = packed[_R_INERTIA_INV : _R_INERTIA_INV + 9]
    k = (packed.size - _R_BATTERY) // 2
    soc_points = packed[_R_BATTERY : _R_BATTERY + k]
    ocv_points = packed[_R_BATTERY + k :]
    work = packed[_R_WORK:_R_BATTERY]
    steps = 0
    while steps < n_steps:
        _step(x, omega_cmd, f_ext, tau_ext, wind, dt, p, inertia, inertia_inv, soc_points, ocv_points, aux, work)
        time_s += dt
        steps += 1
        if time_s >= until_s:
            break
    return steps, time_s


def pack_run_parameters(p, inertia, inertia_inv, soc_points, ocv_points) -> np.ndarray:
    """The constant arguments of :func:`_step` as one vector for :func:`plant_run`, with room for the
    disturbance and the steps' scratch."""
    soc_points, ocv_points = np.ravel(soc_points), np.ravel(ocv_points)
    if soc_points.size != ocv_points.size:
        raise ValueError("soc_points, ocv_points: must have the same length")
    room = np.zeros(_R_BATTERY - _R_DIST)
    return np.concatenate((p, np.ravel(inertia), np.ravel(inertia_inv), room, soc_points, ocv_points)).astype(
        np.float64
    )


@_jit
def euler_state_of(position, velocity, quaternion, omega, out):
    """The 12-state of the Euler model (r, v, roll/pitch/yaw, omega) into ``out`` (12,); returns ``out``."""
    for i in range(3):
        out[i] = position[i]
        out[3 + i] = velocity[i]
        out[9 + i] = omega[i]
    e = quat_to_euler(quaternion)
    out[6] = e[0]
    out[7] = e[1]
    out[8] = e[2]
    return out


@_jit
def euler_states_of(rows, out):
    """:func:`euler_state_of` of each row of ``rows`` (n, >= 13: plant state vectors, e.g. recorded
    :attr:`Plant.state_buffer` rows) into the rows of ``out`` (n, 12): a flight's true states after it."""
    for k in range(rows.shape[0]):
        x = rows[k]
        euler_state_of(x[0:3], x[3:6], x[6:10], x[10:13], out[k])


@_jit
def _euler_state_into(x, out):
    """:func:`euler_state_of` of the plant state vector ``x``, into ``out`` (nothing returned: no boxing)."""
    euler_state_of(x[0:3], x[3:6], x[6:10], x[10:13], out)


@dataclass(frozen=True, slots=True)
class Truth:
    """The simulator's true state after a step. K0 z-up, body FLU, SI units."""

    time_s: float
    position_m: np.ndarray  # (3,) K0
    velocity_m_s: np.ndarray  # (3,) K0
    quaternion: np.ndarray  # (4,) w, x, y, z; body to K0
    omega_rad_s: np.ndarray  # (3,) body rates, FLU
    rotor_speed_rad_s: np.ndarray  # (4,)
    motor_current_a: np.ndarray  # (4,)
    specific_force_m_s2: np.ndarray  # (3,) body FLU: what a perfect accelerometer reads
    battery_voltage_v: float
    battery_current_a: float
    battery_soc: float
    on_ground: bool  # resting on the ground (landed)

    @property
    def euler_rad(self) -> np.ndarray:
        """(roll, pitch, yaw), rad, ZYX, paper convention."""
        return quat_to_euler(self.quaternion)

    def euler_state(self) -> np.ndarray:
        """The 12-state vector of the Euler model: r, v, (phi, theta, psi), omega."""
        return euler_state_of(
            np.asarray(self.position_m, dtype=np.float64), np.asarray(self.velocity_m_s, dtype=np.float64),
            np.asarray(self.quaternion, dtype=np.float64), np.asarray(self.omega_rad_s, dtype=np.float64),
            np.empty(12),
        )  # fmt: skip


_make_truth = positional_constructor(Truth)  # Truth(...) of every field, per sensor sample: sim.frozen


def initial_state(
    vehicle: Vehicle,
    position_m=(0.0, 0.0, None),
    velocity_m_s=(0.0, 0.0, 0.0),
    euler_rad=(0.0, 0.0, 0.0),
    omega_rad_s=(0.0, 0.0, 0.0),
    rotor_speed_rad_s=None,
    soc: float | None = None,
) -> np.ndarray:
    """A plant state vector.

    Parameters
    ----------
    position_m : (3,), K0.  A z of ``None`` means resting on the ground.
    euler_rad : (roll, pitch, yaw), rad.
    rotor_speed_rad_s : (4,) or None.  None: hover speed when airborne, 0 on the ground.
    soc : state of charge, default the battery's ``initial_soc``.
    """
    x = np.zeros(N_STATE)
    z = position_m[2]
    on_ground = z is None
    x[POS] = (position_m[0], position_m[1], vehicle.airframe.landing_gear_height_m if on_ground else z)
    x[VEL] = velocity_m_s
    x[QUAT] = euler_to_quat(*map(float, euler_rad))
    x[RATE] = omega_rad_s
    if rotor_speed_rad_s is None:
        rotor_speed_rad_s = [0.0 if on_ground else vehicle.hover_rotor_speed_rad_s] * 4
    x[ROTOR] = rotor_speed_rad_s
    m, r = vehicle.motors, vehicle.rotors
    if m.model == "dc":  # currents that hold those speeds
        b_eq = m.gear_ratio**2 * m.friction_n_m_s
        o = x[ROTOR]
        x[CURRENT] = (r.drag_coeff_n_m_s2 * o**2 + b_eq * o) / (m.gear_efficiency * m.gear_ratio * m.torque_constant_n_m_a)
    x[SOC] = vehicle.battery.initial_soc if soc is None else soc
    if not np.all(np.isfinite(x)):
        raise ValueError("initial_state: every component must be finite")
    return x


class Plant:
    """The quad-rotor, its motors and battery, in its environment.

    Parameters
    ----------
    vehicle : sim.params.Vehicle
    rate_hz : float
        Plant integration rate (fixed-step RK4), default 1 kHz.
    environment : object with ``sample(time_s, dt_s) -> Disturbance``
        Wind and tosses, e.g. :class:`sim.environment.WindAndTosses`; calm if omitted.
    state : initial state vector from :func:`initial_state`; resting on the ground if omitted.
    """

    def __init__(self, vehicle: Vehicle, rate_hz: float = 1000.0, environment=None, state=None):
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz: must be a finite number > 0, got {rate_hz!r}")
        self.vehicle = vehicle
        self.dt_s = 1.0 / rate_hz
        self.environment = environment if environment is not None else Calm()
        self.time_s = 0.0
        x0 = initial_state(vehicle) if state is None else np.array(state, dtype=float)
        if x0.shape != (N_STATE,):
            raise ValueError(f"state: must have shape ({N_STATE},), got {x0.shape}")
        self._state = np.zeros(N_STATE + N_AUX)  # state vector and auxiliary outputs, one buffer for plant_run
        self._x = self._state[:N_STATE]
        self._aux = self._state[N_STATE:]
        self._p = pack_parameters(vehicle)
        self._inertia = vehicle.airframe.inertia.copy()
        self._inertia_inv = np.linalg.inv(self._inertia)
        self._soc_points = np.asarray(vehicle.battery.soc_points, dtype=float)
        self._ocv_points = np.asarray(vehicle.battery.ocv_per_cell_v, dtype=float)
        self._packed = pack_run_parameters(self._p, self._inertia, self._inertia_inv, self._soc_points,
                                           self._ocv_points)  # fmt: skip
        self._disturbance = self._packed[_R_DIST : _R_DIST + 9]  # (the next step's: plant_run reads it there)
        self._cmd = np.zeros(4)
        self._set_state(x0)

    def _set_state(self, x0: np.ndarray) -> None:
        vehicle = self.vehicle
        self._x[:] = x0
        self._aux[A_VBUS] = vehicle.battery.open_circuit_voltage_v(self._x[SOC])
        self._aux[A_FSP] = quat_to_rotmat(self._x[QUAT])[2, :] * vehicle.environment.gravity_m_s2
        self._aux[A_GROUND] = 1.0 if self._x[2] <= vehicle.airframe.landing_gear_height_m else 0.0

    def place(self, state) -> None:
        """Put the vehicle in ``state`` now (the hands that carried it let go); the clock runs on.

        ``state`` is a state vector from :func:`initial_state`.
        """
        x = np.array(state, dtype=float)
        if x.shape != (N_STATE,) or not np.all(np.isfinite(x)):
            raise ValueError(f"state: must be {N_STATE} finite numbers, got shape {x.shape}")
        self._set_state(x)

    @property
    def state_vector(self) -> np.ndarray:
        """A copy of the raw state vector (layout: the module's slices)."""
        return self._x.copy()

    def step(self, rotor_speed_cmd_rad_s) -> Truth:
        """Advance one plant step with the given rotor-speed commands (rad/s)."""
        self.advance(rotor_speed_cmd_rad_s, 1)
        return self.truth()

    def advance(self, rotor_speed_cmd_rad_s, n_steps: int, until_s: float = math.inf) -> int:
        """Up to ``n_steps`` plant steps on held rotor-speed commands (rad/s), no :class:`Truth` built.

        The same steps, bit for bit, as ``n_steps`` calls of :meth:`step`,
        but the calm stretches run as one compiled loop: while the
        environment's ``calm_until_s()`` (see
        :meth:`sim.environment.WindAndTosses.calm_until_s`) says the next
        steps see no wind, force or torque, it is not sampled.  Otherwise
        (or for an environment without ``calm_until_s``) it is sampled
        before every step, as :meth:`step` does.

        Parameters
        ----------
        rotor_speed_cmd_rad_s : (4,) array_like
            Finite commands, held over the steps.
        n_steps : int
            Most steps to take (>= 1).
        until_s : float
            Stop after the first step whose end time (:attr:`time_s`)
            reaches this, e.g. the next sensor sample's time.

        Returns
        -------
        int
            The steps taken.
        """
        cmd = rotor_speed_cmd_rad_s
        if type(cmd) is not np.ndarray or cmd.dtype is not _F8 or cmd.shape != (4,):
            cmd = self._cmd  # (a float64 (4,) array is read as it is: the steps never write it)
            cmd[:] = rotor_speed_cmd_rad_s
        env = self.environment
        calm_until = getattr(env, "calm_until_s", None)
        state, packed, dt = self._state, self._packed, self.dt_s
        t = self.time_s
        done = 0
        while True:
            calm = calm_until() if calm_until is not None else -math.inf
            if t < calm:  # calm: one compiled run up to the first step starting at or after `calm`
                k, t = plant_run(state, cmd, packed, dt, t, n_steps - done, until_s if until_s < calm else calm, True)
            elif not math.isfinite(cmd[0] + cmd[1] + cmd[2] + cmd[3]) and not np.isfinite(cmd).all():
                k = -1  # checked before the environment draws anything
            else:
                d = env.sample(t, dt)
                dist = self._disturbance
                dist[0:3] = d.force_n
                dist[3:6] = d.torque_n_m
                dist[6:9] = d.wind_m_s
                k, t = plant_run(state, cmd, packed, dt, t, 1, until_s, False)
            if k < 0:
                raise ValueError(f"rotor_speed_cmd_rad_s: must be finite, got {np.array(cmd)}")
            self.time_s = t
            done += k
            if done >= n_steps or t >= until_s:
                return done

    @property
    def state_buffer(self) -> np.ndarray:
        """The live state vector followed by the auxiliary outputs (``N_STATE + N_AUX``; read-only by contract).

        What a per-sample record copies (a row of it a sample; :func:`euler_states_of` and
        ``row[N_STATE + A_GROUND] > 0.5``, :attr:`on_ground`, read it afterwards) instead of
        converting the state every sample.
        """
        return self._state

    @property
    def on_ground(self) -> bool:
        """Resting on the ground now (:attr:`Truth.on_ground` without building a Truth)."""
        return bool(self._aux[A_GROUND] > 0.5)

    def euler_state(self, out=None) -> np.ndarray:
        """The current 12-state of the Euler model (:meth:`Truth.euler_state` without building a Truth).

        Parameters
        ----------
        out : (12,) float64 C-contiguous ndarray, optional
            Written in place and returned; a new array when omitted.
        """
        if out is None:
            out = np.empty(12)
        _euler_state_into(self._x, out)
        return out

    @property
    def battery_soc(self) -> float:
        """The battery's state of charge, 0..1 (what the failsafes read every sample, without building a Truth)."""
        return float(self._x[SOC])

    def battery_terminal(self) -> tuple[float, float]:
        """The pack's terminal voltage (V) and current drawn (A) in the last step (as :class:`Truth` has them)."""
        aux = self._aux
        return float(aux[A_VBUS]), float(aux[A_IBAT])

    def truth(self) -> Truth:
        """The current true state (its arrays are views of one private copy)."""
        aux = self._aux
        buf = self._state.copy()  # the state vector and the auxiliary outputs, as one buffer holds them
        return _make_truth(
            self.time_s,
            buf[0:3],  # position_m
            buf[3:6],  # velocity_m_s
            buf[6:10],  # quaternion
            buf[10:13],  # omega_rad_s
            buf[13:17],  # rotor_speed_rad_s
            buf[17:21],  # motor_current_a
            buf[N_STATE : N_STATE + 3],  # specific_force_m_s2
            float(aux[A_VBUS]),
            float(aux[A_IBAT]),
            float(buf[SOC]),
            bool(aux[A_GROUND] > 0.5),
        )
