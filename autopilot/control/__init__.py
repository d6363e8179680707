"""Onboard control: the common interface, the mixer, LQR and SDRE controllers.

The public classes are re-exported here lazily (PEP 562): importing
``autopilot.control.interface`` or ``autopilot.control.linearize`` does not pull
in python-control or the compiled Riccati solver.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "SETPOINT_MODES": "interface",
    "ControlOutput": "interface",
    "Controller": "interface",
    "Setpoint": "interface",
    "Mixer": "mixer",
    "MixerResult": "mixer",
    "LqrController": "lqr",
    "LqrWeights": "lqr",
    "SdreController": "sdre",
    "tilt_scheduled_q": "sdre",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
