"""``quad-sitl``: the autopilot and the ground station in one terminal, as ArduPilot's ``sim_vehicle.py``.

It starts ``quad-autopilot`` with the options it was given (passed through
untouched) plus one ``--mavlink udpout:127.0.0.1:PORT`` to the ground
station, waits until the autopilot says it is running (or exits: bad options
are its own argparse message and exit status), then runs ``quad-gcs``
attached to that port in the same terminal.  When the ground station exits
the autopilot gets SIGTERM, then SIGKILL after ``STOP_TIMEOUT_S``.  The
autopilot's stdout and stderr go to a log file, never over the TUI.

The launcher is `Sitl`: ``start()``, ``app()``, ``stop()``, so tests drive the
same sequence headless with ``App.run_test()``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from autopilot.wire.argtypes import Parser, int_in_range, readable_file, writable_file
from autopilot.wire.urls import check_listen

__all__ = ["STOP_TIMEOUT_S", "Sitl", "SitlError", "autopilot_command", "main"]

#: Seconds the autopilot has to stop after SIGTERM before it is killed.
STOP_TIMEOUT_S = 10.0
#: Seconds to wait for the autopilot to come up (imports, numba caches), not counting a first start's
#: compilation (the autopilot says when it compiles; quad-sitl waits for it).
START_TIMEOUT_S = 90.0
#: What ``quad-autopilot`` prints to stderr once its links are open and it runs.
_RUNNING_BANNER = "quad-autopilot: system"
#: The autopilot's start-up lines ``quad-sitl`` shows in the terminal before the ground station opens
#: (the first start compiles the flight code for minutes: the user must know why the screen waits).
_PROGRESS_PREFIXES = ("quad-autopilot: compiling", "quad-autopilot: ... done")
#: Port offset per ``--instance`` step (the autopilot adds it to every --mavlink port).
_INSTANCE_PORT_STRIDE = 10


class SitlError(Exception):
    """The autopilot did not start (its exit status and the end of its log are in the message)."""

    def __init__(self, message: str, status: int = 1):
        super().__init__(message)
        self.status = status


def autopilot_command() -> list[str]:
    """How to run ``quad-autopilot``: the console script next to this interpreter, else on PATH, else ``-c``."""
    beside = Path(sys.executable).with_name("quad-autopilot")
    if beside.exists():
        return [str(beside)]
    found = shutil.which("quad-autopilot")
    if found:
        return [found]
    return [sys.executable, "-c", "import sys; from autopilot.sitl.cli import quad_autopilot_main as m; sys.exit(m())"]


def _free_udp_port(host: str = "127.0.0.1") -> int:
    """An ephemeral UDP port nobody holds right now (the kernel picks it; we release it for the GCS to bind)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _peek_identity(autopilot_args: list[str]) -> tuple[int, int]:
    """The ``--sysid`` and ``--instance`` the autopilot will use (it validates them itself)."""
    peek = argparse.ArgumentParser(add_help=False)
    peek.add_argument("--sysid", default="1")
    peek.add_argument("--instance", default="0")
    known, _ = peek.parse_known_args(autopilot_args)
    try:
        return int(known.sysid), int(known.instance)
    except ValueError:
        return 1, 0  # the autopilot refuses the bad value with its own message


