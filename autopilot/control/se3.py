"""Geometric tracking control on SE(3) (Lee, Leok and McClamroch, CDC 2010), the nonlinear baseline.

The control law, in the paper's z-up frames (K0 z up, body FLU; Lee et al.
write it z down, with the thrust along ``-b3`` and gravity along ``+e3``:
flipping both frames' y and z axes, a rotation by pi about x, turns their
``-f R e3`` and ``+m g e3`` into ``+f R e3`` and ``-m g e3`` and leaves the
attitude error and the moment law unchanged)::

    F    = -K_x e_x - K_v e_v - k_i int(e_z) e3 + m g e3        (regulation: no feed-forward acceleration)
    f    = F . R e3  (>= 0: rotors do not reverse)
    b3_d = F / |F|,  b1_c = (cos psi_d, sin psi_d, 0),
    b2_d = b3_d x b1_c / |b3_d x b1_c|,  R_d = [b2_d x b3_d, b2_d, b3_d]
    e_R  = vee(R_d^T R - R^T R_d) / 2,   e_Omega = Omega - R^T R_d Omega_d
    M    = -K_R e_R - K_Omega e_Omega + Omega x J Omega

with diagonal gain matrices.  ``F_z`` is kept at or above
``min_thrust_fraction * m g`` and its horizontal part within
``max_tilt_rad`` of the vertical, so that the desired attitude never points
down (Lee et al.'s ``b3_d`` would turn upside down for a commanded
acceleration below -g) and a large position error does not command a flip.

Gains (:meth:`Se3Gains.from_lqr`): the vertical and attitude gains *are*
the hover LQR's altitude-mode gains (``K_z, K_vz, K_int`` of its collective
row; ``K_phi, K_p`` ... of its torque rows), so that at hover, level, the
two controllers have the same linearisation and differ only away from it --
the comparison the paper's question asks for.  The horizontal gains put the
outer loop at ``horizontal_rad_s`` with damping ``damping`` (``K_x = m w^2``,
``K_v = 2 zeta w m``), a decade below the attitude loop (time-scale
separation, which Lee et al.'s proof needs in practice).

Setpoint modes (as :mod:`autopilot.control.lqr`):

``"position"``: the full law.
``"altitude"``: the horizontal position and velocity errors are not fed back
    (with an IMU and an ultrasonic range finder they are not observable, see
    the LQR's docstring): ``F`` is vertical, ``R_d`` is level at the heading
    setpoint, and the vehicle drifts as PX4's ALTCTL does.
``"attitude"``: ``R_d`` from the roll, pitch and yaw setpoints (or the yaw
    rate as ``Omega_d``); the collective is ``Setpoint.thrust_n`` (or ``m g``)
    passed through, as the LQR does.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from sim.euler_model import EulerModelParams
from sim.params import Vehicle
from sim.rotations import euler_to_rotmat

from .interface import ControlOutput, Setpoint
from .lqr import I_INT, LqrWeights, design_gains
from .mixer import Mixer

__all__ = ["Se3Controller", "Se3Gains", "desired_rotation", "se3_control"]

_E3 = np.array([0.0, 0.0, 1.0])


def _vec3(name: str, value) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"{name}: must be three finite numbers >= 0, got {value!r}")
    a = a.copy()
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Se3Gains:
    """Diagonal gains of the SE(3) law (x, y, z per entry; body axes for the attitude ones).

    Attributes
    ----------
    position_n_m, velocity_n_s_m : (3,)
        ``K_x`` (N/m) and ``K_v`` (N s/m), inertial axes.
    attitude_n_m_rad, rate_n_m_s_rad : (3,)
        ``K_R`` (N m per unit of ``e_R``, which is sin of the angle) and ``K_Omega`` (N m s/rad).
    altitude_integral_n_m_s : float
        ``k_i`` on ``int (z - z_d) dt`` (N per m s), the LQR's integral action.
    """

    position_n_m: np.ndarray
    velocity_n_s_m: np.ndarray
    attitude_n_m_rad: np.ndarray
    rate_n_m_s_rad: np.ndarray
    altitude_integral_n_m_s: float = 0.0

    def __post_init__(self):
        for name in ("position_n_m", "velocity_n_s_m", "attitude_n_m_rad", "rate_n_m_s_rad"):
            object.__setattr__(self, name, _vec3(name, getattr(self, name)))
        k = self.altitude_integral_n_m_s
        if not (isinstance(k, (int, float)) and math.isfinite(k) and k >= 0):
            raise ValueError(f"altitude_integral_n_m_s: must be a finite number >= 0, got {k!r}")

    @classmethod
    def from_lqr(cls, vehicle: Vehicle, weights: LqrWeights | None = None, horizontal_rad_s: float = 1.2,
                 damping: float = 0.9) -> Se3Gains:  # fmt: skip
        """The hover LQR's altitude-mode gains for the vertical and attitude loops; the horizontal loop at
        ``horizontal_rad_s`` (rad/s) with damping ``damping`` (module docstring)."""
        for name, v in (("horizontal_rad_s", horizontal_rad_s), ("damping", damping)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")
        params = EulerModelParams.from_vehicle(vehicle)
        k = design_gains(params, weights or LqrWeights())["altitude"]  # rows: U - m g, tau_x, tau_y, tau_z
        m = params.mass_kg
        kxh, kvh = m * horizontal_rad_s**2, 2.0 * damping * horizontal_rad_s * m
        return cls(
            position_n_m=(kxh, kxh, k[0, 2]),
            velocity_n_s_m=(kvh, kvh, k[0, 5]),
            attitude_n_m_rad=(k[1, 6], k[2, 7], k[3, 8]),
            rate_n_m_s_rad=(k[1, 9], k[2, 10], k[3, 11]),
            altitude_integral_n_m_s=float(k[0, I_INT]),
        )


def _vee(a: np.ndarray) -> np.ndarray:
    return np.array([a[2, 1], a[0, 2], a[1, 0]])


def desired_rotation(force_n: np.ndarray, yaw_rad: float) -> np.ndarray:
    """``R_d = [b2_d x b3_d, b2_d, b3_d]`` with ``b3_d`` along ``force_n`` and ``b1_d`` towards the heading."""
    b3 = force_n / np.linalg.norm(force_n)
    b1c = np.array([math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
    b2 = np.cross(b3, b1c)
    n2 = np.linalg.norm(b2)
    if n2 < 1e-9:  # b3_d horizontal along the heading: keep the heading's left for b2 (cannot happen when F_z > 0)
        b2 = np.array([-math.sin(yaw_rad), math.cos(yaw_rad), 0.0])
    else:
        b2 = b2 / n2
    return np.column_stack((np.cross(b2, b3), b2, b3))


def se3_control(rotation: np.ndarray, omega_rad_s: np.ndarray, force_n: np.ndarray, rotation_d: np.ndarray,
                gains: Se3Gains, inertia_kg_m2: np.ndarray,
                omega_d_rad_s: np.ndarray | None = None) -> tuple[float, np.ndarray, np.ndarray]:  # fmt: skip
    """``(f (N), M (N m, body), e_R)`` of Lee et al.'s law for a desired force ``F`` (K0) and attitude ``R_d``."""
    f = max(0.0, float(force_n @ rotation[:, 2]))
    e_r = 0.5 * _vee(rotation_d.T @ rotation - rotation.T @ rotation_d)
    e_w = omega_rad_s if omega_d_rad_s is None else omega_rad_s - rotation.T @ rotation_d @ omega_d_rad_s
    moment = -gains.attitude_n_m_rad * e_r - gains.rate_n_m_s_rad * e_w
    moment = moment + np.cross(omega_rad_s, inertia_kg_m2 @ omega_rad_s)
    return f, moment, e_r


