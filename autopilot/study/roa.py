"""``quad-study roa``: the region of attraction, swept over initial roll, pitch or total tilt and body rate.

Each trial is a ``quad-sim fly`` flight (:func:`autopilot.sitl.headless.fly`): the
vehicle starts in the air at ``alt0_m`` with the grid point's attitude and
body rates, with the full sensor and estimator chain unless the estimator is
``truth``, the estimators on the true state or off it
(``estimator_starts``, :mod:`autopilot.sitl.estimator_start`), and is judged
by the recovery criterion with the study's tolerances
(:func:`autopilot.sitl.headless.criterion`).  Repeats of a grid point differ
by their seed (sensor noise).

Axes: ``roll``, ``pitch``; ``tilt``, a total tilt ``A`` with roll and pitch
equal (``cos roll cos pitch = cos A``, yaw 0, ``A`` within [0, 90] deg); and
``roll+pitch``, the roll × pitch map.  The *tilt* of a start is its total
tilt ``arccos(cos roll cos pitch)`` (``|roll|`` on the roll axis, ``|pitch|``
on the pitch axis), the angle between the body's z axis and the vertical.

Per controller, estimator start and initial rate the study reports the
*largest recovered tilt*: the largest tilt ``A`` such that every trial with
a tilt of at most ``A`` recovered, the first tilt with a failure, the
success rate against the tilt with its Wilson interval, settle times, and
the worst altitude loss of the recovered flights.

Initial body rates (``rates_rad_s``) turn the vehicle further away from
level when positive, towards it when negative: ``p = rate sgn(roll)`` when
roll is swept, ``q = rate sgn(pitch)`` when pitch is, both for the map,
``p = q = rate / sqrt(2)`` for the tilt axis (a rate of magnitude ``rate``
about the tilt's axis), ``sgn(0) = +1``.  With more than one rate the
report has the phase portrait: each start's initial angle and rate,
recovered or not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from autopilot.sitl.estimator_start import parse_estimator_start
from autopilot.sitl.headless import FlightCase, fly_traced

from . import conditions, report, roa_plots
from .base import Study
from .roa_plots import start_of as _start
from .settings import FlightSettings, RecoverySettings
from .stats import format_share, share
from .trials import Trial, trial_seed

AXES = ("roll", "pitch", "tilt", "roll+pitch")
CONTROLLERS = ("lqg", "sdre", "lqr", "lqg-tc", "lqr-tc", "se3")
ESTIMATORS = ("kalman", "ekf", "paper", "truth")  # the common ones; any spec of autopilot.estimation.options


def check_estimator(estimator: str, truth: bool = True) -> None:
    """Refuse, naming ``--estimator``, a name that is neither ``truth`` (when allowed) nor a valid spec."""
    from autopilot.onboard import estimator_options

    if not isinstance(estimator, str) or (estimator.strip().lower() == "truth" and not truth):
        raise ValueError(f"--estimator: must be a spec (kalman, paper, default-gate, ...), got {estimator!r}")
    try:
        estimator_options(estimator)
    except ValueError as err:
        raise ValueError(f"--estimator: {str(err).removeprefix('estimator: ')}") from None


def flight_controller(controller: str, estimator: str) -> tuple[str, str]:
    """``(FlightCase.controller, FlightCase.estimator)`` of a study's controller name.

    ``lqg``, ``sdre`` and ``se3`` (Lee et al.'s geometric controller) fly on ``estimator``; ``lqr`` is the LQR
    on the true state; ``-tc``: the LQR/LQG with the SDRE's tilt-compensated collective.
    """
    if controller in ("lqr", "lqr-tc"):
        return controller, "truth"
    if controller in ("lqg", "lqg-tc") and estimator.strip().lower() == "truth":
        raise ValueError(f"--estimator: truth turns {controller} into the LQR on the true state; ask for "
                         f"--controller {controller.replace('lqg', 'lqr')}")  # fmt: skip
    return controller, estimator


def check_controllers(controllers: tuple[str, ...], estimator: str) -> None:
    """Refuse, naming the option, study controllers or an estimator that cannot fly (the studies' common check)."""
    for c in controllers:
        if c not in CONTROLLERS:
            raise ValueError(f"--controller: unknown {c!r} (choose from {', '.join(CONTROLLERS)})")
    if not controllers:
        raise ValueError("--controller: at least one")
    check_estimator(estimator)
    for c in controllers:
        flight_controller(c, estimator)


@dataclass(frozen=True)
class RoaParams:
    controllers: tuple[str, ...] = ("lqg", "sdre")
    axis: str = "roll"
    angles_deg: tuple[float, ...] = tuple(float(a) for a in range(0, 91, 5))
    rates_rad_s: tuple[float, ...] = (0.0,)
    estimator: str = "kalman"
    flight: FlightSettings = FlightSettings()
    recovery: RecoverySettings = RecoverySettings()
    plant_errors: tuple[str, ...] = ("none",)  # the plant's error from the model, one sweep each (sim.plant_error)
    winds_m_s: tuple[float, ...] = (0.0,)  # mean wind from the south, one sweep each

    def __post_init__(self):
        if self.axis not in AXES:
            raise ValueError(f"--axis: must be one of {', '.join(AXES)}, got {self.axis!r}")
        check_controllers(self.controllers, self.estimator)
        if not self.angles_deg or any(abs(a) > 180 for a in self.angles_deg):
            raise ValueError(f"--angles: need at least one angle, each within [-180, 180] deg, got {self.angles_deg}")
        if self.axis == "tilt" and any(not 0 <= a <= 90 for a in self.angles_deg):
            raise ValueError(f"--angles: a total tilt lies within [0, 90] deg, got {self.angles_deg}")
        if self.flight.trials_per_point < 1:
            raise ValueError(f"--trials-per-point: must be >= 1, got {self.flight.trials_per_point}")
        starts = []
        for text in self.recovery.estimator_starts:
            try:
                starts.append(parse_estimator_start(text).spec())
            except ValueError as err:
                raise ValueError(f"--estimator-start: {str(err).removeprefix('estimator_start: ')}") from None
        if not starts:
            raise ValueError("--estimator-start: at least one")
        if any(s != "truth" for s in starts) and self.estimator.strip().lower() == "truth":
            raise ValueError("--estimator-start: the true-state estimator has no starting error")
        object.__setattr__(self, "recovery", replace(self.recovery, estimator_starts=tuple(dict.fromkeys(starts))))
        errors, winds = conditions.check_conditions(self.plant_errors, self.winds_m_s)
        object.__setattr__(self, "plant_errors", errors)
        object.__setattr__(self, "winds_m_s", winds)
        for name, option in (("attitude_tolerance_deg", "--tolerance-deg"), ("yaw_tolerance_deg",
                             "--yaw-tolerance-deg"), ("altitude_tolerance_m", "--altitude-tolerance-m")):  # fmt: skip
            v = getattr(self.recovery, name)
            if not (math.isfinite(v) and v > 0) or (name != "altitude_tolerance_m" and v > 180):
                raise ValueError(f"{option}: must be > 0" + ("" if name == "altitude_tolerance_m" else
                                 " and <= 180 deg") + f", got {v!r}")  # fmt: skip

    @property
    def criterion(self) -> str:
        return self.recovery.criterion


def _sgn(a: float) -> float:
    return -1.0 if a < 0 else 1.0


def total_tilt_deg(roll_deg: float, pitch_deg: float) -> float:
    """The angle between the body's z axis and the vertical, deg: ``arccos(cos roll cos pitch)``."""
    if pitch_deg == 0.0:
        return abs(roll_deg)  # exactly, not through arccos's rounding
    if roll_deg == 0.0:
        return abs(pitch_deg)
    c = math.cos(math.radians(roll_deg)) * math.cos(math.radians(pitch_deg))
    return round(math.degrees(math.acos(max(-1.0, min(1.0, c)))), 9)


def tilt_components_deg(tilt_deg: float) -> float:
    """The equal roll and pitch, deg, whose total tilt is ``tilt_deg`` (within [0, 90]): ``arccos(sqrt(cos A))``."""
    return math.degrees(math.acos(math.sqrt(max(0.0, math.cos(math.radians(tilt_deg))))))


def _tilt(p: dict) -> float:
    if "tilt0_deg" in p:
        return p["tilt0_deg"]
    return total_tilt_deg(p["roll0_deg"], p["pitch0_deg"])




class RoaStudy(Study):
    name = "roa"
    p: RoaParams

    def grid(self) -> list[tuple[float, float]]:
        a = self.p.angles_deg
        if self.p.axis == "roll":
            return [(x, 0.0) for x in a]
        if self.p.axis == "pitch":
            return [(0.0, x) for x in a]
        if self.p.axis == "tilt":
            return [(tilt_components_deg(x), tilt_components_deg(x)) for x in a]
        return [(r, q) for q in a for r in a]

    def case(self, controller: str, roll: float, pitch: float, rate: float, repeat: int, estimator_start: str = "truth",
             condition: tuple[str, float] = conditions.NOMINAL) -> FlightCase:  # fmt: skip
        p = self.p
        ctrl, est = flight_controller(controller, p.estimator)
        if p.axis == "tilt":
            prate = qrate = rate / math.sqrt(2.0)
        else:
            prate = rate * _sgn(roll) if p.axis in ("roll", "roll+pitch") else 0.0
            qrate = rate * _sgn(pitch) if p.axis in ("pitch", "roll+pitch") else 0.0
        return FlightCase(controller=ctrl, estimator=est, roll0_deg=roll, pitch0_deg=pitch,
                          rates0_rad_s=(prate, qrate, 0.0), alt0_m=p.flight.alt0_m, duration_s=p.flight.duration_s,
                          control_rate_hz=p.flight.control_rate_hz, plant_rate_hz=p.flight.plant_rate_hz,
                          seed=trial_seed(p.flight.seed, repeat), estimator_start=estimator_start,
                          attitude_tolerance_deg=p.recovery.attitude_tolerance_deg, yaw_tolerance_deg=p.recovery.yaw_tolerance_deg,
                          altitude_tolerance_m=p.recovery.altitude_tolerance_m, plant_error=condition[0],
                          wind_m_s=condition[1])  # fmt: skip

    def starts(self, controller: str) -> tuple[str, ...]:
        """The estimator starts ``controller`` flies: all of them on an estimate, only ``truth`` on the true state."""
        if flight_controller(controller, self.p.estimator)[1].strip().lower() == "truth":
            return ("truth",)
        return self.p.recovery.estimator_starts

    def cases(self):
        tilts = self.p.angles_deg if self.p.axis == "tilt" else None
        for condition in self.conditions():
            for c in self.p.controllers:
                for start in self.starts(c):
                    for rate in self.p.rates_rad_s:
                        for i, (roll, pitch) in enumerate(self.grid()):
                            for r in range(self.p.flight.trials_per_point):
                                point = {"controller": c, "rate_rad_s": rate, "roll0_deg": roll,
                                         "pitch0_deg": pitch, "repeat": r}  # fmt: skip
                                if tilts is not None:
                                    point["tilt0_deg"] = tilts[i]
                                if start != "truth":  # truth is left out: the trial ids of earlier stores hold
                                    point["estimator_start"] = start
                                point.update(conditions.condition_point(*condition))  # likewise the nominal one
                                yield point, self.case(c, roll, pitch, rate, r, start, condition)

    def conditions(self) -> list[tuple[str, float]]:
        """Every (plant error, wind) the sweep is flown in."""
        return [(e, w) for e in self.p.plant_errors for w in self.p.winds_m_s]

    def _conditions_swept(self) -> bool:
        return self.conditions() != [conditions.NOMINAL]

    # ------------------------------------------------------------ summary
    def summarise(self, plan: list[Trial], results: dict) -> dict:
        groups: dict[tuple, list[tuple[Trial, dict]]] = {}
        for t in plan:
            if t.trial_id in results:
                c = t.coords
                key = (c["controller"], _start(c), c["rate_rad_s"], conditions.condition_of(c))
                groups.setdefault(key, []).append((t, results[t.trial_id]))
        rows = []
        for (controller, start, rate, condition), items in groups.items():
            levels = sorted({_tilt(t.coords) for t, _ in items})
            curve = []
            limit, first_failure, all_ok = None, None, True
            for level in levels:
                at = [r for t, r in items if _tilt(t.coords) == level]
                ok = [r for r in at if r["recovered"]]
                settles = [r["settle_time_s"] for r in ok if r.get("settle_time_s") is not None]
                losses = [r["worst_altitude_loss_m"] for r in ok if r.get("worst_altitude_loss_m") is not None]
                curve.append({
                    "angle_deg": level, "trials": len(at), "recovered": len(ok),
                    **share(len(ok), len(at)),
                    "settle_time_s_median": float(np.median(settles)) if settles else None,
                    "settle_time_s_max": max(settles) if settles else None,
                    "worst_altitude_loss_m": max(losses) if losses else None,
                    "fallbacks": sum(r.get("fallbacks") or 0 for r in at),
                    "errors": sum(1 for r in at if "error" in r),
                })  # fmt: skip
                if all_ok and len(ok) == len(at):
                    limit = level
                elif all_ok:
                    all_ok, first_failure = False, level
            upto = [e for e in curve if limit is not None and e["angle_deg"] <= limit]
            rows.append({
                "controller": controller,
                "estimator": flight_controller(controller, self.p.estimator)[1],
                "estimator_start": start,
                "rate_rad_s": rate,
                **conditions.summary_fields(*condition),
                "largest_recovered_deg": limit,
                "first_failure_deg": first_failure,
                "settle_time_s_at_limit_max": upto[-1]["settle_time_s_max"] if upto else None,
                "worst_altitude_loss_m_to_limit": max((e["worst_altitude_loss_m"] or 0.0 for e in upto), default=None),
                "trials": len(items),
                "curve": curve,
            })  # fmt: skip
        return {"study": "roa", "axis": self.p.axis, "criterion": self.p.criterion,
                "tolerances": {"attitude_deg": self.p.recovery.attitude_tolerance_deg, "yaw_deg": self.p.recovery.yaw_tolerance_deg,
                               "altitude_m": self.p.recovery.altitude_tolerance_m},
                "limit_definition": self._limit_definition(),
                "model": "the vehicle as loaded: the estimator and controllers are designed on it in every "
                         "condition; a plant error changes only the simulated plant",
                "plant_errors": list(self.p.plant_errors), "winds_m_s": list(self.p.winds_m_s),
                "limits": rows}  # fmt: skip

    def _limit_definition(self) -> str:
        if self.p.axis in ("roll+pitch", "tilt"):
            return ("largest A such that every trial with a total tilt arccos(cos roll0 cos pitch0) <= A "
                    "recovered")  # fmt: skip
        return f"largest A such that every trial with |{self.p.axis}0| <= A recovered"

    # ------------------------------------------------------------ report
    def title(self) -> str:
        return f"quad-study roa: recovery from initial {self._axis_words()}"

    def _axis_words(self) -> str:
        return {"tilt": "total tilt (roll = pitch)", "roll+pitch": "roll and pitch"}.get(self.p.axis, self.p.axis)

    def _angle_label(self) -> str:
        return "initial total tilt (deg)" if self.p.axis in ("tilt", "roll+pitch") else f"initial {self.p.axis} (deg)"

    def _column(self, r: dict) -> str:
        """A limits row's column header: the controller, and its estimator start when several are swept."""
        several = len(self.p.recovery.estimator_starts) > 1 or r["estimator_start"] != "truth"
        text = r["controller"].upper() + (f", from {r['estimator_start']}" if several else "")
        if self._conditions_swept():
            text += f", {conditions.describe(r['plant_error'], r['wind_m_s'])}"
        return text

    def _label(self, r: dict, rates: bool = True) -> str:
        """A limits row's name: controller (estimator[, start])[, rate]."""
        text = f"{r['controller'].upper()} ({r['estimator']}"
        if len(self.p.recovery.estimator_starts) > 1 or r["estimator_start"] != "truth":
            text += f", start {r['estimator_start']}"
        if self._conditions_swept():
            text += f", {conditions.describe(r['plant_error'], r['wind_m_s'])}"
        text += ")"
        if rates and len(self.p.rates_rad_s) > 1:
            text += f", {r['rate_rad_s']:g} rad/s"
        return text

    def intro(self) -> str:
        p = self.p
        reps = f"{p.flight.trials_per_point} trial{'s' if p.flight.trials_per_point > 1 else ''} per point (seeds differ)"
        return (f"Vehicle `{self.vehicle.name}`, {p.flight.control_rate_hz:g} Hz control, {p.flight.plant_rate_hz:g} Hz plant, "
                f"{p.flight.duration_s:g} s flights from {p.flight.alt0_m:g} m, estimator `{p.estimator}` for LQG, SDRE and SE3 "
                f"(LQR: the true state), estimators starting from "
                f"{', '.join(f'`{s}`' for s in p.recovery.estimator_starts)} (`truth`: the true state), {reps}. "
                f"Criterion: {p.criterion}. Largest recovered: {self._limit_definition()}."
                + (f" Conditions (the plant's error from the model the estimator and controllers keep, and the wind): "
                   f"{'; '.join(conditions.describe(*c) for c in self.conditions())}."
                   if self._conditions_swept() else ""))  # fmt: skip

    def sections(self, plan: list[Trial], results: dict, summary: dict, out_dir: Path) -> list[str]:
        rows = summary["limits"]
        what = "tilt" if self.p.axis in ("tilt", "roll+pitch") else self.p.axis
        swept = self._conditions_swept()  # the condition's columns only then: other reports read as before
        out = ["## Recovery limits", "",
               report.md_table(
                   ["controller", "estimator", "estimator start", *(["plant error", "wind (m/s)"] if swept else []),
                    "initial rate (rad/s)", f"largest recovered {what} (deg)", "first failure (deg)",
                    "settle time at the limit, max (s)", "worst altitude loss to the limit (m)", "trials"],
                   [[r["controller"].upper(), r["estimator"], r["estimator_start"],
                     *([r["plant_error"], r["wind_m_s"]] if swept else []), r["rate_rad_s"],
                     r["largest_recovered_deg"], r["first_failure_deg"], r["settle_time_s_at_limit_max"],
                     r["worst_altitude_loss_m_to_limit"], r["trials"]] for r in rows])]  # fmt: skip
        if swept:
            out += ["The estimator and controllers are designed on the nominal vehicle in every condition; a plant "
                    "error scales the simulated plant's mass, inertia tensor or thrust coefficient C_f by 1 + the "
                    "fraction; the wind blows from the south with turbulence of 0.2 times its speed. The phase "
                    "portrait, map and re-flown trajectories below are the first condition's "
                    f"({conditions.describe(*self.conditions()[0])}).", ""]  # fmt: skip
        shown = [t for t in plan if conditions.condition_of(t.coords) == self.conditions()[0]]
        roa_plots.success(rows, out_dir / "success_vs_angle.png", self._angle_label(), self._label)
        out += ["## Success rate against the initial angle", "", "![success rate](success_vs_angle.png)", ""]
        levels = sorted({e["angle_deg"] for r in rows for e in r["curve"]})
        for rate in sorted({r["rate_rad_s"] for r in rows}):
            these = [r for r in rows if r["rate_rad_s"] == rate]
            table = []
            for level in levels:
                cells = [level]
                for r in these:
                    e = next((e for e in r["curve"] if e["angle_deg"] == level), None)
                    cells.append("—" if e is None else format_share(e["recovered"], e["trials"]))
                table.append(cells)
            out += [f"Recovered trials, initial rate {rate:g} rad/s (share and its 95 % Wilson interval):", "",
                    report.md_table([self._angle_label().removeprefix("initial "),
                                     *(self._column(r) for r in these)], table)]  # fmt: skip
        if len(self.p.rates_rad_s) > 1 and self.p.axis != "roll+pitch":
            roa_plots.phase_portrait(self.p, shown, results, out_dir / "phase_portrait.png", self._angle_label())
            out += ["## Phase portrait", "",
                    f"Every start in the {self._angle_label().removeprefix('initial ')} × initial rate plane: "
                    "recovered (green circle) or not (red cross), repeats side by side; a positive rate turns the "
                    "vehicle further away from level.", "", "![phase portrait](phase_portrait.png)", ""]  # fmt: skip
        if self.p.axis == "roll+pitch":
            roa_plots.roll_pitch_map(self.p, shown, results, out_dir / "roa_map.png")
            out += ["## Roll × pitch map", "",
                    "Success rate per (roll, pitch) start, first initial rate and estimator start; the dashed "
                    "circles are lines of equal total tilt.", "", "![roll-pitch map](roa_map.png)", ""]  # fmt: skip
        consistency = self._plot_trajectories(shown, results, rows, out_dir / "recovery_trajectory.png")
        out += ["## A recovery", "",
                "Repeat 0 at each controller's largest recovered angle (solid) and at its first failure (dashed), "
                "flown again here with its trace: " + consistency, "",
                "![recovery trajectories](recovery_trajectory.png)", ""]  # fmt: skip
        detail = [[r["controller"].upper(), r["estimator_start"],
                   *([conditions.describe(r["plant_error"], r["wind_m_s"])] if swept else []), r["rate_rad_s"],
                   e["angle_deg"], e["trials"],
                   format_share(e["recovered"], e["trials"]),
                   e["settle_time_s_median"], e["settle_time_s_max"], e["worst_altitude_loss_m"], e["fallbacks"]]
                  for r in rows for e in r["curve"]]  # fmt: skip
        out += ["## Per angle", "",
                report.md_table(["controller", "estimator start", *(["condition"] if swept else []),
                                 "initial rate (rad/s)",
                                 self._angle_label().removeprefix("initial "), "trials", "recovered [95 % CI]",
                                 "settle median (s)", "settle max (s)", "worst altitude loss, recovered (m)",
                                 "SDRE fallbacks"], detail)]  # fmt: skip
        errors = [(t, results[t.trial_id]) for t in plan if "error" in results.get(t.trial_id, {})]
        if errors:
            out += ["## Trials that raised", "",
                    report.md_table(["trial", "point", "error"],
                                    [[t.trial_id, str(t.coords), r["error"]] for t, r in errors[:50]])]  # fmt: skip
        return out

    def _plot_trajectories(self, plan, results, rows, path: Path) -> str:
        """Fly the limit and first-failure trials of each controller again with their traces; plot them."""
        plt = report.figure()
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        checked, mismatched = 0, []
        rate0 = self.p.rates_rad_s[0]
        first = self.conditions()[0]
        for i, r in enumerate(x for x in rows if x["rate_rad_s"] == rate0 and x["estimator_start"] == "truth"
                              and (x["plant_error"], x["wind_m_s"]) == first):  # fmt: skip
            color = f"C{i}"
            for level, style in ((r["largest_recovered_deg"], "-"), (r["first_failure_deg"], "--")):
                if level is None:
                    continue
                t = self._representative(plan, r["controller"], rate0, level, r["estimator_start"])
                if t is None:
                    continue
                res, trace = fly_traced(t.case, self.vehicle)
                checked += 1
                if res.recovered != results[t.trial_id]["recovered"]:
                    mismatched.append(t.trial_id)
                tt = trace.time_s - trace.time_s[0]
                tilt = np.degrees(np.arccos(np.clip(np.cos(trace.true_x[:, 6]) * np.cos(trace.true_x[:, 7]), -1, 1)))
                label = (f"{r['controller'].upper()} from {t.coords['roll0_deg']:g}/{t.coords['pitch0_deg']:g} deg "
                         f"({'recovered' if res.recovered else 'not recovered'})")  # fmt: skip
                a1.plot(tt, tilt, style, color=color, label=label)
                a2.plot(tt, trace.true_x[:, 2], style, color=color)
        report.finish_recovery_axes(a1, a2, self.p.flight.alt0_m, "true total tilt (deg)")
        report.save_figure(plt, fig, path)
        if mismatched:
            return (
                f"**{len(mismatched)} of {checked} re-flown trials disagree with the sweep** ({', '.join(mismatched)})."
            )
        return f"all {checked} agree with the sweep's verdicts."

    def _representative(self, plan, controller, rate, level, start="truth") -> Trial | None:
        """Repeat 0 at ``level``: the diagonal point on the map, the positive angle in one dimension."""
        best = None
        for t in plan:
            c = t.coords
            if (c["controller"] != controller or c["rate_rad_s"] != rate or c["repeat"] != 0 or _tilt(c) != level
                    or _start(c) != start):  # fmt: skip
                continue
            score = (c["roll0_deg"] == c["pitch0_deg"], c["roll0_deg"] + c["pitch0_deg"] >= 0)
            if best is None or score > best[0]:
                best = (score, t)
        return None if best is None else best[1]

    def text(self, summary: dict) -> str:
        lines = [f"largest recovered initial {self._axis_words()} ({summary['limit_definition']}):"]
        for r in summary["limits"]:
            lim = r["largest_recovered_deg"]
            lines.append(f"  {self._label(r, rates=False)}, initial rate {r['rate_rad_s']:g} rad/s: "
                         f"{'none' if lim is None else f'{lim:g} deg'}"
                         + (f", first failure {r['first_failure_deg']:g} deg" if r["first_failure_deg"] is not None
                            else ", no failure in the grid"))  # fmt: skip
        return "\n".join(lines)

    def resolved_options(self) -> list[str]:
        p = self.p
        return ["--controller", ",".join(p.controllers), "--axis", p.axis,
                "--angles", ",".join(f"{a:g}" for a in p.angles_deg),
                "--rates", ",".join(f"{r:g}" for r in p.rates_rad_s),
                "--trials-per-point", str(p.flight.trials_per_point), "--seed", str(p.flight.seed), "--estimator", p.estimator,
                "--duration", f"{p.flight.duration_s:g}", "--alt0", f"{p.flight.alt0_m:g}", "--rate", f"{p.flight.control_rate_hz:g}",
                "--plant-rate", f"{p.flight.plant_rate_hz:g}", "--estimator-start", ",".join(p.recovery.estimator_starts),
                "--tolerance-deg", f"{p.recovery.attitude_tolerance_deg:g}", "--yaw-tolerance-deg", f"{p.recovery.yaw_tolerance_deg:g}",
                "--altitude-tolerance-m", f"{p.recovery.altitude_tolerance_m:g}",
                *(["--plant-error", ",".join(p.plant_errors), "--wind", ",".join(f"{w:g}" for w in p.winds_m_s)]
                  if self._conditions_swept() else [])]  # fmt: skip
