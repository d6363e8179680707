"""Starting and stopping the project's programs as real subprocesses, for end-to-end tests.

Every test that needs a running ``quad-autopilot`` (the pymavlink e2e tests,
the MAVProxy tests, the Python client, the ground station, the mission CLI)
starts it through `AutopilotSubprocess`: the test binds its own ground-station
socket on an ephemeral loopback port first and passes that port, so the
autopilot sends there (``udpout``) and tests can run side by side.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

#: Wall-clock seconds a process may take to come up on a loaded machine (imports, numba caches).
START_TIMEOUT_S = 60.0
#: Whether the test being set up is marked ``e2e`` (tests/conftest.py sets it; None outside pytest): a process
#: started by an unmarked test would put a slow, wall-clock test into the fast tier (``-m "not e2e"``).
RUNNING_E2E: bool | None = None


def console_script(name: str) -> list[str]:
    """How to run one of our console scripts (``quad-autopilot``, ``quad-mission``...) with this interpreter."""
    exe = Path(sys.executable).with_name(name)
    if exe.exists():
        return [str(exe)]
    module, func = {
        "quad-autopilot": ("autopilot.sitl.cli", "quad_autopilot_main"),
        "quad-sim": ("autopilot.sitl.cli", "quad_sim_main"),
        "quad-study": ("autopilot.study.cli", "main"),
        "quad-gcs": ("groundstation.tui.cli", "main"),
        "quad-sitl": ("groundstation.sitl", "main"),
        "quad-mission": ("groundstation.cli", "quad_mission_main"),
    }[name]
    return [sys.executable, "-c", f"import sys; from {module} import {func} as m; sys.exit(m())"]


def autopilot_command() -> list[str]:
    """How to start ``quad-autopilot`` with the interpreter running the tests."""
    return console_script("quad-autopilot")


def venv_script(name: str) -> list[str]:
    """A pymavlink/MAVProxy script installed next to the interpreter, run by it."""
    path = Path(sys.executable).with_name(name)
    if not path.exists():
        pytest.skip(f"{name} not installed next to {sys.executable}")
    return [sys.executable, str(path)]


def free_udp_port() -> int:
    """A loopback UDP port the kernel just handed out (free now; the test binds or passes it next)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def autopilot_options(workdir: Path, gcs_port: int, *args: str, speedup: float | str = 2, log_dir: bool = True,
                      duration_s: float = 900.0) -> list[str]:  # fmt: skip
    """The ``quad-autopilot`` options of a test's autopilot (a process or in-process: the same vehicle).

    It sends to ``127.0.0.1:gcs_port``, keeps its parameters in ``workdir/state`` (each autopilot its own: a
    test's PARAM_SETs must not reach the next test's vehicle), logs to ``workdir/logs`` with ``log_dir``, and
    stops after ``duration_s`` simulated seconds; ``args`` are more options.
    """
    opts = ["--mavlink", f"udpout:127.0.0.1:{gcs_port}", "--speedup", str(speedup), "--duration", str(duration_s),
            "--state-dir", str(workdir / "state")]  # fmt: skip
    if log_dir:
        opts += ["--log-dir", str(workdir / "logs")]
    return opts + list(args)


class AutopilotSubprocess:
    """``quad-autopilot`` sending to a ground station on ``127.0.0.1:gcs_port``.

    Parameters
    ----------
    workdir : Path
        Where its stderr (``autopilot.stderr``) and, with ``log_dir``, its logs go.
    gcs_port : int
        The UDP port the test's ground station already listens on.
    *args : str
        More ``quad-autopilot`` options (``--position-sensor``, ``--radio-loss 0.2``...).
    speedup : float or "max"
        ``--speedup``.
    log_dir : bool
        Pass ``--log-dir workdir/logs``.
    duration_s : float
        ``--duration``: a bound in simulated seconds, so a leaked process ends by itself.
    """

    def __init__(self, workdir: Path, gcs_port: int, *args: str, speedup: float | str = 2, log_dir: bool = True,
                 duration_s: float = 900.0):  # fmt: skip
        if RUNNING_E2E is False:
            raise AssertionError("quad-autopilot started by a test not marked e2e: mark it (pytest.mark.e2e)")
        workdir.mkdir(parents=True, exist_ok=True)
        self.log_dir = workdir / "logs" if log_dir else None
        self.state_dir = workdir / "state"
        cmd = autopilot_command() + autopilot_options(workdir, gcs_port, *args, speedup=speedup, log_dir=log_dir,
                                                      duration_s=duration_s)  # fmt: skip
        self.stderr_path = workdir / "autopilot.stderr"
        self._stderr = open(self.stderr_path, "wb")  # noqa: SIM115 - closed in stop()
        env = dict(os.environ, MAVLINK20="1", PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=self._stderr, stderr=self._stderr,
                                     env=env, cwd=workdir)  # fmt: skip

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stderr(self) -> str:
        """The last 3000 characters it wrote (for assertion messages)."""
        self._stderr.flush()
        return self.stderr_path.read_text(errors="replace")[-3000:]

    def stop(self) -> int | None:
        """SIGTERM, then SIGKILL after 10 s; the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        if not self._stderr.closed:
            self._stderr.close()
        return self.proc.returncode
