"""``quad-study ablate``: the recovery experiment of ``roa`` for each estimator variant.

The paper's estimator is the steady-state LQE with nothing added
(``paper``); the project's (``default``) has a dozen additions, each a
switch (:mod:`autopilot.estimation.options`).  This study flies the
``roa`` recovery sweep (the same flights, criterion and limit definition:
:class:`autopilot.study.roa.RoaStudy`) once per estimator variant and
controller, and reports per variant the share of trials recovered at each
angle with its 95 % Wilson interval, and the largest recovered angle.

Variants are specs (``paper``, ``default-gate``, ``paper+dz``) and two
expansions: ``default-each`` (the default with each of its switches turned
off in turn) and ``paper+each`` (the paper's filter with each switch turned
on in turn, with what it needs).  Variants that come out equal are flown
once.  Repeat ``r`` of every variant sees the same sensor noise (the seeds
depend on the repeat only), so a difference between two variants is the
estimator's, not the draw's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from autopilot.estimation.options import DEFAULT, PAPER, SWITCHES, parse_estimator

from . import report
from .base import Study
from .roa import RoaParams, RoaStudy, check_estimator
from .settings import FlightSettings, RecoverySettings
from .stats import format_share
from .trials import Trial

__all__ = ["AblateParams", "AblateStudy", "EXPANSIONS", "expand_variants"]

EXPANSIONS = ("default-each", "paper+each")
CONTROLLERS = ("lqg", "lqg-tc", "sdre", "se3")  # the controllers that fly on an estimate


def expand_variants(items: tuple[str, ...]) -> tuple[str, ...]:
    """The variants' specs, expansions expanded, each set of switches once (written as :meth:`spec` writes it).

    Raises ValueError naming ``--estimators`` for a bad spec.
    """
    out: dict = {}
    for item in items:
        item = item.strip().lower()
        if item == "default-each":
            specs = [f"default-{s}" for s in SWITCHES if getattr(DEFAULT, s)]
        elif item == "paper+each":
            specs = [f"paper+{s}" for s in SWITCHES if not getattr(PAPER, s)]
        else:
            specs = [item]
        for spec in specs:
            try:
                check_estimator(spec, truth=False)
            except ValueError as err:
                raise ValueError(str(err).replace("--estimator:", "--estimators:", 1)) from None
            options = parse_estimator(spec)
            out.setdefault(options, options.spec())
    if not out:
        raise ValueError("--estimators: at least one")
    return tuple(out.values())


@dataclass(frozen=True)
class AblateParams:
    controllers: tuple[str, ...] = ("lqg", "sdre")
    estimators: tuple[str, ...] = ("paper", "default", "default-each", "paper+each")
    axis: str = "roll"
    angles_deg: tuple[float, ...] = (40.0, 50.0, 60.0, 70.0)
    flight: FlightSettings = FlightSettings(trials_per_point=10)
    recovery: RecoverySettings = RecoverySettings()

    def __post_init__(self):
        for c in self.controllers:
            if c not in CONTROLLERS:
                raise ValueError(f"--controller: {c!r} does not fly on an estimate "
                                 f"(choose from {', '.join(CONTROLLERS)})")  # fmt: skip
        object.__setattr__(self, "estimators", tuple(self.estimators))
        self.variants()  # checks the specs
        self.roa(self.variants()[0])  # the roa sweep's own checks (axis, angles, counts)

    def variants(self) -> tuple[str, ...]:
        return expand_variants(self.estimators)

    def roa(self, spec: str) -> RoaParams:
        """The ``roa`` sweep of one variant."""
        return RoaParams(controllers=self.controllers, axis=self.axis, angles_deg=self.angles_deg, rates_rad_s=(0.0,),
                         estimator=spec, flight=self.flight, recovery=self.recovery)


class AblateStudy(Study):
    name = "ablate"
    p: AblateParams

    def __init__(self, params, vehicle):
        super().__init__(params, vehicle)
        self._roa = {spec: RoaStudy(params.roa(spec), vehicle) for spec in params.variants()}

    def cases(self):
        for spec, roa in self._roa.items():
            for point, case in roa.cases():
                yield {"estimator": spec, **point}, case

    def summarise(self, plan: list[Trial], results: dict) -> dict:
        rows = []
        for spec, roa in self._roa.items():
            mine = [t for t in plan if t.coords["estimator"] == spec]
            options = parse_estimator(spec)
            for r in roa.summarise(mine, results)["limits"]:
                rows.append({"estimator": spec, "switches_on": list(options.on()), **{k: v for k, v in r.items()
                             if k not in ("estimator", "rate_rad_s")}})  # fmt: skip
        first = self._first()
        return {"study": "ablate", "axis": self.p.axis, "criterion": first.p.criterion,
                "limit_definition": self._first()._limit_definition(), "switches": list(SWITCHES),
                "variants": rows}  # fmt: skip

    def title(self) -> str:
        return f"quad-study ablate: recovery from initial {self._first()._axis_words()} per estimator variant"

    def _first(self) -> RoaStudy:
        """The first variant's roa sweep: what every variant's sweep shares (axis, criterion, starts)."""
        return next(iter(self._roa.values()))

    def _row_name(self, r: dict) -> str:
        """A variant's name in the table and the plot: its spec, and its start when more than one is swept."""
        if len(self.p.roa(r["estimator"]).recovery.estimator_starts) > 1 or r["estimator_start"] != "truth":
            return f"{r['estimator']} from {r['estimator_start']}"
        return r["estimator"]

    def intro(self) -> str:
        p = self.p
        return (f"Vehicle `{self.vehicle.name}`, {p.flight.control_rate_hz:g} Hz control, {p.flight.plant_rate_hz:g} Hz plant, "
                f"{p.flight.duration_s:g} s flights from {p.flight.alt0_m:g} m, {p.flight.trials_per_point} trials per angle (repeat r "
                f"has the same seed in every variant), {len(self._roa)} estimator variants. `paper` is the "
                f"steady-state LQE of eq. 11-15 with nothing added; `default` has every addition on. "
                f"Estimators start from {', '.join(f'`{s}`' for s in self._starts())} (`truth`: the true state). "
                f"Criterion: {self._first().p.criterion}. "
                f"Largest recovered: {self._first()._limit_definition()}.")  # fmt: skip

    def _starts(self) -> tuple[str, ...]:
        return self._first().p.recovery.estimator_starts

    def sections(self, plan: list[Trial], results: dict, summary: dict, out_dir: Path) -> list[str]:
        rows = summary["variants"]
        angles = sorted({e["angle_deg"] for r in rows for e in r["curve"]})
        table = []
        for r in rows:
            cells = {e["angle_deg"]: format_share(e["recovered"], e["trials"]) for e in r["curve"]}
            table.append([self._row_name(r), r["controller"].upper(), r["largest_recovered_deg"],
                          r["first_failure_deg"], *(cells.get(a, "—") for a in angles)])  # fmt: skip
        out = ["## Recovered share per variant", "",
               "Share of trials recovered at each initial angle, with its 95 % Wilson interval (the switches of "
               "each variant: *Estimator switches* below).", "",
               report.md_table(["estimator", "controller", "largest recovered (deg)", "first failure (deg)",
                                *(f"{a:g} deg" for a in angles)], table)]  # fmt: skip
        self._plot(rows, out_dir / "ablate_success.png")
        out += ["## Recovered share per variant and angle", "",
                "Colour: the share recovered; text: trials recovered of those flown (the intervals: the table above).",
                "", "![recovered share per variant](ablate_success.png)", ""]  # fmt: skip
        errors = [(t, results[t.trial_id]) for t in plan if "error" in results.get(t.trial_id, {})]
        if errors:
            out += ["## Trials that raised", "",
                    report.md_table(["trial", "point", "error"],
                                    [[t.trial_id, str(t.coords), r["error"]] for t, r in errors[:50]])]  # fmt: skip
        return out

    def _plot(self, rows, path: Path) -> None:
        """One panel per controller: variants down, angles across, each cell its share (colour) and k/n."""
        import numpy as np

        plt = report.figure()
        controllers = list(dict.fromkeys(r["controller"] for r in rows))
        specs = list(dict.fromkeys(self._row_name(r) for r in rows))
        angles = sorted({e["angle_deg"] for r in rows for e in r["curve"]})
        height = 1.2 + 0.28 * len(specs)
        fig, axes = plt.subplots(1, len(controllers), figsize=(3.2 + 2.4 * len(controllers), height), squeeze=False,
                                 sharey=True, layout="constrained")  # fmt: skip
        for ax, c in zip(axes[0], controllers, strict=True):
            share = np.full((len(specs), len(angles)), np.nan)
            for r in rows:
                if r["controller"] != c:
                    continue
                for e in r["curve"]:
                    i, j = specs.index(self._row_name(r)), angles.index(e["angle_deg"])
                    share[i, j] = e["success_rate"]
                    ax.text(j, i, f"{e['recovered']}/{e['trials']}", ha="center", va="center", fontsize=6)
            im = ax.imshow(100 * share, cmap="RdYlGn", vmin=0, vmax=100, aspect="auto")
            ax.set_xticks(range(len(angles)), [f"{a:g}" for a in angles])
            ax.set_yticks(range(len(specs)), specs, fontsize=6)
            ax.set_xlabel(self._first()._angle_label())
            ax.set_title(c.upper())
        fig.colorbar(im, ax=axes[0].tolist(), label="trials recovered (%)")
        report.save_figure(plt, fig, path, tight=False)

    def text(self, summary: dict) -> str:
        lines = [f"largest recovered initial {self._first()._axis_words()} per estimator "
                 f"({summary['limit_definition']}):"]
        for r in summary["variants"]:
            lim = r["largest_recovered_deg"]
            shares = ", ".join(f"{e['angle_deg']:g}: {e['recovered']}/{e['trials']}" for e in r["curve"])
            lines.append(f"  {r['controller'].upper():5s} {self._row_name(r):32s} "
                         f"{'none' if lim is None else f'{lim:g} deg':>8s}  ({shares})")  # fmt: skip
        return "\n".join(lines)

    def resolved_options(self) -> list[str]:
        p = self.p
        return ["--controller", ",".join(p.controllers), "--estimators", ",".join(p.estimators), "--axis", p.axis,
                "--angles", ",".join(f"{a:g}" for a in p.angles_deg), "--trials-per-point", str(p.flight.trials_per_point),
                "--seed", str(p.flight.seed), "--duration", f"{p.flight.duration_s:g}", "--alt0", f"{p.flight.alt0_m:g}",
                "--rate", f"{p.flight.control_rate_hz:g}", "--plant-rate", f"{p.flight.plant_rate_hz:g}",
                "--estimator-start", ",".join(self._starts()), "--tolerance-deg", f"{p.recovery.attitude_tolerance_deg:g}",
                "--yaw-tolerance-deg", f"{p.recovery.yaw_tolerance_deg:g}",
                "--altitude-tolerance-m", f"{p.recovery.altitude_tolerance_m:g}"]  # fmt: skip

