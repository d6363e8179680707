"""The estimator's model: hover linearisation, noise figures, measurement groups.

State
-----
The first twelve states are the Euler model's (paper eq. 6/16), K0 z-up,
body FLU::

    0-2  r = (x, y, z)        m
    3-5  v = (vx, vy, vz)     m/s
    6-8  (roll, pitch, yaw)   rad, ZYX
    9-11 omega = (p, q, r)    rad/s, body

Two optional augmentations follow, in this order:

``vertical_disturbance`` (one state, ``dz``, m/s^2)
    An unknown constant vertical acceleration, ``dv_z/dt = (U - m g)/m + dz``,
    modelled as a random walk.  A vehicle 10 % heavier than its parameters
    needs 10 % more thrust to hover; without ``dz`` the model would predict a
    climb of ``0.1 g`` (ten times the vertical process noise over a second)
    that only the 20 Hz ultrasonic contradicts: the estimates of ``z`` and
    ``vz`` carry a bias, and in the test flight the gate ends up rejecting
    the ultrasonic and the height estimate runs off by metres.  ``dz``
    absorbs it (mass error, thrust-coefficient error, battery sag, ground
    effect).  It is observable through the ultrasonic (or the position sensor).

``gyro_bias`` (three states, ``b``, rad/s)
    The gyroscope's turn-on bias (``Imu.gyro_initial_bias_rad_s``, 1 deg/s for
    the default vehicle, several times the gyro's white noise per sample) as a
    random walk; the gyro measures ``omega + b``.  Observable because the
    fused attitude is measured too.

``baro_bias`` (one state, ``b_baro``, m; only with the barometer)
    The barometer's offset (a barometer knows pressure, not height) as a
    random walk; it measures ``z + b_baro``.  Observable wherever another
    source gives the height: resting on the ground (the landing gear), the
    ultrasonic, the position sensor.  Above the ultrasonic's range without a
    position sensor the barometer holds the height to within the offset's
    drift since the last such source.

Model
-----
``dx/dt = A x + B w + G n`` with ``A, B`` of
:func:`autopilot.control.linearize.hover_linearization` (wrench input
``w = [U - m g, tau_x, tau_y, tau_z]``), plus the airframe's linear drag
``-D v / m`` (still air, wind is left to the process noise; the horizontal
coefficient is the mean of the x and y ones, so that it does not depend on
the heading), and white process noise ``n`` of spectral densities given by
:class:`EstimatorNoise`: horizontal and vertical
acceleration, angular acceleration, and the random walks of ``dz`` and ``b``.
It is discretised exactly (zero-order hold for the input, Van Loan for the
noise).  The horizontal rows depend on the heading (``v_x = g (theta cos psi
+ phi sin psi)``, ...): with ``T(psi)`` the rotation of the horizontal
position and velocity components, ``Phi(psi) = T Phi(0) T^T`` and
``Q_d(psi) = T Q_d(0) T^T`` exactly (the horizontal noise is isotropic), so
one discretisation serves every heading.

Measurement groups
------------------
``"imu"`` (6)
    The built-in fusion's (roll, pitch, yaw) and the gyro rates.
``"ultrasonic"`` (1)
    Height of the CG above the ground, from the slant range (see
    :func:`height_from_range`).
``"position"`` (6)
    Position and velocity, K0 (the height with its own, larger, noise).
``"barometer"`` (1)
    Barometric height, ``z + b_baro``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import scipy.linalg

from autopilot.control.linearize import hover_linearization
from sim.euler_model import EulerModelParams

from .design_memo import DesignMemo

__all__ = [
    "GROUPS",
    "EstimatorModel",
    "EstimatorNoise",
    "StateLayout",
    "height_from_range",
    "height_variance",
    "SteadyGain",
    "steady_gains",
    "wrap_angle",
]

GROUPS = ("imu", "ultrasonic", "position", "barometer")
DESIGNS = DesignMemo()  # discretisations and steady gains, by the values they are computed from
STATE_NAMES_12 = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r")
YAW = 8

# MTi-class fusion: static accuracy < 0.5 deg roll/pitch, < 1 deg heading; the
# filter's output is treated as white noise of twice that (its error is
# correlated in time, so a smaller figure would make the estimator trust its
# average too much).
DEFAULT_ATTITUDE_NOISE_RAD = (math.radians(1.0), math.radians(1.0), math.radians(2.0))
# process noise of the gyro-bias state against the IMU's own bias random walk (see EstimatorNoise.from_vehicle)
GYRO_BIAS_WALK_FACTOR = 10.0


def wrap_angle(angle_rad):
    """Wrap an angle (or array of angles) to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(angle_rad, dtype=float), 2.0 * np.pi)


