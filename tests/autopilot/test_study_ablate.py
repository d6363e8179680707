"""quad-study ablate: the roa sweep per estimator variant, its expansions, its report, resume and bad input."""

from __future__ import annotations

import json

import pytest

from autopilot.estimation import DEFAULT, SWITCHES, model
from autopilot.estimation.design_memo import DesignMemo
from autopilot.sitl.headless import FlightCase, fly
from autopilot.study import cli
from autopilot.study.ablate import AblateParams, AblateStudy, expand_variants
from autopilot.study.roa import RoaParams, RoaStudy, tilt_components_deg
from autopilot.study.settings import FlightSettings
from autopilot.study.trials import deterministic, make_trial, run_chunk, run_trial, trial_seed, vehicle_fingerprint


def run_cli(args, capsys):
    code = cli.main([*args, "--json"])
    captured = capsys.readouterr()
    return code, (json.loads(captured.out) if code in (0, 1) else None), captured.err


def test_expansions_give_each_switch_once_and_equal_variants_once():
    minus = expand_variants(("default-each",))
    assert len(minus) == sum(getattr(DEFAULT, s) for s in SWITCHES)
    plus = expand_variants(("paper+each",))
    assert len(plus) == len(SWITCHES) and "paper+gate" in plus and "paper+dz" in plus
    assert "paper+accel_thrust" in plus and "default-accel_thrust" in minus
    # kalman and default are one variant; default+thrust_projection is written ekf
    assert expand_variants(("kalman", "default", "default+thrust_projection")) == ("default", "ekf")


def test_every_variant_gets_the_same_seeds_and_the_roa_flights(vehicle):
    p = AblateParams(controllers=("lqg",), estimators=("paper", "default-gate"), axes=("roll",), angles_deg=(30.0,),
                     flight=FlightSettings(trials_per_point=2))
    plan = AblateStudy(p, vehicle).plan()
    assert len(plan) == 4 and len({t.trial_id for t in plan}) == 4
    for t in plan:
        assert t.case.seed == trial_seed(0, t.coords["repeat"]) and t.case.roll0_deg == 30.0
    assert {t.case.estimator for t in plan} == {"paper", "default-gate-gate_reset-reset_reopen"}


def test_a_small_ablation_reports_each_variant_with_intervals_and_resumes(vehicle, tmp_path, capsys):
    args = ["ablate", "--controller", "lqg", "--estimators", "paper,default", "--axes", "roll", "--angles", "20",
            "--trials-per-point",
            "1", "--duration", "1.5", "--workers", "1", "--out", str(tmp_path), "--no-progress"]  # fmt: skip
    code, summary, _ = run_cli(args, capsys)
    assert code == 0
    rows = {r["estimator"]: r for r in summary["variants"]}
    assert set(rows) == {"paper", "default"} and rows["paper"]["switches_on"] == []
    assert summary["estimators"]["paper"] == dict.fromkeys(SWITCHES, False)
    for spec, row in rows.items():  # each share is what the flight itself says
        r = fly(FlightCase(controller="lqg", estimator=spec, roll0_deg=20.0, duration_s=1.5, seed=trial_seed(0, 0)),
                vehicle)  # fmt: skip
        (entry,) = row["curve"]
        assert entry["recovered"] == int(r.recovered) and entry["trials"] == 1
        assert entry["ci95_low"] <= entry["success_rate"] <= entry["ci95_high"]
    report = (tmp_path / "report.md").read_text()
    assert "## Recovered share per variant" in report and "## Estimator switches" in report
    assert "none: the paper's steady-state LQE" in report and (tmp_path / "ablate_success.png").exists()
    code, again, _ = run_cli(args, capsys)
    assert code == 0 and again["run"]["computed"] == 0 and again["run"]["reused"] == 2
    assert again["variants"] == summary["variants"]


