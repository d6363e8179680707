"""quad-study roa's region of attraction: the rate plane, total tilt, tolerances and estimator starts.

Also ``quad-sim fly --estimator-start``: the start error reaches both
estimation layers (the IMU's fusion and the Kalman filter), bad specs are
refused naming the option.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict

import numpy as np
import pytest

from autopilot.sitl.cli import quad_sim_main
from autopilot.sitl.estimator_start import TRUTH, EstimatorStart, parse_estimator_start
from autopilot.sitl.headless import CRITERION, FLIGHT_REVISION, FlightCase, fly, fly_traced, prepare
from autopilot.study import cli
from autopilot.study.ablate import AblateParams, AblateStudy
from autopilot.study.roa import RoaParams, RoaStudy, total_tilt_deg
from autopilot.study.settings import FlightSettings, RecoverySettings
from autopilot.study.trials import make_trial, vehicle_fingerprint

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run_cli(args, capsys) -> tuple[int, dict | None, str]:
    code = cli.main([*args, "--json"])
    captured = capsys.readouterr()
    return code, (json.loads(captured.out) if code in (0, 1) else None), captured.err


# ---------------------------------------------------------------- the estimator start spec
def test_estimator_start_specs_parse_to_their_canonical_form():
    assert parse_estimator_start("truth") is TRUTH and TRUTH.spec() == "truth"
    s = parse_estimator_start(" ERROR:alt_m=0.3:roll_deg=-10:gyro_bias=unlearnt ")
    assert s == EstimatorStart(roll_deg=-10.0, alt_m=0.3, gyro_bias="unlearnt")
    assert s.spec() == "error:roll_deg=-10:alt_m=0.3:gyro_bias=unlearnt"
    assert parse_estimator_start(s.spec()) == s
    assert parse_estimator_start("error:roll_deg=0").spec() == "truth"  # a zero error is the true state
    x = s.estimate(np.arange(12.0))
    assert x[2] == 2.3 and x[6] == pytest.approx(6.0 - math.radians(10.0)) and x[0] == 0.0


@pytest.mark.parametrize(
    ("text", "words"),
    [("error:", "truth or error"), ("guess", "truth or error"), ("error:roll_deg", "KEY=VALUE"),
     ("error:roll=1", "unknown key 'roll'"), ("error:roll_deg=x", "roll_deg is not a number"),
     ("error:roll_deg=nan", "finite"), ("error:roll_deg=200", "[-180, 180]"),
     ("error:gyro_bias=maybe", "learnt or unlearnt"), ("error:alt_m=1:alt_m=2", "alt_m given twice")],
)  # fmt: skip
def test_bad_estimator_start_specs_are_refused_with_the_reason(text, words):
    with pytest.raises(ValueError, match="estimator_start") as exc:
        parse_estimator_start(text)
    assert words in str(exc.value)


@pytest.mark.parametrize(
    ("argv", "option"),
    [(["fly", "--estimator-start", "error:roll=5"], "--estimator-start"),
     (["fly", "--estimator-start", "error:roll_deg=abc"], "--estimator-start"),
     (["fly", "--controller", "lqr", "--estimator", "truth", "--estimator-start", "error:roll_deg=5"],
      "--estimator-start"),
     (["fly", "--tolerance-deg", "0"], "--tolerance-deg"), (["fly", "--tolerance-deg", "nan"], "--tolerance-deg")],
)  # fmt: skip
def test_quad_sim_fly_refuses_a_bad_start_or_tolerance_in_one_line(argv, option, capsys):
    with pytest.raises(SystemExit) as exc:
        code = quad_sim_main(argv)
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert option in err and "\n" not in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("args", "option"),
    [(["roa", "--estimator-start", "error:pitch=3"], "--estimator-start"),
     (["roa", "--estimator-start", "truth,,error:alt_m=1"], "--estimator-start"),
     (["roa", "--estimator", "truth", "--controller", "sdre", "--estimator-start", "error:alt_m=1"],
      "--estimator-start"),
     (["roa", "--axis", "tilt", "--angles", "0,100"], "--angles"),
     (["roa", "--altitude-tolerance-m", "0"], "--altitude-tolerance-m"),
     (["roa", "--tolerance-deg", "200"], "--tolerance-deg"),
     (["ablate", "--estimator-start", "error:x=1"], "--estimator-start")],
)  # fmt: skip
def test_quad_study_refuses_a_bad_start_axis_or_tolerance_naming_the_option(args, option, tmp_path, capsys):
    out = tmp_path / "out"
    try:
        code = cli.main([*args, "--out", str(out)])
    except SystemExit as exc:  # argparse's own checks (a tolerance that is not > 0)
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert option in err and "\n" not in err.strip() and "Traceback" not in err
    assert not out.exists()


# ---------------------------------------------------------------- what the options do to a flight
def test_the_rate_dimension_sets_the_first_sample_s_body_rate(vehicle):
    study = RoaStudy(RoaParams(controllers=("lqg",), angles_deg=(-30.0, 30.0), rates_rad_s=(-4.0, 3.0),
                               flight=FlightSettings(trials_per_point=1, duration_s=0.02)), vehicle)  # fmt: skip
    plan = study.plan()
    assert {(t.coords["roll0_deg"], t.coords["rate_rad_s"]) for t in plan} == {(-30.0, -4.0), (30.0, -4.0),
                                                                              (-30.0, 3.0), (30.0, 3.0)}  # fmt: skip
    for t in plan:
        _, trace = fly_traced(t.case, vehicle)
        p0 = trace.true_x[0, 9]  # the first sample: one control period (2 ms) after the start
        expected = t.coords["rate_rad_s"] * (1.0 if t.coords["roll0_deg"] > 0 else -1.0)  # away from level: + rate
        assert p0 == pytest.approx(expected, abs=0.05 * abs(expected))
        assert abs(trace.true_x[0, 10]) < 0.05 and math.degrees(trace.true_x[0, 6]) == pytest.approx(
            t.coords["roll0_deg"], abs=0.5)  # fmt: skip


def test_the_tilt_axis_starts_at_the_total_tilt_with_equal_roll_and_pitch(vehicle):
    plan = RoaStudy(RoaParams(controllers=("sdre",), axis="tilt", angles_deg=(0.0, 45.0, 90.0), rates_rad_s=(2.0,),
                              flight=FlightSettings(trials_per_point=1)), vehicle).plan()  # fmt: skip
    for t in plan:
        c = t.case
        assert c.roll0_deg == pytest.approx(c.pitch0_deg)
        assert total_tilt_deg(c.roll0_deg, c.pitch0_deg) == pytest.approx(t.coords["tilt0_deg"], abs=1e-9)
        assert math.hypot(*c.rates0_rad_s) == pytest.approx(2.0)
    assert total_tilt_deg(30.0, 30.0) == pytest.approx(41.4096, abs=1e-4)  # the (30, 30): a 41 deg tilt
    assert total_tilt_deg(-40.0, 0.0) == 40.0


def test_the_estimator_start_error_reaches_both_estimation_layers(vehicle):
    truth_case = FlightCase(controller="lqg", roll0_deg=30.0, alt0_m=2.0, seed=3)
    bad = FlightCase(controller="lqg", roll0_deg=30.0, alt0_m=2.0, seed=3,
                     estimator_start="error:roll_deg=-10:alt_m=0.3:vz_m_s=-1:gyro_bias=unlearnt")  # fmt: skip
    world, onboard, _ = prepare(bad, vehicle, vehicle)
    x = onboard.estimator.x
    assert math.degrees(x[6]) == pytest.approx(20.0) and x[2] == pytest.approx(2.3) and x[5] == pytest.approx(-1.0)
    imu = world.sensors.imu
    assert np.all(imu.fusion_gyro_bias_estimate_rad_s == 0.0) and np.any(imu.gyro_bias_rad_s != 0.0)
    world0, onboard0, _ = prepare(truth_case, vehicle, vehicle)
    assert math.degrees(onboard0.estimator.x[6]) == pytest.approx(30.0)
    imu0 = world0.sensors.imu
    np.testing.assert_array_equal(imu0.fusion_gyro_bias_estimate_rad_s, imu0.gyro_bias_rad_s)
    # in flight, 0.1 s (10 IMU readings) on: the estimate is still about 10 deg under the true roll, so the
    # IMU's fusion started off too (the filter alone would have followed its readings back to the truth)
    _, tb = fly_traced(FlightCase(**{**asdict(bad), "duration_s": 0.1, "tosses": ()}), vehicle)
    _, tt = fly_traced(FlightCase(**{**asdict(truth_case), "duration_s": 0.1, "tosses": ()}), vehicle)
    assert 8.0 < math.degrees(tb.true_x[-1, 6] - tb.est_x[-1, 6]) < 12.0
    assert abs(math.degrees(tt.true_x[-1, 6] - tt.est_x[-1, 6])) < 1.0


def test_a_truth_start_hands_the_filter_the_gyro_s_true_bias_and_unlearnt_starts_it_at_zero(vehicle):
    """The filter's gyro-bias states are part of the true state (they started at 0 before revision 2)."""
    for spec in ("truth", "error:alt_m=0.1"):
        world, onboard, _ = prepare(FlightCase(controller="lqg", roll0_deg=30.0, seed=3, estimator_start=spec),
                                    vehicle, vehicle)  # fmt: skip
        est = onboard.estimator.estimate
        true_bias = world.sensors.imu.gyro_bias_rad_s
        assert np.max(np.abs(true_bias)) > math.radians(0.2)  # a bias worth learning
        np.testing.assert_array_equal(est.gyro_bias_rad_s, true_bias)
    _, onboard, _ = prepare(FlightCase(controller="lqg", roll0_deg=30.0, seed=3,
                                       estimator_start="error:gyro_bias=unlearnt"), vehicle, vehicle)  # fmt: skip
    assert np.all(onboard.estimator.estimate.gyro_bias_rad_s == 0.0)
    _, onboard, _ = prepare(FlightCase(controller="lqg", roll0_deg=30.0, seed=3, estimator="paper"), vehicle, vehicle)
    assert onboard.estimator.layout.gyro_bias_slice is None  # the paper's filter has no such state: nothing to set
    # the bias known from the start, the 2 deg criterion is met where the filter had to learn it first
    bias_known = fly(FlightCase(controller="lqg", roll0_deg=40.0, seed=3, duration_s=5.0), vehicle)
    assert bias_known.recovered and bias_known.estimator_error_at_start["roll_deg"] == 0.0


