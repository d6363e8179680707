"""``quad-study ablate``: the recovery experiment of ``roa`` for each estimator variant, in roll, pitch and tilt.

The paper's estimator is the steady-state LQE with nothing added
(``paper``); the project's (``default``) has a dozen additions, each a
switch (:mod:`autopilot.estimation.options`).  This study flies the
``roa`` recovery sweep (the same flights, criterion and limit definition:
:class:`autopilot.study.roa.RoaStudy`) once per axis (roll, pitch, total
tilt by default), estimator variant and controller, and reports per
variant and axis the share of trials recovered at each angle with its 95 %
Wilson interval, and the largest recovered angle.  A trial's id is the one
the single-axis sweep gives it (the axis is told by its start, not stored
in its point), and a start two axes share (0 deg of roll and of pitch) is
flown once.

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
from .ablate_defaults import DEFAULT_ANGLES_DEG, DEFAULT_AXES, DEFAULT_TRIALS_PER_POINT
from .base import Study
from .roa import AXES, RoaParams, RoaStudy, check_estimator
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
    axes: tuple[str, ...] = DEFAULT_AXES
    angles_deg: tuple[float, ...] = DEFAULT_ANGLES_DEG
    flight: FlightSettings = FlightSettings(trials_per_point=DEFAULT_TRIALS_PER_POINT)
    recovery: RecoverySettings = RecoverySettings()

    def __post_init__(self):
        for c in self.controllers:
            if c not in CONTROLLERS:
                raise ValueError(f"--controller: {c!r} does not fly on an estimate "
                                 f"(choose from {', '.join(CONTROLLERS)})")  # fmt: skip
        object.__setattr__(self, "estimators", tuple(self.estimators))
        if isinstance(self.axes, str) or not self.axes:
            raise ValueError(f"--axes: a list of one or more of {', '.join(AXES)}, got {self.axes!r}")
        axes = tuple(dict.fromkeys(str(a).strip().lower() for a in self.axes))
        for a in axes:
            if a not in AXES:
                raise ValueError(f"--axes: unknown {a!r} (choose from {', '.join(AXES)})")
        object.__setattr__(self, "axes", axes)
        self.variants()  # checks the specs
        for a in axes:
            self.roa(self.variants()[0], a)  # the roa sweep's own checks (angles per axis, counts)

    def variants(self) -> tuple[str, ...]:
        return expand_variants(self.estimators)

    def roa(self, spec: str, axis: str) -> RoaParams:
        """The ``roa`` sweep of one variant on one axis."""
        return RoaParams(controllers=self.controllers, axis=axis, angles_deg=self.angles_deg, rates_rad_s=(0.0,),
                         estimator=spec, flight=self.flight, recovery=self.recovery)


class AblateStudy(Study):
    name = "ablate"
    p: AblateParams

    def __init__(self, params, vehicle):
        super().__init__(params, vehicle)
        self._roa = {(axis, spec): RoaStudy(params.roa(spec, axis), vehicle)
                     for axis in params.axes for spec in params.variants()}  # fmt: skip

    def _sweeps(self):
        """Every (axis, variant, its roa sweep, its points in this study's grid with their flights)."""
        for (axis, spec), roa in self._roa.items():
            yield axis, spec, roa, [({"estimator": spec, **point}, case) for point, case in roa.cases()]

    def cases(self):
        seen = set()
        for _, _, _, cases in self._sweeps():
            for point, case in cases:
                key = tuple(point.items())
                if key not in seen:  # 0 deg of roll is 0 deg of pitch: one flight
                    seen.add(key)
                    yield point, case

    def summarise(self, plan: list[Trial], results: dict) -> dict:
        by_point = {t.point: t for t in plan}
        rows = []
        for axis, spec, roa, cases in self._sweeps():
            mine = [by_point[k] for k in (tuple(point.items()) for point, _ in cases) if k in by_point]
            options = parse_estimator(spec)
            for r in roa.summarise(mine, results)["limits"]:
                rows.append({"axis": axis, "estimator": spec, "switches_on": list(options.on()),
                             **{k: v for k, v in r.items() if k not in ("estimator", "rate_rad_s")}})  # fmt: skip
        return {"study": "ablate", "axes": list(self.p.axes), "criterion": self._first().p.criterion,
                "limit_definition": {a: self._first(a)._limit_definition() for a in self.p.axes},
                "switches": list(SWITCHES), "variants": rows}  # fmt: skip

    def title(self) -> str:
        return f"quad-study ablate: recovery from initial {self._axes_words()} per estimator variant"

    def _axes_words(self) -> str:
        words = [self._first(a)._axis_words() for a in self.p.axes]
        return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]

    def _first(self, axis: str | None = None) -> RoaStudy:
        """The first variant's roa sweep on ``axis`` (default: the first axis): what its variants share."""
        axis = self.p.axes[0] if axis is None else axis
        return next(roa for (a, _), roa in self._roa.items() if a == axis)

    def _row_name(self, r: dict) -> str:
        """A variant's name in the table and the plot: its spec, and its start when more than one is swept."""
        if len(self._starts()) > 1 or r["estimator_start"] != "truth":
            return f"{r['estimator']} from {r['estimator_start']}"
        return r["estimator"]

    def intro(self) -> str:
        p = self.p
        return (f"Vehicle `{self.vehicle.name}`, {p.flight.control_rate_hz:g} Hz control, {p.flight.plant_rate_hz:g} Hz plant, "
                f"{p.flight.duration_s:g} s flights from {p.flight.alt0_m:g} m, {p.flight.trials_per_point} trials per angle (repeat r "
                f"has the same seed in every variant and on every axis), {len(p.variants())} estimator variants, axes "
                f"{', '.join(f'`{a}`' for a in p.axes)} (`tilt`: a total tilt with roll = pitch). `paper` is the "
                f"steady-state LQE of eq. 11-15 with nothing added; `default` has every addition on. "
                f"Estimators start from {', '.join(f'`{s}`' for s in self._starts())} (`truth`: the true state). "
                f"Criterion: {self._first().p.criterion}. Largest recovered: "
                f"{'; '.join(self._first(a)._limit_definition() for a in p.axes)}.")  # fmt: skip

    def _starts(self) -> tuple[str, ...]:
        return self._first().p.recovery.estimator_starts

    def sections(self, plan: list[Trial], results: dict, summary: dict, out_dir: Path) -> list[str]:
        rows = summary["variants"]
        out = ["## Largest recovered angle per variant and axis", "",
               "The largest angle from which every trial recovered (deg; `none`: not even the smallest), "
               "per controller and axis.", "", self._limits_table(rows)]  # fmt: skip
        for axis in self.p.axes:
            these = [r for r in rows if r["axis"] == axis]
            angles = sorted({e["angle_deg"] for r in these for e in r["curve"]})
            table = []
            for r in these:
                cells = {e["angle_deg"]: format_share(e["recovered"], e["trials"]) for e in r["curve"]}
                table.append([self._row_name(r), r["controller"].upper(), r["largest_recovered_deg"],
                              r["first_failure_deg"], *(cells.get(a, "—") for a in angles)])  # fmt: skip
            out += [f"## Recovered share per variant: {self._first(axis)._axis_words()}", "",
                    f"Share of trials recovered at each initial {self._first(axis)._axis_words()}, with its 95 % "
                    "Wilson interval (the switches of each variant: *Estimator switches* below).", "",
                    report.md_table(["estimator", "controller", "largest recovered (deg)", "first failure (deg)",
                                     *(f"{a:g} deg" for a in angles)], table)]  # fmt: skip
        self._plot(rows, out_dir / "ablate_success.png")
        out += ["## Recovered share per variant and angle", "",
                "One row of panels per axis, one column per controller. Colour: the share recovered; text: trials "
                "recovered of those flown (the intervals: the tables above).", "",
                "![recovered share per variant](ablate_success.png)", ""]  # fmt: skip
        errors = [(t, results[t.trial_id]) for t in plan if "error" in results.get(t.trial_id, {})]
        if errors:
            out += ["## Trials that raised", "",
                    report.md_table(["trial", "point", "error"],
                                    [[t.trial_id, str(t.coords), r["error"]] for t, r in errors[:50]])]  # fmt: skip
        return out

    def _limits_table(self, rows: list[dict]) -> str:
        """Variants down; a column per (controller, axis): the largest recovered angle."""
        columns = list(dict.fromkeys((r["controller"], r["axis"]) for r in rows))
        names = list(dict.fromkeys(self._row_name(r) for r in rows))
        cell = {(self._row_name(r), r["controller"], r["axis"]): r["largest_recovered_deg"] for r in rows}
        table = [[n, *("none" if (v := cell.get((n, c, a), "—")) is None else v for c, a in columns)] for n in names]
        return report.md_table(["estimator", *(f"{c.upper()} {a}" for c, a in columns)], table)

    def _plot(self, rows, path: Path) -> None:
        """A panel per axis and controller: variants down, angles across, each cell its share (colour) and k/n."""
        import numpy as np

        plt = report.figure()
        controllers = list(dict.fromkeys(r["controller"] for r in rows))
        specs = list(dict.fromkeys(self._row_name(r) for r in rows))
        height = 1.2 + 0.28 * len(specs)
        fig, axes = plt.subplots(len(self.p.axes), len(controllers), squeeze=False, sharey=True, layout="constrained",
                                 figsize=(3.2 + 2.4 * len(controllers), height * len(self.p.axes)))  # fmt: skip
        im = None
        for row, axis in zip(axes, self.p.axes, strict=True):
            these = [r for r in rows if r["axis"] == axis]
            angles = sorted({e["angle_deg"] for r in these for e in r["curve"]})
            for ax, c in zip(row, controllers, strict=True):
                share = np.full((len(specs), max(1, len(angles))), np.nan)
                for r in these:
                    if r["controller"] != c:
                        continue
                    for e in r["curve"]:
                        i, j = specs.index(self._row_name(r)), angles.index(e["angle_deg"])
                        share[i, j] = e["success_rate"]
                        ax.text(j, i, f"{e['recovered']}/{e['trials']}", ha="center", va="center", fontsize=6)
                im = ax.imshow(100 * share, cmap="RdYlGn", vmin=0, vmax=100, aspect="auto")
                ax.set_xticks(range(len(angles)), [f"{a:g}" for a in angles])
                ax.set_yticks(range(len(specs)), specs, fontsize=6)
                ax.set_xlabel(self._first(axis)._angle_label())
                ax.set_title(f"{c.upper()}, {axis}")
        fig.colorbar(im, ax=axes.ravel().tolist(), label="trials recovered (%)")
        report.save_figure(plt, fig, path, tight=False)

    def text(self, summary: dict) -> str:
        lines = []
        for axis in summary["axes"]:
            lines.append(f"largest recovered initial {self._first(axis)._axis_words()} per estimator "
                         f"({summary['limit_definition'][axis]}):")  # fmt: skip
            for r in summary["variants"]:
                if r["axis"] != axis:
                    continue
                lim = r["largest_recovered_deg"]
                shares = ", ".join(f"{e['angle_deg']:g}: {e['recovered']}/{e['trials']}" for e in r["curve"])
                lines.append(f"  {r['controller'].upper():5s} {self._row_name(r):32s} "
                             f"{'none' if lim is None else f'{lim:g} deg':>8s}  ({shares})")  # fmt: skip
        return "\n".join(lines)

    def resolved_options(self) -> list[str]:
        p = self.p
        return ["--controller", ",".join(p.controllers), "--estimators", ",".join(p.estimators), "--axes", ",".join(p.axes),
                "--angles", ",".join(f"{a:g}" for a in p.angles_deg), "--trials-per-point", str(p.flight.trials_per_point),
                "--seed", str(p.flight.seed), "--duration", f"{p.flight.duration_s:g}", "--alt0", f"{p.flight.alt0_m:g}",
                "--rate", f"{p.flight.control_rate_hz:g}", "--plant-rate", f"{p.flight.plant_rate_hz:g}",
                "--estimator-start", ",".join(self._starts()), "--tolerance-deg", f"{p.recovery.attitude_tolerance_deg:g}",
                "--yaw-tolerance-deg", f"{p.recovery.yaw_tolerance_deg:g}",
                "--altitude-tolerance-m", f"{p.recovery.altitude_tolerance_m:g}"]  # fmt: skip
