"""``quad-study``: the paper's study, reproduced and scaled (roa, toss, drift, cost).

Every study flies its trials (``quad-sim fly`` flights) on a process pool
(default: one worker per core), or on a Dask cluster with ``--dask ADDRESS``
(``--dask local``: a LocalCluster), keeps each finished trial in
``OUT/trials.jsonl`` (an interrupted study resumes where it stopped when the
same command is run again) and writes ``OUT/report.md`` with tables, PNG
plots, the raw results (``results.csv``) and the command and versions that
reproduce it.

Exit status: 0 when the study ran, 1 when some trial raised (listed in the
report), 2 on bad input (the message names the argument), 130 when
interrupted by Ctrl-C or SIGTERM (finished trials are kept).
"""

from __future__ import annotations

import os

# Small matrices at high rates: OpenBLAS threads only cost, and the pool already uses every core. Before numpy.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from autopilot.wire.argtypes import (  # noqa: E402
    Parser,
    creatable_dir,
    finite_float,
    int_in_range,
    option_message,
    positive_float,
)
from autopilot.sitl.interrupts import caused_by_interrupt  # noqa: E402
from autopilot.study import interrupts  # noqa: E402
from sim.params import ParameterError, load_vehicle  # noqa: E402

STUDIES = ("roa", "toss", "drift", "cost", "ablate")
MAX_TRIALS = 1_000_000  # a typo in a range should not queue a year of flights


class CliError(Exception):
    """Bad input on the command line: printed, exit status 2."""


