"""Command-line entry points: ``quad-sim`` (and, later, ``quad-autopilot``, ``quad-study``).

Every command exits 0 on success, 1 when the job ran but failed its
criterion (e.g. a flight that did not recover), 2 on bad input; errors name
the bad argument or field.
"""

from __future__ import annotations

import os

# 12x12 matrices at 500 Hz: OpenBLAS threads only cost (up to 10x on a busy machine). Before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json
import math
import sys
from pathlib import Path

from autopilot.wire.argtypes import (
    Parser,
    creatable_dir,
    finite_float,
    int_in_range,
    non_negative_float,
    option_message,
    positive_float,
    probability,
    readable_file,
    writable_file,
)
from autopilot.control.interface import FLIGHT_CONTROLLERS
from sim.params import ParameterError, load_vehicle


class CliError(Exception):
    """Bad input on the command line: printed and exit status 2."""



def flight_log_file(text: str) -> Path:
    """A :func:`writable_file` whose suffix names a flight-log format (``.parquet`` or ``.csv``)."""
    from autopilot.sitl.flight_log import format_of  # (pyarrow: only when asked for)

    path = writable_file(text)
    try:
        format_of(path)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text}: must end in .parquet or .csv (the flight log's format)") from None
    return path

def _print_trim(trim: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(trim, indent=2))
        return
    width = max(len(k) for k in trim)
    for key, value in trim.items():
        if isinstance(value, float):
            value = f"{value:.6g}"
        print(f"{key:<{width}}  {value}")


def _vehicle(name: str):
    """``load_vehicle(name)``; its errors name ``--vehicle``."""
    try:
        return load_vehicle(name)
    except ParameterError as err:
        raise CliError(f"--vehicle: {err}") from None


def cmd_trim(args) -> int:
    from sim.trim import hover_trim

    vehicle = _vehicle(args.vehicle)
    _print_trim(hover_trim(vehicle), args.json)
    return 0


def _rates(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected P,Q,R (three rad/s values), got {text!r}")
    return tuple(finite_float(p) for p in parts)


def _estimator_start(text: str) -> str:
    from autopilot.sitl.estimator_start import parse_estimator_start

    try:
        return parse_estimator_start(text).spec()
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err).removeprefix("estimator_start: ")) from None


def _plant_error(text: str) -> str:
    from sim.plant_error import parse_plant_error

    try:
        return parse_plant_error(text).spec()
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err).removeprefix("plant_error: ")) from None


def _estimator(text: str) -> str:
    from autopilot.estimation.options import estimator_argument

    return estimator_argument(text)


_FLY_OPTIONS = {"roll0_deg": "--roll0", "pitch0_deg": "--pitch0", "yaw0_deg": "--yaw0", "rates0_rad_s": "--rates0",
                "alt0_m": "--alt0", "duration_s": "--duration", "control_rate_hz": "--rate",
                "plant_rate_hz": "--plant-rate", "toss_rate_per_s": "--tosses", "wind_m_s": "--wind",
                "estimator_start": "--estimator-start", "attitude_tolerance_deg": "--tolerance-deg",
                "plant_error": "--plant-error"}  # fmt: skip


def cmd_fly(args) -> int:
    from autopilot.sitl.headless import FlightCase, fly

    vehicle = _vehicle(args.vehicle)
    try:
        case = FlightCase(
            controller=args.controller, estimator=args.estimator, roll0_deg=args.roll0, pitch0_deg=args.pitch0,
            yaw0_deg=args.yaw0, rates0_rad_s=args.rates0, alt0_m=args.alt0, duration_s=args.duration,
            control_rate_hz=args.rate, plant_rate_hz=args.plant_rate, position_sensor=args.position_sensor,
            toss_rate_per_s=args.tosses, wind_m_s=args.wind, seed=args.seed, estimator_start=args.estimator_start,
            attitude_tolerance_deg=args.tolerance_deg, plant_error=args.plant_error,
        )  # fmt: skip
    except ValueError as err:
        raise CliError(option_message(str(err), _FLY_OPTIONS)) from None
    try:
        result = fly(case, vehicle, log_path=args.log)
    except OSError as err:  # the log could not be written after all (the type checked what it could)
        raise CliError(f"--log: {args.log}: {err.strerror or err}") from None
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        _print_flight(result)
    return 0 if result.recovered else 1


