"""The autopilot process over real UDP: pacing, stream rates, command latency, parameter download.

Prints one JSON object, every figure measured in this run against a real
``quad-autopilot`` process on loopback, with pymavlink as the ground station:

* deadline misses at ``--speedup 1`` with SDRE at 500 Hz (target < 0.5 %),
  beside the machine's floor: the same pacing (``autopilot.sitl.loop.Pacer``) in
  a bare process that only burns the autopilot's measured compute time per
  sample, so that what the host's scheduler costs is told from what ours does;
* achieved ATTITUDE rate against the requested 50 Hz and 200 Hz (within 2 %),
  counted on the vehicle's own ``time_boot_ms``;
* COMMAND_LONG -> COMMAND_ACK round trip, median and p99 (target median < 10 ms);
* time to download all parameters (target < 0.3 s);
* real-time factor at ``--speedup max`` with telemetry on, LQG (target >= 20x).

Run: ``python benchmarks/link.py [--duration S]`` (default 60 s for the pacing run).
``--baseline DIR`` runs the lockstep measurement on the source tree in DIR too
(e.g. ``git archive REV | tar -x -C DIR``: any commit, before or after the
folder-per-role layout, as each tree's autopilot starts from its own
pyproject entry point), alternating with this tree's runs in the same
session, and prints both; ``--lockstep-only`` skips the pacing run.
``--startup-runs N`` also times N starts (of each tree, alternating) from launch to the first HEARTBEAT.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from benchmarks.live_vehicle import LiveVehicle  # noqa: E402

M = mavutil.mavlink
ROOT = Path(__file__).resolve().parents[1]


class Vehicle(LiveVehicle):
    """A quad-autopilot subprocess and a pymavlink ground station listening for it, once it has said hello."""

    def __init__(self, *args: str, **kwargs):
        super().__init__(*args, **kwargs)
        if self.gcs.wait_heartbeat(timeout=30) is None:
            self.close()
            raise RuntimeError("no heartbeat from the autopilot")

    def recv(self, kinds, timeout=2.0):
        return self.gcs.recv_match(type=kinds, blocking=True, timeout=timeout)


def entry_point(tree: Path) -> tuple[str, str]:
    """The ``quad-autopilot`` entry point (module, function) of the source tree ``tree``, from its pyproject.toml."""
    scripts = tomllib.loads((tree / "pyproject.toml").read_text())["project"]["scripts"]
    module, func = scripts["quad-autopilot"].split(":")
    return module, func


class TreeVehicle:
    """The ``quad-autopilot`` of source tree ``tree`` (its own entry point, the tree first on its path) sending to a
    pymavlink ground station, with only the options every tree's autopilot has had."""

    def __init__(self, tree: Path, *args: str, speedup: str = "max", duration_s: float = 900.0):
        self.gcs = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255, source_component=190)
        module, func = entry_point(tree)
        self._workdir = tempfile.TemporaryDirectory(prefix="quadpilot-bench-")
        self._err = open(Path(self._workdir.name) / "autopilot.stderr", "wb")  # noqa: SIM115 - closed in close()
        code = f"import sys; sys.path.insert(0, {str(tree)!r}); from {module} import {func} as m; sys.exit(m())"
        cmd = [sys.executable, "-c", code, "--mavlink", f"udpout:127.0.0.1:{self.gcs.port.getsockname()[1]}",
               "--speedup", str(speedup), "--duration", str(duration_s), *args]  # fmt: skip
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=self._err, stderr=self._err,
                                     env=dict(os.environ, PYTHONPATH=str(tree)), cwd=self._workdir.name)  # fmt: skip
        if self.gcs.wait_heartbeat(timeout=300) is None:  # a tree's first start may compile its kernels
            self.close()
            raise RuntimeError(f"no heartbeat from the autopilot of {tree}")

    def recv(self, kinds, timeout=2.0):
        return self.gcs.recv_match(type=kinds, blocking=True, timeout=timeout)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._err.close()
        self.gcs.close()
        self._workdir.cleanup()


def drain(v: Vehicle) -> None:
    """Drop what has queued up in the socket, so the next message read is current."""
    while v.gcs.recv_match(blocking=False) is not None:
        pass


