"""The .tlog writer: readable by mavlogdump.py and mavutil, right timestamps, flushed on cadence."""

from __future__ import annotations

import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from autopilot.sitl.tlog import TlogWriter, sim_epoch_clock, wall_clock_us

T0_US = 1_700_000_000_123_456  # 2023-11-14 22:13:20.123456 UTC


class _Sink:
    def __init__(self) -> None:
        self.buf = b""

    def write(self, data: bytes) -> None:
        self.buf += bytes(data)


def _frames():
    """Frames of a few types, as a vehicle (1/1) and a GCS (255/190) would send them."""
    sink = _Sink()
    vehicle = mavlink.MAVLink(sink, 1, 1)
    gcs = mavlink.MAVLink(sink, 255, 190)
    msgs = [
        (vehicle, mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3)),
        (gcs, mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)),
        (gcs, mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)),
        (vehicle, mavlink.MAVLink_command_ack_message(400, 0)),
        (vehicle, mavlink.MAVLink_attitude_message(1000, 0.1, -0.2, 0.3, 0, 0, 0)),
        (vehicle, mavlink.MAVLink_statustext_message(6, b"Armed")),
    ]
    out = []
    for mav, msg in msgs:
        mav.send(msg)
        out.append((msg.get_type(), sink.buf))
        sink.buf = b""
    return out


def _write_log(path: Path) -> list[tuple[str, int]]:
    """Write `_frames` 0.1 s apart; return (type, t_us) per record."""
    frames = _frames()
    expected = []
    with TlogWriter(path, clock_us=lambda: 0) as tlog:
        for k, (name, frame) in enumerate(frames):
            t = T0_US + k * 100_000
            tlog.write(frame, t)
            expected.append((name, t))
        assert tlog.records == len(frames)
        assert tlog.bytes_written == sum(8 + len(f) for _, f in frames)
    return expected


def _mavlogdump() -> str:
    exe = Path(sys.executable).with_name("mavlogdump.py")
    if exe.exists():
        return str(exe)
    found = shutil.which("mavlogdump.py")
    if found is None:
        pytest.skip("mavlogdump.py not installed")
    return found


def test_record_layout(tmp_path):
    path = tmp_path / "layout.tlog"
    expected = _write_log(path)
    raw = path.read_bytes()
    (t,) = struct.unpack(">Q", raw[:8])
    assert t == expected[0][1]
    assert raw[8] == 0xFD  # the raw MAVLink 2 frame follows the big-endian µs stamp


@pytest.mark.e2e
def test_mavlogdump_reads_it(tmp_path):
    path = tmp_path / "flight.tlog"
    expected = _write_log(path)
    env = dict(os.environ, MAVLINK20="1", TZ="UTC")
    run = subprocess.run(
        [sys.executable, _mavlogdump(), "--format", "json", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
        check=True,
    )
    records = [json.loads(line) for line in run.stdout.splitlines() if line.startswith("{")]
    assert [(r["meta"]["type"], round(r["meta"]["timestamp"] * 1e6)) for r in records] == expected
    assert records[-1]["data"]["text"] == "Armed"

    # The plain listing too, with the UTC wall time of the first record.
    run = subprocess.run(
        [sys.executable, _mavlogdump(), str(path)], capture_output=True, text=True, timeout=60, env=env, check=True
    )
    lines = [ln for ln in run.stdout.splitlines() if ": " in ln]
    assert [ln.split(": ", 1)[1].split(" ", 1)[0] for ln in lines] == [name for name, _ in expected]
    assert lines[0].startswith("2023-11-14 22:13:20.12: HEARTBEAT")


def test_mavutil_reads_it_with_the_right_timestamps(tmp_path):
    path = tmp_path / "flight.tlog"
    expected = _write_log(path)
    log = mavutil.mavlink_connection(str(path))
    got = []
    try:
        while (msg := log.recv_match()) is not None:
            got.append((msg.get_type(), msg._timestamp, msg.get_srcSystem()))
    finally:
        log.close()
    assert [name for name, _, _ in got] == [name for name, _ in expected]
    for (_, ts, _), (_, t_us) in zip(got, expected, strict=True):
        assert ts == pytest.approx(t_us * 1e-6, abs=2e-6)
    assert [s for _, _, s in got] == [1, 255, 255, 1, 1, 1]  # both directions are in the log


def test_datagrams_are_split_into_one_frame_per_record(tmp_path):
    path = tmp_path / "dgram.tlog"
    frames = [f for _, f in _frames()]
    with TlogWriter(path, clock_us=lambda: T0_US) as tlog:
        assert tlog.write_datagram(b"".join(frames[:3])) == 3  # one datagram, three frames
        assert tlog.write_datagram(b"garbage" + frames[3] + frames[4][:6]) == 1  # junk is not logged
        assert tlog.write_datagram(b"") == 0
        sink = _Sink()
        mav = mavlink.MAVLink(sink, 1, 1)
        msg = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3)
        mav.send(msg)
        tlog.write_message(msg)  # a message object: its packed frame
    log = mavutil.mavlink_connection(str(path))
    types = []
    while (m := log.recv_match()) is not None:
        types.append(m.get_type())
        assert m._timestamp == pytest.approx(T0_US * 1e-6, abs=2e-6)
    log.close()
    assert types == ["HEARTBEAT", "HEARTBEAT", "COMMAND_LONG", "COMMAND_ACK", "HEARTBEAT"]