def _print_flight(r) -> None:
    c = r.case
    est = r.estimator
    if r.estimator_switches is not None:
        on = [k for k, v in r.estimator_switches.items() if v]
        est += f": {', '.join(on) if on else 'nothing added'}"
    print(f"{c['controller'].upper()} ({est} estimate), start roll {c['roll0_deg']:g} deg pitch {c['pitch0_deg']:g} deg "
          f"yaw {c['yaw0_deg']:g} deg at {c['alt0_m']:g} m, {c['duration_s']:g} s at {c['control_rate_hz']:g} Hz")  # fmt: skip
    if c.get("plant_error", "none") != "none":
        print(f"  plant error: {c['plant_error']} (the onboard software keeps the vehicle file's values)")
    verdict = "RECOVERED" if r.recovered else "NOT RECOVERED"
    settle = f"settled after {r.settle_time_s:.2f} s" if r.settle_time_s is not None else "did not settle"
    print(f"  {verdict}: {settle}; worst altitude loss {r.worst_altitude_loss_m:.3f} m"
          f"{'; touched the ground' if r.touched_ground else ''}")  # fmt: skip
    print(f"  criterion: {r.criterion}")
    f = r.final_state
    print("  final: position " + " ".join(f"{v:+.3f}" for v in f["position_m"]) + " m, attitude "
          + " ".join(f"{v:+.2f}" for v in f["euler_deg"]) + " deg")  # fmt: skip
    print(f"  horizontal drift {r.horizontal_drift_m:.3f} m (max {r.max_horizontal_drift_m:.3f} m)")
    e = r.estimator_error_rms
    print(
        f"  estimator RMS error: xy {e['horizontal_position_m']:.3f} m, z {e['altitude_m']:.3f} m, "
        f"v {e['velocity_m_s']:.3f} m/s, attitude {e['attitude_deg']:.2f} deg, rates {e['rates_rad_s']:.3f} rad/s"
    )
    ct = r.controller_time_us
    print(
        f"  controller {ct['median']:.0f} us median, {ct['p99']:.0f} us p99; fallbacks {r.fallbacks}; "
        f"saturated {100 * r.saturated_fraction:.1f}% of samples"
    )
    print(f"  {r.simulated_s:.2f} s simulated in {r.wall_s:.2f} s: {r.real_time_factor:.1f}x real time")


