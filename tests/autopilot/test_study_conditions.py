"""Model error and wind (issue 15 item 8): a plant that differs from the model the onboard software keeps.

``sim.plant_error`` scales the simulated plant's mass, inertia tensor or
thrust coefficient; ``FlightCase.plant_error`` (``quad-sim fly
--plant-error``) and ``quad-study roa --plant-error/--wind`` fly it while the
estimator and controllers stay designed on the nominal vehicle.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict

import numpy as np
import pytest

from autopilot.sitl.cli import quad_sim_main
from autopilot.sitl.headless import FlightCase, fly, plant_vehicle_of, prepare
from autopilot.study import cli
from autopilot.study.roa import RoaParams, RoaStudy
from autopilot.study.settings import FlightSettings, RecoverySettings
from sim.plant_error import NOMINAL, PlantError, parse_plant_error


def run_cli(args, capsys) -> tuple[int, dict | None, str]:
    code = cli.main([*args, "--json"])
    captured = capsys.readouterr()
    return code, (json.loads(captured.out) if code in (0, 1) else None), captured.err


# ---------------------------------------------------------------- the spec
def test_plant_error_specs_parse_to_their_canonical_form():
    assert parse_plant_error("none") is NOMINAL and NOMINAL.spec() == "none"
    e = parse_plant_error(" THRUST=-0.2:mass=0.2 ")
    assert e == PlantError(mass=0.2, thrust=-0.2) and e.spec() == "mass=+0.2:thrust=-0.2"
    assert parse_plant_error(e.spec()) == e
    assert parse_plant_error("inertia=0").spec() == "none"  # a zero error is the model
    assert e.factors() == {"mass": 1.2, "inertia": 1.0, "thrust": 0.8}


@pytest.mark.parametrize(
    ("text", "words"),
    [("", "empty"), ("mass", "KEY=VALUE"), ("weight=0.1", "unknown key 'weight'"), ("mass=x", "not a number"),
     ("mass=nan", "within (-1, 1]"), ("thrust=-1", "within (-1, 1]"), ("inertia=1.5", "within (-1, 1]"),
     ("mass=0.1:mass=0.2", "mass given twice")],
)  # fmt: skip
def test_bad_plant_error_specs_are_refused_with_the_reason(text, words):
    with pytest.raises(ValueError, match="plant_error") as exc:
        parse_plant_error(text)
    assert words in str(exc.value)


def test_the_plant_error_scales_only_the_plant_s_mass_inertia_and_thrust_coefficient(vehicle):
    plant = PlantError(mass=0.2, inertia=-0.2, thrust=0.1).apply(vehicle)
    assert plant.airframe.mass_kg == pytest.approx(1.2 * vehicle.airframe.mass_kg)
    np.testing.assert_allclose(plant.airframe.inertia, 0.8 * vehicle.airframe.inertia, rtol=1e-12)
    assert plant.rotors.thrust_coeff_n_s2 == pytest.approx(1.1 * vehicle.rotors.thrust_coeff_n_s2)
    assert plant.rotors.drag_coeff_n_m_s2 == vehicle.rotors.drag_coeff_n_m_s2
    assert plant.motors == vehicle.motors and plant.sensors == vehicle.sensors
    assert NOMINAL.apply(vehicle) is vehicle


# ---------------------------------------------------------------- the flight
def _hover_thrust_n(case: FlightCase, vehicle, seconds: float = 4.0, last_s: float = 1.0):
    """Fly ``case`` (a hover) ``seconds``; the true plant's mean total thrust over the last ``last_s``, the onboard."""
    world, onboard, setpoint = prepare(case, plant_vehicle_of(case, vehicle), vehicle)
    dt = 1.0 / case.control_rate_hz
    n, keep = int(seconds / dt), int(last_s / dt)
    cf = world.vehicle.rotors.thrust_coeff_n_s2
    readings, thrust, alt = None, [], []
    for k in range(n):
        cmd = onboard.step(k * dt, readings, setpoint)
        readings = world.advance(cmd, dt)
        if k >= n - keep:
            truth = world.truth
            thrust.append(cf * float(np.sum(np.square(truth.rotor_speed_rad_s))))
            alt.append(truth.position_m[2])
    return float(np.mean(thrust)), world, onboard, float(np.mean(alt))


@pytest.mark.parametrize("spec", ["mass=+0.2", "mass=-0.2", "thrust=+0.2"])
def test_the_true_plant_needs_the_hover_thrust_of_its_own_mass_while_the_model_keeps_the_nominal(vehicle, spec):
    g = vehicle.environment.gravity_m_s2
    error = parse_plant_error(spec)
    case = FlightCase(controller="lqg", alt0_m=2.0, duration_s=4.0, seed=7, plant_error=spec)
    thrust, world, onboard, alt = _hover_thrust_n(case, vehicle)
    # the plant is the scaled vehicle ...
    assert world.vehicle.airframe.mass_kg == pytest.approx(error.factors()["mass"] * vehicle.airframe.mass_kg)
    assert world.vehicle.rotors.thrust_coeff_n_s2 == pytest.approx(
        error.factors()["thrust"] * vehicle.rotors.thrust_coeff_n_s2)  # fmt: skip
    # ... which, held in hover by the closed loop, carries its own weight: the thrust changes by the mass factor
    assert thrust == pytest.approx(error.factors()["mass"] * vehicle.airframe.mass_kg * g, rel=0.02)
    assert abs(alt - 2.0) < 0.1
    # ... and the rotor speed it needs by sqrt(mass / thrust factor): what the model believes is not that
    omega_h2 = world.vehicle.hover_rotor_speed_rad_s**2
    assert omega_h2 == pytest.approx(error.factors()["mass"] / error.factors()["thrust"]
                                     * vehicle.hover_rotor_speed_rad_s**2)  # fmt: skip
    # the onboard software is designed on the nominal vehicle, untouched
    assert onboard.vehicle is vehicle
    assert onboard.vehicle.hover_rotor_speed_rad_s == vehicle.hover_rotor_speed_rad_s


