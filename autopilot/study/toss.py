"""``quad-study toss``: hovering under random tosses of growing magnitude; the largest each controller survives.

A *toss* is the vehicle's own impulsive disturbance (its ``[environment]``
figures: a torque pulse in body axes and a force pulse in K0, each of fixed
magnitude and length; 0.05 N m and 0.5 N for 50 ms on the default vehicle).
A trial hovers at ``alt0_m`` for ``duration_s`` and takes ``tosses_per_trial``
tosses at random times in the first half of the flight, each with random
torque and force directions (uniform on the sphere) and both magnitudes
multiplied by the grid's *scale*.  Repeat ``r`` draws its times and
directions from its own seed (:func:`autopilot.study.trials.trial_seed`,
stream 1), the same at every scale and for every controller, so the scale
alone grows.  A trial survives when the flight meets
:data:`autopilot.sitl.headless.CRITERION` (settled by the end, never touching the
ground); the largest survived scale is the largest with every trial at it and
below surviving.  The roll-rate kick of a toss is ``scale * torque * length /
J_xx``, for a torque about the roll axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.sitl.headless import CRITERION, FlightCase, fly_traced
from sim.environment import Toss
from sim.euler_model import EulerModelParams
from sim.params import Vehicle

from . import report
from .base import Study
from .roa import check_controllers, flight_controller
from .settings import FlightSettings
from .stats import format_share, share
from .trials import Trial, trial_seed

FIRST_TOSS_S = 0.5  # the estimator and controller hold hover before the first toss


@dataclass(frozen=True)
class TossParams:
    controllers: tuple[str, ...] = ("lqg", "sdre")
    scales: tuple[float, ...] = tuple(float(s) for s in range(0, 13))
    tosses_per_trial: int = 1
    estimator: str = "kalman"
    flight: FlightSettings = FlightSettings(trials_per_point=5, duration_s=6.0)

    def __post_init__(self):
        check_controllers(self.controllers, self.estimator)
        if not self.scales or min(self.scales) < 0:
            raise ValueError(f"--scales: need at least one scale, each >= 0, got {self.scales}")
        if self.flight.trials_per_point < 1:
            raise ValueError(f"--trials-per-point: must be >= 1, got {self.flight.trials_per_point}")
        if self.tosses_per_trial < 1:
            raise ValueError(f"--tosses-per-trial: must be >= 1, got {self.tosses_per_trial}")
        if self.flight.duration_s / 2 <= FIRST_TOSS_S:
            raise ValueError(f"--duration: must exceed {2 * FIRST_TOSS_S:g} s (tosses come in the first half)")


def toss_pattern(
    base_seed: int, repeat: int, count: int, duration_s: float
) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Repeat ``repeat``'s tosses: ``(time_s, unit torque direction, unit force direction)``, sorted by time."""
    rng = np.random.default_rng(trial_seed(base_seed, repeat, stream=1))
    times = np.sort(rng.uniform(FIRST_TOSS_S, duration_s / 2, count))
    out = []
    for t in times:
        d = rng.standard_normal(6)
        out.append((float(t), d[:3] / np.linalg.norm(d[:3]), d[3:] / np.linalg.norm(d[3:])))
    return out