def build_quad_sim_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="quad-sim", description="The quadpilot simulator, without MAVLink.")
    sub = parser.add_subparsers(dest="command", required=True)
    trim = sub.add_parser("trim", help="hover trim and the vehicle's key figures")
    trim.add_argument("--vehicle", default="default", help="shipped vehicle name or a vehicle .toml file")
    trim.add_argument("--json", action="store_true", help="print one JSON object")
    trim.set_defaults(func=cmd_trim)

    fly = sub.add_parser("fly", help="fly one closed-loop case headless, as fast as possible")
    fly.add_argument("--controller", choices=FLIGHT_CONTROLLERS, default="lqg",
                     help="lqr/lqg (-tc: collective divided by cos(roll) cos(pitch), as the SDRE's), sdre, or se3 "
                          "(geometric, Lee et al. 2010)")  # fmt: skip
    fly.add_argument("--estimator", type=_estimator, default=None, metavar="SPEC",
                     help="truth, or the Kalman filter: paper (the paper's steady-state LQE, nothing added), "
                          "kalman = default (every addition on), ekf = default+thrust_projection, or a preset with "
                          "switches on/off, e.g. paper+gate, default-gate-dz (see README, 'Estimator switches'); "
                          "default: kalman for lqg and lqg-tc, truth for lqr, lqr-tc, sdre and se3")  # fmt: skip
    fly.add_argument("--estimator-start", type=_estimator_start, default="truth", metavar="SPEC",
                     help="where the estimators (the IMU's fusion and the Kalman filter) start: truth (default) or "
                          "error:KEY=VALUE[:KEY=VALUE...], keys roll_deg, pitch_deg, yaw_deg, alt_m, vz_m_s "
                          "(offsets added to the true state), dz_m_s2 (the filter's vertical disturbance) and "
                          "gyro_bias=unlearnt; or ground[:rest_s=S][:lift_s=S]"
                          "[:turn_s=S]: at rest on the ground (the true state there) for rest_s (default 1), lifted to "
                          "the toss height by hands in lift_s (default 2), turned to the toss attitude in its last "
                          "turn_s (default 0.5), then thrown; :dz=zeroed sets the filter's vertical-disturbance "
                          "state to 0 at the throw (an ablation)")  # fmt: skip
    fly.add_argument("--tolerance-deg", type=positive_float, default=2.0, metavar="DEG",
                     help="the recovery criterion's roll and pitch tolerance, deg (default 2)")  # fmt: skip
    fly.add_argument("--roll0", type=finite_float, default=0.0, metavar="DEG", help="initial roll, deg")
    fly.add_argument("--pitch0", type=finite_float, default=0.0, metavar="DEG", help="initial pitch, deg")
    fly.add_argument("--yaw0", type=finite_float, default=0.0, metavar="DEG", help="initial yaw, deg")
    fly.add_argument("--rates0", type=_rates, default=(0.0, 0.0, 0.0), metavar="P,Q,R",
                     help="initial body rates, rad/s")  # fmt: skip
    fly.add_argument("--alt0", type=positive_float, default=2.0, metavar="M", help="initial altitude and setpoint, m")
    fly.add_argument("--duration", type=positive_float, default=5.0, metavar="S", help="simulated seconds")
    fly.add_argument("--rate", type=positive_float, default=500.0, metavar="HZ", help="control rate")
    fly.add_argument("--plant-rate", type=positive_float, default=1000.0, metavar="HZ", help="plant integration rate")
    fly.add_argument("--vehicle", default="default", help="shipped vehicle name or a vehicle .toml file")
    fly.add_argument("--position-sensor", action="store_true", help="fit the position sensor (position hold)")
    fly.add_argument("--tosses", type=non_negative_float, default=0.0, metavar="PER_S", help="random tosses per second")
    fly.add_argument("--wind", type=finite_float, default=0.0, metavar="M_S", help="mean wind from the south, m/s")
    fly.add_argument("--plant-error", type=_plant_error, default="none", metavar="SPEC",
                     help="the simulated plant's error from the model the onboard software keeps: none (default) or "
                          "KEY=VALUE[:KEY=VALUE...], keys mass, inertia, thrust, signed fractions (mass=+0.2)")  # fmt: skip
    fly.add_argument("--seed", type=int_in_range(0), default=0, help="random seed, >= 0 (default 0)")
    fly.add_argument("--log", type=flight_log_file, metavar="FILE.parquet|FILE.csv",
                     help="flight log at the control rate (quad-autopilot's columns: NED, units in the names)")
    fly.add_argument("--json", action="store_true", help="print one JSON object")
    fly.set_defaults(func=cmd_fly)
    return parser


def _run(parser: argparse.ArgumentParser, argv) -> int:
    args = parser.parse_args(argv)  # argparse exits 2 on its own errors
    try:
        return args.func(args)
    except BrokenPipeError:  # ``quad-sim fly ... | head``: the reader left; no traceback (Python's documented recipe)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except (ParameterError, CliError) as err:
        print(f"{parser.prog}: error: {err}", file=sys.stderr)
        return 2