def test_a_nominal_plant_error_flies_exactly_the_flight_without_one(vehicle):
    base = FlightCase(controller="lqg", roll0_deg=20.0, duration_s=1.0, seed=3)
    same = FlightCase(**{**asdict(base), "tosses": (), "plant_error": "mass=0"})
    assert same.plant_error == "none"
    a, b = fly(base, vehicle), fly(same, vehicle)
    assert a.final_state == b.final_state and a.settle_time_s == b.settle_time_s
    heavy = fly(FlightCase(**{**asdict(base), "tosses": (), "plant_error": "mass=+0.2"}), vehicle)
    assert heavy.final_state != a.final_state and heavy.case["plant_error"] == "mass=+0.2"


def test_quad_sim_fly_says_and_records_its_plant_error(capsys):
    code = quad_sim_main(["fly", "--duration", "0.1", "--plant-error", "inertia=+0.1:mass=-0.1"])
    out = capsys.readouterr().out
    assert code in (0, 1) and "plant error: mass=-0.1:inertia=+0.1 (the onboard software keeps" in out
    assert quad_sim_main(["fly", "--duration", "0.1", "--plant-error", "thrust=0.2", "--json"]) in (0, 1)
    assert json.loads(capsys.readouterr().out)["case"]["plant_error"] == "thrust=+0.2"


# ---------------------------------------------------------------- bad input on the command line
@pytest.mark.parametrize(
    ("args", "option"),
    [(["roa", "--plant-error", "mass=2"], "--plant-error"), (["roa", "--plant-error", "weight=0.1"], "--plant-error"),
     (["roa", "--plant-error", "none,,mass=0.1"], "--plant-error"), (["roa", "--plant-error", "mass"], "--plant-error"),
     (["roa", "--wind", "40"], "--wind"), (["roa", "--wind", "x"], "--wind"), (["roa", "--wind", "nan"], "--wind")],
)  # fmt: skip
def test_quad_study_refuses_a_bad_plant_error_or_wind_in_one_line(args, option, tmp_path, capsys):
    out = tmp_path / "out"
    code = cli.main([*args, "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"quad-study roa: error: {option}:") and "\n" not in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("spec", ["mass=3", "thrust", "drag=0.1"])
def test_quad_sim_fly_refuses_a_bad_plant_error_in_one_line(spec, capsys):
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(quad_sim_main(["fly", "--plant-error", spec]))
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "--plant-error" in err and "\n" not in err and "Traceback" not in err


# ---------------------------------------------------------------- the study
def test_the_roa_sweep_flies_each_condition_and_its_json_records_the_plant_error(tmp_path, capsys):
    out = tmp_path / "cond"
    code, summary, _ = run_cli(["roa", "--controller", "lqg", "--angles", "0,20", "--trials-per-point", "1",
                                "--duration", "1", "--tolerance-deg", "5", "--altitude-tolerance-m", "0.5",
                                "--plant-error", "none,inertia=-0.2", "--wind", "0,3", "--workers", "1",
                                "--out", str(out)], capsys)  # fmt: skip
    assert code == 0
    assert summary["run"]["trials"] == 2 * 2 * 2  # plant errors x winds x angles
    assert summary["plant_errors"] == ["none", "inertia=-0.2"] and summary["winds_m_s"] == [0.0, 3.0]
    assert "designed on it in every condition" in summary["model"]
    rows = {(r["plant_error"], r["wind_m_s"]): r for r in summary["limits"]}
    assert set(rows) == {("none", 0.0), ("none", 3.0), ("inertia=-0.2", 0.0), ("inertia=-0.2", 3.0)}
    assert rows[("inertia=-0.2", 3.0)]["plant_error_factors"] == {"mass": 1.0, "inertia": 0.8, "thrust": 1.0}
    for r in rows.values():  # every share with its Wilson interval, as in every study
        assert r["trials"] == 2 and all(e["ci95_low"] <= e["success_rate"] <= e["ci95_high"] for e in r["curve"])
    report = (out / "report.md").read_text()
    assert "--plant-error none,inertia=-0.2 --wind 0,3" in report
    assert "| LQG, inertia=-0.2, wind 3 m/s |" in report
    # the nominal condition's trials are those of a sweep without the options (their ids: earlier stores')
    flight = FlightSettings(trials_per_point=1, duration_s=1.0)
    recovery = RecoverySettings(attitude_tolerance_deg=5.0, altitude_tolerance_m=0.5)
    plain = RoaStudy(RoaParams(controllers=("lqg",), angles_deg=(0.0, 20.0), flight=flight, recovery=recovery), None).plan()  # fmt: skip
    swept = RoaStudy(RoaParams(controllers=("lqg",), angles_deg=(0.0, 20.0), flight=flight, recovery=recovery,
                               plant_errors=("none", "inertia=-0.2"), winds_m_s=(0.0, 3.0)), None).plan()  # fmt: skip
    assert {t.trial_id for t in plain} < {t.trial_id for t in swept}
    winds = {t.case.wind_m_s for t in swept}
    assert winds == {0.0, 3.0} and not math.isnan(sum(winds))
