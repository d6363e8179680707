"""quad-study ablate: the roa sweep per estimator variant, its expansions, its report, resume and bad input."""

from __future__ import annotations

import json

import pytest

from autopilot.estimation import DEFAULT, SWITCHES
from autopilot.sitl.headless import FlightCase, fly
from autopilot.study import cli
from autopilot.study.ablate import AblateParams, AblateStudy, expand_variants
from autopilot.study.settings import FlightSettings
from autopilot.study.trials import trial_seed


def run_cli(args, capsys):
    code = cli.main([*args, "--json"])
    captured = capsys.readouterr()
    return code, (json.loads(captured.out) if code in (0, 1) else None), captured.err


def test_expansions_give_each_switch_once_and_equal_variants_once():
    minus = expand_variants(("default-each",))
    assert len(minus) == sum(getattr(DEFAULT, s) for s in SWITCHES)
    plus = expand_variants(("paper+each",))
    assert len(plus) == len(SWITCHES) and "paper+gate" in plus and "paper+dz" in plus
    # kalman and default are one variant; default+thrust_projection is written ekf
    assert expand_variants(("kalman", "default", "default+thrust_projection")) == ("default", "ekf")


def test_every_variant_gets_the_same_seeds_and_the_roa_flights(vehicle):
    p = AblateParams(controllers=("lqg",), estimators=("paper", "default-gate"), angles_deg=(30.0,),
                     flight=FlightSettings(trials_per_point=2))
    plan = AblateStudy(p, vehicle).plan()
    assert len(plan) == 4 and len({t.trial_id for t in plan}) == 4
    for t in plan:
        assert t.case.seed == trial_seed(0, t.coords["repeat"]) and t.case.roll0_deg == 30.0
    assert {t.case.estimator for t in plan} == {"paper", "default-gate-gate_reset-reset_reopen"}


def test_a_small_ablation_reports_each_variant_with_intervals_and_resumes(vehicle, tmp_path, capsys):
    args = ["ablate", "--controller", "lqg", "--estimators", "paper,default", "--angles", "20", "--trials-per-point",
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
    (["--controller", "lqr"], "--controller"), (["--angles", "200"], "--angles"), (["--axis", "yaw"], "--axis"),
])  # fmt: skip
def test_bad_arguments_are_one_line_naming_the_option(extra, option, tmp_path, capsys):
    code = cli.main(["ablate", *extra, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and option in err and "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "x" / "trials.jsonl").exists()
