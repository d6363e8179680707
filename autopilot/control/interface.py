"""What every controller takes and gives: one interface for LQR, LQG and SDRE.

A controller sees the estimated 12-state of the Euler model (K0 z-up, FLU
body rates) and a :class:`Setpoint`, and returns a :class:`ControlOutput`:
the wrench it wants, the rotor speeds the mixer made of it, and what it cost.
Because all controllers share this interface and the mixer, the autopilot can
switch between them in flight; bumpless transfer is the controllers' job
(they share integrator state through :meth:`Controller.handover`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from sim.frozen import positional_constructor

SETPOINT_MODES = ("position", "altitude", "attitude")
#: What a flight (``quad-sim fly``, ``quad-study``) can fly: ``-tc`` is the LQR/LQG with its collective divided
#: by ``cos phi cos theta`` (:mod:`autopilot.control.collective`); ``se3`` Lee et al.'s geometric controller.
FLIGHT_CONTROLLERS = ("lqr", "lqg", "lqr-tc", "lqg-tc", "sdre", "se3")


@dataclass(frozen=True, slots=True)
class Setpoint:
    """What the vehicle should do, in the paper's frames (K0 z-up, rad, m).

    mode
        ``"position"``: hold ``position_m`` (needs a position estimate);
        ``"altitude"``: hold ``position_m[2]`` and ``yaw_rad``, level attitude,
        horizontal position free (the paper's setting without a position
        sensor); ``"attitude"``: manual flight, hold ``roll_rad``,
        ``pitch_rad``, ``yaw_rad`` and the collective ``thrust_n``.
    velocity_m_s
        Feed-forward velocity (position mode), K0.
    """

    mode: str = "altitude"
    position_m: tuple[float, float, float] = (0.0, 0.0, 1.0)
    velocity_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    thrust_n: float | None = None  # attitude mode; None = hover thrust
    yaw_rate_rad_s: float | None = None  # attitude mode: rate instead of heading, when given

    def __post_init__(self):
        if self.mode not in SETPOINT_MODES:
            raise ValueError(f"mode: must be one of {SETPOINT_MODES}, got {self.mode!r}")
        for name in ("position_m", "velocity_m_s"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(c) for c in v):
                raise ValueError(f"{name}: must be three finite numbers, got {v!r}")
        for name in ("yaw_rad", "roll_rad", "pitch_rad"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name}: must be finite, got {getattr(self, name)!r}")
        for name in ("thrust_n", "yaw_rate_rad_s"):
            v = getattr(self, name)
            if v is not None and not math.isfinite(v):
                raise ValueError(f"{name}: must be finite or None, got {v!r}")


_new = object.__new__
_SET = tuple(Setpoint.__dict__[name].__set__ for name in ("mode", "position_m", "velocity_m_s", "yaw_rad", "roll_rad",
                                                          "pitch_rad", "thrust_n", "yaw_rate_rad_s"))  # fmt: skip


def position_setpoint(mode: str, position_m: tuple, velocity_m_s: tuple, yaw_rad: float) -> Setpoint:
    """``Setpoint(mode=mode, position_m=..., velocity_m_s=..., yaw_rad=...)`` of a position or altitude ``mode``
    and two 3-tuples of floats, as the mode machine and the limits build one most samples: the slots written
    at once when the seven numbers are finite (what ``__post_init__`` would find); else the checked constructor
    (its error)."""
    if len(position_m) != 3 or len(velocity_m_s) != 3 or not math.isfinite(
            sum(position_m) + sum(velocity_m_s) + yaw_rad):  # (a sum is finite only if each number is)
        return Setpoint(mode=mode, position_m=position_m, velocity_m_s=velocity_m_s, yaw_rad=yaw_rad)
    sp = _new(Setpoint)
    s_mode, s_pos, s_vel, s_yaw, s_roll, s_pitch, s_thrust, s_rate = _SET
    s_mode(sp, mode)
    s_pos(sp, position_m)
    s_vel(sp, velocity_m_s)
    s_yaw(sp, yaw_rad)
    s_roll(sp, 0.0)
    s_pitch(sp, 0.0)
    s_thrust(sp, None)
    s_rate(sp, None)
    return sp


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """One control sample's result."""

    rotor_speed_cmd_rad_s: np.ndarray  # (4,) after the mixer, within the rotor limits
    wrench_demand: np.ndarray  # (4,) [U (N), tau_x, tau_y, tau_z (N m)] the control law asked for
    wrench_applied: np.ndarray  # (4,) what the commanded rotor speeds give (after saturation)
    saturated: bool  # the mixer had to give something up
    compute_time_s: float  # wall time of this sample (control law + mixer)
    fallback: str | None = None  # SDRE: why it used another gain this sample ("last_good", "lqr")
    info: dict = field(default_factory=dict)  # controller-specific figures (iterations, residual, ...)


#: ``ControlOutput(...)`` of all seven fields in order, built without the frozen ``__init__``'s per-field
#: ``object.__setattr__`` (a compiled sample's hot path; an equal object: :mod:`sim.frozen`)
control_output = positional_constructor(ControlOutput)


@runtime_checkable
class Controller(Protocol):
    """The interface of LQR, LQG and SDRE controllers."""

    name: str

    def compute(self, time_s: float, x_hat: np.ndarray, setpoint: Setpoint, dt_s: float) -> ControlOutput:
        """One control sample from the state estimate ``x_hat`` (12,)."""
        ...

    def reset(self) -> None:
        """Forget integrator and warm-start state (on arming)."""
        ...

    def handover(self, other: Controller) -> None:
        """Take over ``other``'s integrator state so switching makes no jump."""
        ...