def height_from_range(range_m: float, roll_rad: float, pitch_rad: float, offset_below_cg_m: float) -> float:
    """Height of the CG above flat ground from an ultrasonic slant range.

    The sensor sits ``offset_below_cg_m`` below the CG on the body -z axis and
    ranges along that axis.  The axis points down at ``cos(roll) cos(pitch)``
    to the vertical (``R[2, 2]`` of the ZYX rotation), so the CG, at
    ``range + offset`` along the axis from the ground point, is at

    ``h = (range + offset) * cos(roll) * cos(pitch)``.

    Parameters
    ----------
    range_m : float
        Slant range along the sensor axis, m.
    roll_rad, pitch_rad : float
        Attitude, rad (the estimate's).
    offset_below_cg_m : float
        Sensor below the CG along body -z, m.

    Returns
    -------
    float
        CG height above the ground (K0 ``z`` when the ground is ``z = 0``), m.
    """
    return (range_m + offset_below_cg_m) * math.cos(roll_rad) * math.cos(pitch_rad)


def height_variance(range_m, roll_rad, pitch_rad, offset_below_cg_m, range_var_m2, roll_var_rad2, pitch_var_rad2):
    """Variance of :func:`height_from_range` by first-order propagation, m^2.

    ``var(h) = (c_phi c_theta)^2 var(range)
    + (range + offset)^2 [(s_phi c_theta)^2 var(phi) + (c_phi s_theta)^2 var(theta)]``.
    """
    cp, sp = math.cos(roll_rad), math.sin(roll_rad)
    ct, st = math.cos(pitch_rad), math.sin(pitch_rad)
    lever = range_m + offset_below_cg_m
    return (cp * ct) ** 2 * range_var_m2 + lever * lever * (
        (sp * ct) ** 2 * roll_var_rad2 + (cp * st) ** 2 * pitch_var_rad2
    )


