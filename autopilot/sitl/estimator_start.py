"""Where the onboard estimation starts a headless flight: on the true state, or off it by stated errors.

A flight of ``quad-sim fly`` starts in the air as a toss left the vehicle.
``truth`` (the default) hands both estimation layers the true state: the
IMU's built-in attitude fusion (Mahony, part of the sensor) with the gyro
bias it would have learnt after minutes of running, and the Kalman filter,
its gyro-bias states (if it has them) at the gyro's true bias.
A real vehicle after a toss is not so lucky: its attitude reference lags
the toss, its height and climb rate are off, and a vehicle switched on just
now has not learnt its gyro bias.  ``error:KEY=VALUE[:KEY=VALUE...]`` starts
both layers at the true state *plus* these offsets (signed, in the units
their names give):

``roll_deg``, ``pitch_deg``, ``yaw_deg``
    The attitude both layers start from (the fusion's quaternion and the
    filter's Euler angles) is the true one plus these.  The fusion then
    converges at its own gains, as a real AHRS does; the filter follows
    the fusion's readings.
``alt_m``, ``vz_m_s``
    The filter's height and vertical velocity (z up).
``dz_m_s2``
    The filter's vertical-disturbance state (the unmodelled vertical
    acceleration, z up; truly 0 on the nominal plant): an ablation, e.g. the
    value a ground start's carry teaches it; it needs a filter with that state.
``gyro_bias``
    ``learnt`` (default) or ``unlearnt``: the fusion's integral term and
    the filter's gyro-bias states start at zero instead of the gyro's
    turn-on bias (a vehicle tossed right after power-up without a gyro
    calibration).

``ground[:rest_s=S][:lift_s=S][:turn_s=S][:gyro_bias=...][:dz=...]``
    Both layers start where the vehicle was switched on: at rest on the
    ground below the toss point, level at the toss's heading, at the
    true state there (what an estimator initialised on the ground knows).
    The vehicle stays there for ``rest_s`` (default 1 s), then hands lift
    it to the toss height in ``lift_s`` (default 2 s) and, in the last
    ``turn_s`` of it (default 0.5 s), turn it to the toss attitude
    (:class:`sim.carry.Carry`), while the estimation runs on
    the sensors with the motors off (``Onboard.step`` idle, as a vehicle
    armed for a throw waits).  Then the throw: the plant is in the toss
    state (the same as the other starts') and the flight begins.  The
    flight's duration and judgement count from the throw.  ``dz=zeroed``
    (an ablation; default ``learnt``) sets the filter's vertical-disturbance
    state back to zero at the throw, keeping everything else the carry left
    (it learns the hands' lift during the carry); it needs a filter with
    that state.

The spec is written out canonically by :meth:`EstimatorStart.spec` (keys in
the order above, zero offsets left out), so equal starts have equal specs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["EstimatorStart", "TRUTH", "parse_estimator_start"]

_OFFSETS = ("roll_deg", "pitch_deg", "yaw_deg", "alt_m", "vz_m_s", "dz_m_s2")
_BIAS = ("learnt", "unlearnt")
_DZ = ("learnt", "zeroed")
_CARRY = (1.0, 2.0, 0.5)  # a ground start's default rest_s, lift_s, turn_s


@dataclass(frozen=True)
class EstimatorStart:
    """Offsets of the estimators' starting point from the true state (see the module's docstring)."""

    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    yaw_deg: float = 0.0
    alt_m: float = 0.0
    vz_m_s: float = 0.0
    dz_m_s2: float = 0.0  # the filter's vertical-disturbance state, m/s^2 (not an offset of the 12-state)
    gyro_bias: str = "learnt"
    ground: bool = False  # start at rest on the ground and be carried to the toss (module docstring)
    rest_s: float = 1.0  # with ground: at rest before the lift, s
    lift_s: float = 2.0  # with ground: the lift to the toss height, s
    turn_s: float = 0.5  # with ground: the turn to the toss attitude, the end of the lift, s
    dz: str = "learnt"  # with ground: "zeroed" sets the filter's vertical-disturbance state to 0 at the throw

    def __post_init__(self):
        for name in _OFFSETS:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"estimator_start: {name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v) + 0.0)
        for name in ("roll_deg", "pitch_deg", "yaw_deg"):
            if abs(getattr(self, name)) > 180.0:
                raise ValueError(f"estimator_start: {name} must lie within [-180, 180] deg, got {getattr(self, name)}")
        if self.gyro_bias not in _BIAS:
            raise ValueError(f"estimator_start: gyro_bias must be learnt or unlearnt, got {self.gyro_bias!r}")
        for name, low in (("rest_s", 0.0), ("lift_s", 0.1), ("turn_s", 0.1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and low <= v <= 60.0):
                raise ValueError(f"estimator_start: {name} must be a number within [{low:g}, 60] s, got {v!r}")
            object.__setattr__(self, name, float(v) + 0.0)
        if self.dz not in _DZ:
            raise ValueError(f"estimator_start: dz must be learnt or zeroed, got {self.dz!r}")
        if not self.ground and self.dz != "learnt":
            raise ValueError("estimator_start: dz belongs to a ground start (ground:dz=zeroed)")
        if not isinstance(self.ground, bool):
            raise ValueError(f"estimator_start: ground must be True or False, got {self.ground!r}")
        if self.ground and any(getattr(self, n) != 0.0 for n in _OFFSETS):
            raise ValueError("estimator_start: a ground start has no offsets (it starts on the ground's true state)")
        if not self.ground and (self.rest_s, self.lift_s, self.turn_s) != _CARRY:
            raise ValueError("estimator_start: rest_s, lift_s and turn_s belong to a ground start (ground:rest_s=...)")
        if self.turn_s > self.lift_s:
            raise ValueError(f"estimator_start: turn_s ({self.turn_s:g}) must not exceed lift_s ({self.lift_s:g})")

    @property
    def is_truth(self) -> bool:
        return self == TRUTH

    def spec(self) -> str:
        """``truth`` or ``error:KEY=VALUE:...`` (canonical: the keys in order, defaults left out)."""
        if self.is_truth:
            return "truth"
        if self.ground:
            keys = zip(("rest_s", "lift_s", "turn_s"), _CARRY, strict=True)
            items = [f"{n}={getattr(self, n):g}" for n, d in keys if getattr(self, n) != d]
            items += [f"gyro_bias={self.gyro_bias}"] if self.gyro_bias != "learnt" else []
            items += [f"dz={self.dz}"] if self.dz != "learnt" else []
            return ":".join(["ground", *items])
        items = [f"{n}={getattr(self, n):g}" for n in _OFFSETS if getattr(self, n) != 0.0]
        if self.gyro_bias != "learnt":
            items.append(f"gyro_bias={self.gyro_bias}")
        return "error:" + ":".join(items)

    def estimate(self, true_x: np.ndarray) -> np.ndarray:
        """The filter's initial 12-state: ``true_x`` (Euler state, z up) with the offsets added."""
        x = np.array(true_x, dtype=float)
        x[2] += self.alt_m
        x[5] += self.vz_m_s
        x[6:9] += np.radians([self.roll_deg, self.pitch_deg, self.yaw_deg])
        return x


