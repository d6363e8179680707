"""Reliability over real UDP: a signed ground station behind a lossy radio, a GCS-loss failsafe, ``kill -9``.

One ``quad-autopilot`` (``--signing-key``, ``--radio-loss 0.3 --radio-latency
200``, ``--position-sensor``, ``--log-dir``, ``--speedup 2``) is shared by the
module; the tests run in file order:

1. an unsigned intruder is ignored while the signed pymavlink ground station
   is heard (and everything the vehicle sends is signed);
2. parameter writes, all in flight at once and each retried until its
   PARAM_VALUE echo, land intact (read back by a complete download);
3. commands are acknowledged exactly once per attempt that arrives (the
   vehicle's own ``.tlog`` is the witness: it records what the radio let
   through) and are idempotent (arm when armed, takeoff while climbing);
4. in flight, the ground station stops its heartbeat: the vehicle holds, then
   lands (``NAV_DLL_ACT`` 3) and disarms;
5. ``kill -9``: the ``.tlog`` and the flight log are readable and miss at
   most the last second.

Every wait is bounded in wall-clock seconds.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink's first import

import pyarrow.parquet as pq  # noqa: E402
import pytest  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from tests.autopilot.flight import texts_of  # noqa: E402
from tests.autopilot.test_autopilot_e2e import VEHICLE, Gcs, armed, int_param_bits, param_name, param_value  # noqa: E402
from tests.processes import START_TIMEOUT_S, AutopilotSubprocess  # noqa: E402

pytestmark = pytest.mark.e2e  # real processes (see pyproject's markers)

M = mavutil.mavlink
KEY = bytes.fromhex("5a" * 32)
SPEEDUP = 2  # (3 failed once with a busy core: the re-sent take-off found the climb finished)
PX4_LAND = (4 << 16) | (6 << 24)
ATTEMPT_S = 0.7  # wait this long for an answer before trying again (200 ms each way, plus the vehicle)
MAX_ATTEMPTS = 25  # 0.7 x 0.7 per round trip: (1 - 0.49)^25 < 1e-7
HEARTBEAT_HZ = 5.0  # with COM_DL_LOSS_T 2.5 s, a false alarm needs 12 heartbeats lost in a row: 0.3^12 = 5e-7


class SignedGcs(Gcs):
    """The e2e ground station with MAVLink 2 signing, a switchable heartbeat, and per-attempt bookkeeping."""

    def __init__(self, key: bytes):
        super().__init__()
        self.conn.setup_signing(key, sign_outgoing=True, link_id=1)
        self.heartbeats = True
        self.attempts: dict[int, int] = {}  # command id -> COMMAND_LONGs sent
        self.acks: dict[int, int] = {}  # command id -> COMMAND_ACKs received

    def _service(self) -> None:
        """Heartbeats at `HEARTBEAT_HZ` (a lost one must not look like a lost link to COM_DL_LOSS_T)."""
        now = time.monotonic()
        if self.heartbeats and now >= self._next_heartbeat and self.conn.clients:
            self.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
            self._next_heartbeat = now + 1.0 / HEARTBEAT_HZ

    def poll(self, timeout: float = 0.02):
        msg = super().poll(timeout)
        if msg is not None and msg.get_type() == "COMMAND_ACK":
            self.acks[msg.command] = self.acks.get(msg.command, 0) + 1
        return msg

    def command_until_acked(self, command: int, *params: float):
        """COMMAND_LONG, re-sent (confirmation + 1) until a COMMAND_ACK comes back; that ACK."""
        p = list(params) + [0.0] * (7 - len(params))
        for confirmation in range(MAX_ATTEMPTS):
            self.mav.command_long_send(*VEHICLE, command, confirmation, *p)
            self.attempts[command] = self.attempts.get(command, 0) + 1
            deadline = time.monotonic() + ATTEMPT_S
            while time.monotonic() < deadline:
                msg = self.poll(0.02)
                if msg is not None and msg.get_type() == "COMMAND_ACK" and msg.command == command:
                    return msg
        raise AssertionError(f"command {command}: no ACK in {MAX_ATTEMPTS} attempts; texts {self.texts[-8:]}")

    def params_until_acked(self, writes) -> tuple[dict[str, float | int], int]:
        """PARAM_SETs of ``writes`` ((name, value, type), ...), all in flight at once, each re-sent until its
        PARAM_VALUE echo carries the value (as a ground station queues a batch); (the values echoed, attempts)."""
        pending = {name: (int_param_bits(value) if kind != M.MAV_PARAM_TYPE_REAL32 else float(value), kind)
                   for name, value, kind in writes}  # fmt: skip
        echoed: dict[str, float | int] = {}
        attempts = 0
        for _ in range(MAX_ATTEMPTS):
            for name, (wire, kind) in pending.items():
                self.mav.param_set_send(*VEHICLE, name.encode(), wire, kind)
                attempts += 1
            deadline = time.monotonic() + ATTEMPT_S
            while time.monotonic() < deadline and pending:
                msg = self.poll(0.02)
                if msg is not None and msg.get_type() == "PARAM_VALUE" and param_name(msg) in pending:
                    echoed[param_name(msg)] = param_value(msg)
                    del pending[param_name(msg)]
            if not pending:
                return echoed, attempts
        raise AssertionError(f"{sorted(pending)}: no PARAM_VALUE in {MAX_ATTEMPTS} attempts")

    def download_all(self, timeout: float = 30.0) -> dict[str, float | int]:
        """Every parameter: PARAM_REQUEST_LIST, then PARAM_REQUEST_READ by index for the ones the radio lost."""
        got: dict[int, tuple[str, float | int]] = {}
        count = None
        deadline = time.monotonic() + timeout
        self.mav.param_request_list_send(*VEHICLE)
        next_ask = time.monotonic() + ATTEMPT_S
        while time.monotonic() < deadline:
            msg = self.poll(0.02)
            if msg is not None and msg.get_type() == "PARAM_VALUE":
                count = msg.param_count
                got[msg.param_index] = (param_name(msg), param_value(msg))
                if len(got) == count:
                    return {name: value for name, value in got.values()}
            if time.monotonic() >= next_ask:
                next_ask = time.monotonic() + ATTEMPT_S
                if count is None:
                    self.mav.param_request_list_send(*VEHICLE)
                else:  # every missing one, twice: a request and its answer both get through 49 % of the time
                    for i in [i for i in range(count) if i not in got] * 2:
                        self.mav.param_request_read_send(*VEHICLE, b"", i)
        raise AssertionError(f"download incomplete: {len(got)} of {count}")


@pytest.fixture(scope="module")
def vehicle_proc(tmp_path_factory):
    work = tmp_path_factory.mktemp("reliability")
    key = work / "signing.key"
    key.write_text(KEY.hex() + "\n")
    os.chmod(key, 0o600)
    gcs = SignedGcs(KEY)
    sub = AutopilotSubprocess(work, gcs.port, "--signing-key", str(key), "--radio-loss", "0.3", "--radio-latency",
                              "200", "--position-sensor", "--seed", "5", speedup=SPEEDUP)  # fmt: skip
    deadline = time.monotonic() + START_TIMEOUT_S
    try:
        while gcs.last.get("HEARTBEAT") is None:
            assert sub.alive(), sub.stderr()
            assert time.monotonic() < deadline, f"no signed HEARTBEAT: {sub.stderr()}"
            gcs.poll(0.1)
        yield sub, gcs
    finally:
        sub.stop()
        gcs.close()


def test_unsigned_intruder_is_ignored_and_all_telemetry_is_signed(vehicle_proc):
    sub, gcs = vehicle_proc
    gcs.wait_sim(2.0)
    assert all(getattr(m, "_signed", False) for m in gcs.last.values())  # only signed frames pass our parser
    host, port = next(iter(gcs.conn.clients))  # where the vehicle's datagrams come from
    intruder = mavutil.mavlink_connection(f"udpout:{host}:{port}", source_system=255, source_component=190)
    try:
        for _ in range(10):
            intruder.mav.command_long_send(*VEHICLE, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 21196, 0, 0, 0, 0, 0)
            gcs.poll(0.05)
    finally:
        intruder.close()
    gcs.wait_sim(1.5)
    assert not armed(gcs.last["HEARTBEAT"])
    assert M.MAV_CMD_COMPONENT_ARM_DISARM not in gcs.acks


def test_parameter_writes_land_intact_under_loss(vehicle_proc):
    sub, gcs = vehicle_proc
    writes = [
        ("COM_DL_LOSS_T", 2.5, M.MAV_PARAM_TYPE_REAL32),
        ("COM_FAIL_ACT_T", 1.5, M.MAV_PARAM_TYPE_REAL32),
        ("NAV_DLL_ACT", 3, M.MAV_PARAM_TYPE_INT32),
        ("MIS_TAKEOFF_ALT", 2.0, M.MAV_PARAM_TYPE_REAL32),
        ("MPC_Z_VEL_MAX_UP", 0.15, M.MAV_PARAM_TYPE_REAL32),  # a slow climb: the repeated takeoff meets it climbing
        ("GF_ACTION", 2, M.MAV_PARAM_TYPE_INT32),
        ("COM_DISARM_PRFLT", 120.0, M.MAV_PARAM_TYPE_REAL32),  # retries under loss take a while before the takeoff
    ]
    echoed, attempts = gcs.params_until_acked(writes)
    for name, value, _ in writes:
        assert echoed[name] == pytest.approx(value), name
    assert attempts > len(writes)  # 30 % loss each way: some were sent again
    values = gcs.download_all()
    for name, value, _ in writes:
        assert values[name] == pytest.approx(value), name
    assert len(values) > 50


def test_commands_acked_once_per_attempt_and_idempotent(vehicle_proc):
    sub, gcs = vehicle_proc
    gcs.wait("SYS_STATUS", lambda m: m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK, 30, "pre-arm")
    assert gcs.command_until_acked(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert gcs.command_until_acked(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED  # armed: ok
    assert gcs.command_until_acked(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7).result == M.MAV_RESULT_ACCEPTED
    again = gcs.command_until_acked(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)
    assert again.result == M.MAV_RESULT_ACCEPTED  # re-sent while climbing: accepted, as MAVSDK expects
    gcs.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 800, 30, "climbing through 0.8 m")
    for command, n in gcs.acks.items():
        assert n <= gcs.attempts.get(command, 0), (command, n, gcs.attempts)


def test_gcs_heartbeat_loss_in_flight_holds_then_lands_and_disarms(vehicle_proc):
    sub, gcs = vehicle_proc
    gcs.heartbeats = False
    gcs.wait("SYS_STATUS", lambda m: m.errors_count1 & 1, 10, "GCS_LINK failsafe flag in SYS_STATUS")
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == PX4_LAND and m.system_status == M.MAV_STATE_CRITICAL, 15,
             "land after COM_FAIL_ACT_T")  # fmt: skip
    gcs.wait("HEARTBEAT", lambda m: not armed(m), 40, "disarm after landing")
    gcs.wait_sim(1.0)


def test_kill_9_leaves_readable_logs_missing_at_most_the_last_second(vehicle_proc):
    sub, gcs = vehicle_proc
    gcs.heartbeats = True
    gcs.wait_sim(3.0)
    seen_ms = max(m.time_boot_ms for m in gcs.last.values() if hasattr(m, "time_boot_ms"))
    sub.proc.kill()  # SIGKILL: no shutdown, no flush
    sub.proc.wait(10)
    (tlog,) = Path(sub.log_dir).glob("*.tlog")
    (flight_parts,) = Path(sub.log_dir).glob("*.parquet.parts")  # killed: the finished parts, not merged
    # the .tlog: every record readable; the last one at most a second (x speedup) older than what we saw
    log = mavutil.mavlink_connection(str(tlog), robust_parsing=True)
    last_ms, ours, acks, texts = 0, {}, {}, []
    while (msg := log.recv_match()) is not None:
        if msg.get_type() == "BAD_DATA":
            continue
        src = msg.get_srcSystem()
        if src == VEHICLE[0] and hasattr(msg, "time_boot_ms"):
            last_ms = max(last_ms, msg.time_boot_ms)
        if src == 255 and msg.get_type() == "COMMAND_LONG" and msg.get_msgbuf()[2] & M.MAVLINK_IFLAG_SIGNED:
            ours[msg.command] = ours.get(msg.command, 0) + 1  # the intruder's unsigned ones were not for acting on
        if src == VEHICLE[0] and msg.get_type() == "COMMAND_ACK":
            acks[msg.command] = acks.get(msg.command, 0) + 1
        if src == VEHICLE[0] and msg.get_type() == "STATUSTEXT":
            texts.append(msg)
    texts = texts_of(texts)
    assert last_ms >= seen_ms - 1000 * (1.0 * SPEEDUP + 0.5), (last_ms, seen_ms)
    # every command that reached the vehicle was answered exactly once, per attempt
    assert ours and ours == acks, (ours, acks, gcs.attempts)
    for command, n in ours.items():
        assert n <= gcs.attempts[command]
    assert any("GCS link lost for 2.5 s: holding, then land" in t for t in texts), texts
    assert any("Mode TAKEOFF -> LOITER" in t for t in texts), texts  # the hold, before the land
    assert any("ignored a unsigned COMMAND_LONG" in t for t in texts)
    # the flight log: every finished part reads; the last row at most two flush intervals (x speedup) older
    times = pq.read_table(flight_parts).column("time_s").to_pylist()
    assert times == sorted(times)
    assert times[-1] >= seen_ms / 1000 - (2.0 * SPEEDUP + 0.5), (times[-1], seen_ms)