def test_clock_is_used_when_no_timestamp_given(tmp_path):
    sim_t = [0.0]
    clock = sim_epoch_clock(lambda: sim_t[0], epoch_start_us=T0_US)
    path = tmp_path / "clock.tlog"
    frame = _frames()[0][1]
    with TlogWriter(path, clock_us=clock) as tlog:
        for t in (0.0, 0.5, 12.25):
            sim_t[0] = t
            tlog.write(frame)
    raw = path.read_bytes()
    step = 8 + len(frame)
    stamps = [struct.unpack(">Q", raw[k : k + 8])[0] for k in range(0, len(raw), step)]
    assert stamps == [T0_US, T0_US + 500_000, T0_US + 12_250_000]
    # Without an epoch start, simulated "now" maps to the wall clock now.
    mapped = sim_epoch_clock(lambda: 42.0)()
    assert abs(mapped - wall_clock_us()) < 5_000_000


def test_flush_cadence(tmp_path):
    path = tmp_path / "cadence.tlog"
    frame = _frames()[0][1]
    tlog = TlogWriter(path, clock_us=lambda: T0_US, flush_interval_s=1.0)
    try:
        assert not tlog.maybe_flush(100.0)  # nothing written yet
        tlog.write(frame)
        assert path.stat().st_size == 0  # buffered
        assert not tlog.maybe_flush(100.5)  # under a second since the reference
        assert tlog.maybe_flush(101.0)
        assert path.stat().st_size == tlog.bytes_written  # in the kernel now
        tlog.write(frame)
        assert not tlog.maybe_flush(101.9)
        assert tlog.maybe_flush(102.0)
        assert not tlog.maybe_flush(105.0)  # nothing new: no flush, no fsync
        assert path.stat().st_size == tlog.bytes_written
    finally:
        tlog.close()
    assert tlog.closed
    tlog.write(frame)  # after close: ignored, not raised
    tlog.close()


@pytest.mark.e2e
def test_kill_9_loses_at_most_the_last_interval(tmp_path):
    """A writer killed with SIGKILL keeps every record written before its last flush."""
    path = tmp_path / "killed.tlog"
    frame = _frames()[0][1]
    child = textwrap.dedent(
        f"""
        import os, signal
        from autopilot.sitl.tlog import TlogWriter
        frame = {frame!r}
        tlog = TlogWriter({str(path)!r}, clock_us=lambda: {T0_US})
        tlog.maybe_flush(0.0)
        for k in range(30):              # 3 s of records at 10 Hz, maybe_flush every record
            tlog.write(frame, {T0_US} + k * 100_000)
            tlog.maybe_flush((k + 1) * 0.1)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    repo = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=str(repo) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    run = subprocess.run([sys.executable, "-c", child], env=env, timeout=60, capture_output=True)
    assert run.returncode == -signal.SIGKILL, run.stderr.decode()
    raw = path.read_bytes()
    step = 8 + len(frame)
    assert len(raw) % step == 0
    n = len(raw) // step
    # Flushes happened at t = 1.0, 2.0 and 3.0 s (after records 10, 20, 30): at most 1 s of records lost.
    assert n >= 20
    log = mavutil.mavlink_connection(str(path))
    count = 0
    while log.recv_match() is not None:
        count += 1
    log.close()
    assert count == n


def test_bad_flush_interval_and_unwritable_path(tmp_path):
    with pytest.raises(ValueError):
        TlogWriter(tmp_path / "x.tlog", flush_interval_s=0)
    (tmp_path / "file").write_text("")
    with pytest.raises(OSError):
        TlogWriter(tmp_path / "file" / "x.tlog")  # a file where a directory should be