def test_the_criterion_s_tolerances_judge_the_flight_and_name_themselves(vehicle):
    base = FlightCase(controller="lqg", roll0_deg=20.0, duration_s=2.0, seed=5)
    assert base.criterion == CRITERION and fly(base, vehicle).criterion == CRITERION
    loose = FlightCase(**{**asdict(base), "tosses": (), "attitude_tolerance_deg": 30.0, "yaw_tolerance_deg": 90.0,
                          "altitude_tolerance_m": 5.0})  # fmt: skip
    strict = FlightCase(**{**asdict(base), "tosses": (), "attitude_tolerance_deg": 0.001})
    r_loose, r_strict = fly(loose, vehicle), fly(strict, vehicle)
    assert r_loose.recovered and r_loose.settle_time_s == pytest.approx(0.002)  # within 30 deg from the start
    assert not r_strict.recovered
    assert "within 30 deg, yaw within 90 deg and altitude within 5 m" in r_loose.criterion


def test_trial_ids_at_the_default_start_and_tolerances_leave_the_new_fields_out(vehicle):
    """The new fields at their defaults do not enter the id; the flight revision does (older flights re-fly)."""
    t = RoaStudy(RoaParams(controllers=("lqg",), angles_deg=(30.0,), flight=FlightSettings(trials_per_point=1)), vehicle).plan()[0]
    old_case = {k: v for k, v in asdict(t.case).items()
                if k not in ("estimator_start", "attitude_tolerance_deg", "yaw_tolerance_deg", "altitude_tolerance_m",
                             "plant_error")}
    key = json.dumps({"study": "roa", "point": t.coords, "case": old_case, "record": "summary", "trace_every_s": 0.0,
                      "vehicle": vehicle_fingerprint(vehicle), "flight_revision": FLIGHT_REVISION}, sort_keys=True)  # fmt: skip
    assert t.trial_id == hashlib.sha256(key.encode()).hexdigest()[:20]
    other = FlightCase(**{**asdict(t.case), "tosses": (), "estimator_start": "error:alt_m=0.1"})
    assert make_trial("roa", 0, t.coords, other, vehicle_fingerprint(vehicle)).trial_id != t.trial_id


