"""One closed-loop flight without MAVLink, as fast as the machine allows (``quad-sim fly``).

The vehicle starts in the air at ``alt0_m`` with the given attitude and body
rates (as a toss would leave it), its IMU fusion and estimator having tracked
it there: the IMU's fusion starts from the true attitude with the gyro bias
learnt (as after minutes of running), the estimator from the true state.
The question is whether the loop recovers, not whether a filter can be
initialised upside down; ``estimator_start`` asks the other question, both
layers starting off the true state by stated errors, or at rest on the
ground, carried up to the toss by hands (:mod:`autopilot.sitl.estimator_start`,
:mod:`autopilot.sitl.ground_start`; the flight then starts at the throw).  The
setpoint is to hold ``alt0_m`` at yaw 0, level; with a position sensor also
to hold the start point.

Recovery criterion (:data:`CRITERION`, :func:`criterion` for other
tolerances): from some time on until the end, the
true roll and pitch stay within 2 deg of the setpoint, the true yaw within
5 deg (with the paper's sensors the heading comes from a magnetometer that
turns tilt errors into heading errors of about twice their size) and the
true altitude within 0.1 m, for at least the last 0.5 s, and the vehicle
never touched the ground after the start.  The settle time is the
first time from which the criterion holds to the end.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from autopilot.control.interface import FLIGHT_CONTROLLERS, Setpoint
from autopilot.control.riccati import solve_care_scipy
from autopilot.estimation.gating import EstimatorCounters
from autopilot.sitl.flight_log import FlightLog, format_of
from autopilot.onboard import Onboard, estimator_options
from autopilot.sitl.estimator_report import counts_between, estimate_extras
from autopilot.sitl.estimator_start import parse_estimator_start
from autopilot.sitl.ground_start import carry_duration_s, carry_to_toss, ground_state
from sim.environment import Toss
from sim.params import Vehicle
from sim.plant import A_GROUND, N_STATE, euler_states_of, initial_state
from sim.plant_error import parse_plant_error
from sim.rotations import euler_to_quat
from sim.world import World, with_overrides

ATTITUDE_TOLERANCE_RAD = math.radians(2.0)  # roll and pitch
YAW_TOLERANCE_RAD = math.radians(5.0)
ALTITUDE_TOLERANCE_M = 0.1
HOLD_AT_END_S = 0.5


def criterion(attitude_deg: float = 2.0, yaw_deg: float = 5.0, altitude_m: float = 0.1) -> str:
    """The recovery criterion in words, with its tolerances."""
    return (f"roll and pitch within {attitude_deg:g} deg, yaw within {yaw_deg:g} deg and altitude within "
            f"{altitude_m:g} m of the setpoint from the settle time to the end (at least the last "
            f"{HOLD_AT_END_S:g} s), and never touched the ground after the start")  # fmt: skip


CRITERION = criterion(math.degrees(ATTITUDE_TOLERANCE_RAD), math.degrees(YAW_TOLERANCE_RAD), ALTITUDE_TOLERANCE_M)
CARE_SOLVERS = ("riccati", "scipy")  # autopilot.control.riccati.CareSolver, scipy.linalg.solve_continuous_are


@dataclass(frozen=True)
class FlightCase:
    """Everything that defines one headless flight."""

    controller: str = "lqg"  # FLIGHT_CONTROLLERS: lqr, lqg (-tc: tilt-compensated collective), sdre, se3
    estimator: str | None = None  # truth or a spec (kalman, paper, default-gate, ...); None: kalman for lqg, else truth
    roll0_deg: float = 0.0
    pitch0_deg: float = 0.0
    yaw0_deg: float = 0.0
    rates0_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    alt0_m: float = 2.0
    duration_s: float = 5.0
    control_rate_hz: float = 500.0
    plant_rate_hz: float = 1000.0
    position_sensor: bool = False
    toss_rate_per_s: float = 0.0
    wind_m_s: float = 0.0
    seed: int = 0
    tosses: tuple[Toss, ...] = ()
    kalman_kind: str | None = None  # overrides the spec's time_varying switch: time_varying, steady
    care_solver: str = "riccati"  # the SDRE's CARE solver: riccati (ours, warm-started) or scipy (from scratch)
    estimator_start: str = "truth"  # truth or error:KEY=VALUE:... (autopilot.sitl.estimator_start), canonical
    attitude_tolerance_deg: float = 2.0  # the recovery criterion's roll and pitch tolerance
    yaw_tolerance_deg: float = 5.0
    altitude_tolerance_m: float = 0.1
    plant_error: str = "none"  # the plant's mass/inertia/thrust error from the model (sim.plant_error), canonical

    def __post_init__(self):
        for name in ("roll0_deg", "pitch0_deg", "yaw0_deg", "alt0_m", "duration_s", "control_rate_hz",
                     "plant_rate_hz", "toss_rate_per_s", "wind_m_s"):  # fmt: skip
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name}: must be finite, got {getattr(self, name)!r}")
        if self.duration_s <= 0:
            raise ValueError(f"duration_s: must be > 0, got {self.duration_s}")
        if self.alt0_m <= 0.2:
            raise ValueError(f"alt0_m: must be > 0.2 m (start in the air), got {self.alt0_m}")
        ratio = self.plant_rate_hz / self.control_rate_hz
        if self.control_rate_hz <= 0 or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"control_rate_hz: the plant rate ({self.plant_rate_hz} Hz) must be a whole multiple of it, "
                f"got {self.control_rate_hz} Hz"
            )
        if self.controller not in FLIGHT_CONTROLLERS:
            raise ValueError(f"controller: must be one of {FLIGHT_CONTROLLERS}, got {self.controller!r}")
        if self.care_solver not in CARE_SOLVERS:
            raise ValueError(f"care_solver: must be one of {CARE_SOLVERS}, got {self.care_solver!r}")
        if len(self.rates0_rad_s) != 3 or not all(math.isfinite(r) for r in self.rates0_rad_s):
            raise ValueError(f"rates0_rad_s: must be three finite numbers, got {self.rates0_rad_s!r}")
        options = estimator_options(self.estimator, self.controller.removesuffix("-tc"))  # raises naming the switch
        start = parse_estimator_start(self.estimator_start)
        if options is None and not start.is_truth:
            raise ValueError("estimator_start: the true-state estimator has no starting error "
                             "(fly on an estimate, e.g. --estimator kalman)")  # fmt: skip
        if (start.dz == "zeroed" or start.dz_m_s2) and not options.dz:
            what = "dz=zeroed" if start.dz == "zeroed" else "dz_m_s2"
            raise ValueError(f"estimator_start: {what} needs a filter with the dz state (the estimator "
                             f"{options.spec()} has none)")  # fmt: skip
        object.__setattr__(self, "estimator_start", start.spec())
        object.__setattr__(self, "plant_error", parse_plant_error(self.plant_error).spec())
        for name, high in (("attitude_tolerance_deg", 180.0), ("yaw_tolerance_deg", 180.0),
                           ("altitude_tolerance_m", math.inf)):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 < v <= high):
                raise ValueError(f"{name}: must be > 0" + (f" and <= {high:g}" if math.isfinite(high) else "")
                                 + f", got {v!r}")  # fmt: skip

    @property
    def criterion(self) -> str:
        """The recovery criterion this flight is judged by, in words."""
        return criterion(self.attitude_tolerance_deg, self.yaw_tolerance_deg, self.altitude_tolerance_m)


@dataclass(frozen=True)
class FlightResult:
    recovered: bool
    criterion: str
    touched_ground: bool
    settle_time_s: float | None
    worst_altitude_loss_m: float
    final_state: dict
    horizontal_drift_m: float
    max_horizontal_drift_m: float
    estimator_error_rms: dict
    controller_time_us: dict
    estimator_time_us: dict
    fallbacks: int
    fallback_reasons: dict
    saturated_fraction: float
    simulated_s: float
    wall_s: float
    real_time_factor: float
    case: dict = field(default_factory=dict)
    estimator: str = ""  # "truth", or the Kalman filter's spec written out (paper, default, default-gate, ...)
    estimator_switches: dict | None = None  # {switch: on} of the Kalman filter (None: the true state)
    estimator_error_at_start: dict = field(default_factory=dict)  # estimate - truth as the flight starts (signed)
    # the filter's states beyond the vehicle's 12 as the flight starts (vertical disturbance, gyro bias; None: none)
    estimate_at_start: dict = field(default_factory=dict)
    # readings per sensor group during the flight: {group: {readings, accepted, rejected, by_reason}}
    estimator_reading_counts: dict = field(default_factory=dict)
    # the same, counted before the flight's first sample (a ground start's carry; else nothing)
    estimator_reading_counts_at_start: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class FlightTrace:
    """The per-sample record of a flight (one row per control sample), as :func:`fly_traced` returns it.

    Attributes
    ----------
    time_s : (n,) ndarray
        Plant time at the end of each control period, s.
    true_x, est_x : (n, 12) ndarray
        True and estimated Euler state (x, y, z m; vx, vy, vz m/s; roll, pitch, yaw rad; p, q, r rad/s; z up).
    controller_s, estimator_s : (n,) ndarray
        Wall time of the controller (mixer included) and of the estimator in each sample, s.
    """

    time_s: np.ndarray
    true_x: np.ndarray
    est_x: np.ndarray
    controller_s: np.ndarray
    estimator_s: np.ndarray


def fly(case: FlightCase, vehicle: Vehicle, log_path=None) -> FlightResult:
    """Fly ``case`` on ``vehicle`` (the onboard model; the plant is it with the case's plant error) and judge it."""
    return fly_with(case, plant_vehicle_of(case, vehicle), vehicle, log_path)


def fly_traced(case: FlightCase, vehicle: Vehicle) -> tuple[FlightResult, FlightTrace]:
    """:func:`fly`, and the flight's per-sample record (trajectories, per-sample costs).

    The same loop and the same judgement as :func:`fly`: the result is identical.
    """
    return _fly(case, plant_vehicle_of(case, vehicle), vehicle, None)


def plant_vehicle_of(case: FlightCase, vehicle: Vehicle) -> Vehicle:
    """What :func:`fly` builds the world from: ``vehicle`` with the case's plant error, wind, tosses and position
    sensor (the onboard software keeps ``vehicle``: its model)."""
    return with_overrides(parse_plant_error(case.plant_error).apply(vehicle), wind_m_s=case.wind_m_s or None,
                          toss_rate_per_s=case.toss_rate_per_s, position_sensor=case.position_sensor)  # fmt: skip


def prepare(case: FlightCase, plant_vehicle: Vehicle, model_vehicle: Vehicle) -> tuple[World, Onboard, Setpoint]:
    """The world, the onboard software and the setpoint of ``case``, ready for its first sample.

    Parameters
    ----------
    case : FlightCase
    plant_vehicle : Vehicle
        What the world is built from (with the case's overrides applied, see :func:`fly`).
    model_vehicle : Vehicle
        What the onboard estimator and controllers are designed on.

    Returns
    -------
    world : sim.world.World
    onboard : autopilot.onboard.Onboard
    setpoint : Setpoint
    """
    euler0 = tuple(math.radians(a) for a in (case.roll0_deg, case.pitch0_deg, case.yaw0_deg))
    x0 = initial_state(plant_vehicle, position_m=(0.0, 0.0, case.alt0_m), euler_rad=euler0,
                       omega_rad_s=case.rates0_rad_s)  # fmt: skip
    start = parse_estimator_start(case.estimator_start)
    tosses = case.tosses
    if start.ground:  # the case's toss times count from the throw
        shift = carry_duration_s(start, case.control_rate_hz)
        tosses = tuple(replace(t, time_s=t.time_s + shift) for t in tosses)
    world = World(plant_vehicle, np.random.default_rng(case.seed), case.plant_rate_hz,
                  state=ground_state(plant_vehicle, euler0[2]) if start.ground else x0,
                  position_sensor=case.position_sensor, tosses=tosses)  # fmt: skip
    imu = world.sensors.imu
    x_est0 = start.estimate(world.truth.euler_state())
    quaternion = world.truth.quaternion if start.is_truth else euler_to_quat(*map(float, x_est0[6:9]))
    bias = imu.gyro_bias_rad_s if start.gyro_bias == "learnt" else np.zeros(3)
    imu.reset_fusion(quaternion, bias)  # powered up long ago: converged, tracking (unless the start says otherwise)
    controller, tilt_compensation = case.controller.removesuffix("-tc"), case.controller.endswith("-tc")
    onboard = Onboard(model_vehicle, controller, case.estimator, case.control_rate_hz,
                      initial_state=x_est0, kalman_kind=case.kalman_kind,
                      position_sensor=case.position_sensor, tilt_compensation=tilt_compensation)  # fmt: skip
    if case.care_solver == "scipy" and onboard.controller_name == "sdre":
        onboard.controller.care_solver = solve_care_scipy  # a hook: its gains are checked by their eigenvalues
    if not start.ground and start.gyro_bias == "learnt":
        _start_gyro_bias(onboard.estimator, x_est0, imu.gyro_bias_rad_s)
    if start.dz_m_s2:  # the ablation's vertical disturbance (the live state vector, before any estimate is built)
        onboard.estimator.x[onboard.estimator.layout.dz] = start.dz_m_s2
    if start.ground:
        carry_to_toss(world, onboard, start, x0, case.control_rate_hz)  # the flight starts at the throw
        if start.dz == "zeroed":  # the ablation: only the learnt lift is undone (the live state vector)
            onboard.estimator.x[onboard.estimator.layout.dz] = 0.0
    mode = "position" if case.position_sensor else "altitude"
    setpoint = Setpoint(mode=mode, position_m=(0.0, 0.0, case.alt0_m), yaw_rad=0.0)
    return world, onboard, setpoint


#: Bumped whenever the same :class:`FlightCase` flies differently (a study's
#: resume store then flies its older trials again instead of mixing them in).
#: 2: a ``truth`` start hands the filter's gyro-bias states the true bias.
FLIGHT_REVISION = 2


def _start_gyro_bias(estimator, x12: np.ndarray, gyro_bias_rad_s: np.ndarray) -> None:
    """Start a filter's gyro-bias states (if it has them) at the gyro's true bias, the rest at ``x12``.

    A ``truth`` or ``error`` start with the bias learnt hands the filter what a
    vehicle powered up long ago knows, as it hands the IMU's fusion: the bias
    is part of the state the filter carries (``gyro_bias=unlearnt`` starts
    both at zero).
    """
    layout = getattr(estimator, "layout", None)
    if layout is None or layout.gyro_bias_slice is None:
        return
    x = np.zeros(layout.n)
    x[:12] = x12
    x[layout.gyro_bias_slice] = gyro_bias_rad_s
    estimator.reset(x)


def fly_with(case: FlightCase, plant_vehicle: Vehicle, model_vehicle: Vehicle, log_path=None) -> FlightResult:
    """Fly ``case`` with the plant built from ``plant_vehicle`` and the controller from ``model_vehicle``."""
    return _fly(case, plant_vehicle, model_vehicle, log_path)[0]


def _fly(case, plant_vehicle, model_vehicle, log_path) -> tuple[FlightResult, FlightTrace]:
    world, onboard, setpoint = prepare(case, plant_vehicle, model_vehicle)
    return fly_prepared(case, world, onboard, setpoint, log_path)


def fly_prepared(case: FlightCase, world: World, onboard: Onboard, setpoint: Setpoint, log_path=None,
                 advance: Callable | None = None) -> tuple[FlightResult, FlightTrace]:  # fmt: skip
    """The closed loop of ``case`` on what :func:`prepare` built, judged, and its per-sample record.

    ``advance(rotor_cmd_rad_s, dt_s) -> SensorReadings`` runs the world one
    period (default ``world.advance``); a benchmark passes a timed one, so
    the product's loop carries no probes and the benchmark times this loop.
    """
    if advance is None:
        advance = world.advance
    plant_vehicle = world.vehicle
    truth0 = world.truth
    estimate0 = onboard.estimator.estimate
    start_error = _start_error(estimate0.x[:12], truth0.euler_state())
    n = int(round(case.duration_s * case.control_rate_hz))
    dt = 1.0 / case.control_rate_hz

    true_x = np.empty((n, 12))
    est_x = np.empty((n, 12))
    times, ctrl_s, est_s = [], [], []  # (lists a sample, arrays after: an append costs less than an item store)
    fallbacks: dict[str, int] = {}
    saturated = 0
    cmd = np.asarray(truth0.rotor_speed_rad_s, dtype=float)
    readings = None
    log = FlightLog(Path(log_path), format_of(log_path)) if log_path else None  # the quad-autopilot log's columns
    imu = sonar = fix = None  # the latest readings, held between arrivals as quad-autopilot's log holds them
    try:
        plant = world.plant
        ground_z = plant_vehicle.airframe.landing_gear_height_m + 1e-6
        observe = onboard.observe_truth if onboard.estimator_name == "truth" else None
        step, euler_state = onboard.step, plant.euler_state  # (hoisted: the loop runs them every sample)
        plant_state = plant.state_buffer
        width = plant_state.size
        rows = np.empty((_TRUE_BLOCK, width))
        # the row copies through memoryviews: a slice store of one costs half a numpy row store (the same bytes)
        rows_mv, state_mv = memoryview(rows.reshape(-1)), memoryview(plant_state)
        est_rows = []  # the block's estimates (a new array each sample: an append costs less than a row store)
        j, o, touched = 0, 0, False
        wall0 = time.perf_counter()
        for k in range(n):
            if observe is not None:
                observe(world.truth)
            cmd = step(k * dt, readings, setpoint)
            fallback = onboard.last_fallback  # (what the loop needs of last_output, without building it)
            if fallback:
                fallbacks[fallback] = fallbacks.get(fallback, 0) + 1
            if onboard.last_saturated:
                saturated += 1
            readings = advance(cmd, dt)
            times.append(plant.time_s)
            rows_mv[o : o + width] = state_mv  # the true state, converted a block of samples at a time (no Truth)
            o += width
            x_hat = onboard.last_x_hat
            est_rows.append(x_hat)
            j += 1
            if j == _TRUE_BLOCK:
                touched |= _true_states(rows, j, true_x, k + 1 - j, ground_z)
                _store_rows(est_rows, est_x, k + 1 - j)
                j = o = 0
            ctrl_s.append(onboard.last_controller_s)
            est_s.append(onboard.last_estimator_s)
            if log is not None:
                euler_state(true_x[k])  # the row now (the block's conversion writes the same numbers again)
                imu = imu if readings.imu is None else readings.imu
                sonar = sonar if readings.ultrasonic is None else readings.ultrasonic
                fix = fix if readings.position is None else readings.position
                log.write_row(times[k], true_x[k], x_hat, setpoint, cmd, mode="headless", armed=True,
                              controller=onboard.label, imu=imu, sonar=sonar,
                              fix_position_m=None if fix is None else fix.position_m,
                              controller_s=ctrl_s[k], estimator_s=est_s[k], loop_s=ctrl_s[k] + est_s[k],
                              fallback=fallback or "")  # fmt: skip
                log.maybe_flush(time.perf_counter())
        wall = time.perf_counter() - wall0
    finally:
        if log is not None:
            log.close()
    times, ctrl_s, est_s = np.array(times, dtype=float), np.array(ctrl_s, dtype=float), np.array(est_s, dtype=float)
    if j:
        touched |= _true_states(rows, j, true_x, n - j, ground_z)
        _store_rows(est_rows, est_x, n - j)
    result = _judge(case, setpoint, times, true_x, est_x, ctrl_s, est_s, fallbacks, saturated, touched, wall)
    options = onboard.estimator_options
    result = replace(result, estimator=onboard.estimator_name, estimator_error_at_start=start_error,
                     estimator_switches=None if options is None else options.as_dict(),
                     estimate_at_start=estimate_extras(estimate0),
                     estimator_reading_counts=counts_between(estimate0.counters, onboard.estimator.estimate.counters),
                     estimator_reading_counts_at_start=counts_between(_NO_COUNTS, estimate0.counters))  # fmt: skip
    return result, FlightTrace(times, true_x, est_x, ctrl_s, est_s)


_NO_COUNTS = EstimatorCounters({})
_TRUE_BLOCK = 256  # samples of plant state held before they are converted to the Euler state


def _store_rows(arrays: list, out: np.ndarray, k0: int) -> None:
    """The (12,) arrays ``arrays`` into ``out[k0:]``, one after the other, and ``arrays`` emptied (one
    concatenation costs less than a row store each)."""
    m = len(arrays)
    np.concatenate(arrays, out=out[k0 : k0 + m].reshape(-1))
    arrays.clear()


def _true_states(rows: np.ndarray, m: int, true_x: np.ndarray, k0: int, ground_z: float) -> bool:
    """The first ``m`` recorded plant-state rows as Euler states into ``true_x[k0:k0 + m]``; whether
    the vehicle was on the ground or its CG at or below ``ground_z`` in any of them."""
    block = rows[:m]
    out = true_x[k0 : k0 + m]
    euler_states_of(block, out)
    return bool(np.any(block[:, N_STATE + A_GROUND] > 0.5) or np.any(out[:, 2] <= ground_z))


def _start_error(x_est: np.ndarray, x_true: np.ndarray) -> dict:
    """The estimate's signed error from the truth as the flight starts (after a ground start's carry)."""
    d = np.asarray(x_est, dtype=float) - x_true
    d[6:9] = _wrap_pi_array(d[6:9])
    return {"altitude_m": float(d[2]), "vz_m_s": float(d[5]), "roll_deg": math.degrees(d[6]),
            "pitch_deg": math.degrees(d[7]), "yaw_deg": math.degrees(d[8])}  # fmt: skip


def _wrap_pi_array(angle_rad: np.ndarray) -> np.ndarray:
    """:func:`sim.frames.wrap_pi` elementwise (the same C ``fmod``, so the same bits), without a call per element."""
    a = np.fmod(angle_rad + np.pi, 2.0 * np.pi)
    a = np.where(a <= 0.0, a + 2.0 * np.pi, a)
    return a - np.pi


def _judge(case, setpoint, times, true_x, est_x, ctrl_s, est_s, fallbacks, saturated, touched, wall) -> FlightResult:
    tilt_err = np.maximum(np.abs(true_x[:, 6] - setpoint.roll_rad), np.abs(true_x[:, 7] - setpoint.pitch_rad))
    yaw_err = np.abs(np.remainder(true_x[:, 8] - setpoint.yaw_rad + np.pi, 2 * np.pi) - np.pi)
    alt_err = np.abs(true_x[:, 2] - setpoint.position_m[2])
    ok = ((tilt_err <= math.radians(case.attitude_tolerance_deg)) & (yaw_err <= math.radians(case.yaw_tolerance_deg))
          & (alt_err <= case.altitude_tolerance_m) & np.all(np.isfinite(true_x), axis=1))  # fmt: skip
    # settle: first index from which ok holds to the end
    bad = np.flatnonzero(~ok)
    settle_idx = 0 if bad.size == 0 else bad[-1] + 1
    settle_time = float(times[settle_idx] - times[0] + (times[1] - times[0])) if settle_idx < len(times) else None
    held = settle_idx < len(times) and times[-1] - times[settle_idx] >= HOLD_AT_END_S - 1e-9
    recovered = bool(held and not touched)
    drift = np.hypot(true_x[:, 0] - true_x[0, 0], true_x[:, 1] - true_x[0, 1])
    err = est_x - true_x
    err[:, 6:9] = _wrap_pi_array(err[:, 6:9])

    def rms(cols):
        return float(np.sqrt(np.mean(np.sum(err[:, cols] ** 2, axis=1))))

    final = true_x[-1]
    return FlightResult(
        recovered=recovered,
        criterion=case.criterion,
        touched_ground=bool(touched),
        settle_time_s=settle_time if recovered else None,
        worst_altitude_loss_m=float(max(0.0, setpoint.position_m[2] - true_x[:, 2].min())),
        final_state={
            "position_m": final[0:3].tolist(),
            "velocity_m_s": final[3:6].tolist(),
            "euler_deg": np.degrees(final[6:9]).tolist(),
            "omega_rad_s": final[9:12].tolist(),
        },
        horizontal_drift_m=float(drift[-1]),
        max_horizontal_drift_m=float(drift.max()),
        estimator_error_rms={
            "horizontal_position_m": rms([0, 1]),
            "altitude_m": rms([2]),
            "velocity_m_s": rms([3, 4, 5]),
            "attitude_deg": math.degrees(rms([6, 7, 8])),
            "rates_rad_s": rms([9, 10, 11]),
        },
        controller_time_us={"median": float(np.median(ctrl_s) * 1e6), "p99": float(np.percentile(ctrl_s, 99) * 1e6)},
        estimator_time_us={"median": float(np.median(est_s) * 1e6), "p99": float(np.percentile(est_s, 99) * 1e6)},
        fallbacks=int(sum(fallbacks.values())),
        fallback_reasons=dict(fallbacks),
        saturated_fraction=float(saturated / len(times)),
        simulated_s=float(times[-1] - times[0] + (times[1] - times[0])),
        wall_s=float(wall),
        real_time_factor=float(case.duration_s / wall) if wall > 0 else math.inf,
        case={k: v for k, v in asdict(case).items() if k != "tosses"},
    )