def quad_sim_main(argv=None) -> int:
    """Entry point of ``quad-sim``."""
    return _run(build_quad_sim_parser(), argv)


# ---------------------------------------------------------------- quad-autopilot
def _speedup(text: str) -> float | None:
    if text == "max":
        return None
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0 or 'max', got {text!r}")
    return value


def _home(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected LAT,LON,ALT, got {text!r}")
    lat, lon, alt = (finite_float(p) for p in parts)
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"latitude/longitude out of range in {text!r}")
    return lat, lon, alt


def _fault(text: str) -> tuple[float, str, float]:
    """``NAME=VALUE@T``: a parameter change at simulated time T (fault injection)."""
    assignment, at, when = text.partition("@")
    name, eq, value = assignment.partition("=")
    if not (at and eq and name.strip()):
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE@T (e.g. SIM_SONAR_FAIL=1@20), got {text!r}")
    t = finite_float(when)
    if t < 0:
        raise argparse.ArgumentTypeError(f"time must be >= 0 s, got {when!r} in {text!r}")
    return t, name.strip().upper(), finite_float(value)


def _params_file(text: str) -> Path:
    """A parameter file: read if it exists, else created when a parameter is saved (its directory must exist)."""
    return readable_file(text) if Path(text).exists() else writable_file(text)


def _link_warnings(urls: list[str], signing: bool) -> list[str]:
    """Warnings for links that reach beyond this machine (the URL itself is the explicit choice)."""
    from autopilot.wire.urls import parse_url

    out = []
    for url in urls:
        if parse_url(url).is_loopback:
            continue
        if signing:
            out.append(f"note: --mavlink {url} reaches beyond this machine; only signed commands are accepted")
        else:
            out.append(f"warning: --mavlink {url} reaches beyond this machine and signing is off: anyone who can "
                       "send to it can arm and fly the vehicle (use --signing-key FILE)")  # fmt: skip
    return out


#: A plain ``quad-autopilot`` links as PX4 SITL does: the ground station's port and the offboard API's port
#: (MAVSDK's examples listen on udpin://0.0.0.0:14540), both at once.
DEFAULT_LINKS = ("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14540")


def _estimator_spec(text: str) -> str:
    from autopilot.estimation.options import estimator_argument

    return estimator_argument(text, truth=False)  # the vehicle flies on an estimate


def fitted_sensors(args) -> dict[str, bool]:
    """The sensors beyond the paper's IMU and ultrasonic that the parsed ``quad-autopilot`` options fit."""
    paper = getattr(args, "paper_sensors", False)
    return {"position_sensor": args.position_sensor and not paper, "barometer": args.barometer and not paper}


