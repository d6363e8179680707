"""Identity, streams, parameters and commands on the ground, in-process: what a ground station sees first.

These ran against a ``quad-autopilot`` process at ``--speedup 2`` over UDP
(``test_autopilot_e2e``), where a process added nothing to what they check:
the same `SimulatedVehicle` is stepped here sample by sample (`Flight`),
every message crossing real MAVLink 2 bytes both ways, and every rate and
wait measured in simulated time.  The real process, socket and pymavlink
connection keep their own tests there (a flight, SIGTERM and the logs, a lossy
radio), and MAVProxy's and MAVSDK's tests download parameters over real UDP.
"""

from __future__ import annotations


import pytest
from pymavlink import mavutil

from tests.autopilot.flight import VEHICLE, Flight, M, texts_of
from tests.param_bits import int_param_bits, param_name, param_value

PX4_POSCTL = 3 << 16




class Ground(Flight):
    """`Flight` on the ground, with a GCS heartbeat; waits for messages, bounded in simulated seconds."""

    def timed(self, seconds: float) -> list[tuple[float, object]]:
        """(simulated time it arrived, message) for ``seconds`` of simulated time."""
        out = []
        for _ in range(int(round(seconds * self.ap.rate_hz))):
            out += [(self.ap.time_s, m) for m in self.step()]
        return out

    def wait(self, kind: str, cond=None, max_s: float = 5.0, what: str = "", replies=()):
        """The first message of ``kind`` (satisfying ``cond``) among ``replies``, then within ``max_s`` simulated s."""
        for m in replies:
            if m.get_type() == kind and (cond is None or cond(m)):
                return m
        for _ in range(int(max_s * self.ap.rate_hz)):
            for m in self.step():
                if m.get_type() == kind and (cond is None or cond(m)):
                    return m
        raise AssertionError(f"no {what or kind} within {max_s} s simulated; texts {self.texts()[-8:]}")

    def ack(self, command: int, *params: float):
        """COMMAND_LONG; its one COMMAND_ACK (with the vehicle's other replies in the log)."""
        acks, texts = self.command(command, *params)
        assert len(acks) == 1, (acks, texts)
        return acks[0]

    def param_set(self, name: str, value: float, param_type: int = M.MAV_PARAM_TYPE_REAL32):
        """PARAM_SET; the PARAM_VALUE echo (whatever the vehicle kept)."""
        wire = int_param_bits(value) if param_type != M.MAV_PARAM_TYPE_REAL32 else float(value)
        replies = self.send(M.MAVLink_param_set_message(*VEHICLE, name.encode(), wire, param_type))
        return self.wait("PARAM_VALUE", lambda m: param_name(m) == name, 2.0, f"PARAM_VALUE {name}", replies)

    def download_params(self, max_s: float = 10.0) -> dict[int, tuple[str, int, float]]:
        """PARAM_REQUEST_LIST: {index: (name, count, value)} until every index arrived."""
        replies = self.send(M.MAVLink_param_request_list_message(*VEHICLE))
        got: dict[int, tuple[str, int, float]] = {}

        def note(msgs) -> bool:
            for m in msgs:
                if m.get_type() == "PARAM_VALUE":
                    got[m.param_index] = (param_name(m), m.param_count, param_value(m))
                    if len(got) == m.param_count:
                        return True
            return False

        if note(replies):
            return got
        for _ in range(int(max_s * self.ap.rate_hz)):
            if note(self.step()):
                return got
        raise AssertionError(f"parameter download incomplete: {len(got)} received in {max_s} s simulated")


@pytest.fixture
def ground(vehicle) -> Ground:
    g = Ground(vehicle)
    g.run(0.2)
    return g


def test_heartbeat_identity_and_rate(ground):
    beats = [(t, m) for t, m in ground.timed(4.0) if m.get_type() == "HEARTBEAT"]
    assert len(beats) >= 3
    for _, hb in beats:
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == VEHICLE
        assert hb.type == M.MAV_TYPE_QUADROTOR
        assert hb.autopilot == M.MAV_AUTOPILOT_PX4
        assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb.custom_mode == PX4_POSCTL  # with a position sensor it starts in POSCTL
        assert hb.system_status == M.MAV_STATE_STANDBY
    assert mavutil.interpret_px4_mode(beats[-1][1].base_mode, beats[-1][1].custom_mode) == "POSCTL"
    span = beats[-1][0] - beats[0][0]
    rate = (len(beats) - 1) / span
    assert 0.7 <= rate <= 1.3, (rate, [t for t, _ in beats])


def test_autopilot_version_capabilities(ground):
    mark = len(ground.log)
    assert ground.ack(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION).result == M.MAV_RESULT_ACCEPTED
    version = ground.wait("AUTOPILOT_VERSION", replies=ground.log[mark:])
    caps = version.capabilities
    for bit in ("MAVLINK2", "MISSION_INT", "COMMAND_INT", "PARAM_ENCODE_BYTEWISE", "SET_POSITION_TARGET_LOCAL_NED",
                "SET_ATTITUDE_TARGET"):  # fmt: skip
        assert caps & getattr(M, f"MAV_PROTOCOL_CAPABILITY_{bit}"), bit
    assert not caps & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST  # one encoding, honestly
    # the deprecated request works as well
    mark = len(ground.log)
    assert ground.ack(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1).result == M.MAV_RESULT_ACCEPTED
    assert ground.wait("AUTOPILOT_VERSION", replies=ground.log[mark:]).capabilities == caps


