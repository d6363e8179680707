"""``quad-autopilot`` inside the test process: its own code on real loopback UDP, without a process start.

`InProcessAutopilot` parses the same options as `tests.processes.AutopilotSubprocess`
with ``quad-autopilot``'s parser and runs ``quad-autopilot``'s `cmd_autopilot`
(checks, `SimulatedVehicle`, logs, `Link`, `Runner`) on an event loop in a
thread of its own, so it keeps flying whatever the test does meanwhile
(await a client, drive a Textual app, wait for a ``quad-mission``
subprocess).  What a process adds (its start, numba's cache load, SIGTERM,
its exit status) stays with the ``e2e`` tests on real processes.
"""

from __future__ import annotations

import asyncio
import threading
import traceback
from pathlib import Path

from autopilot.sitl.cli import CliError, build_quad_autopilot_parser, cmd_autopilot
from tests.processes import autopilot_options

#: Wall-clock seconds to wait for its runner to start (the parameter file, the vehicle's build, the warm-up).
START_TIMEOUT_S = 120.0


class InProcessAutopilot:
    """``quad-autopilot`` sending to a ground station on ``127.0.0.1:gcs_port``, run in a thread of this process.

    The same parameters and attributes (``alive``, ``stderr``, ``stop``,
    ``log_dir``, ``state_dir``) as `tests.processes.AutopilotSubprocess`.
    """

    def __init__(self, workdir: Path, gcs_port: int, *args: str, speedup: float | str = 2, log_dir: bool = True,
                 duration_s: float = 900.0):  # fmt: skip
        workdir.mkdir(parents=True, exist_ok=True)
        self.log_dir = workdir / "logs" if log_dir else None
        self.state_dir = workdir / "state"
        options = autopilot_options(workdir, gcs_port, *args, speedup=speedup, log_dir=log_dir, duration_s=duration_s)
        parsed = build_quad_autopilot_parser().parse_args(options)
        self._runner = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._running = threading.Event()
        self.returncode: int | None = None
        self._error = ""
        self._thread = threading.Thread(target=self._main, args=(parsed,), name=f"quad-autopilot :{gcs_port}",
                                        daemon=True)  # fmt: skip
        self._thread.start()
        if not self._running.wait(START_TIMEOUT_S) and self._thread.is_alive():
            raise AssertionError(f"in-process quad-autopilot did not start within {START_TIMEOUT_S:g} s")
        if self.returncode is not None:
            raise AssertionError(f"in-process quad-autopilot ended at start (status {self.returncode}): {self._error}")

    def _on_runner(self, runner) -> None:
        self._loop, self._runner = asyncio.get_running_loop(), runner
        self._running.set()

    def _main(self, parsed) -> None:
        try:
            self.returncode = cmd_autopilot(parsed, on_runner=self._on_runner)
        except CliError as err:  # what the command prints, and its status (2: bad input)
            self._error = f"quad-autopilot: error: {err}"
            self.returncode = 2
        except BaseException:  # noqa: BLE001 - reported through stderr() and the status, as a process would
            self._error = traceback.format_exc()
            self.returncode = 1
        finally:
            self._running.set()

    def alive(self) -> bool:
        return self._thread.is_alive()

    def stderr(self) -> str:
        """Why it ended, if it failed (for assertion messages)."""
        return self._error[-3000:] or "(in-process quad-autopilot: no error)"

    @property
    def vehicle(self):
        """The running `SimulatedVehicle` (for checks in simulated time)."""
        return None if self._runner is None else self._runner.vehicle

    def stop(self) -> int | None:
        """Stop its runner (as SIGTERM does) and wait for it to close its logs; the status."""
        if self._thread.is_alive() and self._loop is not None:
            try:
                self._loop.call_soon_threadsafe(self._runner.stop)
            except RuntimeError:  # its loop has just closed
                pass
        self._thread.join(30.0)
        if self._thread.is_alive():
            raise AssertionError("in-process quad-autopilot did not stop within 30 s")
        return self.returncode