def build_quad_autopilot_parser() -> argparse.ArgumentParser:
    p = Parser(prog="quad-autopilot",
                                description="The quadpilot autopilot: simulated vehicle, LQG/SDRE, MAVLink 2 over UDP.")  # fmt: skip
    p.add_argument("--vehicle", default="default", help="shipped vehicle name or a vehicle .toml file")
    p.add_argument("--controller", choices=("lqg", "sdre"), default="lqg")
    p.add_argument("--estimator", type=lambda text: _estimator_spec(text), default=None, metavar="SPEC",
                   help="the Kalman filter's switches: default, paper (the paper's LQE, nothing added), ekf, "
                        "then +SWITCH/-SWITCH (e.g. paper+gyro_bias); sets KF_SWITCHES (default: the stored value)")
    p.add_argument("--rate", type=positive_float, default=500.0, metavar="HZ", help="control rate (default 500)")
    p.add_argument("--plant-rate", type=positive_float, default=1000.0, metavar="HZ", help="plant rate (default 1000)")
    p.add_argument("--mavlink", action="append", metavar="URL",
                   help="udpout:HOST:PORT, udpin:HOST:PORT, tcpin:HOST:PORT or tcpout:HOST:PORT, repeatable; "
                        "replaces the default, PX4 SITL's pair: udpout:127.0.0.1:14550 (ground station) and "
                        "udpout:127.0.0.1:14540 (API, MAVSDK)")  # fmt: skip
    p.add_argument("--sysid", type=int_in_range(1, 254), default=1, help="MAVLink system id (default 1)")
    p.add_argument("--instance", type=int_in_range(0), default=0, metavar="N",
                   help="run as instance N: system id + N, every port + 10 N")  # fmt: skip
    p.add_argument("--speedup", type=_speedup, default=1.0, metavar="X|max", help="1 real time, N faster, max lockstep")
    p.add_argument("--duration", type=positive_float, default=None, metavar="S", help="simulated seconds, then exit")
    p.add_argument("--params", type=_params_file, default=None, metavar="FILE",
                   help="parameter file: loaded, changes saved (default: the instance's file in the state directory)")
    p.add_argument("--state-dir", type=creatable_dir, default=None, metavar="DIR",
                   help="where each instance keeps its parameters, DIR/instance-N/params.toml "
                        "(default $XDG_STATE_HOME/quadpilot, else ~/.local/state/quadpilot)")
    p.add_argument("--wipe-params", action="store_true",
                   help="start from the default parameters and overwrite the stored ones (ArduPilot SITL's -w)")
    p.add_argument("--log-dir", type=creatable_dir, default=None, metavar="DIR", help="write a .tlog and a flight log here")
    p.add_argument("--log-format", choices=("parquet", "csv", "ulog"), default="parquet",
                   help="the flight log's format (default parquet; NED, units in the column names; ulog: "
                        "PX4's ULog, .ulg)")  # fmt: skip
    p.add_argument("--home", type=_home, default=(47.397742, 8.545594, 488.0), metavar="LAT,LON,ALT",
                   help="geodetic position of the start point (ground altitude AMSL)")  # fmt: skip
    sensors = p.add_mutually_exclusive_group()
    sensors.add_argument("--position-sensor", dest="position_sensor", action="store_true", default=True,
                         help="fit the position sensor, as every SITL has GPS (the default; accepted for old scripts)")  # fmt: skip
    sensors.add_argument("--no-position-sensor", dest="position_sensor", action="store_false",
                         help="leave out the position sensor: altitude modes, no missions")  # fmt: skip
    sensors.add_argument("--paper-sensors", action="store_true",
                         help="the paper's electronics only (IMU, ultrasonic): no position sensor, no barometer")  # fmt: skip
    p.add_argument("--no-barometer", dest="barometer", action="store_false",
                   help="leave out the barometer every SITL has (--paper-sensors leaves it out too)")  # fmt: skip
    p.add_argument("--radio-loss", type=probability, default=0.0, metavar="P", help="packet loss each way, 0..1")
    p.add_argument("--radio-latency", type=non_negative_float, default=0.0, metavar="MS", help="one-way latency, ms")
    p.add_argument(
        "--radio-baud", type=int_in_range(0), default=0, metavar="N", help="radio bandwidth in baud (0 = unlimited)"
    )
    p.add_argument("--identity", choices=("px4", "generic"), default="px4",
                   help="HEARTBEAT autopilot type; custom_mode keeps PX4's layout (what MAVSDK decodes for both)")  # fmt: skip
    p.add_argument("--signing-key", type=readable_file, default=None, metavar="FILE",
                   help="MAVLink 2 signing key (32 raw bytes or 64 hex characters, chmod 600): sign everything "
                        "sent, act only on signed input")  # fmt: skip
    p.add_argument("--fault", action="append", type=_fault, default=[], metavar="NAME=VALUE@T",
                   help="set parameter NAME (e.g. SIM_SONAR_FAIL) to VALUE at simulated time T s; repeatable")  # fmt: skip
    p.add_argument("--seed", type=int_in_range(0), default=0, help="random seed, >= 0 (default 0)")
    p.add_argument("-v", "--verbose", action="store_true")
    return p