def test_set_message_interval_changes_attitude_rate(ground):
    def attitude_rate(sim_seconds: float) -> float:
        ground.run(0.3)  # messages already due at the old rate
        stamps = [m.time_boot_ms for _, m in ground.timed(sim_seconds) if m.get_type() == "ATTITUDE"]
        return (len(stamps) - 1) / ((stamps[-1] - stamps[0]) / 1000.0)

    assert attitude_rate(2.0) == pytest.approx(50.0, rel=0.2)  # the default
    ack = ground.ack(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 100_000)  # 10 Hz
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert attitude_rate(3.0) == pytest.approx(10.0, rel=0.2)
    ack = ground.ack(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 0)  # back to the default
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert attitude_rate(2.0) == pytest.approx(50.0, rel=0.2)


def test_parameter_download_complete_and_stable(ground):
    first = ground.download_params()
    n = len(first)
    assert n >= 40
    assert set(first) == set(range(n))
    assert {count for _, count, _ in first.values()} == {n}
    names = [first[i][0] for i in range(n)]
    assert len(set(names)) == n
    assert "MIS_TAKEOFF_ALT" in names and "QP_CTRL" in names
    by_name = {name: value for name, _, value in first.values()}
    assert by_name["MIS_TAKEOFF_ALT"] == pytest.approx(2.5)
    assert by_name["QP_CTRL"] == 0 and by_name["GF_ACTION"] == 3  # integers decoded bytewise
    second = ground.download_params()
    assert [second[i][0] for i in range(n)] == names  # stable indices
    # read by index
    index = names.index("MPC_XY_CRUISE")
    replies = ground.send(M.MAVLink_param_request_read_message(*VEHICLE, b"", index))
    msg = ground.wait("PARAM_VALUE", lambda m: m.param_index == index, 2.0, replies=replies)
    assert param_name(msg) == "MPC_XY_CRUISE" and msg.param_count == n


def test_param_set_out_of_range_keeps_old_value(ground):
    mark = len(ground.log)
    echo = ground.param_set("MIS_TAKEOFF_ALT", 500.0)
    assert echo.param_value == pytest.approx(2.5)  # the value in effect: the old one
    ground.run(0.1)
    assert any("MIS_TAKEOFF_ALT" in t for t in texts_of(ground.log[mark:])), texts_of(ground.log[mark:])
    mark = len(ground.log)
    echo = ground.param_set("QP_CTRL", 7, M.MAV_PARAM_TYPE_INT32)
    assert param_value(echo) == 0
    ground.run(0.1)
    assert any("QP_CTRL" in t for t in texts_of(ground.log[mark:])), texts_of(ground.log[mark:])


def test_control_rate_change_takes_effect_in_simulated_time(ground):
    """QP_CTRL_RATE (disarmed): the loop samples at the new rate, read off the vehicle's own clock.

    A stream asked for faster than the control rate is sent once per control sample, so the
    spacing of its ``time_boot_ms`` is the sample period.
    """

    def sample_period_ms() -> int:
        ground.run(0.2)
        stamps = [m.time_boot_ms for _, m in ground.timed(0.5) if m.get_type() == "ATTITUDE"]
        steps = sorted({b - a for a, b in zip(stamps, stamps[1:]) if b > a})
        assert len(stamps) > 50, stamps
        return steps[0]

    assert ground.ack(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 1000).result == M.MAV_RESULT_ACCEPTED
    assert ground.param_set("QP_CTRL_RATE", 250.0).param_value == pytest.approx(250.0)
    assert sample_period_ms() == 4
    assert ground.param_set("QP_CTRL_RATE", 500.0).param_value == pytest.approx(500.0)
    assert sample_period_ms() == 2
    # not a divisor of the plant rate: refused, the old value stays
    mark = len(ground.log)
    assert ground.param_set("QP_CTRL_RATE", 300.0).param_value == pytest.approx(500.0)
    ground.run(0.1)
    assert any("divide the plant rate" in t for t in texts_of(ground.log[mark:])), texts_of(ground.log[mark:])


def test_unknown_command_unsupported_once(ground):
    mark = len(ground.log)
    ground.send(M.MAVLink_command_long_message(*VEHICLE, M.MAV_CMD_DO_SET_SERVO, 0, 5, 1500, 0, 0, 0, 0, 0))
    ground.run(1.5)
    acks = [m for m in ground.log[mark:] if m.get_type() == "COMMAND_ACK" and m.command == M.MAV_CMD_DO_SET_SERVO]
    assert len(acks) == 1, acks  # exactly one ACK
    assert acks[0].result == M.MAV_RESULT_UNSUPPORTED
    assert any("not supported" in t.lower() for t in texts_of(ground.log[mark:]))
