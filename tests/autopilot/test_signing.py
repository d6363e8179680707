"""MAVLink 2 signing on the vehicle: the verifier, the autopilot's policy, the command line, and where it listens.

The ground station here is a raw pymavlink ``MAVLink`` object with signing set
up the way any pymavlink client does it (``mav.signing.secret_key`` and
friends), so the two ends share nothing but the key.
"""

from __future__ import annotations

import asyncio
import os
import time

import pytest

from autopilot.sitl.cli import _link_warnings, quad_autopilot_main
from autopilot.wire.udp_link import UdpEndpoint
from autopilot.wire.urls import parse_url
from autopilot.wire.signing import (
    MAX_NEW_STREAM_AGE_S,
    MessageSigning,
    SigningKeyError,
    signing_key_option,
    signing_timestamp,
)
from autopilot.autopilot import AutopilotOptions
from tests.autopilot.flight import VEHICLE, Flight, M, ground_mav, rc_override

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))


def signed_frame(msg, key=KEY, timestamp: int | None = None, sysid=255, link_id=0) -> bytes:
    mav = ground_mav(sysid=sysid, key=key, link_id=link_id)
    if timestamp is not None:
        mav.signing.timestamp = timestamp
    mav.send(msg)
    return mav.file.frames.pop()


def heartbeat():
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)


# ---------------------------------------------------------------------- the verifier
def test_verifier_accepts_signed_refuses_replay_bad_signature_and_unsigned():
    s = MessageSigning(KEY)
    frame = signed_frame(heartbeat())
    assert s.verify(frame) == "ok"
    assert s.verify(frame) == "replay"  # the same timestamp again
    assert s.verify(signed_frame(heartbeat(), key=OTHER_KEY)) == "bad_signature"
    tampered = bytearray(signed_frame(heartbeat()))
    tampered[12] ^= 1  # payload changed, signature kept
    assert s.verify(bytes(tampered)) == "bad_signature"
    unsigned = ground_mav()
    unsigned.send(heartbeat())
    assert s.verify(unsigned.file.frames.pop()) == "unsigned"
    unsigned.send(M.MAVLink_radio_status_message(200, 190, 90, 10, 10, 0, 0))
    assert s.verify(unsigned.file.frames.pop()) == "unsigned_allowed"  # radios inject it unsigned
    assert s.counters.as_dict() == {"good": 1, "bad_signature": 2, "replay": 1, "unsigned": 1, "unsigned_allowed": 1}
    assert s.last_rejection[0] == "unsigned" and s.last_rejection[2:] == (255, 190)


def test_forged_frame_with_a_future_timestamp_does_not_lock_the_real_sender_out():
    now = signing_timestamp(time.time())
    forged = bytearray(signed_frame(heartbeat(), timestamp=now + 10**9))
    forged[-1] ^= 0xFF  # an attacker without the key cannot sign: the signature is wrong
    ours = MessageSigning(KEY)
    assert ours.verify(bytes(forged)) == "bad_signature"
    assert ours.verify(signed_frame(heartbeat(), timestamp=now + 10)) == "ok"
    # pymavlink's own check records the timestamp before it compares signatures: the same forgery locks it out
    theirs = M.MAVLink(None)
    theirs.robust_parsing = True
    theirs.signing.secret_key = KEY
    theirs.parse_buffer(bytes(forged))
    msgs = theirs.parse_buffer(signed_frame(heartbeat(), timestamp=now + 10)) or []
    assert [m.get_type() for m in msgs] == ["BAD_DATA"]


def test_new_stream_far_behind_our_clock_is_a_replay_and_our_clock_is_the_wall_clock():
    wall = [1_700_000_000.0]
    s = MessageSigning(KEY, clock=lambda: wall[0])
    old = signing_timestamp(wall[0] - MAX_NEW_STREAM_AGE_S - 5)
    assert s.verify(signed_frame(heartbeat(), timestamp=old)) == "replay"
    recent = signing_timestamp(wall[0] - MAX_NEW_STREAM_AGE_S + 5)
    assert s.verify(signed_frame(heartbeat(), timestamp=recent)) == "ok"
    t1 = s.next_timestamp()
    assert t1 == signing_timestamp(wall[0]) and s.next_timestamp() == t1 + 1  # strictly increasing
    ahead = signing_timestamp(wall[0]) + 10**6
    assert s.verify(signed_frame(heartbeat(), timestamp=ahead, sysid=200)) == "ok"
    assert s.next_timestamp() > ahead  # never behind what was accepted
    with pytest.raises(ValueError, match="key"):
        MessageSigning(b"short")


