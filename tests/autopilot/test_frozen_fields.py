"""build_frozen: the same frozen dataclass as its constructor, at a fraction of the cost."""

from __future__ import annotations

import dataclasses

import pytest

from autopilot.frozen_fields import build_frozen


@dataclasses.dataclass(frozen=True)
class _Record:
    a: float
    b: int = 3
    c: dict = dataclasses.field(default_factory=dict)


def test_equals_the_constructor_with_and_without_defaults():
    assert build_frozen(_Record, {"a": 1.5}) == _Record(1.5)
    assert build_frozen(_Record, {"a": 1.5, "b": 7, "c": {"x": 1}}) == _Record(1.5, 7, {"x": 1})
    r = build_frozen(_Record, {"a": 2.0})
    assert r.c == {} and r.c is not build_frozen(_Record, {"a": 2.0}).c  # a fresh default each time, as __init__
    assert repr(r) == repr(_Record(2.0)) and hash(r.b) == hash(_Record(2.0).b)


def test_still_frozen():
    r = build_frozen(_Record, {"a": 1.0})
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.a = 2.0


def test_a_missing_or_unknown_field_is_refused_by_name():
    with pytest.raises(TypeError, match=r"missing fields \['a'\]"):
        build_frozen(_Record, {"b": 1})
    with pytest.raises(TypeError, match=r"unknown fields \['z'\]"):
        build_frozen(_Record, {"a": 1.0, "z": 0})


def test_the_snapshot_equals_the_one_its_constructor_builds():
    from autopilot.autopilot import Autopilot
    from autopilot.mavlink.telemetry import VehicleSnapshot
    from sim.params import load_vehicle

    snap = Autopilot(load_vehicle("default")).snapshot()
    fields = {f.name: getattr(snap, f.name) for f in dataclasses.fields(VehicleSnapshot)}
    assert type(snap) is VehicleSnapshot
    assert repr(snap) == repr(VehicleSnapshot(**fields))
