"""Vehicle files: shipped ones load, bad ones are refused naming field and rule."""

from __future__ import annotations

import re
from importlib import resources

import numpy as np
import pytest

from sim.params import ParameterError, available_vehicles, load_vehicle


def _default_text() -> str:
    return (resources.files("sim") / "vehicles" / "default.toml").read_text()


def _write(tmp_path, text, name="bad.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", ["default", "luukkonen"])
def test_shipped_vehicles_load(name):
    v = load_vehicle(name)
    assert v.name == name
    assert v.airframe.inertia.shape == (3, 3)
    assert v.hover_rotor_speed_rad_s < v.rotors.speed_max_rad_s


def test_available_vehicles_lists_both():
    assert {"default", "luukkonen"} <= set(available_vehicles())


def test_load_by_path_equals_load_by_name(tmp_path):
    path = _write(tmp_path, _default_text(), "default.toml")
    assert load_vehicle(path) == load_vehicle("default")


@pytest.mark.parametrize("name", ["default", "luukkonen"])
def test_every_number_in_a_vehicle_file_has_a_source_comment(name):
    text = (resources.files("sim") / "vehicles" / f"{name}.toml").read_text()
    for line in text.splitlines():
        m = re.match(r"^\s*(\w+)\s*=\s*[-0-9\[]", line)
        if m and not line.strip().startswith("["):
            key = m.group(1)
            # physical constants and identities are self-explaining
            if key in ("initial_soc", "model", "use_magnetometer"):
                continue
            assert "#" in line or key in ("soc_points", "inertia_kg_m2"), f"no source for {key}"


@pytest.mark.parametrize(
    "old, new, field, rule",
    [
        ("mass_kg = 0.650", "", "airframe.mass_kg", "missing key"),
        ("mass_kg = 0.650", "mass_kg = 0.650\nmas_kg = 0.7", "airframe.mas_kg", "unknown key"),
        ("mass_kg = 0.650", "mass_kg = -0.650", "airframe.mass_kg", "> 0"),
        ("mass_kg = 0.650", 'mass_kg = "heavy"', "airframe.mass_kg", "must be a number"),
        ("[0.0,    7.5e-3, 0.0],", "[1.0e-3, 7.5e-3, 0.0],", "airframe.inertia_kg_m2", "symmetric"),
        ("[0.0,    0.0,    1.3e-2],", "[0.0,    0.0,    -1.3e-2],", "airframe.inertia_kg_m2", "positive-definite"),
        ("[0.0,    0.0,    1.3e-2],", "[0.0,    0.0,    1.6e-2],", "airframe.inertia_kg_m2", "triangle"),
        ("speed_min_rad_s = 30.0", "speed_min_rad_s = 400.0", "rotors.speed_min_rad_s", "inverted"),
        ('model = "dc"', 'model = "brushless"', "motors.model", "must be one of"),
        ("gear_efficiency = 0.9", "gear_efficiency = 1.5", "motors.gear_efficiency", "[0.001, 1.0]"),
        ("range_min_m = 0.03", "range_min_m = 7.0", "sensors.ultrasonic.range_min_m", "inverted"),
        ("cells = 3", "cells = 3.5", "battery.cells", "integer"),
        ("dropout_probability = 0.02", "dropout_probability = 2.0", "sensors.ultrasonic.dropout_probability", "[0.0, 1.0]"),
        ("enabled = false", "enabled = 0", "sensors.position.enabled", "true or false"),
    ],
)
def test_bad_field_is_named(tmp_path, old, new, field, rule):
    text = _default_text()
    assert old in text
    path = _write(tmp_path, text.replace(old, new, 1))
    with pytest.raises(ParameterError) as err:
        load_vehicle(path)
    assert err.value.field == field
    assert rule in err.value.rule
    assert str(path) in str(err.value) and field in str(err.value)


def test_missing_section_is_named(tmp_path):
    text = _default_text()
    start = text.index("[battery]")
    end = text.index("[sensors.imu]")
    path = _write(tmp_path, text[:start] + text[end:])
    with pytest.raises(ParameterError, match="battery: missing key"):
        load_vehicle(path)


def test_not_toml(tmp_path):
    path = _write(tmp_path, "this is = = not toml")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_vehicle(path)


def test_unknown_vehicle_name():
    with pytest.raises(ParameterError, match="unknown vehicle 'nope'"):
        load_vehicle("nope")


def test_missing_file(tmp_path):
    with pytest.raises(ParameterError, match="no such file"):
        load_vehicle(tmp_path / "absent.toml")


def test_full_inertia_with_products_is_accepted(tmp_path):
    text = _default_text().replace("[7.5e-3, 0.0,    0.0],", "[7.5e-3, 1.0e-4, 2.0e-4],")
    text = text.replace("[0.0,    7.5e-3, 0.0],", "[1.0e-4, 7.5e-3, 0.0],")
    text = text.replace("[0.0,    0.0,    1.3e-2],", "[2.0e-4, 0.0,    1.3e-2],")
    v = load_vehicle(_write(tmp_path, text))
    assert v.airframe.inertia[0, 2] == pytest.approx(2.0e-4)
    assert np.allclose(v.airframe.inertia, v.airframe.inertia.T)


def test_parameters_are_frozen(vehicle):
    with pytest.raises(AttributeError):
        vehicle.airframe.mass_kg = 1.0
