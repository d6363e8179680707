"""A ground-station port someone else holds is refused before the full-screen UI opens: one line, exit 2."""

from __future__ import annotations

import socket
import subprocess

import pytest

from tests.processes import START_TIMEOUT_S, console_script

pytestmark = pytest.mark.e2e  # real processes (see pyproject's markers)


@pytest.fixture
def busy_port():
    """A UDP port on loopback held by this test for its duration."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        yield s.getsockname()[1]


@pytest.mark.parametrize(
    ("tool", "args", "option"),
    [("quad-gcs", ["--connect", "udpin:127.0.0.1:{port}"], "--connect"), ("quad-sitl", ["--gcs-port", "{port}"], "--gcs-port")],
)
def test_a_busy_port_is_refused_before_the_ui_opens(tool, args, option, busy_port, tmp_path):
    argv = [a.replace("{port}", str(busy_port)) for a in args]
    proc = subprocess.run([*console_script(tool), *argv], capture_output=True, text=True, stdin=subprocess.DEVNULL,
                          timeout=START_TIMEOUT_S, cwd=tmp_path)  # fmt: skip
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert option in lines[0] and str(busy_port) in lines[0] and "in use" in lines[0], lines[0]
    assert proc.stdout == ""  # no screen was drawn
