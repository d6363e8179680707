"""The simulated quad-rotor: ``Plant.step(rotor commands) -> Truth``.

One step reads like a recipe (after ArduPilot SITL's ``update()``):

1. the environment gives wind, toss force and torque;
2. the power stage turns rotor-speed commands into motor voltages from the
   battery's terminal voltage, and the motor currents advance;
3. rotors, motors and rigid body are integrated together with fixed-step RK4
   (thrust, drag torque, gyroscopic torque, translational drag);
4. the quaternion is renormalised and the ground pushes back;
5. the battery gives up the charge the motors drew.

The arithmetic of 2-5 is one compiled kernel (numba): on 13 + 8 states the
cost of a numpy call dwarfs the arithmetic, so the whole step is compiled.
The physics knows nothing of MAVLink, controllers or the wall clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from . import battery as _battery
from .environment import Calm
from .motors import (
    advance_current,
    equivalent_inertia_kg_m2,
    esc_voltage,
    rotor_acceleration_dc,
    rotor_acceleration_lag,
)
from .params import Vehicle
from .rigid_body import rigid_body_derivative, rotor_wrench
from .rotations import euler_to_quat, quat_to_euler, quat_to_rotmat

_jit = numba.njit(cache=True, nogil=True)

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


@_jit
def _derivative(y, current, omega_cmd, f_ext, tau_ext, wind, p, inertia, inertia_inv):
    """d/dt of [rigid body (13), rotor speeds (4)] with motor currents held."""
    omega = y[13:17]
    if p[P_DC_MODEL] > 0.5:
        rotor_acc = rotor_acceleration_dc(omega, current, p[P_KT], p[P_ETA], p[P_GEAR], p[P_BEQ], p[P_CR], p[P_JEQ])
    else:
        rotor_acc = rotor_acceleration_lag(omega, omega_cmd, p[P_TAU])
    thrust, torque = rotor_wrench(omega, y[10:13], rotor_acc, p[P_CF], p[P_CR], p[P_ARM], p[P_JR])
    force = f_ext.copy()
    force[0] -= p[P_DX] * (y[3] - wind[0])
    force[1] -= p[P_DY] * (y[4] - wind[1])
    force[2] -= p[P_DZ] * (y[5] - wind[2])
    out = np.empty(17)
    out[0:13] = rigid_body_derivative(y[0:13], thrust, torque + tau_ext, force, p[P_MASS], inertia, inertia_inv, p[P_G])
    out[13:17] = rotor_acc
    return out


@_jit
def plant_step(x, omega_cmd, f_ext, tau_ext, wind, dt, p, inertia, inertia_inv, soc_points, ocv_points, aux):
    """Advance the plant state ``x`` (in place) by ``dt`` seconds.

    ``aux`` receives the specific force (body), bus voltage, pack current and
    the ground-contact flag of the new state.
    """
    omega = x[13:17].copy()
    cmd = np.maximum(omega_cmd, 0.0)
    current = x[17:21].copy()
    i_bat = 0.0
    if p[P_DC_MODEL] > 0.5:
        v_bus = _battery.terminal_voltage(x[21], aux[A_IBAT], soc_points, ocv_points, p[P_CELLS], p[P_RINT])
        u = esc_voltage(cmd, omega, v_bus, p[P_R], p[P_KT], p[P_KB], p[P_ETA], p[P_GEAR], p[P_BEQ], p[P_CR], p[P_KP])
        current = advance_current(current, u, omega, dt, p[P_R], p[P_L], p[P_KB], p[P_GEAR], p[P_IMAX])
        if v_bus > 0.0:
            for i in range(4):
                i_bat += max(u[i] / v_bus * current[i], 0.0)  # PWM stage: duty x motor current
    else:
        v_bus = _battery.open_circuit_voltage(x[21], soc_points, ocv_points, p[P_CELLS])

    # RK4 on rigid body + rotor speeds
    y = x[0:17].copy()
    k1 = _derivative(y, current, cmd, f_ext, tau_ext, wind, p, inertia, inertia_inv)
    k2 = _derivative(y + 0.5 * dt * k1, current, cmd, f_ext, tau_ext, wind, p, inertia, inertia_inv)
    k3 = _derivative(y + 0.5 * dt * k2, current, cmd, f_ext, tau_ext, wind, p, inertia, inertia_inv)
    k4 = _derivative(y + dt * k3, current, cmd, f_ext, tau_ext, wind, p, inertia, inertia_inv)
    y = y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    qn = math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
    for i in range(6, 10):
        y[i] /= qn
    for i in range(13, 17):
        if y[i] < 0.0:
            y[i] = 0.0

    # specific force at the new state: non-gravitational forces over mass, body axes
    o = y[13:17]
    thrust = p[P_CF] * (o[0] * o[0] + o[1] * o[1] + o[2] * o[2] + o[3] * o[3])
    rot = quat_to_rotmat(y[6:10])
    f_in = f_ext.copy()
    f_in[0] -= p[P_DX] * (y[3] - wind[0])
    f_in[1] -= p[P_DY] * (y[4] - wind[1])
    f_in[2] -= p[P_DZ] * (y[5] - wind[2])
    f_body = rot.T @ f_in
    f_body[2] += thrust
    f_body /= p[P_MASS]

    # ground: the CG rests landing-gear height above z = 0 and never sinks below it
    on_ground = 0.0
    rest = p[P_GEAR_H]
    if y[2] <= rest:
        y[2] = rest
        if y[5] < 0.0:
            y[5] = 0.0
        lift = rot[2, 2] * thrust + f_ext[2]
        if lift < p[P_MASS] * p[P_G]:
            # pressed onto the ground: it stops and sits level on its gear, yaw kept
            on_ground = 1.0
            y[3] = 0.0
            y[4] = 0.0
            y[5] = 0.0
            y[10] = 0.0
            y[11] = 0.0
            y[12] = 0.0
            yaw = math.atan2(rot[1, 0], rot[0, 0])
            y[6] = math.cos(0.5 * yaw)
            y[7] = 0.0
            y[8] = 0.0
            y[9] = math.sin(0.5 * yaw)
            # resting: the accelerometer reads the ground's push, +g along body z
            f_body[0] = 0.0
            f_body[1] = 0.0
            f_body[2] = p[P_G]

    x[0:17] = y
    x[17:21] = current
    x[21] = _battery.soc_after(x[21], i_bat, dt, p[P_CAP])
    aux[0:3] = f_body
    aux[A_VBUS] = v_bus
    aux[A_IBAT] = i_bat
    aux[A_GROUND] = on_ground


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
        return np.concatenate((self.position_m, self.velocity_m_s, quat_to_euler(self.quaternion), self.omega_rad_s))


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
        self._x = (initial_state(vehicle) if state is None else np.array(state, dtype=float)).copy()
        if self._x.shape != (N_STATE,):
            raise ValueError(f"state: must have shape ({N_STATE},), got {self._x.shape}")
        self._p = pack_parameters(vehicle)
        self._inertia = vehicle.airframe.inertia.copy()
        self._inertia_inv = np.linalg.inv(self._inertia)
        self._soc_points = np.asarray(vehicle.battery.soc_points, dtype=float)
        self._ocv_points = np.asarray(vehicle.battery.ocv_per_cell_v, dtype=float)
        self._aux = np.zeros(N_AUX)
        self._aux[A_VBUS] = vehicle.battery.open_circuit_voltage_v(self._x[SOC])
        self._aux[A_FSP] = quat_to_rotmat(self._x[QUAT])[2, :] * vehicle.environment.gravity_m_s2
        self._aux[A_GROUND] = 1.0 if self._x[2] <= vehicle.airframe.landing_gear_height_m else 0.0
        self._cmd = np.zeros(4)

    @property
    def state_vector(self) -> np.ndarray:
        """A copy of the raw state vector (layout: the module's slices)."""
        return self._x.copy()

    def step(self, rotor_speed_cmd_rad_s) -> Truth:
        """Advance one plant step with the given rotor-speed commands (rad/s)."""
        cmd = self._cmd
        cmd[:] = rotor_speed_cmd_rad_s
        if not np.all(np.isfinite(cmd)):
            raise ValueError(f"rotor_speed_cmd_rad_s: must be finite, got {cmd}")
        d = self.environment.sample(self.time_s, self.dt_s)
        plant_step(
            self._x, cmd, d.force_n, d.torque_n_m, d.wind_m_s, self.dt_s,
            self._p, self._inertia, self._inertia_inv, self._soc_points, self._ocv_points, self._aux,
        )  # fmt: skip
        self.time_s += self.dt_s
        return self.truth()

    def truth(self) -> Truth:
        """The current true state."""
        x, aux = self._x, self._aux
        return Truth(
            time_s=self.time_s,
            position_m=x[0:3].copy(),
            velocity_m_s=x[3:6].copy(),
            quaternion=x[6:10].copy(),
            omega_rad_s=x[10:13].copy(),
            rotor_speed_rad_s=x[13:17].copy(),
            motor_current_a=x[17:21].copy(),
            specific_force_m_s2=aux[0:3].copy(),
            battery_voltage_v=float(aux[A_VBUS]),
            battery_current_a=float(aux[A_IBAT]),
            battery_soc=float(x[SOC]),
            on_ground=bool(aux[A_GROUND] > 0.5),
        )