@pytest.mark.parametrize(("extra", "option"), [
    (["--estimators", "paper+gat"], "--estimators"), (["--estimators", "truth"], "--estimators"),
    (["--controller", "lqr"], "--controller"), (["--angles", "200"], "--angles"), (["--axes", "yaw"], "--axes"),
    (["--axis", "roll,yaw"], "--axes"), (["--axes", "roll,,pitch"], "--axes"), (["--axes", "tilt", "--angles", "95"],
    "--angles"),
])  # fmt: skip
def test_bad_arguments_are_one_line_naming_the_option(extra, option, tmp_path, capsys):
    code = cli.main(["ablate", *extra, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and option in err and "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "x" / "trials.jsonl").exists()


def test_the_default_grid_flies_roll_pitch_and_tilt_with_the_single_axis_trial_ids(vehicle):
    p = AblateParams(controllers=("lqg",), estimators=("paper", "default"), angles_deg=(0.0, 40.0),
                     flight=FlightSettings(trials_per_point=2))  # fmt: skip
    assert p.axes == ("roll", "pitch", "tilt")
    plan = AblateStudy(p, vehicle).plan()
    # per variant: roll 0, 40; pitch 40 (its 0 is roll's 0: flown once); tilt 0, 40; two repeats each
    assert len(plan) == 2 * 5 * 2 and len({t.trial_id for t in plan}) == len(plan)
    starts = {(t.case.roll0_deg, t.case.pitch0_deg) for t in plan}
    c = tilt_components_deg(40.0)
    assert starts == {(0.0, 0.0), (40.0, 0.0), (0.0, 40.0), (c, c)}
    fp = vehicle_fingerprint(vehicle)
    ids = {t.trial_id for t in plan}
    for axis in ("roll", "pitch", "tilt"):  # each axis's trials are the ones a one-axis ablation flies, ids and all
        one = AblateStudy(AblateParams(controllers=("lqg",), estimators=("paper", "default"), axes=(axis,),
                                       angles_deg=(0.0, 40.0), flight=FlightSettings(trials_per_point=2)), vehicle)  # fmt: skip
        single = one.plan()
        assert {t.trial_id for t in single} <= ids
        roa = RoaStudy(RoaParams(controllers=("lqg",), axis=axis, angles_deg=(0.0, 40.0), estimator="paper",
                                 flight=FlightSettings(trials_per_point=2)), vehicle)  # fmt: skip
        for i, (point, case) in enumerate(roa.cases()):  # the id is the point the ablation always gave it
            assert make_trial("ablate", i, {"estimator": "paper", **point}, case, fp).trial_id in ids


def test_each_axis_is_reported_with_its_limit_and_shares_as_its_flights_say(vehicle, tmp_path, capsys):
    args = ["ablate", "--controller", "lqg", "--estimators", "paper", "--axes", "pitch,tilt", "--angles", "30",
            "--trials-per-point", "1", "--duration", "1.5", "--workers", "1", "--out", str(tmp_path), "--no-progress"]  # fmt: skip
    code, summary, _ = run_cli(args, capsys)
    assert code == 0 and summary["axes"] == ["pitch", "tilt"]
    assert set(summary["limit_definition"]) == {"pitch", "tilt"} and "total tilt" in summary["limit_definition"]["tilt"]
    rows = {r["axis"]: r for r in summary["variants"]}
    assert set(rows) == {"pitch", "tilt"} and len(summary["variants"]) == 2
    c = tilt_components_deg(30.0)
    for axis, (roll, pitch) in (("pitch", (0.0, 30.0)), ("tilt", (c, c))):
        r = fly(FlightCase(controller="lqg", estimator="paper", roll0_deg=roll, pitch0_deg=pitch, duration_s=1.5,
                           seed=trial_seed(0, 0)), vehicle)  # fmt: skip
        (entry,) = rows[axis]["curve"]
        assert entry["angle_deg"] == pytest.approx(30.0) and entry["recovered"] == int(r.recovered)
        assert entry["ci95_low"] <= entry["success_rate"] <= entry["ci95_high"]
        assert rows[axis]["largest_recovered_deg"] == (30.0 if r.recovered else None)
    report = (tmp_path / "report.md").read_text()
    assert "## Largest recovered angle per variant and axis" in report and "| estimator | LQG pitch | LQG tilt |" in report
    assert "## Recovered share per variant: pitch" in report and "## Recovered share per variant: total tilt" in report
    assert "--axes pitch,tilt" in report


def test_a_trial_flown_inside_the_ablation_is_the_trial_flown_on_its_own(vehicle):
    p = AblateParams(controllers=("lqg", "sdre"), estimators=("paper", "default", "paper+gyro_bias"), axes=("roll",),
                     angles_deg=(45.0,), flight=FlightSettings(trials_per_point=1, duration_s=1.0))  # fmt: skip
    plan = AblateStudy(p, vehicle).plan()
    inside = dict(run_chunk(vehicle, plan))  # one process, one after the other: the designs memoised
    for t in plan:
        model.DESIGNS.clear()  # on its own: nothing memoised
        assert deterministic(run_trial(vehicle, t)) == deterministic(inside[t.trial_id])


def test_the_design_memo_keeps_the_last_values_and_hands_out_copies(vehicle):
    memo, calls = DesignMemo(size=2), []
    for key in ("a", "b", "a", "c", "b"):
        memo.get(key, lambda k=key: calls.append(k) or k.upper())
    assert calls == ["a", "b", "c", "b"] and len(memo) == 2  # "a" was used last before "c" came: "b" dropped
    with pytest.raises(ValueError, match="size"):
        DesignMemo(size=0)
    est = model.EstimatorModel(vehicle, model.EstimatorNoise.from_vehicle(vehicle))
    model.DESIGNS.clear()
    fresh = est.discretize(0.002)  # computed
    phi, _, _ = est.discretize(0.002)  # memoised
    phi[:] = 0.0  # a caller's change never reaches the next caller
    for a, b in zip(est.discretize(0.002), fresh, strict=True):
        assert (a == b).all() and a is not b


def test_the_command_line_default_grid_is_the_params_default_grid(vehicle):
    args = cli.build_parser().parse_args(["ablate"])
    study, plan = cli.make_study(args, vehicle)
    assert study.p == AblateParams()
    assert len(plan) == 29 * 2 * 3 * 4 * 6  # 29 variants x LQG, SDRE x roll, pitch, tilt x 40:70:10 x 6 seeds
