"""Robustness figures (issue 7): hostile traffic survived, refusals, failsafes, integrity under loss, a UDP flood.

Prints one JSON object; every figure is measured in this run:

* ``hostile_sans_io``: hostile packets of every class (``tests/autopilot/hostile.py``: random bytes,
  truncated frames, bad CRC, unknown ids, wrong targets, NaN/inf/out-of-range fields, floods) driven
  straight into the sans-IO core (`Autopilot.receive` between `Autopilot.step` calls) of a vehicle
  hovering in LOITER (LQG, position sensor): packets sent and survived (no exception), what the vehicle
  counted per class, whether it kept its mode, and the largest deviation of the true position from its
  hover setpoint while under fuzz (target: 1,000,000 packets, zero crashes, within 0.3 m).
* ``signed_sans_io``: the same against a vehicle with MAVLink 2 signing: unsigned, wrongly signed and
  replayed traffic, none acted on.
* ``commands_refused``: malformed and unsafe commands and setpoints, each with its expected MAV_RESULT
  and reason.
* ``failsafes``: every failsafe scenario of ``tests/autopilot/test_failsafes.py`` in short: triggered,
  and the action flown the one expected.
* ``integrity_under_loss``: a real ``quad-autopilot`` behind ``--radio-loss 0.3 --radio-latency 200``:
  parameter writes and a mission upload retried until acknowledged, read back and compared.
* ``udp_flood``: a real ``quad-autopilot`` hovering while another socket floods it with hostile datagrams
  over loopback for ``--udp-seconds``: datagrams sent, the vehicle alive, its altitude deviation (from
  SIM_STATE, the simulator's truth) and its deadline misses.

Run: ``.venv/bin/python benchmarks/robustness.py [--packets N] [--udp-seconds S] [--skip-udp]``.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import struct  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from autopilot.flight.failsafes import Failsafe  # noqa: E402
from autopilot.flight.modes import LandedState, Mode  # noqa: E402
from autopilot.autopilot import AutopilotOptions  # noqa: E402
from benchmarks.live_vehicle import LiveVehicle  # noqa: E402
from sim.params import load_vehicle  # noqa: E402
from tests.autopilot.flight import VEHICLE, Flight, ground_mav, rc_override, texts_of  # noqa: E402  # noqa: E402
from tests.autopilot.hostile import HostileTraffic  # noqa: E402

M = mavutil.mavlink
KEY = bytes(range(32))
#: hostile datagrams per control sample, by class (flood: a burst of FLOOD_BURST every FLOOD_EVERY samples)
MIX = {"random": 5, "truncated": 4, "bad_crc": 4, "unknown_id": 3, "wrong_target": 4, "bad_fields": 5}
FLOOD_BURST, FLOOD_EVERY = 300, 50


def _hover(options: AutopilotOptions, key: bytes | None = None) -> Flight:
    f = Flight(load_vehicle("default"), options, key=key)
    f.take_off()
    f.run(2.0)
    return f


def _deviation(f: Flight, setpoint: np.ndarray) -> tuple[float, float]:
    p = f.world.truth.position_m
    return float(np.linalg.norm(p - setpoint)), float(abs(p[2] - setpoint[2]))


def _per_sample(traffic: HostileTraffic) -> int:
    return sum(MIX.values()) + FLOOD_BURST / FLOOD_EVERY


def hostile_sans_io(packets: int, seed: int = 0) -> dict:
    """``packets`` hostile datagrams into a hovering vehicle, between its control samples; and the same
    flight without them (the baseline: the vehicle's truth must not differ at all)."""
    samples = int(math.ceil(packets / _per_sample(HostileTraffic(np.random.default_rng(seed)))))
    baseline = _hostile_flight(samples, None)
    fuzzed = _hostile_flight(samples, HostileTraffic(np.random.default_rng(seed)))
    diff = float(np.max(np.abs(fuzzed.pop("_truth") - baseline.pop("_truth"))))
    total = fuzzed["packets_sent"]
    fuzzed["baseline_without_traffic"] = {k: baseline[k] for k in ("max_position_deviation_m",
                                                                   "max_altitude_deviation_m")}  # fmt: skip
    fuzzed["truth_differs_from_baseline_by_m"] = diff
    fuzzed["target_met"] = (total >= 1_000_000 and fuzzed["crashes"] == 0 and fuzzed["mode_kept"]
                            and fuzzed["max_altitude_deviation_m"] <= 0.3)  # fmt: skip
    return fuzzed


def _hostile_flight(samples: int, traffic: HostileTraffic | None) -> dict:
    f = _hover(AutopilotOptions(position_sensor=True))
    ap = f.ap
    setpoint = ap.modes._carrot.position.copy()
    mode = ap.modes.mode
    sent = dict.fromkeys([*MIX, "flood"], 0)
    crashes, mode_kept, worst_3d, worst_z = [], True, 0.0, 0.0
    truth = np.empty((samples, 3))
    rx_s = 0.0
    t0 = time.perf_counter()
    for sample in range(samples):
        batch = []
        if traffic is not None:
            batch = [(k, traffic.datagram(k)) for k, n in MIX.items() for _ in range(n)]
            if sample % FLOOD_EVERY == 0:
                batch += [("flood", d) for d in traffic.flood(FLOOD_BURST)]
        r0 = time.perf_counter()
        for kind, data in batch:
            sent[kind] += 1
            try:
                f.sim.receive(data)
            except Exception as err:  # noqa: BLE001 - a crash is what we count
                crashes.append(f"{kind}: {type(err).__name__}: {err}")
        rx_s += time.perf_counter() - r0
        try:
            f.step()
        except Exception as err:  # noqa: BLE001
            crashes.append(f"step: {type(err).__name__}: {err}")
        truth[sample] = f.world.truth.position_m
        d3, dz = _deviation(f, setpoint)
        worst_3d, worst_z = max(worst_3d, d3), max(worst_z, dz)
        mode_kept = mode_kept and ap.modes.mode == mode and ap.modes.armed
    wall = time.perf_counter() - t0
    f.run(3.0)  # the counters come round in telemetry
    counters = ap.input_counters()
    shown = {m.name: m.value for m in f.log if m.get_type() == "NAMED_VALUE_FLOAT"}
    total = sum(sent.values())
    return {
        "packets_sent": total,
        "packets_survived": total - len([c for c in crashes if not c.startswith("step")]),
        "crashes": len(crashes),
        "crash_examples": crashes[:5],
        "sent_by_class": sent,
        "counted_by_vehicle": {
            k: counters[k]
            for k in (
                "rx_badmag",
                "rx_trunc",
                "rx_badcrc",
                "rx_unkid",
                "rx_wrongtg",
                "rx_badval",
                "cmd_refuse",
                "sp_refuse",
                "par_refuse",
                "rx_flood",
                "rx_errors",
                "fs_errors",
            )
        },  # fmt: skip
        # (rx_dgrams and rx_msgs still move with the GCS heartbeat; the hostile classes' counters do not)
        "every_counter_telemetered": all(
            shown.get(k) == counters[k] for k in counters if k not in ("rx_dgrams", "rx_msgs")
        ),  # fmt: skip
        "mode_kept": mode_kept,
        "simulated_s": round(samples * ap.dt_s, 2),
        "max_position_deviation_m": round(worst_3d, 4),
        "max_altitude_deviation_m": round(worst_z, 4),
        "target_within_m": 0.3,
        "receive_us_per_packet": round(1e6 * rx_s / max(total, 1), 2),
        "wall_s": round(wall, 1),
        "_truth": truth,
    }


def signed_sans_io(packets: int, seed: int = 1) -> dict:
    """Unsigned, wrongly signed and replayed traffic at a signing vehicle: none of it acted on."""
    f = _hover(AutopilotOptions(position_sensor=True, signing_key=KEY), key=KEY)
    ap = f.ap
    rng = np.random.default_rng(seed)
    msgs = HostileTraffic(rng).valid_messages()
    unsigned, wrong = ground_mav(), ground_mav(key=bytes(32))
    harmless = [  # signed by the GCS, delivered once (and acted on), then replayed by an attacker who recorded them
        M.MAVLink_command_long_message(*VEHICLE, M.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 2.0, -1, 0, 0, 0, 0),
        M.MAVLink_param_set_message(*VEHICLE, b"MPC_XY_CRUISE", 2.0, M.MAV_PARAM_TYPE_REAL32),
        M.MAVLink_command_long_message(*VEHICLE, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0),
        M.MAVLink_param_request_read_message(*VEHICLE, b"MIS_TAKEOFF_ALT", -1),
    ]
    captured = [f.frame(m) for m in harmless]
    for frame in captured:
        f.step()
        ap.receive(frame)
    setpoint, mode = ap.modes._carrot.position.copy(), ap.modes.mode

    def acted() -> int:
        p, c = ap.protocol.counters, ap.protocol.commands.counters
        return (
            c.received
            + p.setpoints
            + p.rc_override
            + p.manual_control
            + ap.protocol.param_protocol.counters.sets_accepted
            + ap.protocol.missions.counters.uploads_started
            + ap.protocol.missions.counters.downloads
        )

    before = acted()
    dropped_before = ap.rx_flood_dropped
    sent = {"unsigned": 0, "bad_signature": 0, "replay": 0}
    worst = 0.0
    while sum(sent.values()) < packets:
        for _ in range(6):
            m = msgs[int(rng.integers(len(msgs)))]
            ap.receive(f.frame(m, unsigned))
            ap.receive(f.frame(m, wrong))
            ap.receive(captured[int(rng.integers(len(captured)))])
            sent["unsigned"] += 1
            sent["bad_signature"] += 1
            sent["replay"] += 1
        f.step()
        worst = max(worst, _deviation(f, setpoint)[0])
    counters = ap.protocol.codec.signing.counters
    refused = counters.unsigned + counters.bad_signature + counters.replay
    dropped = ap.rx_flood_dropped - dropped_before
    return {
        "packets_sent": sum(sent.values()),
        "sent_by_class": sent,
        "refused_by_vehicle": {
            "unsigned": counters.unsigned,
            "bad_signature": counters.bad_signature,
            "replay": counters.replay,
            "cut_by_the_receive_budget": dropped,
        },  # fmt: skip
        "acted_on": acted() - before,
        "all_refused": refused + dropped == sum(sent.values()) and acted() == before,
        "mode_kept": ap.modes.mode == mode and ap.modes.armed,
        "max_position_deviation_m": round(worst, 4),
    }


def commands_refused() -> dict:
    """Malformed and unsafe commands and setpoints: the MAV_RESULT and the reason each gets."""
    f = _hover(AutopilotOptions(position_sensor=True))
    f.ap.params.set("GF_MAX_HOR_DIST", 50.0)  # off by default, as on PX4: the fence cases need one
    cases = [
        ("set mode NaN", (M.MAV_CMD_DO_SET_MODE, math.nan, 4, 6), M.MAV_RESULT_DENIED, "non-finite"),
        ("unknown mode", (M.MAV_CMD_DO_SET_MODE, 129, 99, 0), M.MAV_RESULT_DENIED, "unknown PX4 mode"),
        ("non-custom mode", (M.MAV_CMD_DO_SET_MODE, 0, 4, 6), M.MAV_RESULT_UNSUPPORTED, "only custom"),
        ("takeoff inf", (M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.inf), M.MAV_RESULT_DENIED, "infinite"),
        ("reposition outside fence", (M.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, 47.407742, 8.545594, math.nan),
         M.MAV_RESULT_DENIED, "geofence"),
        ("reposition off the globe", (M.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, 95.0, 8.5, math.nan),
         M.MAV_RESULT_DENIED, "out of range"),
        ("speed 1e9", (M.MAV_CMD_DO_CHANGE_SPEED, 1, 1e9, -1), M.MAV_RESULT_DENIED, "outside"),
        ("disarm in flight", (M.MAV_CMD_COMPONENT_ARM_DISARM, 0), M.MAV_RESULT_DENIED, "flying"),
        ("arm param1 0.5", (M.MAV_CMD_COMPONENT_ARM_DISARM, 0.5), M.MAV_RESULT_DENIED, "param1"),
        ("unknown command", (31999,), M.MAV_RESULT_UNSUPPORTED, "not supported"),
    ]  # fmt: skip
    out = {}
    f.run(2.0)
    for name, params, result, words in cases:
        f.step()
        acks, texts = f.command(*params)
        out[name] = len(acks) == 1 and acks[0].result == result and any(words in t for t in texts)
    setpoints = {
        "setpoint NaN": (math.nan, 0.0, -2.0, "non-finite"),
        "setpoint outside fence": (500.0, 0.0, -2.0, "geofence"),
        "setpoint 1e6 m": (0.0, 0.0, 1e6, "out of range"),
        "setpoint below ground": (0.0, 0.0, 5.0, "below the ground"),
    }
    f.run(2.5)  # a fresh allowance of refusal STATUSTEXTs (they are rate-limited)
    for name, (x, y, z, words) in setpoints.items():
        f.step()
        replies = f.send(M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_LOCAL_NED,
                                                                         0b110111111000, x, y, z, 0, 0, 0, 0, 0, 0,
                                                                         0, 0))  # fmt: skip
        out[name] = any(words in t for t in texts_of(replies))
    return {"cases": len(out), "refused_correctly": sum(out.values()), "by_case": out,
            "mode_kept": f.ap.modes.mode == Mode.LOITER}  # fmt: skip