def _set_parent_death_signal() -> None:  # pragma: no cover - runs in the child
    """Linux: the autopilot gets SIGTERM if quad-sitl dies without stopping it (even by SIGKILL)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class Sitl:
    """One autopilot subprocess and the ground-station port it sends to.

    Parameters
    ----------
    autopilot_args : list of str
        ``quad-autopilot`` options, passed through.
    gcs_port : int
        The local UDP port the ground station listens on (0: pick a free one).
    log_path : Path, optional
        The autopilot's stdout and stderr (default: a new file in the temp directory).
    command : list of str, optional
        How to run the autopilot (default `autopilot_command`).
    signing_key : bytes, optional
        The key in ``signing_key_path``, for the ground station.
    signing_key_path : Path, optional
        Both ends sign with this key file (the autopilot gets ``--signing-key``).
    """

    def __init__(self, autopilot_args: list[str], gcs_port: int = 0, log_path: Path | None = None,
                 command: list[str] | None = None, *, signing_key: bytes | None = None,
                 signing_key_path: Path | None = None):  # fmt: skip
        if not 0 <= gcs_port <= 65535:
            raise SitlError(f"--gcs-port: {gcs_port} is out of range 0..65535", 2)
        self.autopilot_args = list(autopilot_args)
        self.sysid, self.instance = _peek_identity(self.autopilot_args)
        self.gcs_port = gcs_port or _free_udp_port()
        send_port = self.gcs_port - _INSTANCE_PORT_STRIDE * self.instance
        if not 1 <= send_port <= 65535:
            raise SitlError(f"--gcs-port {self.gcs_port} with --instance {self.instance}: the autopilot would add "
                            f"{_INSTANCE_PORT_STRIDE * self.instance} to port {send_port}", 2)  # fmt: skip
        self.command = (command or autopilot_command()) + self.autopilot_args
        self.command += ["--mavlink", f"udpout:127.0.0.1:{send_port}"]
        if (signing_key is None) != (signing_key_path is None):
            raise ValueError("give both signing_key and signing_key_path, or neither")
        self.signing_key = signing_key
        if signing_key_path is not None:
            self.command += ["--signing-key", str(signing_key_path)]
        if log_path is None:
            fd, name = tempfile.mkstemp(prefix=f"quad-sitl-{time.strftime('%Y%m%d-%H%M%S')}-", suffix=".log")
            os.close(fd)
            log_path = Path(name)
        self.log_path = Path(log_path)
        self.proc: subprocess.Popen | None = None
        self._log = None

    @property
    def gcs_url(self) -> str:
        """Where the ground station listens."""
        return f"udpin:127.0.0.1:{self.gcs_port}"

    @property
    def target_sysid(self) -> int:
        """The system id the autopilot will have."""
        return self.sysid + self.instance

    def start(self, timeout_s: float = START_TIMEOUT_S, progress=None) -> None:
        """Start the autopilot and wait until it runs; ``progress(line)`` gets its start-up lines meanwhile.

        Raises
        ------
        SitlError
            If it exits first (bad options: its status, usually 2, and its
            message) or does not come up within ``timeout_s``.
        """
        self._log = open(self.log_path, "ab")  # noqa: SIM115 - closed in stop()
        self._log.write(f"quad-sitl: {' '.join(self.command)}\n".encode())
        self._log.flush()
        env = dict(os.environ, MAVLINK20="1", PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(self.command, stdin=subprocess.DEVNULL, stdout=self._log, stderr=self._log,
                                     env=env, preexec_fn=_set_parent_death_signal if sys.platform == "linux" else None)  # fmt: skip
        self._log.write(f"quad-sitl: autopilot pid {self.proc.pid}\n".encode())
        self._log.flush()
        deadline = time.monotonic() + timeout_s
        shown = 0  # start-up lines passed to progress
        while time.monotonic() < deadline:
            status = self.proc.poll()
            tail = self.log_tail(4000)
            lines = [line for line in tail.splitlines() if line.startswith(_PROGRESS_PREFIXES)]
            if progress is not None:
                for line in lines[shown:]:
                    progress(line)
            shown = max(shown, len(lines))
            if len(lines) == 1:  # compiling, not done: slow (minutes on a busy machine), not hung
                deadline = max(deadline, time.monotonic() + timeout_s)
            if status is not None:
                raise SitlError(f"quad-autopilot exited with status {status}:\n{self.log_tail()}", status or 1)
            if _RUNNING_BANNER in tail:
                return
            time.sleep(0.05)
        self.stop()
        raise SitlError(f"quad-autopilot did not start within {timeout_s:g} s (log: {self.log_path})")

    def log_tail(self, chars: int = 2000) -> str:
        """The end of the autopilot's log."""
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return ""
        lines = [line for line in text[-chars:].splitlines() if not line.startswith("quad-sitl:")]
        return "\n".join(lines)

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> int | None:
        """SIGTERM, then SIGKILL after ``timeout_s``; the autopilot's exit status (None if never started)."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        if self._log is not None and not self._log.closed:
            with contextlib.suppress(OSError):
                self._log.write(f"quad-sitl: autopilot stopped, status {self.proc.returncode}\n".encode())
            self._log.close()
        return self.proc.returncode

    def app(self, **kwargs):
        """The ground station attached to this autopilot (a `groundstation.tui.app.GcsApp`)."""
        from groundstation.tui.app import GcsApp

        return GcsApp(url=self.gcs_url, sysid=self.target_sysid, signing_key=self.signing_key, companion=self, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="quad-sitl",
        description="Start quad-autopilot (every option not listed here is passed to it) and the quad-gcs "
        "ground station attached to it, in this terminal; stop the autopilot when the ground station exits.",
        epilog="Autopilot options: see quad-autopilot --help (--mavlink adds more links, e.g. "
        "udpout:127.0.0.1:14550 for QGroundControl too). Example: quad-sitl --controller sdre --position-sensor",
        allow_abbrev=False,  # an abbreviation must never swallow an autopilot option
    )
    p.add_argument("--gcs-port", type=int_in_range(0, 65535), default=0, metavar="PORT",
                   help="local UDP port for the ground station (default: a free one)")  # fmt: skip
    p.add_argument("--autopilot-log", type=writable_file, default=None, metavar="FILE",
                   help="the autopilot's output (default: a new quad-sitl-*.log in the temp directory)")  # fmt: skip
    p.add_argument("--signing-key", type=readable_file, default=None, metavar="FILE",
                   help="both ends sign with this MAVLink 2 key file (32 raw bytes or 64 hex characters, chmod 600)")  # fmt: skip
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``quad-sitl``."""
    parser = build_parser()
    ours, autopilot_args = parser.parse_known_args(argv)
    if any(a == "--mavlink" or a.startswith("--mavlink=") for a in autopilot_args):
        print("quad-sitl: note: --mavlink adds links; the ground station gets its own", file=sys.stderr)
    key = None
    if ours.signing_key is not None:
        from groundstation.tui.app import load_key_or_exit

        key = load_key_or_exit(ours.signing_key, "quad-sitl")
        if key is None:
            return 2
    try:
        sitl = Sitl(autopilot_args, ours.gcs_port, ours.autopilot_log, signing_key=key,
                    signing_key_path=ours.signing_key if key is not None else None)  # fmt: skip
    except SitlError as err:
        print(f"quad-sitl: error: {err}", file=sys.stderr)
        return err.status
    try:
        check_listen(sitl.gcs_url)  # before the autopilot starts and the UI opens
    except OSError as err:
        print(f"quad-sitl: error: --gcs-port: {err.strerror or err}", file=sys.stderr)
        return 2
    print(f"quad-sitl: starting the autopilot (log: {sitl.log_path})", file=sys.stderr)
    try:
        sitl.start(progress=lambda line: print(f"quad-sitl: {line}", file=sys.stderr, flush=True))
    except SitlError as err:
        print(f"quad-sitl: error: {err}", file=sys.stderr)
        sitl.stop()
        return err.status
    try:
        sitl.app().run()
    finally:
        status = sitl.stop()
    print(f"quad-sitl: autopilot stopped (status {status}); its log: {sitl.log_path}", file=sys.stderr)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
