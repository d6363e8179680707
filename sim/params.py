"""Vehicle parameters: one frozen dataclass per concern, loaded from TOML.

Every number is SI and carries its unit in its name.  Frames follow the paper:
the inertial frame K0 is z-up (x north, y west, z up) and the body frame K is
x forward, y left, z up (FLU).  Rotors are in the "+" layout of the paper's
eq. 3: rotor 1 on +x, 2 on +y, 3 on -x, 4 on -y; 1 and 3 spin one way, 2 and 4
the other.

A vehicle file has the sections ``[airframe]``, ``[rotors]``, ``[motors]``,
``[battery]``, ``[sensors.imu]``, ``[sensors.ultrasonic]``,
``[sensors.position]``, ``[sensors.barometer]`` and ``[environment]``.  Every field must be present and
no unknown field is accepted, so a typo can never fall back to a default.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = [
    "Airframe",
    "Barometer",
    "Battery",
    "Environment",
    "Imu",
    "Motors",
    "ParameterError",
    "PositionSensor",
    "Rotors",
    "Sensors",
    "Ultrasonic",
    "Vehicle",
    "available_vehicles",
    "load_vehicle",
]


class ParameterError(ValueError):
    """A vehicle parameter is missing, unknown, of the wrong type or out of range.

    Attributes
    ----------
    field : str
        Dotted name of the offending field, e.g. ``"airframe.mass_kg"``.
    rule : str
        The rule it breaks, in words.
    """

    def __init__(self, field: str, rule: str, source: str | None = None):
        self.field = field
        self.rule = rule
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field}: {rule}")


# ---------------------------------------------------------------- checks
def _positive(obj, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(name, f"must be a finite number > 0, got {value!r}")


def _non_negative(obj, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (math.isfinite(value) and value >= 0):
            raise ParameterError(name, f"must be a finite number >= 0, got {value!r}")


def _in_range(obj, name: str, low: float, high: float) -> None:
    value = getattr(obj, name)
    if not (math.isfinite(value) and low <= value <= high):
        raise ParameterError(name, f"must lie in [{low}, {high}], got {value!r}")


# ---------------------------------------------------------------- sections
@dataclass(frozen=True)
class Airframe:
    """Rigid-body properties of the frame, body axes FLU."""

    mass_kg: float
    inertia_kg_m2: tuple[tuple[float, float, float], ...]  # full symmetric 3x3, about the CG
    arm_length_m: float  # d: rotor axis to centre of gravity
    linear_drag_n_s_m: tuple[float, float, float]  # translational drag per axis (inertial), N/(m/s)
    landing_gear_height_m: float  # CG height above the ground when resting

    def __post_init__(self):
        _positive(self, "mass_kg", "arm_length_m")
        _non_negative(self, "landing_gear_height_m")
        j = np.asarray(self.inertia_kg_m2, dtype=float)
        if j.shape != (3, 3) or not np.all(np.isfinite(j)):
            raise ParameterError("inertia_kg_m2", f"must be a finite 3x3 matrix, got shape {j.shape}")
        if not np.allclose(j, j.T, rtol=0.0, atol=1e-12 * np.abs(j).max()):
            raise ParameterError("inertia_kg_m2", "must be symmetric (J[i][k] == J[k][i])")
        principal = np.linalg.eigvalsh(j)
        if principal.min() <= 0:
            raise ParameterError("inertia_kg_m2", f"must be positive-definite, eigenvalues {principal}")
        a, b, c = principal
        if a + b < c * (1 - 1e-9):
            raise ParameterError(
                "inertia_kg_m2",
                "principal moments break the triangle inequality (J1 + J2 >= J3): no real body has them",
            )
        if len(self.linear_drag_n_s_m) != 3 or min(self.linear_drag_n_s_m) < 0:
            raise ParameterError("linear_drag_n_s_m", "must be three numbers >= 0")

    @property
    def inertia(self) -> np.ndarray:
        """Inertia tensor as a 3x3 array, kg m^2."""
        return np.asarray(self.inertia_kg_m2, dtype=float)


@dataclass(frozen=True)
class Rotors:
    """Propellers: thrust and drag quadratic in speed (paper eq. 3)."""

    thrust_coeff_n_s2: float  # C_f: thrust = C_f * Omega^2
    drag_coeff_n_m_s2: float  # C_r: drag torque = C_r * Omega^2
    inertia_kg_m2: float  # J_r: rotor + propeller about the spin axis (gyroscopic term, eq. 4)
    speed_min_rad_s: float  # lowest commanded speed while armed
    speed_max_rad_s: float  # highest speed the controller may command

    def __post_init__(self):
        _positive(self, "thrust_coeff_n_s2", "drag_coeff_n_m_s2", "inertia_kg_m2", "speed_max_rad_s")
        _non_negative(self, "speed_min_rad_s")
        if self.speed_min_rad_s >= self.speed_max_rad_s:
            raise ParameterError(
                "speed_min_rad_s",
                f"rotor limits inverted: speed_min_rad_s ({self.speed_min_rad_s}) "
                f">= speed_max_rad_s ({self.speed_max_rad_s})",
            )


MOTOR_MODELS = ("dc", "first_order")


@dataclass(frozen=True)
class Motors:
    """DC motors (paper eq. 5) behind a gearbox, driven by a PWM power stage.

    ``model = "dc"`` integrates eq. 5 with the rotor's drag as load;
    ``model = "first_order"`` takes rotor speed as the input through a lag of
    ``time_constant_s``, the paper's simplification.
    """

    model: str
    resistance_ohm: float  # R
    inductance_h: float  # L
    torque_constant_n_m_a: float  # K_T
    back_emf_v_s_rad: float  # K_b
    inertia_kg_m2: float  # J_m: armature, about the motor shaft
    friction_n_m_s: float  # B: viscous friction at the motor shaft
    gear_ratio: float  # motor speed / rotor speed
    gear_efficiency: float  # fraction of motor torque reaching the rotor
    current_max_a: float  # power-stage current limit per motor
    speed_loop_gain_v_s_rad: float  # ESC speed loop: volts per rad/s of rotor-speed error
    time_constant_s: float  # first-order model only: rotor-speed lag

    def __post_init__(self):
        if self.model not in MOTOR_MODELS:
            raise ParameterError("model", f"must be one of {MOTOR_MODELS}, got {self.model!r}")
        _positive(
            self,
            "resistance_ohm",
            "inductance_h",
            "torque_constant_n_m_a",
            "back_emf_v_s_rad",
            "inertia_kg_m2",
            "gear_ratio",
            "current_max_a",
            "time_constant_s",
        )
        _non_negative(self, "friction_n_m_s", "speed_loop_gain_v_s_rad")
        _in_range(self, "gear_efficiency", 1e-3, 1.0)

    @property
    def electrical_time_constant_s(self) -> float:
        """L / R, s."""
        return self.inductance_h / self.resistance_ohm


@dataclass(frozen=True)
class Battery:
    """A LiPo pack: open-circuit voltage against state of charge, series resistance."""

    cells: int
    capacity_ah: float
    internal_resistance_ohm: float  # whole pack
    soc_points: tuple[float, ...]  # state of charge, 0..1, increasing
    ocv_per_cell_v: tuple[float, ...]  # open-circuit voltage per cell at soc_points
    initial_soc: float
    low_soc: float  # pre-arm and failsafe threshold

    def __post_init__(self):
        if not (isinstance(self.cells, int) and self.cells >= 1):
            raise ParameterError("cells", f"must be an integer >= 1, got {self.cells!r}")
        _positive(self, "capacity_ah")
        _non_negative(self, "internal_resistance_ohm")
        _in_range(self, "initial_soc", 0.0, 1.0)
        _in_range(self, "low_soc", 0.0, 1.0)
        soc = np.asarray(self.soc_points, dtype=float)
        ocv = np.asarray(self.ocv_per_cell_v, dtype=float)
        if soc.size < 2 or soc.shape != ocv.shape:
            raise ParameterError("ocv_per_cell_v", "needs as many points as soc_points (at least 2)")
        if np.any(np.diff(soc) <= 0) or soc[0] != 0.0 or soc[-1] != 1.0:
            raise ParameterError("soc_points", "must increase strictly from 0.0 to 1.0")
        if np.any(np.diff(ocv) < 0) or ocv.min() <= 0:
            raise ParameterError("ocv_per_cell_v", "must be positive and non-decreasing with charge")

    def open_circuit_voltage_v(self, soc: float) -> float:
        """Pack open-circuit voltage at state of charge ``soc`` (0..1), V."""
        return self.cells * float(np.interp(soc, self.soc_points, self.ocv_per_cell_v))


@dataclass(frozen=True)
class Imu:
    """Accelerometer, gyroscope and magnetometer with built-in attitude fusion."""

    rate_hz: float
    gyro_noise_density_rad_s_sqrt_hz: float
    gyro_bias_random_walk_rad_s2_sqrt_hz: float
    gyro_initial_bias_rad_s: float  # 1-sigma turn-on bias per axis
    gyro_range_rad_s: float
    gyro_resolution_rad_s: float
    accel_noise_density_m_s2_sqrt_hz: float
    accel_bias_random_walk_m_s3_sqrt_hz: float
    accel_initial_bias_m_s2: float
    accel_range_m_s2: float
    accel_resolution_m_s2: float
    mag_noise_t: float  # 1-sigma white noise per sample, tesla
    mag_range_t: float
    mag_resolution_t: float
    mag_field_ned_t: tuple[float, float, float]  # Earth field at the flying site, NED, tesla
    fusion_kp: float  # Mahony proportional gain, 1/s
    fusion_ki: float  # Mahony integral gain, 1/s^2
    use_magnetometer: bool

    def __post_init__(self):
        _positive(
            self,
            "rate_hz",
            "gyro_range_rad_s",
            "accel_range_m_s2",
            "mag_range_t",
        )
        _non_negative(
            self,
            "gyro_noise_density_rad_s_sqrt_hz",
            "gyro_bias_random_walk_rad_s2_sqrt_hz",
            "gyro_initial_bias_rad_s",
            "gyro_resolution_rad_s",
            "accel_noise_density_m_s2_sqrt_hz",
            "accel_bias_random_walk_m_s3_sqrt_hz",
            "accel_initial_bias_m_s2",
            "accel_resolution_m_s2",
            "mag_noise_t",
            "mag_resolution_t",
            "fusion_kp",
            "fusion_ki",
        )
        if len(self.mag_field_ned_t) != 3:
            raise ParameterError("mag_field_ned_t", "must be three numbers (N, E, D)")


@dataclass(frozen=True)
class Ultrasonic:
    """Downward ultrasonic range finder."""

    rate_hz: float
    resolution_m: float
    noise_m: float  # 1-sigma
    range_min_m: float
    range_max_m: float
    beam_half_angle_rad: float  # no echo when tilted beyond it
    dropout_probability: float  # per reading
    offset_below_cg_m: float  # sensor below the CG, along body -z

    def __post_init__(self):
        _positive(self, "rate_hz", "resolution_m", "range_max_m", "beam_half_angle_rad")
        _non_negative(self, "noise_m", "range_min_m", "offset_below_cg_m")
        _in_range(self, "dropout_probability", 0.0, 1.0)
        if self.range_min_m >= self.range_max_m:
            raise ParameterError("range_min_m", "range limits inverted: range_min_m >= range_max_m")
        _in_range(self, "beam_half_angle_rad", 0.0, math.pi / 2)


@dataclass(frozen=True)
class PositionSensor:
    """Optional position sensor (GPS-like or motion capture); off by default.

    It reports to MAVLink as a GPS (GPS_RAW_INT): ``satellites``, ``hdop``
    and ``vdop`` are what such a receiver would state with the accuracy given.
    """

    enabled: bool
    rate_hz: float
    noise_m: float  # 1-sigma per horizontal axis
    vertical_noise_m: float  # 1-sigma of the height (a GPS's vertical error is larger than its horizontal)
    velocity_noise_m_s: float  # 1-sigma per axis
    satellites: int  # satellites used in the fix
    hdop: float  # horizontal dilution of precision
    vdop: float  # vertical dilution of precision

    def __post_init__(self):
        _positive(self, "rate_hz", "hdop", "vdop")
        _non_negative(self, "noise_m", "vertical_noise_m", "velocity_noise_m_s")
        if not 0 <= self.satellites <= 254:
            raise ParameterError("satellites", f"must lie in [0, 254], got {self.satellites}")


@dataclass(frozen=True)
class Barometer:
    """Optional barometric altimeter (static pressure as height); off unless fitted.

    It reads the height of the CG above the ground plane ``z = 0`` from the
    static pressure, plus a turn-on offset (the part's absolute accuracy and
    the day's weather: a barometer knows pressure, not height) that then
    wanders as a random walk (temperature, weather), plus white noise.
    """

    enabled: bool
    rate_hz: float
    noise_m: float  # 1-sigma white noise per reading
    initial_bias_m: float  # 1-sigma of the turn-on offset
    bias_random_walk_m_s_sqrt_hz: float  # density of the offset's random walk, m/sqrt(s)

    def __post_init__(self):
        _positive(self, "rate_hz", "noise_m")
        _non_negative(self, "initial_bias_m", "bias_random_walk_m_s_sqrt_hz")


@dataclass(frozen=True)
class Sensors:
    imu: Imu
    ultrasonic: Ultrasonic
    position: PositionSensor
    barometer: Barometer


@dataclass(frozen=True)
class Environment:
    """Gravity, wind and tosses (impulsive disturbances)."""

    gravity_m_s2: float
    wind_mean_m_s: tuple[float, float, float]  # inertial z-up frame
    turbulence_sigma_m_s: float  # 1-sigma gust per axis (Dryden-like first-order)
    turbulence_time_constant_s: float
    toss_rate_per_s: float  # mean rate of random tosses (Poisson); 0 = none
    toss_torque_n_m: float  # peak torque magnitude of a toss, body axes
    toss_force_n: float  # peak force magnitude of a toss, inertial axes
    toss_duration_s: float  # each toss is a rectangular pulse this long

    def __post_init__(self):
        _positive(self, "gravity_m_s2", "turbulence_time_constant_s", "toss_duration_s")
        _non_negative(self, "turbulence_sigma_m_s", "toss_rate_per_s", "toss_torque_n_m", "toss_force_n")
        if len(self.wind_mean_m_s) != 3:
            raise ParameterError("wind_mean_m_s", "must be three numbers (x, y, z)")


@dataclass(frozen=True)
class Vehicle:
    """A whole vehicle: what the simulator needs to fly it."""

    name: str
    airframe: Airframe
    rotors: Rotors
    motors: Motors
    battery: Battery
    sensors: Sensors
    environment: Environment

    # -- derived figures used across the project
    @property
    def hover_rotor_speed_rad_s(self) -> float:
        """Rotor speed at which four rotors carry the weight: 4 C_f Omega^2 = m g."""
        a, r, e = self.airframe, self.rotors, self.environment
        return math.sqrt(a.mass_kg * e.gravity_m_s2 / (4.0 * r.thrust_coeff_n_s2))

    def replace(self, **sections) -> Vehicle:
        """A copy with whole sections replaced, e.g. ``v.replace(motors=m)``."""
        return dataclasses.replace(self, **sections)


# ---------------------------------------------------------------- loading
def _convert(tp, value, field: str):
    """Convert a TOML value to the annotated type, or raise ParameterError."""
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ParameterError(field, "must be a table")
        return _build(tp, value, field)
    if tp is bool:
        if not isinstance(value, bool):
            raise ParameterError(field, f"must be true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(field, f"must be an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(field, f"must be a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ParameterError(field, f"must be a string, got {value!r}")
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list):
            raise ParameterError(field, f"must be an array, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{field}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ParameterError(field, f"must have {len(args)} elements, got {len(value)}")
        return tuple(_convert(a, v, f"{field}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if isinstance(tp, types.UnionType):  # pragma: no cover - not used yet
        raise TypeError(f"unsupported annotation {tp}")
    raise TypeError(f"unsupported annotation {tp} for {field}")


def _build(cls, table: dict, prefix: str):
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise ParameterError(
            f"{prefix}.{unknown[0]}" if prefix else unknown[0],
            f"unknown key (expected one of: {', '.join(names)})",
        )
    kwargs = {}
    for name in names:
        dotted = f"{prefix}.{name}" if prefix else name
        if name not in table:
            raise ParameterError(dotted, "missing key")
        kwargs[name] = _convert(hints[name], table[name], dotted)
    try:
        return cls(**kwargs)
    except ParameterError as err:  # re-raise with the dotted path of the section
        raise ParameterError(f"{prefix}.{err.field}" if prefix else err.field, err.rule) from None


def vehicle_from_dict(table: dict, name: str = "vehicle") -> Vehicle:
    """Build a :class:`Vehicle` from a parsed TOML document (``name`` is informational)."""
    table = dict(table)
    table.setdefault("name", name)
    return _build(Vehicle, table, "")


def available_vehicles() -> list[str]:
    """Names of the vehicle files shipped in the package."""
    folder = resources.files("sim") / "vehicles"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_vehicle(name_or_path: str | Path = "default") -> Vehicle:
    """Load a shipped vehicle by name, or a vehicle TOML file by path.

    Parameters
    ----------
    name_or_path : str or Path
        A name from :func:`available_vehicles` (e.g. ``"default"``) or the path
        of a ``.toml`` file.

    Raises
    ------
    ParameterError
        When the file is missing, is not valid TOML, or breaks a rule; the
        message names the file, the field and the rule.
    """
    text_source = str(name_or_path)
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ParameterError("vehicle", f"no such file: {path}", source=text_source)
        data = path.read_bytes()
        name = path.stem
    else:
        if text_source not in available_vehicles():
            raise ParameterError(
                "vehicle",
                f"unknown vehicle {text_source!r}; shipped: {', '.join(available_vehicles())}",
            )
        data = (resources.files("sim") / "vehicles" / f"{text_source}.toml").read_bytes()
        name = text_source
    try:
        table = tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ParameterError("toml", f"not valid TOML: {err}", source=text_source) from None
    if "name" in table:
        raise ParameterError("name", "unknown key (the name comes from the file name)", source=text_source)
    try:
        return vehicle_from_dict(table, name)
    except ParameterError as err:
        raise ParameterError(err.field, err.rule, source=text_source) from None
