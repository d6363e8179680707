"""What every study writes next to its resume store: report.md, results.csv, summary.json, provenance.

``report.md`` holds the study's own sections (tables and PNG plots, written
by the study) and a *Reproduce* section: the exact command with every option
spelled out, the command as it was typed, the versions of Python, the
numerical libraries and this package (with its git commit), the machine and
its load during the run.
"""

from __future__ import annotations

import csv
import importlib.metadata
import json
import os
import platform
import shlex
import subprocess
from pathlib import Path

from .execution import RunStats
from .trials import Trial

REPORT_NAME = "report.md"
RESULTS_CSV = "results.csv"
SUMMARY_JSON = "summary.json"
_PACKAGES = ("numpy", "scipy", "numba", "matplotlib", "dask", "distributed", "rich")


def fmt(value, digits: int = 3, unit: str = "") -> str:
    """A table cell: numbers to ``digits`` significant digits, None as an em dash."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value}{unit}"
    if isinstance(value, float):
        if value.is_integer() and abs(value) < 1e7:
            return f"{int(value)}{unit}"
        if 10**digits <= abs(value) < 1e7:
            return f"{value:.0f}{unit}"
        return f"{value:.{digits}g}{unit}"
    return f"{value}{unit}"


def share_error_bars(curve: list[dict]) -> list[list[float]]:
    """``yerr`` for ``errorbar`` (percent) from curve entries with ``success_rate``, ``ci95_low``, ``ci95_high``."""
    low = [100 * (e["success_rate"] - e["ci95_low"]) for e in curve]
    high = [100 * (e["ci95_high"] - e["success_rate"]) for e in curve]
    return [low, high]


def md_table(headers: list[str], rows: list[list]) -> str:
    """A GitHub-flavoured markdown table (cells already formatted, or formatted by :func:`fmt`)."""
    cells = [[c if isinstance(c, str) else fmt(c) for c in row] for row in rows]
    out = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    out += ["| " + " | ".join(row) + " |" for row in cells]
    return "\n".join(out) + "\n"


def versions() -> dict:
    """Python, the numerical libraries, this package and its git commit."""
    out = {"python": platform.python_version()}
    for name in ("quadpilot", *_PACKAGES):
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    out["git_commit"] = _git_commit()
    return out


def _git_commit() -> str | None:
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", "autopilot", "sim"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return head + (" (with uncommitted changes in autopilot/ or sim/)" if dirty else "")


def machine(stats: RunStats) -> dict:
    return {
        "platform": platform.platform(),
        "processor": platform.machine(),
        "cpus_visible": os.cpu_count(),
        "backend": stats.backend,
        "worker_slots": stats.slots,
        "load_average_1_5_15_min": stats.load_average,
    }


def write_results_csv(path: Path, plan: list[Trial], results: dict[str, dict]) -> int:
    """One row per finished trial of ``plan``: id, grid point, seed, results (traces left out). Rows written."""
    coord_keys: list[str] = []
    result_keys: list[str] = []
    rows = []
    for t in plan:
        r = results.get(t.trial_id)
        if r is None:
            continue
        for k in t.coords:
            if k not in coord_keys:
                coord_keys.append(k)
        for k in r:
            if k != "trace" and k not in result_keys:
                result_keys.append(k)
        rows.append((t, r))
    columns = ["trial_id", "index", *coord_keys, "seed", *result_keys]
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for t, r in rows:
            c = t.coords
            w.writerow([t.trial_id, t.index, *(c.get(k, "") for k in coord_keys), t.case.seed,
                        *("" if r.get(k) is None else r.get(k) for k in result_keys)])  # fmt: skip
    return len(rows)


def estimators(plan: list[Trial]) -> dict:
    """``{estimator as flown: {switch: on} or None (the true state)}`` of the plan's flights."""
    from autopilot.onboard import estimator_options

    out = {}
    for t in plan:
        c = t.case
        key = estimator_options(c.estimator, c.controller.removesuffix("-tc"))
        name = "truth" if key is None else key.spec()
        if name not in out:
            out[name] = None if key is None else key.as_dict()
    return out


