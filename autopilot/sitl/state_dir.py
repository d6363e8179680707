"""Where a vehicle instance keeps what survives a restart: its parameters.

PX4 SITL keeps ``parameters.bson`` in each instance's working directory and
ArduPilot SITL its ``eeprom.bin``; quad-autopilot keeps
``<state dir>/instance-N/params.toml``, the `ParamStore.save` format, so a
parameter changed over MAVLink is still set after a restart.  The state
directory is ``--state-dir``, else ``$XDG_STATE_HOME/quadpilot``, else
``~/.local/state/quadpilot`` (the XDG base-directory default).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

__all__ = ["PARAMS_FILE_NAME", "default_state_dir", "instance_params_path"]

#: The parameter file's name inside an instance's directory.
PARAMS_FILE_NAME = "params.toml"


def default_state_dir(environ: Mapping[str, str] = os.environ) -> Path:
    """``$XDG_STATE_HOME/quadpilot`` if set (and absolute, as the XDG spec asks), else ``~/.local/state/quadpilot``."""
    xdg = environ.get("XDG_STATE_HOME", "")
    if xdg and os.path.isabs(xdg):
        return Path(xdg) / "quadpilot"
    home = environ.get("HOME") or str(Path.home())
    return Path(home) / ".local" / "state" / "quadpilot"


def instance_params_path(state_dir: os.PathLike | str, instance: int) -> Path:
    """The parameter file of vehicle instance ``instance`` (>= 0) under ``state_dir``."""
    if isinstance(instance, bool) or not isinstance(instance, int) or instance < 0:
        raise ValueError(f"instance: must be an integer >= 0, got {instance!r}")
    return Path(state_dir) / f"instance-{instance}" / PARAMS_FILE_NAME
