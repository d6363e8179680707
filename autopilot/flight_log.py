"""The flight log: true state, estimate, setpoint, rotor commands and timing at the control rate (CSV).

Written line by line and flushed at least once per second (wall clock), so
after ``kill -9`` it is readable and misses at most the last second.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

STATE = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r")
COLUMNS = (
    ["time_s", "mode", "armed", "controller"]
    + [f"true_{n}" for n in STATE]
    + [f"est_{n}" for n in STATE]
    + [f"rotor{i}_cmd_rad_s" for i in range(1, 5)]
    + ["controller_us", "loop_us", "deadline_misses", "battery_v"]
)


class FlightLog:
    """CSV flight log. Frames: the paper's (K0 z-up, body FLU), SI units, angles in rad."""

    def __init__(self, path: Path, flush_interval_s: float = 1.0):
        self.path = Path(path)
        self._file = open(self.path, "w", newline="")  # noqa: SIM115 - closed in close()
        self._writer = csv.writer(self._file)
        self._writer.writerow(COLUMNS)
        self._interval = flush_interval_s
        self._last_flush = -float("inf")

    def write(self, ap) -> None:
        truth = ap.world.truth.euler_state()
        est = ap.onboard.estimator.estimate.x
        out = ap.onboard.last_output
        ctrl_us = 0.0 if out is None else out.compute_time_s * 1e6
        self._writer.writerow(
            [f"{ap.time_s:.4f}", ap.modes.mode.value, int(ap.modes.armed), ap.onboard.label]
            + [f"{v:.6g}" for v in truth]
            + [f"{v:.6g}" for v in est]
            + [f"{v:.2f}" for v in ap._cmd]
            + [f"{ctrl_us:.1f}", f"{ap.loop_compute_s * 1e6:.1f}", ap.deadline_misses,
               f"{ap.world.truth.battery_voltage_v:.3f}"]  # fmt: skip
        )

    def maybe_flush(self, now_s: float) -> None:
        if now_s - self._last_flush >= self._interval:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._last_flush = now_s

    def close(self) -> None:
        if not self._file.closed:
            self._file.flush()
            self._file.close()