def estimators_section(used: dict) -> str:
    """The switches of every estimator the study flew (what ``--estimator`` resolved to)."""
    rows = [[name, "— (the true state)" if sw is None else (", ".join(k for k, v in sw.items() if v) or
             "none: the paper's steady-state LQE")] for name, sw in used.items()]  # fmt: skip
    return "\n".join(["## Estimator switches", "", md_table(["estimator", "switches on"], rows)])


def reproduce_section(resolved_argv: list[str], argv: list[str], stats: RunStats, vers: dict, mach: dict) -> str:
    rate = stats.trials_per_s
    load = mach["load_average_1_5_15_min"]
    lines = [
        "## Reproduce",
        "",
        "```",
        shlex.join(resolved_argv),
        "```",
        "",
        f"As invoked: `{shlex.join(argv)}`. Rerunning the same command with the same `--out` reuses the "
        f"finished trials of `trials.jsonl` (the results do not depend on the workers or the backend).",
        "",
        f"This run: {stats.total} trials, {stats.computed} flown now and {stats.reused} reused from an earlier "
        f"run, in {stats.wall_s:.1f} s on {stats.backend}"
        + (f" ({rate:.2f} trials/s)" if rate else "")
        + f"; load average (1, 5, 15 min) at the start {load.get('start')}, at the end {load.get('end')} "
        f"on {mach['cpus_visible']} CPUs ({mach['platform']}).",
        "",
        md_table(["package", "version"], [[k, fmt(v)] for k, v in vers.items()]),
        "Files: `results.csv` (one row per trial), `summary.json` (the figures above), `trials.jsonl` "
        "(every finished trial, the resume store).",
        "",
    ]
    return "\n".join(lines)


def write_report(out_dir: Path, title: str, intro: str, sections: list[str], summary: dict, plan: list[Trial],
                 results: dict[str, dict], stats: RunStats, resolved_argv: list[str], argv: list[str]) -> dict:  # fmt: skip
    """Write report.md, results.csv and summary.json into ``out_dir``; the summary with its provenance."""
    vers = versions()
    mach = machine(stats)
    write_results_csv(out_dir / RESULTS_CSV, plan, results)
    used = estimators(plan)
    doc = [f"# {title}", "", intro, "", *sections, estimators_section(used),
           reproduce_section(resolved_argv, argv, stats, vers, mach)]  # fmt: skip
    (out_dir / REPORT_NAME).write_text("\n".join(doc), encoding="utf-8")
    full = {
        **summary,
        "estimators": used,
        "run": {
            "trials": stats.total,
            "computed": stats.computed,
            "reused": stats.reused,
            "errors": stats.errors,
            "wall_s": round(stats.wall_s, 3),
            "trials_per_s": stats.trials_per_s,
            "unreadable_store_lines": stats.skipped_lines,
        },  # fmt: skip
        "command": shlex.join(resolved_argv),
        "invoked": shlex.join(argv),
        "versions": vers,
        "machine": mach,
        "files": {
            "report": str(out_dir / REPORT_NAME),
            "results_csv": str(out_dir / RESULTS_CSV),
            "store": str(out_dir / "trials.jsonl"),
        },  # fmt: skip
    }
    (out_dir / SUMMARY_JSON).write_text(json.dumps(full, indent=2) + "\n", encoding="utf-8")
    return full


def figure():
    """A new matplotlib figure on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def save_figure(plt, fig, path: Path, *, tight: bool = True) -> None:
    """Lay out (unless ``tight`` is False: a figure with its own colour-bar layout), write the PNG, free the figure."""
    if tight:
        fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def finish_recovery_axes(tilt_ax, altitude_ax, alt0_m: float, tilt_label: str) -> None:
    """Labels, grid and the start altitude of a recovery-trajectory figure (tilt above, altitude below)."""
    tilt_ax.set_ylabel(tilt_label)
    tilt_ax.grid(True, alpha=0.3)
    tilt_ax.legend(fontsize=8)
    altitude_ax.axhline(alt0_m, color="k", lw=0.5)
    altitude_ax.set_ylabel("true altitude (m)")
    altitude_ax.set_xlabel("time (s)")
    altitude_ax.grid(True, alpha=0.3)
