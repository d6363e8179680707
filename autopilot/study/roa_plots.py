"""The plots of ``quad-study roa``: success against angle, the phase portrait, the roll × pitch map.

Functions of the study's parameters (:class:`autopilot.study.roa.RoaParams`)
and its trials' results; each writes one PNG.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import report

__all__ = ["phase_portrait", "roll_pitch_map", "start_of", "success"]


def start_of(coords: dict) -> str:
    """A trial's estimator start (``truth`` is left out of the grid point, see ``RoaStudy.cases``)."""
    return coords.get("estimator_start", "truth")


def success(rows: list[dict], path: Path, angle_label: str, label_of) -> None:
    """Share recovered against the initial angle, one curve per limits row, with Wilson error bars."""
    plt = report.figure()
    fig, ax = plt.subplots(figsize=(7, 4))
    for r in rows:
        xs = [e["angle_deg"] for e in r["curve"]]
        ys = [100 * e["success_rate"] for e in r["curve"]]
        err = report.share_error_bars(r["curve"])
        ax.errorbar(xs, ys, yerr=err, marker="o", capsize=3, label=label_of(r))
    ax.set_xlabel(angle_label)
    ax.set_ylabel("trials recovered (%), 95 % Wilson interval")
    ax.set_ylim(-5, 105)
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title("Recovery against the initial angle")
    report.save_figure(plt, fig, path)


def phase_portrait(p, plan, results, path: Path, angle_label: str) -> None:
    """Initial angle × initial rate, one panel per controller and estimator start: recovered or not."""
    plt = report.figure()
    panels = list(dict.fromkeys((t.coords["controller"], start_of(t.coords)) for t in plan))
    n = len(panels)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.8), squeeze=False, sharey=True)
    reps = p.flight.trials_per_point
    steps = sorted(set(p.angles_deg))
    width = 0.6 * (min(np.diff(steps)) if len(steps) > 1 else 1.0)
    for ax, (c, start) in zip(axes[0], panels, strict=True):
        for ok, marker, color, name in ((True, "o", "tab:green", "recovered"), (False, "x", "tab:red", "failed")):
            xs, ys = [], []
            for t in plan:
                co = t.coords
                r = results.get(t.trial_id)
                if r is None or co["controller"] != c or start_of(co) != start or bool(r["recovered"]) != ok:
                    continue
                angle = co.get("tilt0_deg", co["pitch0_deg"] if p.axis == "pitch" else co["roll0_deg"])
                offset = (co["repeat"] + 0.5) / reps - 0.5 if reps > 1 else 0.0
                xs.append(angle + width * offset)
                ys.append(co["rate_rad_s"])
            ax.scatter(xs, ys, marker=marker, color=color, s=22, label=name)
        title = c.upper() + ("" if start == "truth" and len(p.recovery.estimator_starts) == 1 else f", {start}")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(angle_label)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.grid(True, alpha=0.3)
    rate_name = {"roll": "roll rate p", "pitch": "pitch rate q", "tilt": "tilt rate"}[p.axis]
    axes[0][0].set_ylabel(f"initial {rate_name}, away from level (rad/s)")
    axes[0][0].legend(fontsize=8, loc="best")
    report.save_figure(plt, fig, path)


def roll_pitch_map(p, plan, results, path: Path) -> None:
    """The roll × pitch map: share recovered per start (first rate and estimator start), lines of equal tilt."""
    plt = report.figure()
    rate0, start0 = p.rates_rad_s[0], p.recovery.estimator_starts[0]
    angles = sorted(set(p.angles_deg))
    n = len(p.controllers)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.8), squeeze=False, layout="constrained")
    for ax, c in zip(axes[0], p.controllers, strict=True):
        grid = np.full((len(angles), len(angles)), np.nan)
        counts = np.zeros_like(grid)
        for t in plan:
            co = t.coords
            r = results.get(t.trial_id)
            if r is None or co["controller"] != c or co["rate_rad_s"] != rate0 or start_of(co) != start0:
                continue
            i, j = angles.index(co["pitch0_deg"]), angles.index(co["roll0_deg"])
            grid[i, j] = (0.0 if np.isnan(grid[i, j]) else grid[i, j]) + float(r["recovered"])
            counts[i, j] += 1
        with np.errstate(invalid="ignore"):
            rate = 100 * grid / counts
        step = (angles[1] - angles[0]) if len(angles) > 1 else 1.0
        extent = (angles[0] - step / 2, angles[-1] + step / 2, angles[0] - step / 2, angles[-1] + step / 2)
        im = ax.imshow(rate, origin="lower", extent=extent, vmin=0, vmax=100, cmap="RdYlGn", aspect="auto")
        rr, pp = np.meshgrid(np.linspace(extent[0], extent[1], 121), np.linspace(extent[2], extent[3], 121))
        tilt = np.degrees(np.arccos(np.clip(np.cos(np.radians(rr)) * np.cos(np.radians(pp)), -1, 1)))
        cs = ax.contour(rr, pp, tilt, levels=[15, 30, 45, 60, 75, 90], colors="k", linewidths=0.6,
                        linestyles="dashed")  # fmt: skip
        ax.clabel(cs, fmt="%g°", fontsize=7)
        ax.set_title(c.upper())
        ax.set_xlabel("initial roll (deg)")
        ax.set_ylabel("initial pitch (deg)")
    fig.colorbar(im, ax=axes[0].tolist(), label="recovered (%)")
    report.save_figure(plt, fig, path, tight=False)
