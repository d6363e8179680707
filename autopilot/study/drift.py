"""``quad-study drift``: horizontal drift while hovering, with the IMU + ultrasonic only and with the position sensor.

Each trial hovers at ``alt0_m`` for ``duration_s`` (:func:`autopilot.sitl.headless.fly_traced`):
without the position sensor in altitude mode (nothing observes the horizontal
position, so nothing holds it), with it in position mode (hold the start
point).  The trace keeps the true horizontal distance from the start point and
the estimator's horizontal error every ``trace_every_s``.  Repeats differ by
their seed (sensor noise); both sensor configurations use the same seeds.

The report gives the drift at checkpoints (median and largest over the
repeats), its growth exponent (the slope of log median drift against log time
from 2 s on: 0.5 for a random walk in position, 1.5 for one in velocity) and a
plot of drift against time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.sitl.headless import FlightCase
from sim.params import Vehicle

from . import report
from .base import Study
from .roa import check_controllers, flight_controller
from .settings import FlightSettings
from .stats import format_share, share
from .trials import Trial, trial_seed

CHECKPOINTS_S = (1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0, 120.0, 300.0, 600.0, 1800.0, 3600.0)
SENSORS = {False: "IMU + ultrasonic", True: "IMU + ultrasonic + position sensor"}


@dataclass(frozen=True)
class DriftParams:
    controllers: tuple[str, ...] = ("lqg",)
    trace_every_s: float = 0.5
    estimator: str = "kalman"
    flight: FlightSettings = FlightSettings(trials_per_point=4, duration_s=60.0)  # one point per controller

    def __post_init__(self):
        check_controllers(self.controllers, self.estimator)
        if self.flight.trials_per_point < 1:
            raise ValueError(f"--trials: must be >= 1, got {self.flight.trials_per_point}")
        if not (0 < self.trace_every_s <= self.flight.duration_s):
            raise ValueError(f"--every: must lie in (0, --duration], got {self.trace_every_s:g}")


class DriftStudy(Study):
    name = "drift"
    record = "drift"
    p: DriftParams

    def __init__(self, params: DriftParams, vehicle: Vehicle):
        super().__init__(params, vehicle)
        self.trace_every_s = params.trace_every_s

    def cases(self):
        p = self.p
        for c in p.controllers:
            ctrl, est = flight_controller(c, p.estimator)
            for position_sensor in (False, True):
                for r in range(p.flight.trials_per_point):
                    case = FlightCase(controller=ctrl, estimator=est, alt0_m=p.flight.alt0_m, duration_s=p.flight.duration_s,
                                      control_rate_hz=p.flight.control_rate_hz, plant_rate_hz=p.flight.plant_rate_hz,
                                      position_sensor=position_sensor, seed=trial_seed(p.flight.seed, r))  # fmt: skip
                    yield {"controller": c, "position_sensor": position_sensor, "repeat": r}, case

    def checkpoints(self) -> list[float]:
        cps = [t for t in CHECKPOINTS_S if t < self.p.flight.duration_s - 1e-9]
        return [*cps, self.p.flight.duration_s]

    def summarise(self, plan: list[Trial], results: dict) -> dict:
        groups: dict[tuple, list[dict]] = {}
        for t in plan:
            r = results.get(t.trial_id)
            if r is not None and "trace" in r:
                groups.setdefault((t.coords["controller"], t.coords["position_sensor"]), []).append(r)
        rows = []
        for (controller, ps), items in groups.items():
            t = np.asarray(items[0]["trace"]["time_s"])
            drift = np.array([r["trace"]["drift_m"] for r in items])  # (repeats, samples)
            median = np.median(drift, axis=0)
            at = []
            for cp in self.checkpoints():
                k = int(np.searchsorted(t, cp + 1e-9) - 1)
                if k >= 0:
                    at.append(
                        {
                            "checkpoint_s": cp,
                            "time_s": float(t[k]),
                            "median_m": float(median[k]),
                            "max_m": float(drift[:, k].max()),
                        }
                    )
            fit = t >= 2.0
            exponent = None
            if fit.sum() >= 3 and np.all(median[fit] > 0):
                exponent = float(np.polyfit(np.log(t[fit]), np.log(median[fit]), 1)[0])
            rows.append({
                "controller": controller, "estimator": flight_controller(controller, self.p.estimator)[1],
                "position_sensor": ps, "sensors": SENSORS[ps], "trials": len(items),
                "held_attitude_and_altitude": sum(1 for r in items if r["recovered"]),
                "held_attitude_and_altitude_share": share(sum(1 for r in items if r["recovered"]), len(items)),
                "drift_at": at,
                "max_drift_m": float(drift.max()),
                "final_drift_m_median": float(median[-1]),
                "est_err_xy_m_final_median": float(np.median([r["trace"]["est_err_xy_m"][-1] for r in items])),
                "growth_exponent": exponent,
            })  # fmt: skip
        return {"study": "drift", "duration_s": self.p.flight.duration_s, "rows": rows}

    def title(self) -> str:
        return "quad-study drift: horizontal drift in hover"

    def intro(self) -> str:
        p = self.p
        return (f"Vehicle `{self.vehicle.name}`, {p.flight.control_rate_hz:g} Hz control, {p.flight.plant_rate_hz:g} Hz plant, "
                f"hover at {p.flight.alt0_m:g} m for {p.flight.duration_s:g} s, estimator `{p.estimator}`; {p.flight.trials_per_point} seeds per "
                f"configuration. Without the position sensor the controller holds altitude, attitude and heading "
                f"(altitude mode); with it, also the start point (position mode). Drift: the true horizontal "
                f"distance from the start point.")  # fmt: skip

    def sections(self, plan, results, summary, out_dir: Path) -> list[str]:
        rows = summary["rows"]
        cps = self.checkpoints()
        headers = ["controller", "sensors", *(f"{c:g} s" for c in cps), "largest (m)", "growth exponent",
                   "estimator xy error at the end (m)", "held attitude/altitude [95 % CI]"]  # fmt: skip
        table = []
        for r in rows:
            by_cp = {a["checkpoint_s"]: a for a in r["drift_at"]}
            cells = [r["controller"].upper(), r["sensors"]]
            for c in cps:
                a = by_cp.get(c)
                cells.append("—" if a is None else f"{a['median_m']:.3g} ({a['max_m']:.3g})")
            cells += [
                r["max_drift_m"],
                r["growth_exponent"],
                r["est_err_xy_m_final_median"],
                format_share(r["held_attitude_and_altitude"], r["trials"]),
            ]
            table.append(cells)
        out = ["## Drift against time", "", "Median over the seeds (largest in brackets), metres.", "",
               report.md_table(headers, table)]  # fmt: skip
        self._plot(plan, results, out_dir / "drift_vs_time.png")
        out += ["![drift against time](drift_vs_time.png)", ""]
        self._write_traces(plan, results, out_dir / "drift_trace.csv")
        out += ["The traces are in `drift_trace.csv` (one row per trial and trace sample).", ""]
        return out

    def _plot(self, plan, results, path):
        plt = report.figure()
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for i, key in enumerate(sorted({(t.coords["controller"], t.coords["position_sensor"]) for t in plan})):
            color = f"C{i}"
            traces = [results[t.trial_id]["trace"] for t in plan
                      if (t.coords["controller"], t.coords["position_sensor"]) == key
                      and "trace" in results.get(t.trial_id, {})]  # fmt: skip
            if not traces:
                continue
            time_s = np.asarray(traces[0]["time_s"])
            drift = np.array([tr["drift_m"] for tr in traces])
            label = f"{key[0].upper()}, {SENSORS[key[1]]}"
            for ax in axes:
                for d in drift:
                    ax.plot(time_s, d, color=color, lw=0.5, alpha=0.4)
                ax.plot(time_s, np.median(drift, axis=0), color=color, lw=2, label=label)
        axes[0].set_ylabel("horizontal drift from the start (m)")
        axes[1].set_xscale("log")
        axes[1].set_yscale("log")
        for ax in axes:
            ax.set_xlabel("time (s)")
            ax.grid(True, alpha=0.3, which="both")
        axes[0].legend(fontsize=8)
        axes[1].set_title("log-log")
        report.save_figure(plt, fig, path)

    def _write_traces(self, plan, results, path):
        import csv

        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(["trial_id", "controller", "position_sensor", "repeat", "time_s", "drift_m", "est_err_xy_m"])
            for t in plan:
                tr = results.get(t.trial_id, {}).get("trace")
                if tr is None:
                    continue
                c = t.coords
                for ts, d, e in zip(tr["time_s"], tr["drift_m"], tr["est_err_xy_m"], strict=True):
                    w.writerow([t.trial_id, c["controller"], c["position_sensor"], c["repeat"], f"{ts:.6g}",
                                f"{d:.6g}", f"{e:.6g}"])  # fmt: skip

    def text(self, summary) -> str:
        lines = [f"horizontal drift after {self.p.flight.duration_s:g} s (median over seeds; largest at any time):"]
        for r in summary["rows"]:
            exp = r["growth_exponent"]
            lines.append(f"  {r['controller'].upper():5s} {r['sensors']:36s} {r['final_drift_m_median']:.3g} m "
                         f"(largest {r['max_drift_m']:.3g} m)"
                         + ("" if exp is None or not math.isfinite(exp) else f", grows as t^{exp:.2g}"))  # fmt: skip
        return "\n".join(lines)

    def resolved_options(self) -> list[str]:
        p = self.p
        return ["--controller", ",".join(p.controllers), "--duration", f"{p.flight.duration_s:g}", "--trials", str(p.flight.trials_per_point),
                "--every", f"{p.trace_every_s:g}", "--seed", str(p.flight.seed), "--estimator", p.estimator,
                "--alt0", f"{p.flight.alt0_m:g}", "--rate", f"{p.flight.control_rate_hz:g}",
                "--plant-rate", f"{p.flight.plant_rate_hz:g}"]  # fmt: skip
