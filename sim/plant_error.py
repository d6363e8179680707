"""Model error: a simulated plant whose mass, inertia or thrust coefficient differ from the vehicle's file.

The onboard estimator and controllers are designed on the vehicle as its
file gives it (the *model*); a flight with a plant error builds the
simulated plant from a copy with some parameters scaled, so the true
vehicle is heavier, lighter, stiffer or weaker than the model believes:

``mass``
    ``airframe.mass_kg`` times ``1 + value``.
``inertia``
    The whole ``airframe.inertia_kg_m2`` tensor times ``1 + value``.
``thrust``
    ``rotors.thrust_coeff_n_s2`` (C_f: thrust and the roll/pitch torque
    ``d C_f Omega^2``) times ``1 + value``.

A spec is ``none`` or ``KEY=VALUE[:KEY=VALUE...]`` with signed fractions
(``mass=+0.2:thrust=-0.2``), each within (-1, 1]; :meth:`PlantError.spec`
writes it canonically (keys in the order above, zeros left out), so equal
errors have equal specs.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .params import Vehicle

__all__ = ["KEYS", "NOMINAL", "PlantError", "parse_plant_error"]

KEYS = ("mass", "inertia", "thrust")


@dataclass(frozen=True)
class PlantError:
    """Fractional errors of the plant's parameters from the model's (0: as the model)."""

    mass: float = 0.0
    inertia: float = 0.0
    thrust: float = 0.0

    def __post_init__(self):
        for name in KEYS:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and -1.0 < v <= 1.0):
                raise ValueError(f"plant_error: {name} must be a fraction within (-1, 1] (0.2 = +20 %), got {v!r}")
            object.__setattr__(self, name, float(v) + 0.0)

    @property
    def is_nominal(self) -> bool:
        return self == NOMINAL

    def factors(self) -> dict[str, float]:
        """``{key: 1 + value}``: what each parameter of the model is multiplied by on the plant."""
        return {k: 1.0 + getattr(self, k) for k in KEYS}

    def spec(self) -> str:
        """``none`` or ``KEY=VALUE:...`` (keys in order, zeros left out, signs written)."""
        if self.is_nominal:
            return "none"
        return ":".join(f"{k}={getattr(self, k):+g}" for k in KEYS if getattr(self, k) != 0.0)

    def apply(self, vehicle: Vehicle) -> Vehicle:
        """The plant: ``vehicle`` with its mass, inertia tensor and thrust coefficient scaled."""
        if self.is_nominal:
            return vehicle
        a, r = vehicle.airframe, vehicle.rotors
        inertia = (np.asarray(a.inertia_kg_m2, dtype=float) * (1.0 + self.inertia)).tolist()
        airframe = dataclasses.replace(a, mass_kg=a.mass_kg * (1.0 + self.mass),
                                       inertia_kg_m2=tuple(tuple(row) for row in inertia))  # fmt: skip
        rotors = dataclasses.replace(r, thrust_coeff_n_s2=r.thrust_coeff_n_s2 * (1.0 + self.thrust))
        return vehicle.replace(airframe=airframe, rotors=rotors)


NOMINAL = PlantError()


def parse_plant_error(text: str) -> PlantError:
    """A :class:`PlantError` from its spec (``none``, ``mass=+0.2``, ``inertia=-0.2:thrust=0.1``).

    Raises ValueError (``plant_error: ...``) naming the bad item.
    """
    if not isinstance(text, str):
        raise ValueError(f"plant_error: must be a spec string, got {text!r}")
    t = text.strip().lower()
    if t in ("none", "nominal", ""):
        if not t:
            raise ValueError("plant_error: empty spec (none, or KEY=VALUE with keys mass, inertia, thrust)")
        return NOMINAL
    values: dict[str, float] = {}
    for item in t.split(":"):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq:
            raise ValueError(f"plant_error: expected KEY=VALUE (keys {', '.join(KEYS)}), got {item!r}")
        if key not in KEYS:
            raise ValueError(f"plant_error: unknown key {key!r} (choose from {', '.join(KEYS)})")
        if key in values:
            raise ValueError(f"plant_error: {key} given twice in {text!r}")
        try:
            values[key] = float(value)
        except ValueError:
            raise ValueError(f"plant_error: {key} is not a number: {value!r}") from None
    return PlantError(**values)