def _check_positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class EstimatorNoise:
    """Noise figures of the estimator: process noise densities, measurement sigmas, initial sigmas.

    Build it with :meth:`from_vehicle` to take the measurement figures from the
    vehicle's sensor parameters; override any field with
    ``dataclasses.replace``.

    Process noise (continuous white noise, one-sided spectral density)
        ``accel_horizontal_m_s2_sqrt_hz``, ``accel_vertical_m_s2_sqrt_hz``:
        unmodelled force per mass (linearisation error, drag, wind, tosses).
        ``angular_accel_rad_s2_sqrt_hz``: unmodelled torque per inertia.
        ``vertical_disturbance_m_s3_sqrt_hz``: random walk of ``dz``.
        ``gyro_bias_rad_s2_sqrt_hz``: random walk of the gyro bias.
        ``barometer_bias_m_s_sqrt_hz``: random walk of the barometer's offset.

    Measurement noise (1 sigma per sample)
        ``attitude_rad`` (roll, pitch, yaw) of the IMU's fusion output,
        ``gyro_rad_s``, ``ultrasonic_m`` (of the slant range),
        ``position_m`` (horizontal), ``position_vertical_m``, ``velocity_m_s``,
        ``barometer_m``.

    Initial uncertainty (1 sigma)
        ``initial_*`` fields, used by :meth:`initial_std`.
    """

    accel_horizontal_m_s2_sqrt_hz: float = 0.3
    accel_vertical_m_s2_sqrt_hz: float = 0.1
    angular_accel_rad_s2_sqrt_hz: float = 1.0
    vertical_disturbance_m_s3_sqrt_hz: float = 0.05
    gyro_bias_rad_s2_sqrt_hz: float = 1.0e-3
    attitude_rad: tuple[float, float, float] = DEFAULT_ATTITUDE_NOISE_RAD
    gyro_rad_s: float = 8.7e-3
    ultrasonic_m: float = 5.8e-3
    position_m: float = 0.05
    position_vertical_m: float = 0.10
    velocity_m_s: float = 0.05
    initial_position_m: float = 0.1
    initial_velocity_m_s: float = 0.1
    initial_attitude_rad: float = math.radians(5.0)
    initial_rate_rad_s: float = 0.1
    initial_vertical_disturbance_m_s2: float = 1.0
    initial_gyro_bias_rad_s: float = 0.0175
    barometer_m: float = 0.10
    barometer_bias_m_s_sqrt_hz: float = 0.02
    initial_barometer_bias_m: float = 12.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "attitude_rad":
                if len(value) != 3:
                    raise ValueError(f"attitude_rad: must be three numbers (roll, pitch, yaw), got {value!r}")
                for i, v in enumerate(value):
                    _check_positive(f"attitude_rad[{i}]", v)
            else:
                _check_positive(f.name, value)

    @classmethod
    def from_vehicle(cls, vehicle, **overrides) -> EstimatorNoise:
        """Measurement figures derived from ``vehicle.sensors``.

        * gyro: ``density * sqrt(rate)`` (white noise of density ``N`` sampled
          at ``f`` with the anti-alias bandwidth ``f``), combined with the
          quantisation ``resolution^2 / 12``;
        * ultrasonic: ``sqrt(noise^2 + resolution^2 / 12)``;
        * position sensor, barometer: their stated sigmas (the barometer's
          offset: its turn-on sigma and random walk);
        * gyro bias: the turn-on bias as the initial sigma, and
          :data:`GYRO_BIAS_WALK_FACTOR` times the IMU's bias random walk: the
          bias is seen against the fusion's attitude, whose own error decays
          only as fast as the fusion's integral gain lets it (a minute for
          the default IMU), and that slow error looks like a drifting bias.
          With the sensor's figure alone the steady filter's bias gain is so
          small that its attitude lags the fusion's by half a degree for
          minutes;
        * fusion attitude: :data:`DEFAULT_ATTITUDE_NOISE_RAD` (the sensor
          parameters give no figure for the fusion's output).

        Parameters
        ----------
        vehicle : sim.params.Vehicle
        **overrides
            Any field of :class:`EstimatorNoise`.
        """
        imu, us, pos = vehicle.sensors.imu, vehicle.sensors.ultrasonic, vehicle.sensors.position
        baro = vehicle.sensors.barometer
        figures = dict(
            gyro_rad_s=math.sqrt(
                (imu.gyro_noise_density_rad_s_sqrt_hz * math.sqrt(imu.rate_hz)) ** 2
                + imu.gyro_resolution_rad_s**2 / 12.0
            ),
            ultrasonic_m=math.sqrt(us.noise_m**2 + us.resolution_m**2 / 12.0),
            position_m=max(pos.noise_m, 1e-6),
            position_vertical_m=max(pos.vertical_noise_m, 1e-6),
            velocity_m_s=max(pos.velocity_noise_m_s, 1e-6),
            gyro_bias_rad_s2_sqrt_hz=max(GYRO_BIAS_WALK_FACTOR * imu.gyro_bias_random_walk_rad_s2_sqrt_hz, 1e-9),
            initial_gyro_bias_rad_s=max(imu.gyro_initial_bias_rad_s, 1e-6),
            barometer_m=max(baro.noise_m, 1e-6),
            barometer_bias_m_s_sqrt_hz=max(baro.bias_random_walk_m_s_sqrt_hz, 1e-9),
            initial_barometer_bias_m=max(baro.initial_bias_m, 1e-3),
        )
        unknown = sorted(set(overrides) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"{unknown[0]}: unknown EstimatorNoise field")
        figures.update(overrides)
        return cls(**figures)

    def measurement_std(self, group: str) -> np.ndarray:
        """Diagonal of a group's measurement noise, 1 sigma (level flight for the ultrasonic)."""
        if group == "imu":
            return np.array([*self.attitude_rad, self.gyro_rad_s, self.gyro_rad_s, self.gyro_rad_s])
        if group == "ultrasonic":
            return np.array([self.ultrasonic_m])
        if group == "position":
            return np.array([self.position_m, self.position_m, self.position_vertical_m] + [self.velocity_m_s] * 3)
        if group == "barometer":
            return np.array([self.barometer_m])
        raise ValueError(f"group: must be one of {GROUPS}, got {group!r}")


