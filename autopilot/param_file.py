"""The parameter set at start-up and on disk: the stored file, the command line's choices, scheduled changes.

:class:`StoredParameters` builds the autopilot's parameter set (the defaults,
then the parameter file unless wiped, then what the command line chose),
rewrites the file after every change, and keeps a scheduled change
(``--fault``) out of the file: a fault is not a setting.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from autopilot import parameters as P
from autopilot.estimation.options import parse_estimator
from autopilot.mavlink.commands import CommandResult
from autopilot.mavlink.params import ParamFileError
from autopilot.wire._dialect import mavlink as M

if TYPE_CHECKING:
    from autopilot.autopilot import AutopilotOptions

Announce = Callable[[str, int], None]


class StoredParameters:
    """The parameter store of one autopilot and its file.

    Parameters
    ----------
    options : AutopilotOptions
        ``params_file``, ``params_skip_bad``, ``wipe_params``, ``controller``,
        ``rate_hz``, ``estimator`` and ``barometer`` are read.

    Raises
    ------
    ParamFileError
        A bad entry in the file (unless ``params_skip_bad``).
    ValueError
        An estimator with fixed gains on a vehicle with a barometer (named).
    """

    def __init__(self, options: AutopilotOptions) -> None:
        self._options = options
        self.store = params = P.make_store()
        #: (name, reason) of the stored entries skipped at start, announced once the link is up
        self.skipped: list[tuple[str, str]] = []
        if options.params_file is not None and Path(options.params_file).exists() and not options.wipe_params:
            # raises ParamFileError naming the entry (unless skipping: then announced once the link is up)
            params.load(options.params_file, self.skipped if options.params_skip_bad else None)
        self._fault_restore: dict[str, float] = {}  # value before a scheduled fault, written to the file instead
        self._fault_writing = False
        params.set("QP_CTRL", 1 if options.controller == "sdre" else 0)
        params.set("QP_CTRL_RATE", options.rate_hz)
        if options.estimator is not None:
            chosen = parse_estimator(options.estimator)
            if options.barometer and not chosen.time_varying:
                raise ValueError(f"estimator: {options.estimator}'s fixed gains cannot fuse the barometer "
                                 "(fly without it, or add +time_varying)")  # fmt: skip
            params.set("KF_SWITCHES", chosen.bits())
        elif options.barometer and not P.estimator_options(params).time_varying:
            # stored by a flight without a barometer: fixed gains cannot fuse one
            stored = int(params.get("KF_SWITCHES"))
            if not options.params_skip_bad:
                raise ValueError(f"KF_SWITCHES: {stored} (fixed gains) cannot fuse the barometer this vehicle has")
            params.reset("KF_SWITCHES")
            self.skipped.append(("KF_SWITCHES", f"{stored} has fixed gains, which cannot fuse the barometer: "
                                                "the default is used"))  # fmt: skip

    def note_change(self, name: str) -> None:
        """A parameter changed: a deliberate write of a faulted parameter is kept (the file stores it)."""
        if not self._fault_writing:
            self._fault_restore.pop(name, None)

    def save(self, announce: Announce) -> None:
        """Write the parameter file, if any, with scheduled faults' values left out (a fault is not a setting)."""
        path = self._options.params_file
        if path is None:
            return
        try:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            self.store.save(path, self._fault_restore)
        except OSError as err:  # the vehicle keeps flying; the operator is told
            announce(f"Could not save parameters: {err.strerror}", M.MAV_SEVERITY_ERROR)

    def storage_command(self, action: float, armed: bool, announce: Announce) -> CommandResult:
        """MAV_CMD_PREFLIGHT_STORAGE, as PX4 takes param1 (QGroundControl's "Reset all to firmware's defaults": 2).

        0 reads the parameter file again, 1 writes it, 2 and 4 set every
        parameter to its default, 3 the sensor calibrations (CAL_*); all but
        writing are refused while armed.  What a reset changes is applied
        and saved as any change is.
        """
        kind = int(action) if math.isfinite(action) and action == int(action) else -1
        if kind == 1:
            self.save(announce)
            return CommandResult.accepted()
        if kind not in (0, 2, 3, 4):
            return CommandResult.denied(f"Parameter storage: param1 must be 0-4, got {action!r}")
        if armed:
            return CommandResult.denied("Parameter storage: not while armed")
        if kind == 0:
            path = self._options.params_file
            if path is None or not Path(path).exists():
                return CommandResult.denied("Parameter storage: no parameter file to read")
            try:
                self.store.load(path)
            except ParamFileError as err:
                return CommandResult.denied(f"Parameter storage: {err}")
        else:
            for name in self.store.names:
                if kind != 3 or name.startswith("CAL_"):
                    self.store.reset(name)
        self.save(announce)
        return CommandResult.accepted()

    def set_scheduled(self, name: str, value: float, announce: Announce) -> None:
        """Set a parameter as a scheduled change (``--fault``): the parameter file keeps the value before it."""
        self._fault_restore.setdefault(name, self.store.get(name))
        self._fault_writing = True
        try:
            result = self.store.set(name, value)
        finally:
            self._fault_writing = False
        if not result.accepted:
            announce(f"Scheduled {name} = {value:g} refused: {result.reason}", M.MAV_SEVERITY_ERROR)
