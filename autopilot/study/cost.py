"""``quad-study cost``: the onboard cost per control sample against the control rate, and where real time ends.

Each trial is a real closed-loop flight (:func:`autopilot.sitl.headless.fly_traced`)
recovering from ``roll0_deg`` at a given control rate, the plant at the
smallest multiple of it not below 1 kHz, with the paper's sensors and
estimator.  Every control sample's estimator and controller (mixer included)
are timed in the loop, as ``quad-sim fly`` reports them.  Variants:

* ``lqg``: the LQR on the Kalman estimate;
* ``sdre``: the SDRE with this project's CARE solver
  (:class:`autopilot.control.riccati.CareSolver`: warm-started Newton-Kleinman);
* ``sdre-scipy``: the same SDRE solving each sample's CARE from scratch with
  ``scipy.linalg.solve_continuous_are``
  (:func:`autopilot.control.riccati.solve_care_scipy`; its gains checked by
  their closed-loop eigenvalues, as any hook's are).

A variant *keeps real time* at a rate when at most 1 % of its samples
(estimator + controller) overrun the sample period (p99 within the period);
the largest rate kept is the largest tested rate with every tested rate up to
it kept.  The rates are flown in increasing order and a variant is not flown
above the first rate it misses (:meth:`CostStudy.next_stage`).  The paper's "Schur method, about 75 n³ flops" is set beside the
measured time: ``n`` is the order of the CARE solved (9 in altitude mode:
``z, v_z`` and the attitude and rates, with the altitude integral) and the
flop rate of this machine is measured on a dense matrix product.

Timing is what this machine does under its current load (recorded in the
report); the default runs one trial at a time (``--workers 1``) so that the
trials do not compete for the cores.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.sitl.headless import FlightCase

from . import report
from .stats import format_share
from .base import Study
from .roa import check_estimator
from .settings import TrialSettings
from .trials import Trial, trial_seed

VARIANTS = {
    "lqg": dict(controller="lqg", care_solver="riccati"),
    "sdre": dict(controller="sdre", care_solver="riccati"),
    "sdre-scipy": dict(controller="sdre", care_solver="scipy"),
}
VARIANT_LABELS = {"lqg": "LQG", "sdre": "SDRE, our CARE solver", "sdre-scipy": "SDRE, scipy's CARE solver"}
CARE_ORDER = 9  # the SDRE's reduced model in altitude mode
PAPER_FULL_ORDER = 12  # the paper's Euler model
MISS_ALLOWED = 0.01


def plant_rate_for(control_rate_hz: float) -> float:
    """The smallest multiple of ``control_rate_hz`` not below 1 kHz."""
    return control_rate_hz * max(1, math.ceil(1000.0 / control_rate_hz - 1e-9))


def machine_flop_rate(n: int = 256, runs: int = 15) -> float:
    """Dense double-precision flop rate of this process (best of ``runs`` ``n x n`` matrix products), flop/s."""
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((n, n)), rng.standard_normal((n, n))
    best = math.inf
    for _ in range(runs):
        t0 = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t0)
    return 2.0 * n**3 / best


@dataclass(frozen=True)
class CostParams:
    variants: tuple[str, ...] = ("lqg", "sdre", "sdre-scipy")
    control_rates_hz: tuple[float, ...] = (100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0, 10000.0, 20000.0)
    roll0_deg: float = 20.0
    estimator: str = "kalman"
    trials: TrialSettings = TrialSettings(trials_per_point=1, duration_s=2.0)  # the rates are swept

    def __post_init__(self):
        for v in self.variants:
            if v not in VARIANTS:
                raise ValueError(f"--controller: unknown {v!r} (choose from {', '.join(VARIANTS)})")
        if not self.variants:
            raise ValueError("--controller: at least one")
        check_estimator(self.estimator, truth=False)  # the onboard chain: a Kalman filter
        if not self.control_rates_hz or min(self.control_rates_hz) <= 0:
            raise ValueError(f"--control-rates: need at least one rate, each > 0 Hz, got {self.control_rates_hz}")
        if any(self.trials.duration_s * r < 10 for r in self.control_rates_hz):
            raise ValueError("--duration: too short for the lowest control rate (need >= 10 samples)")
        if self.trials.trials_per_point < 1:
            raise ValueError(f"--trials-per-point: must be >= 1, got {self.trials.trials_per_point}")


class CostStudy(Study):
    name = "cost"
    record = "timing"
    p: CostParams

    def cases(self):
        p = self.p
        for v in p.variants:
            for rate in p.control_rates_hz:
                for r in range(p.trials.trials_per_point):
                    case = FlightCase(**VARIANTS[v], estimator=p.estimator, roll0_deg=p.roll0_deg,
                                      alt0_m=p.trials.alt0_m, duration_s=p.trials.duration_s, control_rate_hz=rate,
                                      plant_rate_hz=plant_rate_for(rate), seed=trial_seed(p.trials.seed, r))  # fmt: skip
                    yield {"controller": v, "control_rate_hz": rate, "repeat": r}, case

    def next_stage(self, plan: list[Trial], results: dict) -> list[Trial]:
        """The lowest rate's trials not yet flown, of the variants that kept real time at every lower rate.

        A controller that misses real time at one rate is not flown at the higher ones (it would miss
        them too, and ``sdre-scipy`` at 20 kHz would take minutes).
        """
        missed: set[str] = set()
        for rate in sorted(self.p.control_rates_hz):
            todo = []
            for t in plan:
                c = t.coords
                if c["control_rate_hz"] != rate or c["controller"] in missed:
                    continue
                if t.trial_id not in results:
                    todo.append(t)
            if todo:
                return todo
            for t in plan:
                c = t.coords
                r = results.get(t.trial_id)
                if c["control_rate_hz"] == rate and r is not None:
                    if r.get("deadline_miss_fraction") is None or r["deadline_miss_fraction"] > MISS_ALLOWED:
                        missed.add(c["controller"])
        return []

    def summarise(self, plan: list[Trial], results: dict) -> dict:
        groups: dict[tuple, list[dict]] = {}
        for t in plan:
            r = results.get(t.trial_id)
            if r is not None and "samples" in r:
                groups.setdefault((t.coords["controller"], t.coords["control_rate_hz"]), []).append(r)
        rows = []
        for (v, rate), items in groups.items():
            worst = max(items, key=lambda r: r["sample_us_p99"])  # the repeat with the worst tail decides
            miss = max(r["deadline_miss_fraction"] for r in items)
            median_us = float(np.median([r["sample_us_median"] for r in items]))
            rows.append({
                "controller": v, "control_rate_hz": rate, "period_us": 1e6 / rate, "trials": len(items),
                "controller_us_median": float(np.median([r["controller_us_median"] for r in items])),
                "controller_us_p99": worst["controller_us_p99"],
                "estimator_us_median": float(np.median([r["estimator_us_median"] for r in items])),
                "sample_us_median": median_us, "sample_us_p99": worst["sample_us_p99"],
                "sample_us_max": max(r["sample_us_max"] for r in items),
                "cpu_share_median": median_us * 1e-6 * rate,
                "deadline_miss_fraction": miss, "keeps_real_time": miss <= MISS_ALLOWED,
                "recovered": sum(1 for r in items if r["recovered"]),
                "fallbacks": sum(r.get("fallbacks") or 0 for r in items),
                "load_average_1min": max(r.get("load_average_1min") or 0.0 for r in items),
            })  # fmt: skip
        limits = []
        for v in self.p.variants:
            these = sorted((r for r in rows if r["controller"] == v), key=lambda r: r["control_rate_hz"])
            kept = None
            for r in these:
                if not r["keeps_real_time"]:
                    break
                kept = r["control_rate_hz"]
            first_miss = next((r["control_rate_hz"] for r in these if not r["keeps_real_time"]), None)
            at = next((r for r in these if r["control_rate_hz"] == kept), None)
            limits.append({"controller": v, "largest_rate_kept_hz": kept, "first_rate_missed_hz": first_miss,
                           "highest_rate_tried": kept is not None and kept == max(self.p.control_rates_hz),
                           "sample_us_p99_at_limit": None if at is None else at["sample_us_p99"]})  # fmt: skip
        flops = machine_flop_rate()
        paper = {"n": CARE_ORDER, "flops": 75 * CARE_ORDER**3, "n_full": PAPER_FULL_ORDER,
                 "flops_full": 75 * PAPER_FULL_ORDER**3, "machine_flop_rate_gflop_s": flops / 1e9,
                 "time_at_machine_rate_us": 75 * CARE_ORDER**3 / flops * 1e6}  # fmt: skip
        for v in ("sdre", "sdre-scipy"):
            med = [r["controller_us_median"] for r in rows if r["controller"] == v]
            if med:
                paper[f"{v}_controller_us_median"] = float(np.median(med))
                paper[f"{v}_implied_gflop_s"] = paper["flops"] / (float(np.median(med)) * 1e-6) / 1e9
        return {"study": "cost", "miss_allowed": MISS_ALLOWED, "rows": rows, "limits": limits, "paper_75n3": paper}

    def title(self) -> str:
        return "quad-study cost: onboard cost per control sample against the control rate"

    def intro(self) -> str:
        p, t = self.p, self.p.trials
        return (f"Vehicle `{self.vehicle.name}`, {t.duration_s:g} s recoveries from {p.roll0_deg:g} deg of roll at "
                f"{t.alt0_m:g} m, estimator `{p.estimator}` (the paper's sensors), the plant at the smallest multiple "
                f"of the control rate not below 1 kHz. A sample's cost is its estimator and controller (mixer "
                f"included) wall time, measured in the loop; real time is kept when at most "
                f"{100 * MISS_ALLOWED:g} % of the samples overrun the period; a controller is not flown above the first "
            f"rate it misses. Machine load is in *Reproduce*: "
                f"other work on the machine shows up in the tail (p99).")  # fmt: skip

    def sections(self, plan, results, summary, out_dir: Path) -> list[str]:
        lim = [[VARIANT_LABELS[r["controller"]],
                report.fmt(r["largest_rate_kept_hz"]) + (" (highest tried)" if r["highest_rate_tried"] else ""),
                r["first_rate_missed_hz"],
                r["sample_us_p99_at_limit"]] for r in summary["limits"]]  # fmt: skip
        out = ["## Largest control rate that keeps real time", "",
               report.md_table(["controller", "largest rate kept (Hz)", "first rate missed (Hz)",
                                "p99 sample cost at the limit (us)"], lim)]  # fmt: skip
        rows = sorted(summary["rows"], key=lambda r: (self.p.variants.index(r["controller"]), r["control_rate_hz"]))
        table = [[VARIANT_LABELS[r["controller"]], r["control_rate_hz"], r["period_us"], r["controller_us_median"],
                  r["controller_us_p99"], r["estimator_us_median"], r["sample_us_median"], r["sample_us_p99"],
                  f"{100 * r['cpu_share_median']:.3g} %", f"{100 * r['deadline_miss_fraction']:.3g} %",
                  r["keeps_real_time"], format_share(r["recovered"], r["trials"]), r["load_average_1min"]]
                 for r in rows]  # fmt: skip
        out += ["## Cost against the rate", "", "![cost against rate](cost_vs_rate.png)", "",
                report.md_table(["controller", "rate (Hz)", "period (us)", "controller median (us)",
                                 "controller p99 (us)", "estimator median (us)", "sample median (us)",
                                 "sample p99 (us)", "CPU share (median)", "overruns", "real time", "recovered",
                                 "load average (1 min)"],
                                table)]  # fmt: skip
        self._plot(rows, out_dir / "cost_vs_rate.png")
        pp = summary["paper_75n3"]
        lines = [f"The paper: the Schur method needs about 75 n³ flops per Riccati solve. For the CARE solved here "
                 f"(n = {pp['n']}) that is {pp['flops']:,} flops ({pp['flops_full']:,} for the full n = "
                 f"{pp['n_full']} model). This machine does {pp['machine_flop_rate_gflop_s']:.3g} GFlop/s on a dense "
                 f"matrix product, so those flops alone would take {pp['time_at_machine_rate_us']:.3g} us."]  # fmt: skip
        for v in ("sdre", "sdre-scipy"):
            if f"{v}_controller_us_median" in pp:
                lines.append(f"{VARIANT_LABELS[v]}: {pp[f'{v}_controller_us_median']:.3g} us per sample (median over "
                             f"the rates; the whole controller: SDC matrices, stabilisability check, CARE, gain, mixer), "
                             f"i.e. the 75 n³ flops at {pp[f'{v}_implied_gflop_s']:.3g} GFlop/s.")  # fmt: skip
        out += ["## The paper's 75 n³ flops", "", " ".join(lines), ""]
        return out

    def _plot(self, rows, path):
        plt = report.figure()
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
        rates = sorted({r["control_rate_hz"] for r in rows})
        for i, v in enumerate(self.p.variants):
            these = [r for r in rows if r["controller"] == v]
            if not these:
                continue
            x = [r["control_rate_hz"] for r in these]
            a1.plot(
                x, [r["sample_us_median"] for r in these], "o-", color=f"C{i}", label=f"{VARIANT_LABELS[v]}, median"
            )
            a1.plot(x, [r["sample_us_p99"] for r in these], "^--", color=f"C{i}", label=f"{VARIANT_LABELS[v]}, p99")
            a2.plot(x, [100 * r["cpu_share_median"] for r in these], "o-", color=f"C{i}", label=VARIANT_LABELS[v])
        a1.plot(rates, [1e6 / r for r in rates], "k:", label="sample period")
        a2.axhline(100, color="k", ls=":")
        for ax in (a1, a2):
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("control rate (Hz)")
            ax.grid(True, alpha=0.3, which="both")
        a1.set_ylabel("estimator + controller per sample (us)")
        a2.set_ylabel("CPU share of one core (%)")
        a1.legend(fontsize=7)
        report.save_figure(plt, fig, path)

    def text(self, summary) -> str:
        lines = ["largest control rate that keeps real time (<= 1 % of samples overrun):"]
        for r in summary["limits"]:
            kept = r["largest_rate_kept_hz"]
            lines.append(
                f"  {VARIANT_LABELS[r['controller']]:28s} {'none' if kept is None else f'{kept:g} Hz'}"
                + ("" if r["first_rate_missed_hz"] is None else f" (misses at {r['first_rate_missed_hz']:g} Hz)")
                + (" (the highest rate tried)" if r["highest_rate_tried"] else "")
            )
        return "\n".join(lines)

    def resolved_options(self) -> list[str]:
        p, t = self.p, self.p.trials
        return ["--controller", ",".join(p.variants),
                "--control-rates", ",".join(f"{r:g}" for r in p.control_rates_hz), "--duration", f"{t.duration_s:g}",
                "--roll0", f"{p.roll0_deg:g}", "--trials-per-point", str(t.trials_per_point), "--seed", str(t.seed),
                "--estimator", p.estimator, "--alt0", f"{t.alt0_m:g}"]  # fmt: skip