@dataclass(frozen=True)
class StateLayout:
    """Where each state sits in the estimator's vector."""

    vertical_disturbance: bool
    gyro_bias: bool
    baro_bias: bool = False

    @property
    def n(self) -> int:
        """Number of states."""
        return 12 + int(self.vertical_disturbance) + 3 * int(self.gyro_bias) + int(self.baro_bias)

    @property
    def baro(self) -> int | None:
        """Index of the barometer's offset, or None."""
        return 12 + int(self.vertical_disturbance) + 3 * int(self.gyro_bias) if self.baro_bias else None

    @property
    def dz(self) -> int | None:
        """Index of the vertical disturbance, or None."""
        return 12 if self.vertical_disturbance else None

    @property
    def gyro_bias_slice(self) -> slice | None:
        """Slice of the gyro bias, or None."""
        if not self.gyro_bias:
            return None
        start = 12 + int(self.vertical_disturbance)
        return slice(start, start + 3)

    @property
    def names(self) -> tuple[str, ...]:
        extra = (("dz",) if self.vertical_disturbance else ()) + (("bp", "bq", "br") if self.gyro_bias else ())
        extra += ("b_baro",) if self.baro_bias else ()
        return STATE_NAMES_12 + extra


class EstimatorModel:
    """The linear hover model the Kalman estimators run on.

    Parameters
    ----------
    vehicle : sim.params.Vehicle
    noise : EstimatorNoise
    vertical_disturbance : bool
        Augment with the vertical acceleration disturbance ``dz``.
    gyro_bias : bool
        Augment with the gyro bias.
    barometer : bool
        Augment with the barometer's offset (the barometer is fused).
    drag : bool
        The airframe's linear drag in the velocity rows (the paper's eq. 16 has none).

    Attributes
    ----------
    layout : StateLayout
    a, b, g : ndarray
        Continuous ``A (n, n)``, ``B (n, 4)`` (wrench deviation input) and
        ``G (n, k)`` (process noise input), heading 0.
    qc : ndarray (k,)
        Diagonal of the process noise spectral density.
    hover_wrench : ndarray (4,)
        ``[m g, 0, 0, 0]``: subtracted from the applied wrench.
    """

    def __init__(self, vehicle, noise: EstimatorNoise, vertical_disturbance: bool = True, gyro_bias: bool = True,
                 barometer: bool = False, drag: bool = True, vertical_drag: bool = True):  # fmt: skip
        if not isinstance(noise, EstimatorNoise):
            raise TypeError(f"noise: must be an EstimatorNoise, got {type(noise).__name__}")
        self.vehicle = vehicle
        self.noise = noise
        self.layout = layout = StateLayout(bool(vertical_disturbance), bool(gyro_bias), bool(barometer))
        p = EulerModelParams.from_vehicle(vehicle)
        a12, b12 = hover_linearization(p, "wrench", yaw_rad=0.0)
        n = layout.n
        a = np.zeros((n, n))
        a[:12, :12] = a12
        # the airframe's linear drag (still air), which the controllers' Euler model leaves out
        if drag:
            dx, dy, dz = vehicle.airframe.linear_drag_n_s_m
            a[3, 3] = a[4, 4] = -0.5 * (dx + dy) / p.mass_kg
            a[5, 5] = -dz / p.mass_kg if vertical_drag else 0.0  # (an accelerometer-driven prediction feels it)
        b = np.zeros((n, 4))
        b[:12] = b12
        # process noise inputs: ax, ay, az, alpha x/y/z, [dz], [b x/y/z]
        cols = 6 + int(layout.vertical_disturbance) + 3 * int(layout.gyro_bias) + int(layout.baro_bias)
        g = np.zeros((n, cols))
        g[3:6, 0:3] = np.eye(3)
        g[9:12, 3:6] = np.eye(3)
        qc = [noise.accel_horizontal_m_s2_sqrt_hz**2] * 2 + [noise.accel_vertical_m_s2_sqrt_hz**2]
        qc += [noise.angular_accel_rad_s2_sqrt_hz**2] * 3
        k = 6
        if layout.vertical_disturbance:
            a[5, layout.dz] = 1.0
            g[layout.dz, k] = 1.0
            qc.append(noise.vertical_disturbance_m_s3_sqrt_hz**2)
            k += 1
        if layout.gyro_bias:
            bs = layout.gyro_bias_slice
            g[bs, k : k + 3] = np.eye(3)
            qc += [noise.gyro_bias_rad_s2_sqrt_hz**2] * 3
            k += 3
        if layout.baro_bias:
            g[layout.baro, k] = 1.0
            qc.append(noise.barometer_bias_m_s_sqrt_hz**2)
        self.a, self.b, self.g, self.qc = a, b, g, np.asarray(qc)
        self.hover_wrench = np.array([p.mass_kg * p.gravity_m_s2, 0.0, 0.0, 0.0])
        self.offset_below_cg_m = vehicle.sensors.ultrasonic.offset_below_cg_m
        self.gyro_range_rad_s = vehicle.sensors.imu.gyro_range_rad_s

    # ------------------------------------------------------------ discretisation
    def discretize(self, dt_s: float):
        """Exact discretisation over ``dt_s`` at heading 0.

        Returns
        -------
        phi : (n, n) ``expm(A dt)``
        gamma : (n, 4) zero-order-hold input matrix
        qd : (n, n) ``int_0^dt expm(A s) G Qc G^T expm(A s)^T ds`` (Van Loan)
        """
        _check_positive("dt_s", dt_s)
        return tuple(d.copy() for d in DESIGNS.get(("discretize", self.design_key(), float(dt_s)),
                                                    lambda: self._discretize(dt_s)))  # fmt: skip

    def design_key(self) -> tuple:
        """The model by value (its layout, ``A``, ``B``, ``G`` and ``Qc``): the key of its memoised designs."""
        return (self.layout, *((x.shape, x.tobytes()) for x in (self.a, self.b, self.g, self.qc)))

    def _discretize(self, dt_s: float):
        n = self.layout.n
        m = np.zeros((n + 4, n + 4))
        m[:n, :n] = self.a
        m[:n, n:] = self.b
        e = scipy.linalg.expm(m * dt_s)
        phi, gamma = e[:n, :n], e[:n, n:]
        vl = np.zeros((2 * n, 2 * n))
        vl[:n, :n] = -self.a
        vl[:n, n:] = self.g @ np.diag(self.qc) @ self.g.T
        vl[n:, n:] = self.a.T
        ev = scipy.linalg.expm(vl * dt_s)
        qd = phi @ ev[:n, n:]
        return np.ascontiguousarray(phi), np.ascontiguousarray(gamma), np.ascontiguousarray(0.5 * (qd + qd.T))

    def heading_rotation(self, yaw_rad: float) -> np.ndarray:
        """``T(psi)``: rotates the horizontal position and velocity components by ``psi``."""
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        t = np.eye(self.layout.n)
        t[0, 0] = t[1, 1] = t[3, 3] = t[4, 4] = c
        t[0, 1] = t[3, 4] = -s
        t[1, 0] = t[4, 3] = s
        return t

    @staticmethod
    def measurement_rotation(group: str, yaw_rad: float) -> np.ndarray:
        """``S(psi)``: the rotation a heading applies to a group's measurement (identity but for position)."""
        if group != "position":
            return np.eye(6 if group == "imu" else 1)
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        r = np.eye(6)
        r[0, 0] = r[1, 1] = r[3, 3] = r[4, 4] = c
        r[0, 1] = r[3, 4] = -s
        r[1, 0] = r[4, 3] = s
        return r

    # ------------------------------------------------------------ measurements
    def h(self, group: str) -> np.ndarray:
        """Measurement matrix of a group (see the module docstring)."""
        n = self.layout.n
        if group == "imu":
            h = np.zeros((6, n))
            h[0:3, 6:9] = np.eye(3)
            h[3:6, 9:12] = np.eye(3)
            if self.layout.gyro_bias:
                h[3:6, self.layout.gyro_bias_slice] = np.eye(3)
            return h
        if group == "ultrasonic":
            h = np.zeros((1, n))
            h[0, 2] = 1.0
            return h
        if group == "position":
            h = np.zeros((6, n))
            h[:, 0:6] = np.eye(6)
            return h
        if group == "barometer":
            h = np.zeros((1, n))
            h[0, 2] = 1.0
            if self.layout.baro_bias:
                h[0, self.layout.baro] = 1.0
            return h
        raise ValueError(f"group: must be one of {GROUPS}, got {group!r}")

    def r(self, group: str) -> np.ndarray:
        """Measurement noise covariance of a group at level flight (diagonal)."""
        return np.diag(self.noise.measurement_std(group) ** 2)

    def observable_states(self, group: str) -> np.ndarray:
        """Indices of the states a group observes, alone, through the dynamics.

        Found on the structure of ``(A, H)``: start from the states ``H``
        reads and add every state that drives one already in the set.  The
        set is closed (no state outside it drives one inside), so it is a
        subsystem of its own: the observable part of the Kalman
        decomposition, in the state's own coordinates.
        """
        h = self.h(group)
        inside = set(np.flatnonzero(np.any(h != 0, axis=0)).tolist())
        grow = True
        while grow:
            grow = False
            for i in list(inside):
                for j in np.flatnonzero(self.a[i] != 0):
                    if int(j) not in inside:
                        inside.add(int(j))
                        grow = True
        return np.array(sorted(inside))

    def reset_states(self, group: str) -> np.ndarray:
        """The states a group's measurement reads, one per row of :meth:`h` (gyro bias aside).

        ``imu``: roll, pitch, yaw, rates; ``ultrasonic``: ``z``;
        ``position``: position, velocity; ``barometer``: its offset (the
        height has other sources; a barometer the filter has lost is re-zeroed).
        """
        if group == "imu":
            return np.arange(6, 12)
        if group == "ultrasonic":
            return np.array([2])
        if group == "position":
            return np.arange(0, 6)
        if group == "barometer":
            return np.array([self.layout.baro if self.layout.baro_bias else 2])
        raise ValueError(f"group: must be one of {GROUPS}, got {group!r}")

    def initial_std(self) -> np.ndarray:
        """Diagonal of the initial covariance, 1 sigma."""
        nz = self.noise
        std = [nz.initial_position_m] * 3 + [nz.initial_velocity_m_s] * 3
        std += [nz.initial_attitude_rad] * 3 + [nz.initial_rate_rad_s] * 3
        if self.layout.vertical_disturbance:
            std.append(nz.initial_vertical_disturbance_m_s2)
        if self.layout.gyro_bias:
            std += [nz.initial_gyro_bias_rad_s] * 3
        if self.layout.baro_bias:
            std.append(nz.initial_barometer_bias_m)
        return np.asarray(std)

    def diagonals(self) -> dict:
        """The noise diagonals the filters use: process ``qc``, each group's ``r``, the initial std."""
        out = {"process_density": self.qc.copy(), "initial_std": self.initial_std()}
        for group in GROUPS:
            out[f"r_{group}"] = np.diag(self.r(group)).copy()
        return out