# ---------------------------------------------------------------- the study's report
def test_a_small_roa_in_the_rate_plane_with_starts_writes_its_phase_portrait(tmp_path, capsys):
    out = tmp_path / "plane"
    code, summary, _ = run_cli(["roa", "--controller", "lqg,lqr", "--angles", "0,40", "--rates=-2,2",
                                "--estimator-start", "truth,error:alt_m=0.2", "--trials-per-point", "1",
                                "--duration", "1", "--tolerance-deg", "3", "--out", str(out)], capsys)  # fmt: skip
    assert code == 0
    # LQG: 2 starts x 2 rates x 2 angles; LQR flies on the true state: the truth start only
    assert summary["run"]["trials"] == 8 + 4
    keys = {(r["controller"], r["estimator_start"], r["rate_rad_s"]) for r in summary["limits"]}
    assert keys == {("lqg", s, r) for s in ("truth", "error:alt_m=0.2") for r in (-2.0, 2.0)} | {
        ("lqr", "truth", r) for r in (-2.0, 2.0)}  # fmt: skip
    assert summary["tolerances"]["attitude_deg"] == 3.0 and "within 3 deg" in summary["criterion"]
    report = (out / "report.md").read_text()
    assert "## Phase portrait" in report and "![phase portrait](phase_portrait.png)" in report
    assert (out / "phase_portrait.png").read_bytes()[:8] == PNG_MAGIC
    assert "| LQG, from truth | LQG, from error:alt_m=0.2 | LQR, from truth |" in report
    assert "--estimator-start truth,error:alt_m=0.2 --tolerance-deg 3" in report