# ---------------------------------------------------------------------- the autopilot's policy
@pytest.fixture
def signed(vehicle) -> Flight:
    return Flight(vehicle, AutopilotOptions(position_sensor=True, signing_key=KEY), key=KEY)


def test_vehicle_signs_its_telemetry_and_obeys_signed_commands(signed):
    signed.run(2.2)
    assert signed.last("HEARTBEAT") is not None
    assert all(m._signed for m in signed.log)  # the ground's parser holds the key: it accepted only signed frames
    stranger = M.MAVLink(None)
    stranger.robust_parsing = True
    stranger.signing.secret_key = OTHER_KEY
    frames = signed.sim.step()
    assert frames and all(m.get_type() == "BAD_DATA" for f in frames for m in stranger.parse_buffer(f) or [])
    acks, texts = signed.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts


def test_unsigned_and_badly_signed_input_is_ignored_and_the_first_refusal_announced(signed):
    signed.run(2.2)
    intruder = ground_mav()  # same system id as the GCS, no key
    wrong_key = ground_mav(key=OTHER_KEY)
    hostile = [
        M.MAVLink_command_long_message(*VEHICLE, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0),
        M.MAVLink_param_set_message(*VEHICLE, b"MIS_TAKEOFF_ALT", 7.0, M.MAV_PARAM_TYPE_REAL32),
        M.MAVLink_mission_count_message(*VEHICLE, 1, 0),
        M.MAVLink_mission_clear_all_message(*VEHICLE, 0),
        rc_override(1500, 1500, 1800, 1500),
        M.MAVLink_manual_control_message(1, 0, 0, 800, 0, 0),
        M.MAVLink_set_position_target_local_ned_message(
            0, *VEHICLE, M.MAV_FRAME_LOCAL_NED, 0b110111111000, 0, 0, -3, 0, 0, 0, 0, 0, 0, 0, 0
        ),  # fmt: skip
        M.MAVLink_param_request_list_message(*VEHICLE),  # read-only: not answered either (documented)
        M.MAVLink_set_mode_message(1, 1, 6 << 16),
    ]
    for msg in hostile:
        signed.step()  # one pair per control period: none is cut by the receive budget
        assert signed.send(msg, intruder) == []
        assert signed.send(msg, wrong_key) == []
    signed.run(0.2)
    ap = signed.ap
    assert not ap.modes.armed and ap.params.get("MIS_TAKEOFF_ALT") == pytest.approx(2.5)
    assert ap.protocol.counters.rc_override == 0 and ap.protocol.counters.setpoints == 0
    sig = ap.protocol.codec.signing.counters
    assert sig.unsigned == len(hostile) and sig.bad_signature == len(hostile)
    texts = [t for t in signed.texts() if t.startswith("Signing:")]
    assert texts == ["Signing: ignored a unsigned COMMAND_LONG from 255/190 (more are only counted)",
                     "Signing: ignored a badly signed COMMAND_LONG from 255/190 (more are only counted)"]  # fmt: skip
    signed.run(2.0)  # the counters are telemetered (in rotation) and shown by SYS_STATUS errors_comm
    assert signed.named("sig_unsign") == len(hostile) and signed.named("sig_bad") == len(hostile)
    assert signed.named("sig_ok") > 0 and signed.named("sig_replay") == 0
    assert signed.last("SYS_STATUS").errors_comm >= 2 * len(hostile)


def test_replayed_signed_command_is_rejected(signed):
    signed.run(2.2)
    frame = signed.frame(
        M.MAVLink_command_long_message(*VEHICLE, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    )
    acks = [m for m in signed.decode(signed.sim.receive(frame)) if m.get_type() == "COMMAND_ACK"]
    assert acks and acks[0].result == M.MAV_RESULT_ACCEPTED
    acks, _ = signed.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)  # disarm, signed, newer
    assert acks[0].result == M.MAV_RESULT_ACCEPTED and not signed.ap.modes.armed
    assert signed.decode(signed.sim.receive(frame)) == []  # the recorded arm, replayed
    assert not signed.ap.modes.armed
    assert signed.ap.protocol.codec.counters.replayed == 1
    signed.run(0.1)
    assert any("replayed (old timestamp) COMMAND_LONG" in t for t in signed.texts())