@dataclass(frozen=True)
class SteadyGain:
    """Steady-state Kalman gain of one measurement group, from ``control.dlqe``.

    Attributes
    ----------
    group : str
    period_s : float
        The group's sample period ``T_g``: the discrete model of the design
        predicts over it (``Phi_g = expm(A T_g)``, ``Q_g`` by Van Loan).
    design_groups : tuple of str
        The groups in the design: ``group`` and every enabled group at least
        as fast (see :func:`steady_gains`).
    states : ndarray of int
        The states those groups observe (:meth:`EstimatorModel.observable_states`);
        the gain's other rows are zero.
    gain : ndarray (n, m)
        Measurement-update gain of ``group``'s measurement, heading 0:
        ``x+ = x- + gain (y - H x-)``, the ``group`` columns of
        ``P- H^T (H P- H^T + R)^-1``.
    predictor_gain : ndarray (len(states), sum of m)
        ``control.dlqe``'s ``L`` (one-step predictor form, ``Phi_g P- H^T S^-1``)
        of the whole design, on ``states``.
    p_prior, p_post : ndarray (len(states), len(states))
        Steady a-priori covariance (``dlqe``'s ``P``) and a-posteriori one, on ``states``.
    """

    group: str
    period_s: float
    design_groups: tuple
    states: np.ndarray
    gain: np.ndarray
    predictor_gain: np.ndarray
    p_prior: np.ndarray
    p_post: np.ndarray


