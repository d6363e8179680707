"""``quad-log plot``: one PNG of a flight from its flight log (Parquet, its killed run's parts, or CSV).

Panels (:data:`PANELS`): altitude, horizontal position, attitude (each the
truth, the estimate and the setpoint), the estimate's error against the
truth, and the rotor commands.  The log is NED (:mod:`autopilot.sitl.flight_log`);
the plot shows altitude up and angles in degrees.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

PANELS = ("altitude", "horizontal position", "attitude", "estimate - truth", "rotor commands")


class LogError(Exception):
    """A log that cannot be read or lacks a column (one line, exit status 2)."""


def read_log(path: Path) -> dict[str, np.ndarray]:
    """The flight log's numeric columns as arrays (a ``.parquet`` file or parts directory, or a ``.csv``)."""
    import pyarrow as pa
    import pyarrow.csv as pa_csv
    import pyarrow.parquet as pq

    path = Path(path)
    if not path.exists():
        raise LogError(f"LOG: {path} does not exist")
    if path.suffix == ".ulg":
        raise LogError(f"LOG: {path} is a ULog log: open it with pyulog (ulog2csv), PlotJuggler or Flight Review; "
                       "quad-log plots the .parquet and .csv ones")  # fmt: skip
    try:
        table = pa_csv.read_csv(path) if path.suffix == ".csv" else pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as err:
        raise LogError(f"LOG: {path} is not a flight log ({str(err).splitlines()[0]})") from None
    out = {}
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_floating(col.type) or pa.types.is_integer(col.type) or pa.types.is_boolean(col.type):
            out[name] = col.to_numpy(zero_copy_only=False).astype(float)
    need = ("time_s", "true_down_m", "est_down_m", "sp_down_m", "rotor1_cmd_rad_s")
    missing = [n for n in need if n not in out]
    if missing:
        raise LogError(f"LOG: {path} has no column {missing[0]} (not a quad-autopilot flight log?)")
    return out


def plot(log: dict[str, np.ndarray], title: str = ""):
    """The figure of :data:`PANELS` (matplotlib, no display needed)."""
    from matplotlib.figure import Figure

    t = log["time_s"]
    fig = Figure(figsize=(11, 13), layout="constrained")
    axes = fig.subplots(len(PANELS), 1, sharex=True)
    styles = (("true", "-", "truth"), ("est", "--", "estimate"), ("sp", ":", "setpoint"))
    ax = axes[0]
    for prefix, ls, label in styles:
        ax.plot(t, -log[f"{prefix}_down_m"], ls, label=label)
    ax.set_ylabel("altitude, m (up)")
    ax = axes[1]
    for axis in ("north", "east"):
        for prefix, ls, label in styles:
            ax.plot(t, log[f"{prefix}_{axis}_m"], ls, label=f"{axis} {label}")
    ax.set_ylabel("position, m")
    ax = axes[2]
    for angle in ("roll", "pitch", "yaw"):
        for prefix, ls, label in styles:
            ax.plot(t, np.degrees(log[f"{prefix}_{angle}_rad"]), ls, label=f"{angle} {label}")
    ax.set_ylabel("attitude, deg (NED)")
    ax = axes[3]
    for axis in ("north", "east", "down"):
        ax.plot(t, log[f"est_{axis}_m"] - log[f"true_{axis}_m"], label=f"{axis}, m")
    for angle in ("roll", "pitch", "yaw"):
        err = np.angle(np.exp(1j * (log[f"est_{angle}_rad"] - log[f"true_{angle}_rad"])))
        ax.plot(t, np.degrees(err), "--", label=f"{angle}, deg")
    ax.set_ylabel("estimate - truth")
    ax = axes[4]
    for i in range(1, 5):
        ax.plot(t, log[f"rotor{i}_cmd_rad_s"], label=f"rotor {i}")
    ax.set_ylabel("command, rad/s")
    ax.set_xlabel("time, s")
    for ax, name in zip(axes, PANELS, strict=True):
        ax.set_title(name, loc="left")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="x-small", ncol=3)
    if title:
        fig.suptitle(title)
    return fig


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="quad-log", description="Look at a quad-autopilot flight log.")
    sub = p.add_subparsers(dest="command", required=True)
    pl = sub.add_parser("plot", help="altitude, position, attitude, estimate against truth, rotor commands (PNG)")
    pl.add_argument("log", type=Path, metavar="LOG", help="a flight log: .parquet, .parquet.parts (killed run), .csv")
    pl.add_argument("--out", type=Path, default=None, metavar="FILE.png", help="default: LOG with .png")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``quad-log``."""
    args = build_parser().parse_args(argv)
    out = args.out or args.log.with_name(args.log.name.split(".")[0] + ".png")
    try:
        fig = plot(read_log(args.log), title=args.log.name)
        fig.savefig(out, dpi=90)
    except LogError as err:
        print(f"quad-log: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"quad-log: error: --out: cannot write {out}: {err.strerror}", file=sys.stderr)
        return 2
    print(f"quad-log: wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