def test_the_roll_pitch_map_reports_its_limit_by_total_tilt(tmp_path, capsys):
    out = tmp_path / "map"
    code, summary, _ = run_cli(["roa", "--controller", "lqr", "--axis", "roll+pitch", "--angles", "0,30",
                                "--trials-per-point", "1", "--duration", "1", "--out", str(out)], capsys)  # fmt: skip
    assert code == 0
    levels = [e["angle_deg"] for e in summary["limits"][0]["curve"]]
    assert levels == [0.0, 30.0, pytest.approx(41.4096, abs=1e-4)]
    assert "total tilt" in summary["limit_definition"]


def test_ablate_flies_the_tilt_axis_and_its_starts(vehicle):
    params = AblateParams(controllers=("lqg",), estimators=("paper",), axes=("tilt",), angles_deg=(45.0,),
                          flight=FlightSettings(trials_per_point=1),
                          recovery=RecoverySettings(estimator_starts=("truth", "error:roll_deg=3")))  # fmt: skip
    study = AblateStudy(params, vehicle)
    plan = study.plan()
    assert len(plan) == 2 and {t.case.estimator_start for t in plan} == {"truth", "error:roll_deg=3"}
    assert all(total_tilt_deg(t.case.roll0_deg, t.case.pitch0_deg) == pytest.approx(45.0) for t in plan)
