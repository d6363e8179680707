"""Which additions to the paper's estimator are on: one named switch each, two presets, one spec syntax.

The paper's estimator (section 4.1, eq. 11-15) is the steady-state Kalman
filter (LQE) of the hover linearisation (eq. 16): fixed gains ``L`` from the
Riccati equation (eq. 14-15), the covariance that equation's fixed ``P``,
every reading fused.  :data:`PAPER` is exactly that.  Everything this
project added is a switch of :class:`EstimatorOptions`; :data:`DEFAULT` has
them on as the estimator has run so far (``--estimator kalman``).

Spec syntax (``--estimator``, ``quad-study``, the ``KF_EST`` parameter)
-----------------------------------------------------------------------
``BASE[+SWITCH|-SWITCH]...``: a preset, then switches turned on (``+``) or
off (``-``), left to right.  ``paper``, ``default`` (alias ``kalman``),
``ekf`` (``default+thrust_projection``), ``paper+gate``,
``default-gate-dz``.  Turning a switch on turns on what it needs (``+gate_reset``
also sets ``gate``); turning one off turns off what needs it (``-gate`` also
clears ``gate_reset`` and ``reset_reopen``); :meth:`EstimatorOptions.spec`
writes the result out in full, so nothing is implied in a study's output.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, fields, replace

__all__ = ["DEFAULT", "PAPER", "PRESETS", "SWITCHES", "EstimatorOptions",
           "estimator_argument", "from_bits", "parse_estimator", "requirements"]


@dataclass(frozen=True)
class EstimatorOptions:
    """The additions to the paper's LQE, each on or off (field order: the order specs are written in).

    Attributes
    ----------
    time_varying : bool
        Time-varying Kalman gains (``K = P H^T S^-1`` each update) instead of eq. 15's steady gains:
        the gains follow the real uncertainty (start-up, a lost sensor).  Needs ``covariance``.
    covariance : bool
        Propagate the filter's error covariance (``P- = Phi P Phi^T + Q``, Joseph update): a truthful std
        and gate ``S`` when readings are missing.  Off: ``P`` is eq. 14's steady solution, fixed.
    gate : bool
        Chi-square gate on each group's innovation: a wild reading (sonar echo off a wall) is not fused.
    gate_reset : bool
        After a group was rejected for ``gate_reset_s``, its states are reset to the reading, so a
        persistent jump cannot lock the filter out.  Needs ``gate``.
    reset_reopen : bool
        A height reset also re-opens the vertical velocity's and ``dz``'s variance (issue #15's limit-cycle
        fix).  Needs ``gate_reset`` and ``covariance``.
    dz : bool
        A vertical-acceleration disturbance state: absorbs mass, thrust-coefficient and battery errors.
    gyro_bias : bool
        Three gyro-bias states: the gyro's turn-on bias, seen against the fused attitude.
    drag : bool
        The airframe's linear drag ``-D v / m`` in the model (the paper's eq. 16 has none).
    yaw_scheduling : bool
        Rotate the horizontal rows with the estimated heading (eq. 16 is the heading-0 linearisation).
    thrust_projection : bool
        Predict velocity with the thrust projected by the estimated attitude, not the hover
        linearisation (the ``ekf``): right at large tilt, where eq. 16 keeps the full thrust vertical.
    ground_clamp : bool
        The ground holds the estimate up: a height at the landing-gear height neither falls nor slides.
    sonar_tilt : bool
        The sonar's slant range turned into height with the estimated attitude (``cos roll cos pitch``),
        its variance widened by the attitude's; off: the range (plus the sensor's offset) is the height.
    gyro_clip : bool
        A gyro axis at its range is fused with its variance widened to the range squared (PX4's habit).
    accel_thrust : bool
        Predict with the collective thrust the accelerometer measures (mass times the body-z specific force of the
        last IMU reading), not the one the rotors were commanded, as PX4's EKF2 predicts with the IMU: right while
        the motors lag a thrust step, on the ground (which carries the weight) and in hands; the model's vertical
        drag is left out (the accelerometer feels it).  Off (``-accel_thrust``): the paper's input, the commanded thrust.
    """

    time_varying: bool = True
    covariance: bool = True
    gate: bool = True
    gate_reset: bool = True
    reset_reopen: bool = True
    dz: bool = True
    gyro_bias: bool = True
    drag: bool = True
    yaw_scheduling: bool = True
    thrust_projection: bool = False
    ground_clamp: bool = True
    sonar_tilt: bool = True
    gyro_clip: bool = True
    accel_thrust: bool = True

    def __post_init__(self):
        for f in fields(self):
            if not isinstance(getattr(self, f.name), bool):
                raise ValueError(f"{f.name}: must be True or False, got {getattr(self, f.name)!r}")
        for switch, needs in _NEEDS.items():
            for n in needs:
                if getattr(self, switch) and not getattr(self, n):
                    raise ValueError(f"{switch}: needs {n} on")

    @property
    def kind(self) -> str:
        """``"time_varying"`` or ``"steady"`` (the filters' old names)."""
        return "time_varying" if self.time_varying else "steady"

    def on(self) -> tuple[str, ...]:
        """The switches that are on, in field order."""
        return tuple(f.name for f in fields(self) if getattr(self, f.name))

    def as_dict(self) -> dict[str, bool]:
        """``{switch: on}`` for every switch (what a study's JSON says)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def bits(self) -> int:
        """The switches as one integer, bit ``i`` for ``SWITCHES[i]`` (the ``KF_SWITCHES`` parameter)."""
        return sum(1 << i for i, f in enumerate(fields(self)) if getattr(self, f.name))

    def spec(self) -> str:
        """The shortest spec that gives these options: a preset's name, ``paper+...`` or ``default-...``."""
        for name in ("paper", "default", "ekf"):
            if self == PRESETS[name]:
                return name
        up = "paper" + "".join(f"+{s}" for s in self.on())
        off = tuple(f.name for f in fields(self) if getattr(DEFAULT, f.name) != getattr(self, f.name))
        down = "default" + "".join(f"{'+' if getattr(self, s) else '-'}{s}" for s in off)
        return down if len(off) < len(self.on()) else up


#: switch -> the switches it needs on
_NEEDS = {"time_varying": ("covariance",), "gate_reset": ("gate",), "reset_reopen": ("gate_reset", "covariance")}
SWITCHES = tuple(f.name for f in fields(EstimatorOptions))
PAPER = EstimatorOptions(**dict.fromkeys(SWITCHES, False))
DEFAULT = EstimatorOptions()
PRESETS = {"paper": PAPER, "default": DEFAULT, "kalman": DEFAULT, "ekf": replace(DEFAULT, thrust_projection=True)}


def from_bits(mask: int) -> EstimatorOptions:
    """The options of a ``KF_SWITCHES`` value (:meth:`EstimatorOptions.bits`).

    Raises
    ------
    ValueError
        A bit beyond the switches, or a switch on without one it needs, named.
    """
    mask = int(mask)
    if mask < 0 or mask >> len(SWITCHES):
        raise ValueError(f"KF_SWITCHES: {mask} has bits beyond the {len(SWITCHES)} switches ({', '.join(SWITCHES)})")
    try:
        return EstimatorOptions(**{s: bool(mask >> i & 1) for i, s in enumerate(SWITCHES)})
    except ValueError as err:
        raise ValueError(f"KF_SWITCHES: {err}") from None


def requirements(switch: str) -> set[str]:
    """Every switch ``switch`` needs on, transitively."""
    out, todo = set(), [switch]
    while todo:
        for n in _NEEDS.get(todo.pop(), ()):
            if n not in out:
                out.add(n)
                todo.append(n)
    return out


def _dependents(switch: str) -> set[str]:
    return {s for s in SWITCHES if switch in requirements(s)}


def parse_estimator(spec: str) -> EstimatorOptions:
    """The options of a spec (``paper``, ``default-gate``, ``paper+gate+dz``; see the module docstring).

    Raises
    ------
    ValueError
        One line naming the bad preset or switch and the valid ones.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"estimator: empty spec (a preset: {', '.join(PRESETS)})")
    text = spec.strip().lower()
    cut = min((i for i in (text.find("+"), text.find("-")) if i >= 0), default=len(text))
    base, rest = text[:cut], text[cut:]
    if base not in PRESETS:
        raise ValueError(f"estimator: unknown preset {base!r} in {spec!r} (presets: {', '.join(PRESETS)}; "
                         f"then +SWITCH or -SWITCH)")  # fmt: skip
    values = PRESETS[base].as_dict()
    i = 0
    while i < len(rest):
        sign = rest[i]
        j = i + 1
        while j < len(rest) and rest[j] not in "+-":
            j += 1
        name = rest[i + 1 : j].strip()
        if name not in values:
            raise ValueError(f"estimator: unknown switch {name!r} in {spec!r} (switches: {', '.join(SWITCHES)})")
        if sign == "+":
            for s in {name} | requirements(name):
                values[s] = True
        else:
            for s in {name} | _dependents(name):
                values[s] = False
        i = j
    return EstimatorOptions(**values)


def estimator_argument(text: str, truth: bool = True) -> str:
    """argparse type of ``--estimator``: ``truth`` (when allowed) or a valid spec, lower-cased."""
    value = text.strip().lower()
    if truth and value == "truth":
        return value
    try:
        parse_estimator(value)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err).removeprefix("estimator: ")) from None
    return value