class Se3Controller:
    """Lee et al.'s geometric controller behind the common interface (module docstring).

    Parameters
    ----------
    vehicle : sim.params.Vehicle
        The model (mass, inertia) the law uses.
    gains : Se3Gains, optional
        Default: :meth:`Se3Gains.from_lqr` with ``weights``.
    rate_hz : float
        Control rate, Hz (reporting only: the law is static but for the integrator).
    mixer : Mixer, optional
    weights : LqrWeights, optional
        The LQR weights the default gains come from; also the integrator limit fraction.
    max_tilt_rad : float
        Largest tilt of ``b3_d`` the position loop may command.
    min_thrust_fraction : float
        ``F_z >= min_thrust_fraction * m g``: the desired attitude never points down.
    """

    name = "se3"

    def __init__(self, vehicle: Vehicle, gains: Se3Gains | None = None, rate_hz: float = 500.0,
                 mixer: Mixer | None = None, weights: LqrWeights | None = None,
                 max_tilt_rad: float = math.radians(35.0), min_thrust_fraction: float = 0.1):  # fmt: skip
        if not isinstance(vehicle, Vehicle):
            raise TypeError(f"vehicle: must be a sim.params.Vehicle, got {type(vehicle).__name__}")
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz: must be a finite number > 0, got {rate_hz!r}")
        if not (0.0 < max_tilt_rad < math.pi / 2):
            raise ValueError(f"max_tilt_rad: must be within (0, pi/2), got {max_tilt_rad!r}")
        if not (0.0 < min_thrust_fraction <= 1.0):
            raise ValueError(f"min_thrust_fraction: must be within (0, 1], got {min_thrust_fraction!r}")
        self.vehicle = vehicle
        self.params = p = EulerModelParams.from_vehicle(vehicle)
        self.weights = weights or LqrWeights()
        self.gains = Se3Gains.from_lqr(vehicle, self.weights) if gains is None else gains
        if not isinstance(self.gains, Se3Gains):
            raise TypeError(f"gains: must be an Se3Gains or None, got {type(self.gains).__name__}")
        self.mixer = Mixer(vehicle) if mixer is None else mixer
        self.rate_hz = float(rate_hz)
        self.max_tilt_rad = float(max_tilt_rad)
        self.min_thrust_fraction = float(min_thrust_fraction)
        self.mass_kg = p.mass_kg
        self.hover_thrust_n = p.mass_kg * p.gravity_m_s2
        self.inertia_kg_m2 = np.asarray(vehicle.airframe.inertia_kg_m2, dtype=float).reshape(3, 3)
        k_i = self.gains.altitude_integral_n_m_s
        self._int_lim = self.weights.integral_limit_fraction * self.hover_thrust_n / k_i if k_i > 0 else 0.0
        self.reset()

    def reset(self) -> None:
        """Forget the integrator and the last sample (on arming)."""
        self.altitude_integral_m_s = 0.0
        self.last_rotor_speed_rad_s = np.full(4, self.params.hover_rotor_speed_rad_s)
        self.last_mix = None

    def export_handover_state(self) -> dict:
        """What another controller needs to take over without a jump (the LQR's keys and meaning)."""
        return {"altitude_integral_m_s": self.altitude_integral_m_s,
                "last_rotor_speed_rad_s": self.last_rotor_speed_rad_s.copy()}  # fmt: skip

    def handover(self, other) -> None:
        """Take over ``other``'s altitude integral (clamped) and last rotor speeds."""
        export = getattr(other, "export_handover_state", None)
        if export is None:
            raise TypeError(f"other: {type(other).__name__} has no export_handover_state()")
        state = export()
        integral = float(state.get("altitude_integral_m_s", 0.0))
        lim = self._int_lim
        self.altitude_integral_m_s = min(max(integral, -lim), lim) if math.isfinite(integral) else 0.0
        speeds = np.asarray(state.get("last_rotor_speed_rad_s", self.last_rotor_speed_rad_s), dtype=float)
        if speeds.shape == (4,) and np.all(np.isfinite(speeds)):
            self.last_rotor_speed_rad_s = speeds.copy()

    def desired_force_n(self, x_hat: np.ndarray, setpoint: Setpoint) -> np.ndarray:
        """``F`` (K0, N) of the position or altitude law, bounded as the module docstring says."""
        g = self.gains
        e_x = x_hat[0:3] - np.asarray(setpoint.position_m)
        e_v = x_hat[3:6] - np.asarray(setpoint.velocity_m_s)
        if setpoint.mode == "altitude":
            e_x[:2] = 0.0
            e_v[:2] = 0.0
        force = -g.position_n_m * e_x - g.velocity_n_s_m * e_v + self.hover_thrust_n * _E3
        force[2] -= g.altitude_integral_n_m_s * self.altitude_integral_m_s
        force[2] = max(force[2], self.min_thrust_fraction * self.hover_thrust_n)
        horizontal = math.hypot(force[0], force[1])
        limit = force[2] * math.tan(self.max_tilt_rad)
        if horizontal > limit:
            force[:2] *= limit / horizontal
        return force

    def compute(self, time_s: float, x_hat, setpoint: Setpoint, dt_s: float) -> ControlOutput:
        """One control sample (the :class:`~autopilot.control.interface.Controller` protocol)."""
        t0 = time.perf_counter()
        x = np.asarray(x_hat, dtype=float)
        if x.shape != (12,):
            raise ValueError(f"x_hat: must have shape (12,), got {x.shape}")
        if not isinstance(setpoint, Setpoint):
            raise TypeError(f"setpoint: must be a Setpoint, got {type(setpoint).__name__}")
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ValueError(f"dt_s: must be a finite number >= 0, got {dt_s!r}")
        info: dict = {"mode": setpoint.mode}
        if not np.all(np.isfinite(x)):
            info["bad_estimate"] = True
            demand = np.full(4, np.nan)
        else:
            rot = euler_to_rotmat(float(x[6]), float(x[7]), float(x[8]))
            omega = x[9:12]
            omega_d = None
            if setpoint.mode == "attitude":
                yaw = float(x[8]) if setpoint.yaw_rate_rad_s is not None else setpoint.yaw_rad
                rot_d = euler_to_rotmat(setpoint.roll_rad, setpoint.pitch_rad, yaw)
                if setpoint.yaw_rate_rad_s is not None:
                    omega_d = np.array([0.0, 0.0, setpoint.yaw_rate_rad_s])
                force = rot_d[:, 2] * (self.hover_thrust_n if setpoint.thrust_n is None else setpoint.thrust_n)
            else:
                force = self.desired_force_n(x, setpoint)
                rot_d = desired_rotation(force, setpoint.yaw_rad)
            f, moment, e_r = se3_control(rot, omega, force, rot_d, self.gains, self.inertia_kg_m2, omega_d)
            if setpoint.mode == "attitude":
                f = self.hover_thrust_n if setpoint.thrust_n is None else setpoint.thrust_n  # passed through
            demand = np.array([f, *moment])
            info["attitude_error"] = float(np.linalg.norm(e_r))
        mix = self.mixer.mix(demand)
        if setpoint.mode != "attitude" and np.all(np.isfinite(x)):
            self._integrate(float(x[2] - setpoint.position_m[2]), dt_s, mix, demand)
        self.last_rotor_speed_rad_s = mix.rotor_speed_rad_s
        self.last_mix = mix
        info["altitude_integral_m_s"] = self.altitude_integral_m_s
        return ControlOutput(rotor_speed_cmd_rad_s=mix.rotor_speed_rad_s, wrench_demand=demand,
                             wrench_applied=mix.wrench_applied, saturated=mix.saturated,
                             compute_time_s=time.perf_counter() - t0, info=info)  # fmt: skip

    def _integrate(self, z_err: float, dt_s: float, mix, demand) -> None:
        """The LQR's conditional integration: not while the mixer cut the collective the way it would push."""
        push = -self.gains.altitude_integral_n_m_s * z_err
        cut = float(mix.wrench_applied[0] - demand[0])
        if (cut < -1e-9 and push > 0) or (cut > 1e-9 and push < 0):
            return
        lim = self._int_lim
        self.altitude_integral_m_s = min(max(self.altitude_integral_m_s + z_err * dt_s, -lim), lim)