def cmd_autopilot(args, on_runner=None) -> int:
    """Run ``quad-autopilot`` from its parsed options; ``on_runner(runner)`` is told the `Runner` once it starts.

    The hook lets a caller that runs this in a thread of its own (the tests' in-process autopilot) stop it
    through `Runner.stop`; the command itself passes none.
    """
    import asyncio
    import logging
    import time as _time

    import numpy as np

    from autopilot.sitl.flight_log import SUFFIXES as LOG_SUFFIXES, FlightLog
    from autopilot.wire.link import Link
    from autopilot.wire.urls import offset_url
    from sim.radio import Radio
    from autopilot.sitl.loop import Runner
    from autopilot.mavlink.params import ParamFileError
    from autopilot.sitl.tlog import TlogWriter, sim_epoch_clock
    from autopilot.autopilot import AutopilotOptions
    from autopilot.sitl.simulated_vehicle import SimulatedVehicle, SimulatorOptions

    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")  # fmt: skip
    from autopilot.wire.signing import SigningKeyError, signing_key_option

    try:
        signing_key = signing_key_option(args.signing_key)
    except SigningKeyError as err:
        raise CliError(str(err)) from None
    vehicle = _vehicle(args.vehicle)
    ratio = args.plant_rate / args.rate
    if abs(ratio - round(ratio)) > 1e-9:
        raise CliError(f"--rate: the plant rate ({args.plant_rate:g} Hz) must be a whole multiple of it")
    sysid = args.sysid + args.instance
    if sysid > 254:
        raise CliError(f"--instance: system id {sysid} exceeds 254")
    urls = args.mavlink or list(DEFAULT_LINKS)
    try:
        urls = [offset_url(u, args.instance) for u in urls]
    except ValueError as err:
        raise CliError(f"--mavlink: {err}") from None
    for text in _link_warnings(urls, signing_key is not None):
        print(f"quad-autopilot: {text}", file=sys.stderr, flush=True)
    params_file, stored = args.params, False
    if params_file is None:
        from autopilot.sitl.state_dir import default_state_dir, instance_params_path

        params_file = instance_params_path(args.state_dir or default_state_dir(), args.instance)
        stored = True
    options = AutopilotOptions(controller=args.controller, estimator=args.estimator, rate_hz=args.rate,
                               system_id=sysid, home=args.home, position_sensor=fitted_sensors(args)["position_sensor"],
                               barometer=fitted_sensors(args)["barometer"],
                               params_file=params_file, params_skip_bad=stored,
                               wipe_params=args.wipe_params, identity=args.identity,
                               signing_key=signing_key)  # fmt: skip
    simulator = SimulatorOptions(seed=args.seed, plant_rate_hz=args.plant_rate, faults=tuple(args.fault))
    from autopilot.sitl.warmup import compile_cold_cache_side_by_side, compile_notice, warm_up

    from autopilot.param_file import StoredParameters
    from autopilot.sitl.simulated_vehicle import check_fault_schedule

    def built(make):
        try:
            return make()
        except ParamFileError as err:
            raise CliError(f"--params: {err}") from None
        except ValueError as err:  # a bad --fault (unknown parameter, value out of range) names NAME=VALUE@T
            if str(err).startswith("estimator: "):
                raise CliError(f"--{err}") from None
            is_fault = any(str(err).startswith(f"{name}=") for _, name, _ in args.fault)
            raise CliError(f"--fault: {err}" if is_fault else str(err)) from None

    # every check of the options first (cheap): a bad value is one line, never after "compiling ..."
    built(lambda: (StoredParameters(options), check_fault_schedule(simulator.faults)))
    # every kernel a flight can reach, compiled now (a cold cache: minutes), not once the link is up
    with compile_notice(lambda text: print(f"quad-autopilot: {text}", file=sys.stderr, flush=True)) as watch:
        compile_cold_cache_side_by_side(watch)  # two processes at once where there are two cores
        simulated = built(lambda: SimulatedVehicle(vehicle, options, simulator=simulator))
        warm_up(vehicle)
    radio = None
    if args.radio_loss or args.radio_latency or args.radio_baud:
        radio = Radio(args.radio_loss, args.radio_latency / 1000.0, args.radio_baud or None,
                      np.random.default_rng(args.seed + 1))  # fmt: skip
    tlog = flight_log = log_store = None
    if args.log_dir is not None:
        stamp = _time.strftime("%Y%m%d-%H%M%S")
        try:
            args.log_dir.mkdir(parents=True, exist_ok=True)
            # record timestamps follow simulated time, as every MAVLink timestamp does
            tlog = TlogWriter(args.log_dir / f"quadpilot-{stamp}.tlog",
                              clock_us=sim_epoch_clock(lambda: simulated.time_s))  # fmt: skip
            name = f"quadpilot-{stamp}{LOG_SUFFIXES[args.log_format]}"
            flight_log = FlightLog(args.log_dir / name, args.log_format,
                                   origin_m=simulated.autopilot.protocol.origin_m)  # fmt: skip
        except OSError as err:
            if tlog is not None:
                tlog.close()
            raise CliError(f"--log-dir: {args.log_dir}: {err.strerror or err}") from None
        from autopilot.sitl.flight_log_store import FlightLogStore

        # the log protocol serves the flight logs of --log-dir (PX4 SITL: its .ulg files)
        log_store = FlightLogStore(args.log_dir, live=flight_log)
        simulated.autopilot.protocol.logs.store = log_store

    async def main() -> None:
        try:
            link = Link(urls, radio=radio)
        except ValueError as err:
            raise CliError(f"--mavlink: {err}") from None
        async with link:
            runner = Runner(simulated, link, args.speedup, args.duration, tlog, flight_log)
            if on_runner is not None:
                on_runner(runner)
            simulated.radio_fields = radio.radio_status_fields() if radio else {}
            print(f"quad-autopilot: system {sysid}, {args.controller.upper()} at {args.rate:g} Hz "
                  f"(estimator {simulated.autopilot.onboard.estimator_name}), MAVLink on {', '.join(urls)}{', signed' if signing_key else ''}; parameters in {params_file}"
                  f"{' (wiped to defaults)' if args.wipe_params else ''}", file=sys.stderr, flush=True)  # fmt: skip
            await runner.run()
            print(f"quad-autopilot: {_run_summary(simulated.autopilot, runner.wall_s)}", file=sys.stderr, flush=True)

    try:
        asyncio.run(main())
    except OSError as err:
        raise CliError(f"--mavlink: {err}") from None
    finally:
        if tlog is not None:
            tlog.close()
        if log_store is not None:
            log_store.close()
    return 0


def _run_summary(autopilot, wall_s: float) -> str:
    """What the run did, for the log: simulated against wall time, and how the pacing went."""
    n = max(autopilot.samples, 1)
    rtf = autopilot.time_s / wall_s if wall_s > 0 else math.inf
    return (f"stopped after {autopilot.time_s:.1f} s simulated in {wall_s:.1f} s ({rtf:.1f}x real time), "
            f"{autopilot.samples} samples, {autopilot.deadline_misses} deadline misses "
            f"({100 * autopilot.deadline_misses / n:.2f} %), {autopilot.schedule_slip_s:.2f} s of schedule slip")


def quad_autopilot_main(argv=None) -> int:
    """Entry point of ``quad-autopilot``."""
    parser = build_quad_autopilot_parser()
    parser.set_defaults(func=cmd_autopilot)
    return _run(parser, argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(quad_sim_main())