def test_unsigned_heartbeats_do_not_keep_the_gcs_link_alive(vehicle):
    f = Flight(vehicle, AutopilotOptions(position_sensor=True, signing_key=KEY), key=KEY)
    f.take_off()
    f.set_param("COM_DL_LOSS_T", 1.5)
    f.heartbeat = False
    spoofer = ground_mav()
    for _ in range(30):
        f.send(heartbeat(), spoofer)
        f.run(0.1)
    assert f.ap.modes.mode.value == "LOITER" and f.ap.failsafes.triggered["GCS_LINK"] == 1


# ---------------------------------------------------------------------- the command line
@pytest.mark.parametrize("mode, content, words", [
    (0o644, KEY.hex(), "let other users read it"),
    (0o640, KEY.hex(), "let other users read it"),
    (0o600, "abc", "expected 32 raw bytes or 64 hex characters"),
    (0o600, "zz" * 32, "expected 32 raw bytes or 64 hex characters"),
])  # fmt: skip
def test_unsafe_or_malformed_key_file_is_refused_with_exit_2(tmp_path, capsys, mode, content, words):
    key = tmp_path / "key"
    key.write_text(content)
    os.chmod(key, mode)
    assert quad_autopilot_main(["--signing-key", str(key), "--duration", "0.01"]) == 2
    err = capsys.readouterr().err
    assert "--signing-key" in err and words in err and str(key) in err
    with pytest.raises(SystemExit) as exc:  # a missing file is argparse's to refuse, naming the option
        quad_autopilot_main(["--signing-key", str(tmp_path / "missing")])
    assert exc.value.code == 2 and "argument --signing-key: no such file" in capsys.readouterr().err



def test_signing_key_option_every_cli_shares(tmp_path):
    """No option, no key; a good file, its key; a bad one, the loader's reason led by the option's name."""
    assert signing_key_option(None) is None
    key = tmp_path / "key"
    key.write_text(KEY.hex())
    os.chmod(key, 0o600)
    assert signing_key_option(key) == KEY
    os.chmod(key, 0o644)
    with pytest.raises(SigningKeyError, match=rf"^--key-file: signing key {key}: permissions"):
        signing_key_option(key, "--key-file")

def test_listening_beyond_loopback_warns_unless_signed(tmp_path, capsys):
    assert _link_warnings(["udpout:127.0.0.1:14550", "udpin:[::1]:0", "udpout:localhost:1"], False) == []
    (warning,) = _link_warnings(["udpin:0.0.0.0:14550"], False)
    assert warning.startswith("warning:") and "signing is off" in warning
    (note,) = _link_warnings(["udpout:192.168.1.20:14550"], True)
    assert note.startswith("note:") and "only signed commands" in note
    key = tmp_path / "key"
    key.write_text(KEY.hex())
    os.chmod(key, 0o600)
    argv = ["--mavlink", "udpin:0.0.0.0:0", "--speedup", "max", "--duration", "0.02"]
    assert quad_autopilot_main(argv) == 0
    err = capsys.readouterr().err
    assert "warning: --mavlink udpin:0.0.0.0:0 reaches beyond this machine and signing is off" in err
    assert "quad-autopilot: stopped after 0.0 s simulated in " in err and " 10 samples, 0 deadline misses" in err
    assert quad_autopilot_main(argv + ["--signing-key", str(key)]) == 0
    err = capsys.readouterr().err
    assert "warning" not in err and "signed" in err


def test_loopback_links_stay_on_loopback():
    for url, loop in [("udpin:127.0.0.1:0", True), ("udpin:0.0.0.0:0", False), ("udpin::0", False),
                      ("udpout:127.0.0.5:9", True), ("udpout:localhost:9", True), ("udpout:10.0.0.1:9", False),
                      ("udpout:[::1]:9", True), ("udpout:example.org:9", False)]:  # fmt: skip
        assert parse_url(url).is_loopback is loop, url

    async def local_address():
        ep = UdpEndpoint("udpout:127.0.0.1:14550")
        await ep.open()
        try:
            return ep.local_address
        finally:
            ep.close()

    host, port = asyncio.run(local_address())[:2]
    assert host == "127.0.0.1" and port > 0  # not 0.0.0.0: nothing off the machine reaches the vehicle's socket
