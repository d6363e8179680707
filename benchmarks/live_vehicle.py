"""A real ``quad-autopilot`` process and a pymavlink ground station listening for it, for the benchmarks.

The autopilot is started the way the end-to-end tests start it
(`tests.processes.AutopilotSubprocess`: its output to a file, SIGTERM then
SIGKILL to stop); the ground station binds an ephemeral loopback port first
and the autopilot sends there.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from pymavlink import mavutil

from tests.processes import AutopilotSubprocess


class LiveVehicle:
    """``quad-autopilot *args`` sending to ``gcs`` (a pymavlink ``udpin`` connection, system 255).

    Parameters
    ----------
    *args : str
        ``quad-autopilot`` options.
    speedup : float or "max"
    duration_s : float
        ``--duration``, simulated seconds (a leaked process ends by itself).
    key : bytes, optional
        The ground station signs with this MAVLink 2 key.
    """

    def __init__(self, *args: str, speedup: float | str = 1, duration_s: float = 900.0, key: bytes | None = None):
        self.gcs = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255, source_component=190)
        if key is not None:
            self.gcs.setup_signing(key, sign_outgoing=True, link_id=1)
        self.port = self.gcs.port.getsockname()[1]
        self._workdir = tempfile.TemporaryDirectory(prefix="quadpilot-bench-")
        self.autopilot = AutopilotSubprocess(Path(self._workdir.name), self.port, *args, speedup=speedup,
                                             log_dir=False, duration_s=duration_s)  # fmt: skip
        self.proc = self.autopilot.proc

    def close(self) -> None:
        self.autopilot.stop()
        self.gcs.close()
        self._workdir.cleanup()