def take_off(v: Vehicle, altitude_m: float = 2.5, timeout: float = 60.0) -> None:
    """Wait for the pre-arm checks, arm, take off (MAVSDK style: NaN parameters) and climb."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        s = v.recv("SYS_STATUS", 1.0)
        if s is not None and s.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK:
            break
    nan = float("nan")
    for command, params in ((M.MAV_CMD_COMPONENT_ARM_DISARM, (1, 0, 0, 0, 0, 0, 0)),
                            (M.MAV_CMD_NAV_TAKEOFF, (nan, nan, nan, nan, nan, nan, altitude_m))):  # fmt: skip
        v.gcs.mav.command_long_send(v.gcs.target_system, 1, command, 0, *params)
        while True:
            ack = v.recv("COMMAND_ACK", 5.0)
            if ack is None:
                raise RuntimeError(f"no ACK for command {command}")
            if ack.command == command:
                if ack.result != M.MAV_RESULT_ACCEPTED:
                    raise RuntimeError(f"command {command} refused: {ack}")
                break
    while time.monotonic() < end:
        msg = v.recv("GLOBAL_POSITION_INT", 1.0)
        if msg is not None and msg.relative_alt > (altitude_m - 0.2) * 1000:
            return
    raise RuntimeError("did not reach the takeoff altitude")


def named_value(v: Vehicle, name: str, timeout: float = 3.0) -> float:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        msg = v.recv("NAMED_VALUE_FLOAT", 0.5)
        if msg is not None and msg.name == name:
            return float(msg.value)
    raise RuntimeError(f"no NAMED_VALUE_FLOAT {name}")


def set_interval(v: Vehicle, msg_id: int, interval_us: int) -> None:
    v.gcs.mav.command_long_send(v.gcs.target_system, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, interval_us,
                                0, 0, 0, 0, 0)  # fmt: skip
    ack = v.recv("COMMAND_ACK", 3)
    if ack is None or ack.result != M.MAV_RESULT_ACCEPTED:
        raise RuntimeError(f"SET_MESSAGE_INTERVAL refused: {ack}")


def attitude_rate(v: Vehicle, rate_hz: float, seconds: float = 10.0) -> dict:
    set_interval(v, M.MAVLINK_MSG_ID_ATTITUDE, int(round(1e6 / rate_hz)))
    time.sleep(0.5)  # let the new rate settle
    drain(v)
    first = last = None
    count = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        msg = v.recv("ATTITUDE", 1.0)
        if msg is None:
            continue
        if first is None:
            first = msg.time_boot_ms
        else:
            count += 1
        last = msg.time_boot_ms
    achieved = count / ((last - first) / 1000.0)
    return {"requested_hz": rate_hz, "achieved_hz": achieved, "error_pct": 100 * (achieved - rate_hz) / rate_hz}


def command_round_trip(v: Vehicle, n: int = 200) -> dict:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        v.gcs.mav.command_long_send(v.gcs.target_system, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                    M.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)  # fmt: skip
        while True:
            ack = v.recv("COMMAND_ACK", 2.0)
            if ack is None:
                raise RuntimeError("no COMMAND_ACK")
            if ack.command == M.MAV_CMD_REQUEST_MESSAGE:
                break
        times.append(time.perf_counter() - t0)
        time.sleep(0.005)
    t = np.array(times) * 1e3
    return {"n": n, "median_ms": float(np.median(t)), "p99_ms": float(np.percentile(t, 99))}


def parameter_download(v: Vehicle) -> dict:
    t0 = time.perf_counter()
    v.gcs.mav.param_request_list_send(v.gcs.target_system, 1)
    seen: set[int] = set()
    count = None
    while count is None or len(seen) < count:
        msg = v.recv("PARAM_VALUE", 2.0)
        if msg is None:
            raise RuntimeError(f"parameter download stalled at {len(seen)}/{count}")
        count = msg.param_count
        seen.add(msg.param_index)
    return {"count": count, "seconds": time.perf_counter() - t0}


def _sim_time_and_misses(v: Vehicle) -> tuple[float, float]:
    """(simulated s, deadline misses so far) from the vehicle's own telemetry."""
    drain(v)
    pct = None
    while pct is None:
        msg = v.recv("NAMED_VALUE_FLOAT", 2.0)
        if msg is None:
            raise RuntimeError("no NAMED_VALUE_FLOAT")
        if msg.name == "miss_pct":
            pct, t = float(msg.value), msg.time_boot_ms / 1000.0
    return t, pct / 100.0 * t * 500.0  # misses = pct x samples (500 Hz)


