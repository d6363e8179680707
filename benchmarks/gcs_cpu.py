"""The ground station's CPU: ``quad-gcs``'s app showing a live autopilot, in cores (CPU seconds per wall second).

Prints one JSON object.  One real ``quad-autopilot`` (this tree's, real time,
on the ground, default telemetry streams) sends to a loopback port; the
ground station's app (`groundstation.tui.app.GcsApp`, headless through
Textual's ``App.run_test`` at 140 x 45 cells) listens there in a child
process, connects, settles for ``--settle`` seconds, and is measured for
``--seconds``: its process CPU over the wall time, the telemetry datagrams it
received per second (the same load for every run), and how often each widget
drew.  ``--baseline DIR`` runs the same child on the ground station of the
source tree in DIR too, alternating with this tree's runs against the same
autopilot, so both see the same telemetry and the same machine.

Run: ``.venv/bin/python benchmarks/gcs_cpu.py`` (``--runs``, ``--seconds``, ``--baseline DIR``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The child: this file run with ``--child PORT SETTLE SECONDS`` on a tree's PYTHONPATH.
SIZE = (140, 45)


def child(port: int, settle_s: float, seconds: float) -> dict:
    """The app on ``udpin:127.0.0.1:port``: cores, datagrams and draws per second over ``seconds``."""
    import asyncio
    import collections

    from textual.widget import Widget

    from groundstation.core import ClientCore
    from groundstation.tui.app import GcsApp
    from groundstation.tui.attitude import AttitudeIndicator

    counts: collections.Counter = collections.Counter()

    def counted(cls, name: str, key: str) -> None:
        inner = getattr(cls, name)

        def wrapper(self, *args, **kwargs):
            counts[f"{key}:{type(self).__name__}"] += 1
            return inner(self, *args, **kwargs)

        setattr(cls, name, wrapper)

    counted(ClientCore, "receive", "received")
    counted(Widget, "_render_content", "drawn")
    counted(AttitudeIndicator, "render_line", "lines")

    async def run() -> dict:
        app = GcsApp(f"udpin:127.0.0.1:{port}", sysid=1)
        async with app.run_test(size=SIZE):
            deadline = time.monotonic() + 60.0
            while (app.core is None or app.core.state.heartbeat is None) and time.monotonic() < deadline:
                await asyncio.sleep(0.1)
            await asyncio.sleep(settle_s)
            counts.clear()
            c0, w0 = time.process_time(), time.monotonic()
            await asyncio.sleep(seconds)
            cpu, wall = time.process_time() - c0, time.monotonic() - w0
            per_s = {k: round(v / wall, 1) for k, v in sorted(counts.items())}
        return {"cores": cpu / wall, "wall_s": wall, "per_s": per_s}

    return asyncio.run(run())


def run_child(tree: Path, port: int, settle_s: float, seconds: float) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child", str(port), str(settle_s),
                          str(seconds)], capture_output=True, text=True, env=env, cwd=tree, timeout=300)  # fmt: skip
    if out.returncode != 0:
        raise RuntimeError(f"the ground station of {tree} failed: {out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _median(runs: list[dict]) -> dict:
    return {"cores": statistics.median(r["cores"] for r in runs), "runs_cores": [round(r["cores"], 3) for r in runs],
            "per_s_of_median_run": sorted(runs, key=lambda r: r["cores"])[len(runs) // 2]["per_s"]}  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=15.0, help="wall seconds measured per run")
    parser.add_argument("--settle", type=float, default=5.0, help="wall seconds after connecting before measuring")
    parser.add_argument("--runs", type=int, default=3, help="runs of each tree, judged by their median")
    parser.add_argument("--baseline", type=Path, default=None, metavar="DIR",
                        help="a source tree whose ground station is measured too, alternating with this one")  # fmt: skip
    parser.add_argument("--child", nargs=3, metavar=("PORT", "SETTLE", "SECONDS"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child(int(args.child[0]), float(args.child[1]), float(args.child[2]))))
        return 0
    if args.baseline is not None and not (args.baseline / "groundstation" / "tui" / "app.py").is_file():
        parser.error(f"--baseline: {args.baseline} is not a quadpilot source tree")
    if not (args.seconds > 0 and args.settle >= 0 and args.runs >= 1):
        parser.error("--seconds must be > 0, --settle >= 0 and --runs >= 1")
    sys.path.insert(0, str(ROOT))
    from benchmarks.live_vehicle import LiveVehicle

    vehicle = LiveVehicle(speedup=1, duration_s=3600.0)  # its pymavlink socket is let go: the app binds the port
    port = vehicle.port
    vehicle.gcs.close()
    runs, baseline_runs = [], []
    try:
        for _ in range(args.runs):
            runs.append(run_child(ROOT, port, args.settle, args.seconds))
            if args.baseline is not None:
                baseline_runs.append(run_child(args.baseline.resolve(), port, args.settle, args.seconds))
    finally:
        vehicle.autopilot.stop()
    result = {"what": "quad-gcs app CPU, cores, a live autopilot on the ground (real time, default streams)",
              "size_cells": list(SIZE), "seconds": args.seconds, "load_average_1min": os.getloadavg()[0],
              "gcs": _median(runs)}  # fmt: skip
    if baseline_runs:
        result["gcs_baseline"] = dict(_median(baseline_runs), tree=str(args.baseline))
        result["cpu_new_over_baseline"] = result["gcs"]["cores"] / result["gcs_baseline"]["cores"]
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