class TossStudy(Study):
    name = "toss"
    p: TossParams

    def __init__(self, params: TossParams, vehicle: Vehicle):
        super().__init__(params, vehicle)
        env = vehicle.environment
        self.torque0_n_m = env.toss_torque_n_m
        self.force0_n = env.toss_force_n
        self.length_s = env.toss_duration_s
        self.jxx = EulerModelParams.from_vehicle(vehicle).jxx_kg_m2

    def units(self, scale: float) -> dict:
        return {"torque_n_m": scale * self.torque0_n_m, "force_n": scale * self.force0_n,
                "roll_rate_kick_rad_s": scale * self.torque0_n_m * self.length_s / self.jxx}  # fmt: skip

    def tosses(self, scale: float, repeat: int) -> tuple[Toss, ...]:
        p = self.p
        return tuple(
            Toss(time_s=t, torque_n_m=tuple(float(x) for x in scale * self.torque0_n_m * dm),
                 force_n=tuple(float(x) for x in scale * self.force0_n * df), duration_s=self.length_s)
            for t, dm, df in toss_pattern(p.flight.seed, repeat, p.tosses_per_trial, p.flight.duration_s)
        )  # fmt: skip

    def cases(self):
        p = self.p
        for c in p.controllers:
            ctrl, est = flight_controller(c, p.estimator)
            for scale in p.scales:
                for r in range(p.flight.trials_per_point):
                    case = FlightCase(controller=ctrl, estimator=est, alt0_m=p.flight.alt0_m, duration_s=p.flight.duration_s,
                                      control_rate_hz=p.flight.control_rate_hz, plant_rate_hz=p.flight.plant_rate_hz,
                                      seed=trial_seed(p.flight.seed, r), tosses=self.tosses(scale, r))  # fmt: skip
                    yield {"controller": c, "scale": scale, "repeat": r}, case

    def summarise(self, plan: list[Trial], results: dict) -> dict:
        groups: dict[str, list[tuple[Trial, dict]]] = {}
        for t in plan:
            if t.trial_id in results:
                groups.setdefault(t.coords["controller"], []).append((t, results[t.trial_id]))
        rows = []
        for controller, items in groups.items():
            curve = []
            limit, first_failure, all_ok = None, None, True
            for scale in sorted({t.coords["scale"] for t, _ in items}):
                at = [(t, r) for t, r in items if t.coords["scale"] == scale]
                ok = [(t, r) for t, r in at if r["recovered"]]
                after = [max(0.0, r["settle_time_s"] - t.case.tosses[-1].time_s) for t, r in ok
                         if r.get("settle_time_s") is not None and t.case.tosses]  # fmt: skip
                losses = [r["worst_altitude_loss_m"] for _, r in at if r.get("worst_altitude_loss_m") is not None]
                curve.append({"scale": scale, **self.units(scale), "trials": len(at), "survived": len(ok),
                              **share(len(ok), len(at)),
                              "settle_after_last_toss_s_max": max(after) if after else None,
                              "worst_altitude_loss_m": max(losses) if losses else None,
                              "touched_ground": sum(1 for _, r in at if r.get("touched_ground"))})  # fmt: skip
                if all_ok and len(ok) == len(at):
                    limit = scale
                elif all_ok:
                    all_ok, first_failure = False, scale
            rows.append({"controller": controller, "estimator": flight_controller(controller, self.p.estimator)[1],
                         "largest_survived_scale": limit,
                         "largest_survived": None if limit is None else self.units(limit),
                         "first_failure_scale": first_failure, "trials": len(items), "curve": curve})  # fmt: skip
        return {"study": "toss", "criterion": CRITERION,
                "unit_toss": {"torque_n_m": self.torque0_n_m, "force_n": self.force0_n, "duration_s": self.length_s},
                "limits": rows}  # fmt: skip

    def title(self) -> str:
        return "quad-study toss: hovering under random tosses"

    def intro(self) -> str:
        p = self.p
        return (f"Vehicle `{self.vehicle.name}`, {p.flight.control_rate_hz:g} Hz control, {p.flight.plant_rate_hz:g} Hz plant, "
                f"hover at {p.flight.alt0_m:g} m for {p.flight.duration_s:g} s, estimator `{p.estimator}` (LQR: the true state). "
                f"Each trial takes {p.tosses_per_trial} toss(es) at random times in [{FIRST_TOSS_S:g}, "
                f"{p.flight.duration_s / 2:g}] s with random directions; scale 1 is the vehicle's toss "
                f"({self.torque0_n_m:g} N m torque and {self.force0_n:g} N force for {self.length_s:g} s, a roll-rate "
                f"kick of {self.units(1.0)['roll_rate_kick_rad_s']:.3g} rad/s); {p.flight.trials_per_point} toss patterns "
                f"per scale, the same for every scale and controller. Survived: {CRITERION}.")  # fmt: skip

    def sections(self, plan, results, summary, out_dir: Path) -> list[str]:
        rows = summary["limits"]
        table = []
        for r in rows:
            u = r["largest_survived"] or {}
            table.append(
                [
                    r["controller"].upper(),
                    r["estimator"],
                    r["largest_survived_scale"],
                    u.get("torque_n_m"),
                    u.get("force_n"),
                    u.get("roll_rate_kick_rad_s"),
                    r["first_failure_scale"],
                    r["trials"],
                ]
            )
        out = ["## Largest toss survived", "",
               report.md_table(["controller", "estimator", "largest survived (× vehicle toss)", "torque (N m)",
                                "force (N)", "roll-rate kick (rad/s)", "first failure (×)", "trials"], table)]  # fmt: skip
        self._plot_success(rows, out_dir / "success_vs_toss.png")
        out += ["## Survival against the toss magnitude", "", "![survival](success_vs_toss.png)", ""]
        detail = [[r["controller"].upper(), e["scale"], e["torque_n_m"], e["roll_rate_kick_rad_s"], e["trials"],
                   format_share(e["survived"], e["trials"]), e["settle_after_last_toss_s_max"], e["worst_altitude_loss_m"], e["touched_ground"]]
                  for r in rows for e in r["curve"]]  # fmt: skip
        out += [report.md_table(["controller", "scale (×)", "torque (N m)", "roll-rate kick (rad/s)", "trials",
                                 "survived [95 % CI]", "settled after the last toss, max (s)", "worst altitude loss (m)",
                                 "touched the ground"], detail)]  # fmt: skip
        note = self._plot_trajectories(plan, results, rows, out_dir / "toss_trajectory.png")
        out += ["## A toss", "",
                "Toss pattern 0 at each controller's largest survived scale (solid) and first failure (dashed), "
                "flown again with its trace; vertical lines mark the tosses: " + note, "",
                "![toss trajectories](toss_trajectory.png)", ""]  # fmt: skip
        return out

    def _plot_success(self, rows, path):
        plt = report.figure()
        fig, ax = plt.subplots(figsize=(7, 4))
        for r in rows:
            ax.errorbar([e["scale"] for e in r["curve"]], [100 * e["success_rate"] for e in r["curve"]],
                        yerr=report.share_error_bars(r["curve"]), marker="o", capsize=3,
                        label=f"{r['controller'].upper()} ({r['estimator']})")  # fmt: skip
        ax.set_xlabel(f"toss magnitude (× {self.torque0_n_m:g} N m, {self.force0_n:g} N for {self.length_s:g} s)")
        ax.set_ylabel("trials survived (%), 95 % Wilson interval")
        ax.set_ylim(-5, 105)
        ax.grid(True, alpha=0.3)
        ax.legend()
        top = ax.secondary_xaxis("top", functions=(lambda s: s * self.torque0_n_m, lambda m: m / self.torque0_n_m))
        top.set_xlabel("toss torque (N m)")
        report.save_figure(plt, fig, path)

    def _plot_trajectories(self, plan, results, rows, path) -> str:
        plt = report.figure()
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        checked, mismatched = 0, []
        for i, r in enumerate(rows):
            for scale, style in ((r["largest_survived_scale"], "-"), (r["first_failure_scale"], "--")):
                t = next((t for t in plan if t.coords["controller"] == r["controller"] and t.coords["scale"] == scale
                          and t.coords["repeat"] == 0), None)  # fmt: skip
                if scale is None or t is None:
                    continue
                res, trace = fly_traced(t.case, self.vehicle)
                checked += 1
                if res.recovered != results[t.trial_id]["recovered"]:
                    mismatched.append(t.trial_id)
                tt = trace.time_s - trace.time_s[0]
                tilt = np.degrees(np.maximum(np.abs(trace.true_x[:, 6]), np.abs(trace.true_x[:, 7])))
                a1.plot(
                    tt,
                    tilt,
                    style,
                    color=f"C{i}",
                    label=f"{r['controller'].upper()} ×{scale:g} ({'survived' if res.recovered else 'not'})",
                )
                a2.plot(tt, trace.true_x[:, 2], style, color=f"C{i}")
                for toss in t.case.tosses:
                    a1.axvline(toss.time_s, color=f"C{i}", lw=0.5, ls=style)
        report.finish_recovery_axes(a1, a2, self.p.flight.alt0_m, "true tilt (deg)")
        report.save_figure(plt, fig, path)
        if mismatched:
            return f"**{len(mismatched)} of {checked} re-flown trials disagree with the sweep**."
        return f"all {checked} agree with the sweep's verdicts."

    def text(self, summary) -> str:
        lines = ["largest toss survived (every trial at it and below):"]
        for r in summary["limits"]:
            s = r["largest_survived_scale"]
            u = r["largest_survived"]
            lines.append(f"  {r['controller'].upper():5s} ({r['estimator']}): " + (
                "none" if s is None else f"x{s:g} = {u['torque_n_m']:.3g} N m, {u['force_n']:.3g} N "
                f"({u['roll_rate_kick_rad_s']:.3g} rad/s roll-rate kick)"))  # fmt: skip
        return "\n".join(lines)

    def resolved_options(self) -> list[str]:
        p = self.p
        return ["--controller", ",".join(p.controllers), "--scales", ",".join(f"{s:g}" for s in p.scales),
                "--trials-per-point", str(p.flight.trials_per_point), "--tosses-per-trial", str(p.tosses_per_trial),
                "--seed", str(p.flight.seed), "--estimator", p.estimator, "--duration", f"{p.flight.duration_s:g}",
                "--alt0", f"{p.flight.alt0_m:g}", "--rate", f"{p.flight.control_rate_hz:g}",
                "--plant-rate", f"{p.flight.plant_rate_hz:g}"]  # fmt: skip
