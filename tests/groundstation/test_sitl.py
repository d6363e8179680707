"""``quad-sitl``: the autopilot and the ground station in one terminal, stopped together.

Three ways in: the launcher driven headless (``Sitl`` + ``App.run_test``),
``main`` with bad options, and the real console script in a pseudo-terminal,
quit with ctrl+q like a user would, leaving no autopilot behind.
"""

from __future__ import annotations

import fcntl
import os
import pty
import re
import secrets
import select
import signal
import struct
import subprocess
import termios
import time

import pytest

from autopilot.wire.signing import load_signing_key
from groundstation.sitl import Sitl, main
from groundstation.tui.widgets import MessageLog
from tests.groundstation.live_app import bound_pilot_idle
from tests.processes import START_TIMEOUT_S, console_script

pytestmark = pytest.mark.e2e  # real processes (see pyproject's markers)


@pytest.fixture(autouse=True)
def idle_waits(monkeypatch):
    """The pilot's idle waits bounded: the app never idles while telemetry streams in (`bound_pilot_idle`)."""
    bound_pilot_idle(monkeypatch)


def _gone(pid: int) -> bool:
    """The process no longer runs (reaped, or a zombie waiting for init)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def _autopilot_pid(log_path) -> int | None:
    m = (
        re.search(r"quad-sitl: autopilot pid (\d+)", log_path.read_text(errors="replace"))
        if log_path.exists()
        else None
    )
    return int(m.group(1)) if m else None


async def test_the_launcher_attaches_the_gcs_and_stops_the_autopilot(tmp_path):
    key_file = tmp_path / "key"
    key_file.write_text(secrets.token_hex(32))
    key_file.chmod(0o600)
    sitl = Sitl(["--speedup", "3", "--duration", "300", "--sysid", "7"], log_path=tmp_path / "ap.log",
                signing_key=load_signing_key(key_file), signing_key_path=key_file)  # fmt: skip
    try:
        sitl.start(timeout_s=START_TIMEOUT_S)
        assert sitl.alive() and f"udpout:127.0.0.1:{sitl.gcs_port}" in " ".join(sitl.command)
        app = sitl.app()
        assert app.sysid == 7 and app.url == f"udpin:127.0.0.1:{sitl.gcs_port}"
        async with app.run_test(size=(100, 32)) as pilot:
            deadline = time.monotonic() + 30
            while app.core is None or app.core.state.heartbeat is None:
                assert time.monotonic() < deadline, sitl.log_tail()
                await pilot.pause(0.1)
            assert app.core.vehicle == (7, 1)
            await pilot.press("p")  # a signed request the autopilot must accept to answer
            while len(app.core.params) < 30:
                assert time.monotonic() < deadline, sitl.log_tail()
                await pilot.pause(0.1)
            assert app.core.state.link.signing["good"] > 0  # the vehicle signs too, with the same key
            await pilot.press("ctrl+q")
        assert app.return_code == 0
    finally:
        status = sitl.stop()
    assert not sitl.alive() and status == 0  # it stopped cleanly on SIGTERM
    log = (tmp_path / "ap.log").read_text()
    assert "quad-autopilot: system 7" in log and "autopilot stopped, status 0" in log


async def test_the_gcs_says_when_the_autopilot_dies(tmp_path):
    sitl = Sitl(["--speedup", "3"], log_path=tmp_path / "ap.log")
    try:
        sitl.start(timeout_s=START_TIMEOUT_S)
        app = sitl.app()
        async with app.run_test(size=(80, 24)) as pilot:
            sitl.proc.kill()
            deadline = time.monotonic() + 30
            while not any("the autopilot exited" in line.text for line in app.messages):
                assert time.monotonic() < deadline
                await pilot.pause(0.1)
            assert any(f"killed by signal 9); its log: {sitl.log_path}" in line.text for line in app.messages)
            assert app.main.query_one(MessageLog).lines  # and the widget shows it
    finally:
        sitl.stop()


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--bogus"], "unrecognized arguments: --bogus"),
        (["--speedup", "0"], "--speedup: must be > 0"),
        (["--controller", "pid"], "invalid choice: 'pid'"),
    ],
)
def test_bad_autopilot_options_are_its_own_clear_error(argv, words, tmp_path, capsys):
    log = tmp_path / "ap.log"
    assert main([*argv, "--autopilot-log", str(log)]) == 2
    err = capsys.readouterr().err
    assert "quad-sitl: error: quad-autopilot exited with status 2" in err and words in err
    pid = _autopilot_pid(log)
    assert pid is not None and _gone(pid)


def test_bad_sitl_options_exit_non_zero(capsys, tmp_path):
    for value in ("70000", "many"):
        with pytest.raises(SystemExit) as exc:
            main(["--gcs-port", value, "--autopilot-log", str(tmp_path / "x.log")])
        assert exc.value.code == 2 and "argument --gcs-port" in capsys.readouterr().err


def test_quad_sitl_in_a_terminal_quits_with_ctrl_q_and_leaves_no_autopilot(tmp_path):
    log = tmp_path / "ap.log"
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 32, 100, 0, 0))
    env = dict(os.environ, TERM="xterm-256color", COLUMNS="100", LINES="32")
    proc = subprocess.Popen(console_script("quad-sitl") + ["--speedup", "3", "--autopilot-log", str(log)],
                            stdin=slave, stdout=slave, stderr=slave, env=env, start_new_session=True)  # fmt: skip
    os.close(slave)
    screen = b""

    def read_until(pattern: bytes, timeout_s: float) -> bool:
        nonlocal screen
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.1)
            if ready:
                try:
                    screen += os.read(master, 65536)
                except OSError:  # the child closed the terminal
                    return pattern in screen
            if pattern in screen:
                return True
        return False

    try:
        assert read_until(b"LINK \xe2\x97\x8f", START_TIMEOUT_S), screen[-2000:]  # "LINK ●": a heartbeat arrived
        pid = _autopilot_pid(log)
        assert pid is not None and not _gone(pid)
        os.write(master, b"\x11")  # ctrl+q
        # Keep draining the terminal while the app shuts down: a full pty buffer
        # blocks its last redraw and it could never exit.
        read_until(b"autopilot stopped", 30)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
        os.close(master)
    assert proc.returncode == 0, screen[-2000:]
    assert _gone(pid), f"autopilot {pid} still running"
    assert b"quad-sitl: autopilot stopped (status 0)" in screen
    assert "quad-autopilot: system 1" in log.read_text()  # its output went to the log, not the terminal
    assert b"quad-autopilot: system" not in screen


def test_the_first_starts_compilation_is_shown_before_the_ground_station_opens(tmp_path):
    """A cold cache compiles for minutes: the launcher relays the autopilot's notice, and waits for it."""
    import sys

    fake = ("import sys, time; w = sys.stderr.write; w('quad-autopilot: compiling flight code (first start only) "
            "...\\n'); sys.stderr.flush(); time.sleep(3.5); w('quad-autopilot: ... done in 2 s\\n'); "
            "w('quad-autopilot: system 1, LQG at 500 Hz\\n'); sys.stderr.flush(); time.sleep(60)")  # fmt: skip
    sitl = Sitl([], log_path=tmp_path / "ap.log", command=[sys.executable, "-c", fake])
    shown = []
    try:
        sitl.start(timeout_s=2.0, progress=shown.append)  # compiling outlasts the timeout: not counted as hung
    finally:
        sitl.stop()
    assert shown == ["quad-autopilot: compiling flight code (first start only) ...",
                     "quad-autopilot: ... done in 2 s"]  # fmt: skip