TRUTH = EstimatorStart()


def parse_estimator_start(text: str) -> EstimatorStart:
    """``truth``, ``error:KEY=VALUE[:KEY=VALUE...]`` or ``ground[:KEY=VALUE...]`` as an :class:`EstimatorStart`.

    Raises ValueError starting ``estimator_start:`` and naming the bad item.
    """
    if isinstance(text, EstimatorStart):
        return text
    if not isinstance(text, str):
        raise ValueError(f"estimator_start: must be truth or error:KEY=VALUE:..., got {text!r}")
    s = text.strip().lower()
    if s == "truth":
        return TRUTH
    ground = s == "ground" or s.startswith("ground:")
    if ground:
        names, values = {"rest_s", "lift_s", "turn_s", "gyro_bias", "dz"}, {"ground": True}
        rest = s.removeprefix("ground")
        items = rest.removeprefix(":").split(":") if rest else []
        if rest == ":":
            raise ValueError(f"estimator_start: expected KEY=VALUE after ground:, got {text!r}")
    elif not s.startswith("error:") or s == "error:":
        raise ValueError(f"estimator_start: must be truth or error:KEY=VALUE[:KEY=VALUE...] or ground[:KEY=VALUE...], "
                         f"got {text!r}")  # fmt: skip
    else:
        names, values = set(_OFFSETS) | {"gyro_bias"}, {}
        items = s.removeprefix("error:").split(":")
    for item in items:
        key, eq, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or not value:
            raise ValueError(f"estimator_start: expected KEY=VALUE, got {item!r}")
        if key not in names:
            raise ValueError(f"estimator_start: unknown key {key!r} (choose from {', '.join(sorted(names))})")
        if key in values:
            raise ValueError(f"estimator_start: {key} given twice")
        if key in ("gyro_bias", "dz"):
            values[key] = value
            continue
        try:
            values[key] = float(value)
        except ValueError:
            raise ValueError(f"estimator_start: {key} is not a number: {value!r}") from None
    return EstimatorStart(**values)
