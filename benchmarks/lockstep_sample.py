"""One lock-step sample of the autopilot process, counted in instructions: SimulatedVehicle + the sans-IO MAVLink side.

Flies the lock-step flight of ``tests/autopilot/lockstep_witness.py`` as far
as a steady hover (LQG, the default sensors and telemetry streams, a
pymavlink ground station sending a HEARTBEAT every simulated second on the
sans-IO seam), then measures ``--samples`` samples of it: under callgrind
(``--instr-atstart=no``, switched on and off around the measured samples
with ``callgrind_control -i``) the instructions per sample, which a busy
machine does not scatter (the trees then run side by side: minutes each);
and, in a plain run, the CPU time per sample.
``--baseline DIR`` measures the source tree in DIR too (e.g. ``git archive
main | tar -x -C DIR``), alternating with this tree's runs, and prints both.

Run: ``python benchmarks/lockstep_sample.py [--samples N] [--runs R] [--baseline DIR] [--no-callgrind]``;
prints one JSON object.  ``--worker`` is the measured process itself.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _worker(samples: int, callgrind: bool) -> dict:
    """Take off, hover, measure ``samples`` samples; runs inside the tree on ``sys.path[0]``."""
    import math

    from pymavlink.dialects.v20 import common as M

    from autopilot.autopilot import AutopilotOptions
    from autopilot.sitl.simulated_vehicle import SimulatedVehicle, SimulatorOptions
    from sim.params import load_vehicle

    class Sink:
        def __init__(self):
            self.frames = []

        def write(self, data):
            self.frames.append(bytes(data))

    sim = SimulatedVehicle(load_vehicle("default"), AutopilotOptions(position_sensor=True),
                           simulator=SimulatorOptions(seed=7))  # fmt: skip
    ap = sim.autopilot
    gcs = M.MAVLink(Sink(), 255, 190)
    parser = M.MAVLink(None)
    parser.robust_parsing = True
    next_heartbeat = [0.0]
    received = [0]

    def send(msg):
        gcs.send(msg)
        return sim.receive(gcs.file.frames.pop())

    def step(n, decode=True):
        for _ in range(n):
            if ap.time_s >= next_heartbeat[0]:
                send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
                next_heartbeat[0] = ap.time_s + 1.0
            frames = sim.step()
            received[0] += len(frames)
            if decode:
                for data in frames:
                    parser.parse_buffer(data)

    def command(cmd, *params):
        p = list(params) + [0.0] * (7 - len(params))
        replies = send(M.MAVLink_command_long_message(1, 1, cmd, 0, *p))
        for data in replies:
            for msg in parser.parse_buffer(data) or ():
                if msg.get_type() == "COMMAND_ACK" and msg.command == cmd:
                    return msg.result
        return None

    rate = ap.rate_hz
    step(int(2.1 * rate))
    assert command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED, "arming refused"
    assert command(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7) == M.MAV_RESULT_ACCEPTED, "takeoff refused"
    step(int(9 * rate))  # up and settled in the hover (1 s spool-up, the ramped climb to 2.5 m done by ~6 s)
    received[0] = 0
    t_sim0 = ap.time_s
    if callgrind:
        subprocess.run(["callgrind_control", "-i", "on", str(os.getpid())], check=True, capture_output=True)
    c0 = time.process_time()
    step(samples, decode=False)
    cpu = time.process_time() - c0
    if callgrind:
        subprocess.run(["callgrind_control", "-i", "off", str(os.getpid())], check=True, capture_output=True)
    simulated = ap.time_s - t_sim0
    return {"samples": samples, "simulated_s": simulated, "messages": received[0],
            "messages_per_simulated_s": received[0] / simulated, "cpu_us_per_sample": 1e6 * cpu / samples,
            "altitude_m": float(sim.world.truth.position_m[2]), "mode": ap.modes.mode.value,
            "autopilot_package": str(Path(sys.modules["autopilot"].__file__).parent)}  # fmt: skip


def _start(tree: Path, samples: int, callgrind: bool, out: Path) -> tuple[subprocess.Popen, Path]:
    """The worker on source tree ``tree`` in its own process (under callgrind, writing ``out``, when asked)."""
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1", MAVLINK20="1")
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--samples", str(samples)]
    if callgrind:
        cmd = ["valgrind", "--tool=callgrind", "--instr-atstart=no", "--dump-instr=no",
               f"--callgrind-out-file={out}", *cmd, "--callgrind"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=tree, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, out


def _finish(proc: subprocess.Popen, out: Path, tree: Path, samples: int, callgrind: bool) -> dict:
    stdout, stderr = proc.communicate()
    if proc.returncode != 0:
        raise RuntimeError(f"worker on {tree} failed:\n{stderr[-3000:]}")
    result = json.loads(stdout.strip().splitlines()[-1])
    if callgrind:  # "totals:" counts what ran while instrumentation was on ("summary:" stays 0 with -i toggling)
        m = re.search(r"^totals:\s*(\d+)", out.read_text(errors="replace"), re.M)
        result["instructions_per_sample"] = int(m.group(1)) / samples
    result["tree"] = str(tree)
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1000, help="measured samples of steady hover (default 1000)")
    parser.add_argument("--runs", type=int, default=1, help="runs of each tree, alternating (the median is kept)")
    parser.add_argument("--baseline", type=Path, default=None, help="a source tree to measure too, alternating")
    parser.add_argument("--no-callgrind", action="store_true", help="CPU time only (no valgrind)")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--callgrind", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.samples < 1:
        parser.error("--samples: must be at least 1")
    if args.runs < 1:
        parser.error("--runs: must be at least 1")
    if args.baseline is not None and not (args.baseline / "autopilot").is_dir():
        parser.error(f"--baseline: {args.baseline} is not a quadpilot source tree")
    if args.worker:
        print(json.dumps(_worker(args.samples, args.callgrind)))
        return 0
    callgrind = not args.no_callgrind
    key = "instructions_per_sample" if callgrind else "cpu_us_per_sample"
    trees = [("this", ROOT)] + ([("baseline", args.baseline.resolve())] if args.baseline is not None else [])
    runs: dict[str, list[dict]] = {name: [] for name, _ in trees}
    if callgrind:  # each tree's numba kernels compiled (or loaded) natively first: a compile under callgrind takes hours
        for _, tree in trees:
            _finish(*_start(tree, 10, False, Path(os.devnull)), tree, 10, False)
    with tempfile.TemporaryDirectory(prefix="lockstep-sample-") as tmp:
        outs = (Path(tmp) / f"callgrind.{k}.out" for k in itertools.count())  # one file a run: never shared
        for _ in range(args.runs):
            # the baseline first, then this tree, alternating; under callgrind side by side (instructions do
            # not depend on the load, and a run takes minutes there)
            started = []
            for name, tree in reversed(trees):
                started.append((name, tree, *_start(tree, args.samples, callgrind, next(outs))))
                if not callgrind:
                    runs[name].append(_finish(*started.pop()[2:], tree, args.samples, callgrind))
            for name, tree, proc, out in started:
                runs[name].append(_finish(proc, out, tree, args.samples, callgrind))
    result: dict = {"load_average": os.getloadavg()}
    for name, rs in runs.items():
        best = sorted(rs, key=lambda r: r[key])[len(rs) // 2]
        result[name] = dict(best, **{f"{key}_runs": [r[key] for r in rs],
                                     f"{key}_median": statistics.median(r[key] for r in rs)})  # fmt: skip
    if args.baseline is not None:
        result[f"{key}_this_over_baseline"] = result["this"][f"{key}_median"] / result["baseline"][f"{key}_median"]
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