def steady_gains(model: EstimatorModel, rates_hz: dict) -> dict:
    """Steady-state gains of multi-rate measurement groups (paper eq. 14-15, discrete).

    The measurements arrive at different rates, so there is no single
    steady-state Riccati equation.  Each group ``g`` (rate ``f_g``) gets its
    own: the discrete model over one sample period ``T_g = 1/f_g`` with

    * the measurements of ``g`` and of every other group at least as fast;
      a group ``h`` faster than ``g`` delivers ``f_h/f_g`` samples per period,
      which enter as one lumped sample of variance ``R_h f_g / f_h``;
    * restricted to the states those measurements observe (so the Riccati
      equation has a stabilising solution: the horizontal position and
      velocity without the position sensor are not observable, and not
      corrected);

    solved as python-control's ``dlqe`` does (scipy's DARE, then the gain;
    not python-control itself, whose import costs a flight process seconds);
    the columns of ``g``'s measurement are its
    gain.  Groups observing disjoint subsystems (the IMU's attitude, rates
    and gyro bias; the ultrasonic's height, climb rate and ``dz``: the
    paper's sensor set) decouple, and each gain is then exactly the periodic
    steady state of the multi-rate Kalman filter.  With the position sensor
    the horizontal chain is shared by the 100 Hz IMU and the 20 Hz position
    fixes; lumping the IMU into the position design tells it the attitude is
    already well known (without it, the position fixes would tilt the
    attitude estimate by degrees), and the fixed-gain filter's covariance
    then comes within a few per cent of the time-varying filter's.
    Measurements of one call are fused simultaneously with these gains.

    Parameters
    ----------
    model : EstimatorModel
    rates_hz : dict
        ``{group: rate}`` of the enabled groups.

    Returns
    -------
    dict
        ``{group: SteadyGain}``.
    """
    for group, rate in rates_hz.items():
        if group not in GROUPS:
            raise ValueError(f"rates_hz: unknown group {group!r}, expected one of {GROUPS}")
        if group == "barometer":
            # its offset is observable only through the other height sources, which a fixed-gain design at
            # the barometer's rate (50 Hz, faster than they) leaves out: no stabilising Riccati solution
            raise ValueError("rates_hz: the steady (fixed-gain) filter has no barometer gain; use the time-varying one")
        _check_positive(f"rates_hz[{group!r}]", rate)
    order = [g for g in GROUPS if g in rates_hz]
    key = ("steady_gains", model.design_key(), model.layout.n,
           tuple((g, float(rates_hz[g]), model.h(g).tobytes(), model.r(g).tobytes()) for g in order))  # fmt: skip
    gains = DESIGNS.get(key, lambda: _steady_gains(model, rates_hz, order))
    return {g: SteadyGain(sg.group, sg.period_s, sg.design_groups, sg.states.copy(), sg.gain.copy(),
                          sg.predictor_gain.copy(), sg.p_prior.copy(), sg.p_post.copy()) for g, sg in gains.items()}  # fmt: skip