# The floor: the autopilot's pacer and its sleeps (a batch ahead, then until due) around nothing but a busy wait as long as its samples take.
_FLOOR = """
import asyncio, json, sys, time
from autopilot.sitl.loop import PACE_AHEAD_S, Pacer, TIMER_SLACK_S
work_s, seconds, period = float(sys.argv[1]), float(sys.argv[2]), 0.002
async def main():
    pacer = Pacer(period, time.monotonic())
    for k in range(1, int(seconds / period) + 1):
        end = time.perf_counter() + work_s
        while time.perf_counter() < end:
            pass
        wait_s = pacer.sample_done(time.monotonic())
        if wait_s > PACE_AHEAD_S:
            await asyncio.sleep(wait_s - TIMER_SLACK_S)
        elif k % 10 == 0:
            await asyncio.sleep(0)
    print(json.dumps({"samples": k, "misses": pacer.misses, "slip_s": pacer.slip_s}))
asyncio.run(main())
"""


def machine_floor(work_s: float, seconds: float) -> dict:
    """Deadline misses of a bare 500 Hz loop with the autopilot's pacing and ``work_s`` of compute per sample."""
    out = subprocess.run([sys.executable, "-c", _FLOOR, str(work_s), str(seconds)], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).resolve().parents[1])  # fmt: skip
    r = json.loads(out.stdout)
    return {"work_us_per_sample": work_s * 1e6, "seconds": seconds, "deadline_miss_pct": 100 * r["misses"] / r["samples"],
            "schedule_slip_s": r["slip_s"]}  # fmt: skip


def pacing(duration_s: float) -> dict:
    """SDRE at 500 Hz in real time, hovering at 2.5 m: the misses over ``duration_s`` of flight."""
    v = Vehicle("--controller", "sdre", "--rate", "500", speedup=1)
    try:
        take_off(v)
        t0, m0 = _sim_time_and_misses(v)
        slip0, w0 = named_value(v, "slip_s"), time.monotonic()
        time.sleep(duration_s)
        t1, m1 = _sim_time_and_misses(v)
        slip1, w1 = named_value(v, "slip_s"), time.monotonic()
        ctrl_us = named_value(v, "ctrl_us")
        loop_us = float(np.median([named_value(v, "loop_us") for _ in range(25)]))
        rates = [attitude_rate(v, 50.0), attitude_rate(v, 200.0)]
        rtt = command_round_trip(v)
        params = parameter_download(v)
    finally:
        v.close()
    samples = (t1 - t0) * 500.0
    return {"flight_s": t1 - t0, "wall_s": w1 - w0, "deadline_misses": round(m1 - m0),
            "deadline_miss_pct": 100 * (m1 - m0) / samples, "schedule_slip_s": slip1 - slip0,
            "controller_us_median": ctrl_us, "loop_us_median": loop_us,
            "machine_floor": machine_floor(loop_us * 1e-6, min(duration_s, 30.0)),
            "attitude_rates": rates, "command_round_trip": rtt, "parameter_download": params}  # fmt: skip


def lockstep(duration_s: float = 60.0, tree: Path | None = None) -> dict:
    """LQG at --speedup max with the default telemetry streams, flying: simulated over wall time.

    A minute of flight (about 3 s of wall time): shorter windows scatter by +-20 % on a shared machine.
    ``tree``: run the autopilot of that source tree (`TreeVehicle`); None: this one's, started the same way.
    """
    v = TreeVehicle(ROOT if tree is None else tree, "--controller", "lqg", duration_s=duration_s + 30.0)
    try:
        take_off(v)
        drain(v)
        first = v.recv("ATTITUDE", 2.0)
        w0 = time.perf_counter()
        received = 0
        last = first
        while time.perf_counter() - w0 < 10.0 and last.time_boot_ms - first.time_boot_ms < duration_s * 1000:
            msg = v.gcs.recv_match(blocking=True, timeout=1.0)
            if msg is None:
                break
            received += 1
            if msg.get_type() == "ATTITUDE":
                last = msg
        wall = time.perf_counter() - w0
    finally:
        v.close()
    simulated = (last.time_boot_ms - first.time_boot_ms) / 1000.0
    return {"simulated_s": simulated, "wall_s": wall, "real_time_factor": simulated / wall,
            "telemetry_messages_received": received}  # fmt: skip