# ---------------------------------------------------------------------- failsafes
def _low_soc_vehicle(soc: float):
    import dataclasses

    v = load_vehicle("default")
    return v.replace(battery=dataclasses.replace(v.battery, initial_soc=soc))


def _flying(position_sensor=True, vehicle=None, barometer=True) -> Flight:
    f = Flight(vehicle or load_vehicle("default"), AutopilotOptions(position_sensor=position_sensor,
                                                                     barometer=barometer))  # fmt: skip
    f.take_off()
    return f


def _until(f: Flight, pred, seconds: float) -> bool:
    for _ in range(int(seconds * f.ap.rate_hz)):
        f.step()
        if pred():
            return True
    return False


def failsafes() -> dict:
    """Each failsafe made to happen in flight: did it trigger, and was the action the expected one?"""
    results = {}

    def scenario(name, flag, expected_mode, setup, position_sensor=True, vehicle=None, seconds=10.0, barometer=True):
        f = _flying(position_sensor, vehicle, barometer)
        setup(f)
        triggered = _until(f, lambda: f.ap.failsafes.triggered[flag.name] > 0, seconds)
        acted = _until(f, lambda: f.ap.modes.mode == expected_mode, seconds) if triggered else False
        results[name] = {"triggered": triggered, "action": f.ap.modes.mode.value, "correct": triggered and acted}

    def gcs_quiet(f):
        f.ap.params.set("COM_DL_LOSS_T", 2.0)
        f.ap.params.set("COM_FAIL_ACT_T", 1.0)
        f.heartbeat = False

    scenario("gcs_loss_return", Failsafe.GCS_LINK, Mode.RTL, gcs_quiet)
    scenario("gcs_loss_land_without_position", Failsafe.GCS_LINK, Mode.LAND, gcs_quiet, position_sensor=False)

    def offboard(f):
        target = M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                                 0.0, 0.0, -2.5, 0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
        f.send(target)
        f.command(M.MAV_CMD_DO_SET_MODE, 129, 6, 0)

    scenario("offboard_loss_hold", Failsafe.OFFBOARD, Mode.LOITER, offboard)

    def rc(f):
        f.command(M.MAV_CMD_DO_SET_MODE, 129, 2, 0)
        f.send(rc_override(1500, 1500, 1500, 1500))

    scenario("rc_timeout_altitude_held", Failsafe.RC, Mode.ALTCTL, rc)
    scenario("battery_critical_return", Failsafe.BATTERY_CRITICAL, Mode.RTL,
             lambda f: (f.ap.params.set("COM_FAIL_ACT_T", 1.0), f.ap.params.set("BAT_CRIT_THR", 0.35)),
             vehicle=_low_soc_vehicle(0.3))  # fmt: skip
    scenario("battery_emergency_land", Failsafe.BATTERY_EMERGENCY, Mode.LAND,
             lambda f: f.ap.params.set("BAT_EMERGEN_THR", 0.35), vehicle=_low_soc_vehicle(0.3))  # fmt: skip
    # the paper's sensors: with a barometer or a position sensor the altitude has another source and nothing fails
    scenario("ultrasonic_loss_land", Failsafe.ULTRASONIC, Mode.LAND, lambda f: f.ap.params.set("SIM_SONAR_FAIL", 1),
             position_sensor=False, barometer=False)  # fmt: skip
    scenario("estimator_divergence_land", Failsafe.ESTIMATOR, Mode.LAND,
             lambda f: f.ap.params.set("SIM_GYR_BIAS_X", 0.3))  # fmt: skip

    def sdre(f):
        f.ap.params.set("QP_CTRL", 1)
        f.run(0.5)

        def broken(a, b, q, r):
            raise np.linalg.LinAlgError("injected")

        f.ap.onboard.controller.care_solver = broken

    scenario("sdre_solve_failure_fallback", Failsafe.CONTROLLER, Mode.LOITER, sdre)
    scenario("geofence_breach_return", Failsafe.GEOFENCE, Mode.RTL, lambda f: f.ap.params.set("GF_MAX_VER_DIST", 1.5))
    no_gcs = Flight(load_vehicle("default"), AutopilotOptions(position_sensor=True), heartbeat=False)
    no_gcs.ap.params.set("COM_DL_LOSS_T", 1.0)
    no_gcs.take_off()
    no_gcs.run(5.0)
    results["no_gcs_ever_no_action"] = {"triggered": bool(no_gcs.ap.failsafes.active),
                                        "action": no_gcs.ap.modes.mode.value,
                                        "correct": not no_gcs.ap.failsafes.active and no_gcs.ap.modes.flying}  # fmt: skip
    ground = Flight(load_vehicle("default"))
    ground.ap.params.set("COM_DL_LOSS_T", 1.0)
    ground.run(2.2)
    ground.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ground.heartbeat = False
    ok = _until(ground, lambda: not ground.ap.modes.armed, 4.0)
    results["gcs_loss_on_ground_disarms"] = {"triggered": ok, "action": "disarm", "correct": ok and (
        ground.ap.modes.landed_state == LandedState.ON_GROUND)}  # fmt: skip
    return {"scenarios": len(results), "triggered_correctly": sum(r["correct"] for r in results.values()),
            "by_scenario": results}  # fmt: skip


