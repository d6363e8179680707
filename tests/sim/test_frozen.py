"""sim.frozen: the per-sample constructors build what the dataclasses' own __init__ builds."""

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pytest

from autopilot.control.interface import ControlOutput, control_output
from sim.frozen import positional_constructor
from sim.params import load_vehicle
from sim.plant import Plant, Truth, initial_state
from sim.readings import ImuReading, SensorReadings, _make_imu_reading, _make_sensor_readings


def _fields(obj) -> tuple:
    return tuple(getattr(obj, f.name) for f in dataclasses.fields(obj))


def test_control_output_equals_the_dataclass_and_stays_frozen():
    a = np.arange(4.0)
    values = (a, a + 1, a + 2, True, 1.5e-6, "last_good", {"mode": "altitude"})
    fast, slow = control_output(*values), ControlOutput(*values)
    assert type(fast) is ControlOutput
    assert all(x is y for x, y in zip(_fields(fast), values, strict=True))
    assert repr(fast) == repr(slow)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.saturated = False


def test_truth_of_the_plant_equals_the_dataclass():
    plant = Plant(load_vehicle("default"), state=initial_state(load_vehicle("default"), position_m=(0.0, 0.0, 2.0)))
    plant.advance(np.full(4, 400.0), 3)
    t = plant.truth()
    again = Truth(*_fields(t))
    assert type(t) is Truth and repr(t) == repr(again)
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.time_s = 0.0


def test_readings_equal_the_dataclasses():
    z = np.zeros(3)
    imu = _make_imu_reading(0.01, z, z + 1, z + 2, np.array([1.0, 0, 0, 0]), z + 3)
    assert repr(imu) == repr(ImuReading(*_fields(imu)))
    readings = _make_sensor_readings(imu, None, None, None)
    assert readings == SensorReadings(imu, None, None, None)


def test_classes_whose_init_does_more_are_refused():
    @dataclass(frozen=True, slots=True)
    class Checked:
        x: float

        def __post_init__(self):
            pass

    @dataclass(frozen=True)
    class NoSlots:
        x: float

    @dataclass(frozen=True, slots=True)
    class Derived:
        x: float
        y: float = field(init=False, default=0.0)

    for cls in (Checked, NoSlots, Derived):
        with pytest.raises(TypeError, match="cls"):
            positional_constructor(cls)