def startup_s(tree: Path | None = None) -> float:
    """Wall seconds from launching a tree's ``quad-autopilot`` (LQG, real time) to its first HEARTBEAT."""
    t0 = time.monotonic()
    v = TreeVehicle(ROOT if tree is None else tree, "--controller", "lqg", speedup="1", duration_s=60.0)
    took = time.monotonic() - t0
    v.close()
    return took


def _startup_summary(runs: list[float]) -> dict:
    return {"runs_s": [round(r, 3) for r in runs], "median_s": statistics.median(runs)}


def _median_run(runs: list[dict]) -> dict:
    ls = dict(sorted(runs, key=lambda r: r["real_time_factor"])[len(runs) // 2])
    ls["real_time_factor_runs"] = [r["real_time_factor"] for r in runs]
    return ls


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of the real-time SDRE pacing run")
    parser.add_argument("--baseline", type=Path, default=None, metavar="DIR",
                        help="a source tree to run the lockstep measurement on too, alternating with this one")  # fmt: skip
    parser.add_argument("--lockstep-only", action="store_true", help="skip the real-time pacing run")
    parser.add_argument("--runs", type=int, default=3, help="lockstep runs (of each tree), judged by their median")
    parser.add_argument("--startup-runs", type=int, default=0, metavar="N",
                        help="also time N starts to the first HEARTBEAT (of each tree, alternating)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.baseline is not None:
        try:
            entry_point(args.baseline)
        except (OSError, KeyError, ValueError, tomllib.TOMLDecodeError):
            parser.error(f"--baseline: {args.baseline} is not a quadpilot source tree (no quad-autopilot in its "
                         "pyproject.toml)")  # fmt: skip
    if args.runs < 1:
        parser.error(f"--runs: must be >= 1, got {args.runs}")
    if args.startup_runs < 0:
        parser.error(f"--startup-runs: must be >= 0, got {args.startup_runs}")
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    p = None if args.lockstep_only else pacing(args.duration)
    # the machine is shared and noisy: several lockstep runs, judged by their median (alternating with the
    # baseline's, so that both see the same load)
    runs, baseline_runs = [], []
    for _ in range(args.runs):
        if args.baseline is not None:
            baseline_runs.append(lockstep(tree=args.baseline))
        runs.append(lockstep())
    starts, baseline_starts = [], []
    for _ in range(args.startup_runs):
        starts.append(startup_s())
        if args.baseline is not None:
            baseline_starts.append(startup_s(args.baseline))
    ls = _median_run(runs)
    result = {
        "benchmark": "link",
        "load_average_1_5_15_min": list(os.getloadavg()),
        "pacing_sdre_500hz_speedup_1": p,
        "lockstep_lqg": ls,
        "targets": {
            "deadline_miss_pct_below": 0.5,
            "attitude_rate_error_pct_within": 2.0,
            "command_round_trip_median_ms_below": 10.0,
            "parameter_download_s_below": 0.3,
            "lockstep_real_time_factor_at_least": 20.0,
        },
    }
    if baseline_runs:
        old = _median_run(baseline_runs)
        result["lockstep_lqg_baseline"] = dict(old, tree=str(args.baseline))
        result["lockstep_factor_new_over_baseline"] = ls["real_time_factor"] / old["real_time_factor"]
    if starts:
        result["startup_to_first_heartbeat"] = _startup_summary(starts)
    if baseline_starts:
        result["startup_to_first_heartbeat_baseline"] = dict(_startup_summary(baseline_starts), tree=str(args.baseline))
    result["meets"] = {"lockstep": ls["real_time_factor"] >= 20.0}
    if p is not None:
        result["meets"].update({
            "deadline_misses": p["deadline_miss_pct"] < 0.5,
            "attitude_rates": all(abs(r["error_pct"]) <= 2.0 for r in p["attitude_rates"]),
            "command_round_trip": p["command_round_trip"]["median_ms"] < 10.0,
            "parameter_download": p["parameter_download"]["seconds"] < 0.3,
        })  # fmt: skip
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