# ---------------------------------------------------------------------- real UDP
class _Process(LiveVehicle):
    """A live vehicle whose ground station heartbeats at 5 Hz and keeps the latest of each message."""

    def __init__(self, *args: str, **kwargs):
        super().__init__(*args, **kwargs)
        self._hb = 0.0
        self.last: dict = {}
        self.named: dict = {}

    def poll(self, timeout: float = 0.02):
        now = time.monotonic()
        if now >= self._hb and self.gcs.clients:
            self.gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
            self._hb = now + 0.2
        msg = self.gcs.recv_match(blocking=True, timeout=timeout)
        if msg is not None and msg.get_type() != "BAD_DATA":
            self.last[msg.get_type()] = msg
            if msg.get_type() == "NAMED_VALUE_FLOAT":
                self.named[msg.name] = msg.value
            return msg
        return None

    def wait(self, kind, cond=None, timeout=30.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            m = self.poll(0.05)
            if m is not None and m.get_type() == kind and (cond is None or cond(m)):
                return m
        raise RuntimeError(f"no {kind} within {timeout} s")

    def until_acked(self, send, answer, attempt_s=0.7, attempts=40):
        for n in range(1, attempts + 1):
            send(n - 1)
            deadline = time.monotonic() + attempt_s
            while time.monotonic() < deadline:
                m = self.poll(0.02)
                if m is not None and answer(m):
                    return m, n
        raise RuntimeError("no answer")


def _param_name(msg) -> str:
    name = msg.param_id
    return (name.decode() if isinstance(name, bytes) else name).split("\x00")[0]


def _param_value(msg):
    if msg.param_type == M.MAV_PARAM_TYPE_REAL32:
        return msg.param_value
    return struct.unpack("<i", struct.pack("<f", msg.param_value))[0]


#: The flooding process: blasts the datagrams of a pool file at HOST:PORT for SECONDS; prints how many it sent.
_FLOODER = """
import socket, struct, sys, time
raw = open(sys.argv[1], "rb").read()
pool, i = [], 0
while i < len(raw):
    (n,) = struct.unpack_from("<H", raw, i)
    pool.append(raw[i + 2 : i + 2 + n])
    i += 2 + n
addr, end, sent = (sys.argv[2], int(sys.argv[3])), time.monotonic() + float(sys.argv[4]), 0
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
while time.monotonic() < end:
    for d in pool[sent % len(pool) : sent % len(pool) + 100]:
        try:
            s.sendto(d, addr)
            sent += 1
        except OSError:
            pass
print(sent)
"""


def integrity_under_loss(key_file: str) -> dict:
    """Parameter writes and a mission through --radio-loss 0.3 --radio-latency 200, retried, read back."""
    p = _Process("--radio-loss", "0.3", "--radio-latency", "200", "--position-sensor", "--signing-key", key_file,
                 "--seed", "11", speedup=2, key=KEY)  # fmt: skip
    try:
        p.wait("HEARTBEAT", timeout=60)
        t0 = time.monotonic()
        rng = np.random.default_rng(4)
        writes = {"MIS_TAKEOFF_ALT": 2.0 + float(rng.uniform(0, 5)), "MPC_XY_CRUISE": float(rng.uniform(1, 5)),
                  "RTL_RETURN_ALT": float(rng.uniform(3, 8)), "NAV_ACC_RAD": float(rng.uniform(0.2, 1)),
                  "COM_DL_LOSS_T": float(rng.uniform(5, 20)), "LQR_MAX_Z": float(rng.uniform(0.2, 1)),
                  "GF_MAX_HOR_DIST": float(rng.uniform(40, 100)), "MPC_LAND_SPEED": float(rng.uniform(0.3, 1))}  # fmt: skip
        attempts = 0
        for name, value in writes.items():
            _, n = p.until_acked(lambda _c, n=name, v=value: p.gcs.mav.param_set_send(*VEHICLE, n.encode(), v,
                                                                                        M.MAV_PARAM_TYPE_REAL32),
                                 lambda m, n=name: m.get_type() == "PARAM_VALUE" and _param_name(m) == n)  # fmt: skip
            attempts += n
        read = {}
        for name in writes:
            m, n = p.until_acked(lambda _c, n=name: p.gcs.mav.param_request_read_send(*VEHICLE, n.encode(), -1),
                                 lambda m, n=name: m.get_type() == "PARAM_VALUE" and _param_name(m) == n)  # fmt: skip
            read[name] = _param_value(m)
            attempts += n
        params_ok = all(abs(read[k] - np.float32(v)) < 1e-6 * max(1, abs(v)) for k, v in writes.items())
        params_s = time.monotonic() - t0
        # a mission: 12 waypoints, uploaded item by item as the vehicle asks (retried), then downloaded
        items = [M.MAVLink_mission_item_int_message(*VEHICLE, i, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                    M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.5, 0, math.nan,
                                                    473977420 + 50 * i, 85455940 + 70 * i, 2.0 + 0.1 * i)
                 for i in range(12)]  # fmt: skip
        t1 = time.monotonic()
        sent_requests = 0
        p.until_acked(lambda _c: p.gcs.mav.mission_count_send(*VEHICLE, len(items), 0),
                      lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST"))  # fmt: skip
        ack = None
        deadline = time.monotonic() + 90
        last_seq = 0
        while ack is None and time.monotonic() < deadline:
            p.gcs.mav.send(items[last_seq])
            sent_requests += 1
            until = time.monotonic() + 0.7
            while time.monotonic() < until:
                m = p.poll(0.02)
                if m is None:
                    continue
                if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                    last_seq = m.seq
                    break
                if m.get_type() == "MISSION_ACK":
                    ack = m
                    break
        upload_ok = ack is not None and ack.type == M.MAV_MISSION_ACCEPTED
        count, _ = p.until_acked(lambda _c: p.gcs.mav.mission_request_list_send(*VEHICLE, 0),
                                 lambda m: m.get_type() == "MISSION_COUNT")  # fmt: skip
        back = []
        for i in range(count.count):
            m, n = p.until_acked(lambda _c, i=i: p.gcs.mav.mission_request_int_send(*VEHICLE, i, 0),
                                 lambda m, i=i: m.get_type() == "MISSION_ITEM_INT" and m.seq == i)  # fmt: skip
            back.append(m)
        p.gcs.mav.mission_ack_send(*VEHICLE, M.MAV_MISSION_ACCEPTED, 0)
        mission_ok = upload_ok and len(back) == len(items) and all(
            (a.x, a.y, a.command, a.frame) == (b.x, b.y, b.command, b.frame) and abs(a.z - b.z) < 1e-4
            for a, b in zip(items, back, strict=True))  # fmt: skip
        return {"radio": "--radio-loss 0.3 --radio-latency 200 (signed)", "parameter_writes": len(writes),
                "parameters_intact": params_ok, "parameter_attempts": attempts, "parameters_s": round(params_s, 1),
                "mission_items": len(items), "mission_intact": mission_ok, "mission_item_sends": sent_requests,
                "mission_s": round(time.monotonic() - t1, 1)}  # fmt: skip
    finally:
        p.close()


def udp_flood(seconds: float) -> dict:
    """A hovering real autopilot flooded with hostile datagrams over loopback."""
    p = _Process("--position-sensor", speedup=1)
    try:
        p.wait("HEARTBEAT", timeout=60)
        p.wait("SYS_STATUS", lambda m: m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK, 30)
        for cmd, params in ((M.MAV_CMD_COMPONENT_ARM_DISARM, [1]), (M.MAV_CMD_NAV_TAKEOFF, [math.nan] * 7)):
            p.gcs.mav.command_long_send(*VEHICLE, cmd, 0, *(params + [0.0] * (7 - len(params))))
            p.wait("COMMAND_ACK", lambda m, c=cmd: m.command == c)
        p.wait("STATUSTEXT", lambda m: "Takeoff complete" in m.text, 30)
        p.wait("GLOBAL_POSITION_INT", timeout=5)
        settle = time.monotonic() + 3
        while time.monotonic() < settle:
            p.poll(0.02)
        z_set = p.last["SIM_STATE"].alt  # AMSL of the truth, hovering
        mode_before = p.last["HEARTBEAT"].custom_mode
        calm, calm_end = 0.0, time.monotonic() + seconds / 2  # the baseline: the same hover without the flood
        while time.monotonic() < calm_end:
            m = p.poll(0.02)
            if m is not None and m.get_type() == "SIM_STATE":
                calm = max(calm, abs(m.alt - z_set))
        p.wait("NAMED_VALUE_FLOAT", lambda m: m.name == "miss_pct")
        miss0, t0_ms = p.named["miss_pct"], p.last["NAMED_VALUE_FLOAT"].time_boot_ms
        host, port = next(iter(p.gcs.clients))
        traffic = HostileTraffic(np.random.default_rng(9))
        pool = [traffic.datagram(k) for k in MIX for _ in range(300)] + traffic.flood(600)
        with tempfile.NamedTemporaryFile(suffix=".pool", delete=False) as tmp:
            tmp.write(b"".join(struct.pack("<H", len(d)) + d for d in pool))
        flooder = subprocess.Popen([sys.executable, "-c", _FLOODER, tmp.name, host, str(port), str(seconds)],
                                   stdout=subprocess.PIPE, text=True)  # fmt: skip
        seen_before = p.named.get("rx_dgrams", 0.0)
        worst, z_samples = 0.0, 0
        end = time.monotonic() + seconds + 1.0
        while time.monotonic() < end:  # the GCS keeps its heartbeat and reads the truth meanwhile
            m = p.poll(0.02)
            if m is not None and m.get_type() == "SIM_STATE":
                worst = max(worst, abs(m.alt - z_set))
                z_samples += 1
        sent = int(flooder.communicate(timeout=30)[0].strip() or 0)
        os.unlink(tmp.name)
        p.wait("NAMED_VALUE_FLOAT", lambda m: m.name == "miss_pct")
        miss1, t1_ms = p.named["miss_pct"], p.last["NAMED_VALUE_FLOAT"].time_boot_ms
        flood_miss = (miss1 * t1_ms - miss0 * t0_ms) / max(t1_ms - t0_ms, 1)  # the misses of the flood's samples
        tail = time.monotonic() + 3
        while time.monotonic() < tail:
            m = p.poll(0.02)
            if m is not None and m.get_type() == "SIM_STATE":
                worst = max(worst, abs(m.alt - z_set))
        alive = p.proc.poll() is None
        seen = p.named.get("rx_dgrams", 0.0) - seen_before
        return {"seconds": seconds, "datagrams_sent": sent, "datagrams_per_s": round(sent / seconds),
                "datagrams_the_vehicle_read": int(seen), "read_per_s": round(seen / seconds),
                "vehicle_alive": alive, "mode_kept": p.last["HEARTBEAT"].custom_mode == mode_before,
                "sim_state_samples": z_samples, "max_altitude_deviation_m": round(float(worst), 4),
                "errors_comm_in_sys_status": p.last["SYS_STATUS"].errors_comm,
                "deadline_miss_pct_during_flood": round(flood_miss, 2),
                "deadline_miss_pct_before_flood": round(miss0, 2),
                "max_altitude_deviation_before_flood_m": round(float(calm), 4),
                "vehicle_counted": {k: p.named.get(k) for k in ("rx_dgrams", "rx_badmag", "rx_badcrc", "rx_trunc", "rx_unkid",
                                                                "rx_wrongtg", "rx_badval", "rx_flood")}}  # fmt: skip
    finally:
        p.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--packets", type=int, default=1_000_000, help="hostile packets into the sans-IO core")
    parser.add_argument("--signed-packets", type=int, default=60_000)
    parser.add_argument("--udp-seconds", type=float, default=20.0)
    parser.add_argument("--skip-udp", action="store_true")
    args = parser.parse_args(argv)
    out = {"hostile_sans_io": hostile_sans_io(args.packets), "signed_sans_io": signed_sans_io(args.signed_packets),
           "commands_refused": commands_refused(), "failsafes": failsafes()}  # fmt: skip
    if not args.skip_udp:
        with tempfile.TemporaryDirectory() as tmp:
            key = Path(tmp) / "key"
            key.write_text(KEY.hex())
            os.chmod(key, 0o600)
            out["integrity_under_loss"] = integrity_under_loss(str(key))
        out["udp_flood"] = udp_flood(args.udp_seconds)
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