def _dlqe(a: np.ndarray, c: np.ndarray, qn: np.ndarray, rn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``control.dlqe(a, I, c, qn, rn)``'s predictor gain and a-priori covariance, by the same arithmetic.

    python-control (without slycot) solves ``scipy.linalg.solve_discrete_are(a', c', qn, rn)`` and
    ``solve(c P c' + rn, c P a')``; so does this, without importing python-control (seconds, for
    scipy.signal and matplotlib) in a flight process.  `tests/autopilot/test_estimation.py` checks it
    against python-control bit for bit.
    """
    a_t, c_t = np.array(a.T), np.array(c.T)  # python-control's copies: BLAS rounds by memory layout
    p = scipy.linalg.solve_discrete_are(a_t, c_t, qn, rn)  # python-control's G qn G' with G = I: qn exactly
    lt = scipy.linalg.solve(c_t.T @ p @ c_t + rn, c_t.T @ p @ a_t)
    return lt.T, p


def _steady_gains(model: EstimatorModel, rates_hz: dict, order: list) -> dict:
    out = {}
    for group in order:
        f = rates_hz[group]
        design = tuple(h for h in order if rates_hz[h] >= f)
        idx = np.array(sorted(set().union(*(set(model.observable_states(h).tolist()) for h in design))))
        phi, _, qd = model.discretize(1.0 / f)
        sub = np.ix_(idx, idx)
        h = np.vstack([model.h(d)[:, idx] for d in design])
        r = scipy.linalg.block_diag(*(model.r(d) * (f / rates_hz[d]) for d in design))
        l_pred, p_prior = _dlqe(phi[sub], h, qd[sub], r)
        k = np.linalg.solve(h @ p_prior @ h.T + r, h @ p_prior).T
        i_kh = np.eye(idx.size) - k @ h
        p_post = i_kh @ p_prior @ i_kh.T + k @ r @ k.T
        start = sum(model.h(d).shape[0] for d in design[: design.index(group)])
        m = model.h(group).shape[0]
        gain = np.zeros((model.layout.n, m))
        gain[idx] = k[:, start : start + m]
        out[group] = SteadyGain(group, 1.0 / f, design, idx, gain, np.asarray(l_pred), p_prior, p_post)
    return out