# ---------------------------------------------------------------- argument parsing
def _number(text: str, option: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise CliError(f"{option}: not a number: {text!r}") from None
    if not math.isfinite(value):
        raise CliError(f"{option}: must be finite, got {text!r}")
    return value


def parse_values(text: str, option: str) -> tuple[float, ...]:
    """``START:STOP:STEP`` (STOP included when the steps reach it), ``A,B,C``, or a mix (``0:30:10,45``).

    Raises
    ------
    CliError
        Naming ``option``: a bad number, a step <= 0, START above STOP, or no value at all.
    """
    values: list[float] = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            raise CliError(f"{option}: empty item in {text!r}")
        parts = item.split(":")
        if len(parts) == 1:
            values.append(_number(parts[0], option))
            continue
        if len(parts) != 3:
            raise CliError(f"{option}: expected START:STOP:STEP, got {item!r}")
        start, stop, step = (_number(p, option) for p in parts)
        if step <= 0:
            raise CliError(f"{option}: STEP must be > 0 in {item!r}")
        if start > stop:
            raise CliError(f"{option}: START {start:g} is above STOP {stop:g} in {item!r}")
        count = int(math.floor((stop - start) / step + 1e-9)) + 1
        if count > MAX_TRIALS:
            raise CliError(f"{option}: {item!r} has {count} values")
        values.extend(round(start + k * step, 12) for k in range(count))
    out = tuple(dict.fromkeys(v + 0.0 for v in values))  # in order, once each (-0.0 is 0.0)
    return out


def _names(text: str, option: str, choices) -> tuple[str, ...]:
    names = tuple(dict.fromkeys(n.strip().lower() for n in text.split(",")))
    for n in names:
        if n not in choices:
            raise CliError(f"{option}: unknown {n!r} (choose from {', '.join(choices)})")
    return names


def _common(p: argparse.ArgumentParser, controllers: str, default_out: str) -> None:
    p.add_argument("--controller", default=controllers, metavar="A,B", help=f"comma-separated (default {controllers})")
    p.add_argument("--seed", type=int_in_range(0), default=0, help="base seed of the per-trial seeds (default 0)")
    p.add_argument("--vehicle", default="default", help="shipped vehicle name or a vehicle .toml file")
    p.add_argument("--workers", type=int_in_range(1), default=None, metavar="N",
                   help="worker processes (default: one per core; cost: 1); with --dask local, its workers")  # fmt: skip
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run on the Dask scheduler at ADDRESS (tcp://host:port), or 'local' for a LocalCluster")  # fmt: skip
    p.add_argument("--out", type=creatable_dir, default=Path(default_out), metavar="DIR",
                   help=f"report and resume store (default ./{default_out}); rerun to resume")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object (no progress bar)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _flight(p: argparse.ArgumentParser, duration: float, estimator: bool = True) -> None:
    if estimator:
        p.add_argument("--estimator", default="kalman", metavar="SPEC",
                       help="kalman = default (every addition on; default), paper (the paper's steady-state LQE, "
                            "nothing added), ekf (default+thrust_projection), a preset with switches (paper+gate, "
                            "default-gate-dz) or truth")  # fmt: skip
    p.add_argument(
        "--duration", type=positive_float, default=duration, metavar="S", help=f"flight, s (default {duration:g})"
    )
    p.add_argument("--alt0", type=positive_float, default=2.0, metavar="M", help="start altitude and setpoint, m")
    p.add_argument("--rate", type=positive_float, default=500.0, metavar="HZ", help="control rate (default 500)")
    p.add_argument("--plant-rate", type=positive_float, default=1000.0, metavar="HZ", help="plant rate (default 1000)")


def _recovery(p: argparse.ArgumentParser) -> None:
    """The options of the recovery sweep (roa, ablate): where the estimators start, the criterion's tolerances."""
    p.add_argument("--estimator-start", default="truth", metavar="SPEC[,SPEC...]",
                   help="where the estimators start, one sweep each: truth (the true state; default) or "
                        "error:KEY=VALUE[:KEY=VALUE...] with keys roll_deg, pitch_deg, yaw_deg, alt_m, vz_m_s "
                        "(offsets added to the true state), dz_m_s2 (the filter's vertical disturbance) and "
                        "gyro_bias=unlearnt; or ground[:rest_s=S][:lift_s=S][:turn_s=S] "
                        "(from rest on the ground, carried up to the toss, then thrown; :dz=zeroed sets the filter's "
                        "vertical-disturbance state to 0 at the throw)")  # fmt: skip
    p.add_argument("--tolerance-deg", type=positive_float, default=2.0, metavar="DEG",
                   help="the criterion's roll and pitch tolerance, deg (default 2)")  # fmt: skip
    p.add_argument("--yaw-tolerance-deg", type=positive_float, default=5.0, metavar="DEG",
                   help="the criterion's yaw tolerance, deg (default 5)")  # fmt: skip
    p.add_argument("--altitude-tolerance-m", type=positive_float, default=0.1, metavar="M",
                   help="the criterion's altitude tolerance, m (default 0.1)")  # fmt: skip


def _recovery_settings(args):
    from .settings import RecoverySettings

    return RecoverySettings(estimator_starts=tuple(s for s in args.estimator_start.split(",")),
                            attitude_tolerance_deg=args.tolerance_deg, yaw_tolerance_deg=args.yaw_tolerance_deg,
                            altitude_tolerance_m=args.altitude_tolerance_m)  # fmt: skip


def _flight_settings(args):
    from .settings import FlightSettings

    return FlightSettings(trials_per_point=args.trials_per_point, seed=args.seed, duration_s=args.duration,
                          alt0_m=args.alt0, control_rate_hz=args.rate, plant_rate_hz=args.plant_rate)  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="quad-study", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="study", required=True)

    roa = sub.add_parser("roa", help="region of attraction: largest initial roll/pitch recovered")
    _common(roa, "lqg,sdre", "study-roa")
    _flight(roa, 5.0)
    _recovery(roa)
    roa.add_argument("--axis", default="roll", metavar="AXIS",
                     help="roll, pitch, tilt (a total tilt, roll = pitch) or roll+pitch (a 2-D map)")  # fmt: skip
    roa.add_argument("--angles", default="0:90:5", metavar="START:STOP:STEP", help="initial angles, deg (or A,B,C)")
    roa.add_argument("--rates", default="0", metavar="LIST",
                     help="initial body rates away from level (negative: towards it), rad/s (default 0; ranges "
                          "as --angles); more than one: the report's phase portrait")  # fmt: skip
    roa.add_argument("--trials-per-point", type=int_in_range(1), default=3, metavar="N",
                     help="trials per grid point, seeds differ (default 3)")  # fmt: skip
    roa.add_argument("--plant-error", default="none", metavar="SPEC[,SPEC...]",
                     help="the simulated plant's error from the model the estimator and controllers keep, one sweep "
                          "each: none (default) or KEY=VALUE[:KEY=VALUE...] with keys mass, inertia, thrust and "
                          "signed fractions (mass=+0.2: 20 %% heavier; thrust=-0.2:inertia=+0.2)")  # fmt: skip
    roa.add_argument("--wind", default="0", metavar="M_S[,M_S...]",
                     help="mean wind from the south, m/s, with turbulence of 0.2 times it, one sweep each "
                          "(default 0; ranges as --angles)")  # fmt: skip

    toss = sub.add_parser("toss", help="hover under random tosses of growing magnitude")
    _common(toss, "lqg,sdre", "study-toss")
    _flight(toss, 6.0)
    toss.add_argument("--scales", default="0:20:1", metavar="START:STOP:STEP",
                      help="toss magnitudes, multiples of the vehicle's toss (default 0:20:1)")  # fmt: skip
    toss.add_argument("--trials-per-point", type=int_in_range(1), default=5, metavar="N",
                      help="toss patterns per magnitude (default 5)")  # fmt: skip
    toss.add_argument("--tosses-per-trial", type=int_in_range(1), default=1, metavar="N", help="default 1")

    drift = sub.add_parser("drift", help="horizontal drift in hover, with and without the position sensor")
    _common(drift, "lqg", "study-drift")
    _flight(drift, 60.0)
    drift.add_argument("--trials", type=int_in_range(1), default=4, metavar="N", help="seeds per configuration")
    drift.add_argument("--every", type=positive_float, default=0.5, metavar="S", help="drift trace interval, s")

    from .ablate_defaults import DEFAULT_ANGLES_DEG, DEFAULT_AXES, DEFAULT_TRIALS_PER_POINT

    ablate_angles = ",".join(f"{a:g}" for a in DEFAULT_ANGLES_DEG)
    ablate = sub.add_parser("ablate", help="roa's recovery sweep for each estimator variant (paper, default, ...)")
    _common(ablate, "lqg,sdre", "study-ablate")
    _flight(ablate, 5.0, estimator=False)
    ablate.add_argument("--estimators", default="paper,default,default-each,paper+each", metavar="A,B",
                        help="estimator specs (paper, default, paper+gate, default-gate-dz, ...) and the expansions "
                             "default-each (each switch of the default off in turn) and paper+each (each switch on "
                             "the paper's filter in turn); default paper,default,default-each,paper+each")  # fmt: skip
    _recovery(ablate)
    ablate.add_argument("--axes", "--axis", dest="axes", default=",".join(DEFAULT_AXES), metavar="A,B",
                        help="the sweeps' axes, one sweep each: roll, pitch, tilt (a total tilt, roll = pitch) or "
                             f"roll+pitch, as roa's --axis (default {','.join(DEFAULT_AXES)})")  # fmt: skip
    ablate.add_argument("--angles", default=ablate_angles, metavar="START:STOP:STEP",
                        help=f"initial angles on every axis, deg (default {ablate_angles})")  # fmt: skip
    ablate.add_argument("--trials-per-point", type=int_in_range(1), default=DEFAULT_TRIALS_PER_POINT, metavar="N",
                        help=f"trials per angle, seeds differ (default {DEFAULT_TRIALS_PER_POINT})")  # fmt: skip

    cost = sub.add_parser("cost", help="controller cost per sample against the control rate")
    _common(cost, "lqg,sdre,sdre-scipy", "study-cost")
    cost.add_argument("--estimator", default="kalman", metavar="SPEC",
                      help="kalman (default), paper, ekf or a preset with switches (as roa's)")  # fmt: skip
    cost.add_argument("--control-rates", default="100,200,500,1000,2000,5000,10000,20000", metavar="LIST",
                      help="control rates, Hz (ranges as in roa --angles)")  # fmt: skip
    cost.add_argument("--duration", type=positive_float, default=2.0, metavar="S", help="flight, s (default 2)")
    cost.add_argument("--roll0", type=finite_float, default=20.0, metavar="DEG", help="initial roll, deg (default 20)")
    cost.add_argument("--alt0", type=positive_float, default=2.0, metavar="M", help="start altitude, m")
    cost.add_argument("--trials-per-point", type=int_in_range(1), default=1, metavar="N", help="default 1")
    return parser


# ---------------------------------------------------------------- building the study
def make_study(args, vehicle):
    """The study object of ``args`` (raises CliError naming the bad argument)."""
    try:
        if args.study == "roa":
            from .roa import CONTROLLERS, RoaParams, RoaStudy

            params = RoaParams(controllers=_names(args.controller, "--controller", CONTROLLERS), axis=args.axis,
                               angles_deg=parse_values(args.angles, "--angles"),
                               rates_rad_s=parse_values(args.rates, "--rates"), estimator=args.estimator,
                               flight=_flight_settings(args), recovery=_recovery_settings(args),
                               plant_errors=tuple(args.plant_error.split(",")),
                               winds_m_s=parse_values(args.wind, "--wind"))  # fmt: skip
            study = RoaStudy(params, vehicle)
        elif args.study == "toss":
            from .roa import CONTROLLERS
            from .toss import TossParams, TossStudy

            params = TossParams(controllers=_names(args.controller, "--controller", CONTROLLERS),
                                scales=parse_values(args.scales, "--scales"), tosses_per_trial=args.tosses_per_trial,
                                estimator=args.estimator, flight=_flight_settings(args))  # fmt: skip
            study = TossStudy(params, vehicle)
        elif args.study == "drift":
            from .drift import DriftParams, DriftStudy
            from .roa import CONTROLLERS
            from .settings import FlightSettings

            params = DriftParams(controllers=_names(args.controller, "--controller", CONTROLLERS),
                                 trace_every_s=args.every, estimator=args.estimator,
                                 flight=FlightSettings(trials_per_point=args.trials, seed=args.seed,
                                                       duration_s=args.duration, alt0_m=args.alt0,
                                                       control_rate_hz=args.rate, plant_rate_hz=args.plant_rate))  # fmt: skip
            study = DriftStudy(params, vehicle)
        elif args.study == "ablate":
            from .ablate import CONTROLLERS, AblateParams, AblateStudy

            params = AblateParams(controllers=_names(args.controller, "--controller", CONTROLLERS),
                                  estimators=tuple(e for e in args.estimators.split(",")),
                                  axes=tuple(a for a in args.axes.split(",")),
                                  angles_deg=parse_values(args.angles, "--angles"), flight=_flight_settings(args),
                                  recovery=_recovery_settings(args))  # fmt: skip
            study = AblateStudy(params, vehicle)
        else:
            from .cost import VARIANTS, CostParams, CostStudy
            from .settings import TrialSettings

            if not math.isfinite(args.roll0) or abs(args.roll0) > 180:
                raise CliError(f"--roll0: must lie within [-180, 180] deg, got {args.roll0}")
            params = CostParams(variants=_names(args.controller, "--controller", VARIANTS),
                                control_rates_hz=parse_values(args.control_rates, "--control-rates"),
                                roll0_deg=args.roll0, estimator=args.estimator,
                                trials=TrialSettings(trials_per_point=args.trials_per_point, seed=args.seed,
                                                     duration_s=args.duration, alt0_m=args.alt0))  # fmt: skip
            study = CostStudy(params, vehicle)
        plan = study.plan()
    except ValueError as err:  # the params' and FlightCase's checks name the argument
        raise CliError(option_message(str(err), _FIELD_OPTIONS)) from None
    if len(plan) > MAX_TRIALS:
        raise CliError(f"--trials-per-point: {len(plan)} trials is more than {MAX_TRIALS}")
    return study, plan


_FIELD_OPTIONS = {"duration_s": "--duration", "alt0_m": "--alt0", "control_rate_hz": "--rate",
                  "plant_rate_hz": "--plant-rate", "roll0_deg": "--angles", "pitch0_deg": "--angles",
                  "rates0_rad_s": "--rates", "estimator_start": "--estimator-start",
                  "attitude_tolerance_deg": "--tolerance-deg", "yaw_tolerance_deg": "--yaw-tolerance-deg",
                  "altitude_tolerance_m": "--altitude-tolerance-m", "plant_error": "--plant-error",
                  "wind_m_s": "--wind"}  # fmt: skip




def make_backend(args, study_name: str):
    from .execution import Backend, default_workers

    if args.dask is None:
        workers = args.workers or (1 if study_name == "cost" else default_workers())
        return Backend("pool", workers=workers)
    if args.dask != "local" and args.workers is not None:
        raise CliError("--workers: not used with --dask ADDRESS (the cluster has its own workers)")
    return Backend("dask", workers=args.workers or default_workers(), address=args.dask)


def _resolved_argv(args, study, backend) -> list[str]:
    out = ["quad-study", args.study, *study.resolved_options(), "--vehicle", str(args.vehicle), "--out", str(args.out)]
    if backend.kind == "pool":
        out += ["--workers", str(backend.workers)]
    else:
        out += ["--dask", backend.address] + (["--workers", str(backend.workers)] if backend.address == "local" else [])
    return out


# ---------------------------------------------------------------- main
def _interrupted(args, plan, guard) -> int:
    """Say what was kept of an interrupted study; exit status 130."""
    from .store import TrialStore

    guard.stop_raising()  # another Ctrl-C now must not cut this message short
    kept = len(set(TrialStore(args.out).load()) & {t.trial_id for t in plan})
    print(f"quad-study {args.study}: interrupted; {kept} of {len(plan)} trials kept in "
          f"{args.out / 'trials.jsonl'}: run the same command again to resume", file=sys.stderr)  # fmt: skip
    return 130


def run(args, argv: list[str], guard) -> int:
    from .execution import BackendError, run_plan, run_stages
    from .report import write_report
    from .store import StoreBusyError

    try:
        vehicle = load_vehicle(args.vehicle)
    except ParameterError as err:
        raise CliError(f"--vehicle: {err}") from None
    study, plan = make_study(args, vehicle)
    backend = make_backend(args, args.study)
    if args.out.exists() and not args.out.is_dir():
        raise CliError(f"--out: {args.out} exists and is not a directory")
    show_progress = not (args.json or args.no_progress) and sys.stderr.isatty()

    def on_start(stats):
        if stats.reused and not args.json:
            print(f"quad-study {args.study}: resuming, {stats.reused} of {stats.total} trials already in "
                  f"{args.out / 'trials.jsonl'}", file=sys.stderr)  # fmt: skip

    try:
        options = dict(progress=show_progress, description=f"quad-study {args.study}", on_start=on_start)
        staged = getattr(study, "next_stage", None)
        if staged is None:
            results, stats = run_plan(plan, vehicle, backend, args.out, **options)
        else:
            results, stats = run_stages(staged, plan, vehicle, backend, args.out, **options)
            plan = [t for t in plan if t.trial_id in results]
    except StoreBusyError as err:
        raise CliError(f"--out: {err}") from None
    except BackendError as err:
        raise CliError(str(err)) from None
    except KeyboardInterrupt:
        return _interrupted(args, plan, guard)
    except Exception as err:
        if guard.count or caused_by_interrupt(err):  # a signal that surfaced as another exception
            return _interrupted(args, plan, guard)
        raise
    summary = study.summarise(plan, results)
    sections = study.sections(plan, results, summary, args.out)
    full = write_report(args.out, study.title(), study.intro(), sections, summary, plan, results, stats,
                        _resolved_argv(args, study, backend), ["quad-study", *argv])  # fmt: skip
    if args.json:
        print(json.dumps(full, indent=2))
    else:
        rate = stats.trials_per_s
        print(study.text(summary))
        print(f"{stats.total} trials ({stats.computed} flown, {stats.reused} reused) in {stats.wall_s:.1f} s"
              + (f", {rate:.1f} trials/s" if rate else "") + f" on {stats.backend}")  # fmt: skip
        print(f"report: {args.out / 'report.md'}")
    if stats.errors:
        print(f"quad-study {args.study}: {stats.errors} trials raised an error (see the report)", file=sys.stderr)
        return 1
    return 0


def main(argv=None) -> int:
    """Entry point of ``quad-study``.

    SIGINT and SIGTERM stop a study with exit status 130, its finished trials
    kept (:mod:`autopilot.study.interrupts`).  Run as the program (``argv``
    None), later signals are ignored once the exit status is known, so none
    turns the exit into a traceback.
    """
    as_program = argv is None
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)  # argparse exits 2 on its own errors, naming the argument
    with interrupts.guarding() as guard:
        try:
            code = run(args, argv, guard)
        except (CliError, ParameterError) as err:
            print(f"quad-study {args.study}: error: {err}", file=sys.stderr)
            code = 2
        except KeyboardInterrupt:  # before the study started (loading the vehicle, planning)
            guard.stop_raising()
            print(f"quad-study {args.study}: interrupted before any trial ran", file=sys.stderr)
            code = 130
        if as_program:
            guard.ignore_from_now()
        return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
