"""quad-study: small sweeps checked against individual flights, determinism, resume, reports, bad arguments.

The sweeps here are tiny and short (a few trials of 1-4 s); the real studies
and their numbers are in the README, with the commands that reproduce them.
The Dask cluster tests are in test_study_dask.py.
"""

from __future__ import annotations

import csv
import json
import signal
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest

from autopilot.control.riccati import solve_care_scipy
from autopilot.sitl.headless import FlightCase, fly, fly_traced, prepare
from autopilot.study import cli
from autopilot.study.roa import RoaParams, RoaStudy
from autopilot.study.settings import FlightSettings
from autopilot.study.stats import format_share, wilson_interval
from autopilot.study.store import StoreBusyError, TrialStore
from autopilot.study.toss import TossParams, TossStudy
from autopilot.study.trials import deterministic, make_trial, trial_seed
from tests.processes import console_script

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
WAIT_S = 120.0  # wall-clock bound of every subprocess wait (shared, loaded machine)


def run_cli(args, capsys) -> tuple[int, dict | None, str]:
    """``quad-study ARGS --json`` in this process: exit status, the JSON summary, stderr."""
    code = cli.main([*args, "--json"])
    captured = capsys.readouterr()
    return code, (json.loads(captured.out) if code in (0, 1) else None), captured.err


def store_results(out_dir) -> dict[str, dict]:
    return {json.loads(line)["id"]: json.loads(line)["result"] for line in (out_dir / "trials.jsonl").open()}


# ---------------------------------------------------------------- seeds and identity
def test_trial_seeds_come_from_the_base_seed_and_the_repeat_only():
    assert trial_seed(0, 0) == trial_seed(0, 0)
    assert len({trial_seed(0, 0), trial_seed(0, 1), trial_seed(1, 0), trial_seed(0, 0, stream=1)}) == 4
    expected = int(np.random.SeedSequence(7, spawn_key=(3, 0)).generate_state(1, dtype=np.uint64)[0])
    assert trial_seed(7, 3) == expected


def test_a_plan_gives_every_controller_the_same_noise_per_repeat_and_every_trial_its_own_id(vehicle):
    plan = RoaStudy(RoaParams(controllers=("lqg", "sdre"), angles_deg=(0.0, 30.0), flight=FlightSettings(trials_per_point=2)), vehicle).plan()
    assert len(plan) == 8 and len({t.trial_id for t in plan}) == 8
    for t in plan:
        assert t.case.seed == trial_seed(0, t.coords["repeat"])
    # the id is a function of the flight: the same spec gives the same id, another seed another one
    t = plan[0]
    assert (
        make_trial("roa", 99, t.coords, t.case, "fp").trial_id == make_trial("roa", 0, t.coords, t.case, "fp").trial_id
    )
    assert make_trial("roa", 0, t.coords, replace(t.case, seed=1), "fp").trial_id != t.trial_id


def test_toss_patterns_scale_with_the_magnitude_and_keep_their_times_and_directions(vehicle):
    study = TossStudy(TossParams(controllers=("lqg",), scales=(1.0, 3.0), tosses_per_trial=2,
                                 flight=FlightSettings(trials_per_point=1, duration_s=6.0)),
                      vehicle)  # fmt: skip
    small, big = (t.case.tosses for t in study.plan())
    assert [a.time_s for a in small] == [b.time_s for b in big]
    for a, b in zip(small, big, strict=True):
        np.testing.assert_allclose(np.array(b.torque_n_m), 3.0 * np.array(a.torque_n_m), rtol=1e-12)
        assert np.linalg.norm(a.torque_n_m) == pytest.approx(vehicle.environment.toss_torque_n_m)


# ---------------------------------------------------------------- the loop the studies reuse
def test_fly_traced_is_fly_with_a_trace(vehicle):
    case = FlightCase(controller="lqg", roll0_deg=20.0, duration_s=1.0, seed=3)
    a = fly(case, vehicle).to_dict()
    b, trace = fly_traced(case, vehicle)
    b = b.to_dict()
    for timing in ("wall_s", "real_time_factor", "controller_time_us", "estimator_time_us"):
        a.pop(timing), b.pop(timing)
    assert a == b
    assert trace.true_x.shape == (500, 12) and trace.controller_s.shape == (500,)
    assert trace.true_x[-1].tolist()[:3] == b["final_state"]["position_m"]


def test_the_sdre_can_solve_its_riccati_equation_with_scipy_and_flies_the_same(vehicle):
    case = FlightCase(controller="sdre", estimator="kalman", roll0_deg=30.0, duration_s=0.5, care_solver="scipy")
    _, onboard, _ = prepare(case, vehicle, vehicle)
    assert onboard.controller.care_solver is solve_care_scipy
    ours, theirs = fly(replace(case, care_solver="riccati"), vehicle), fly(case, vehicle)
    assert theirs.fallbacks == 0
    # the same gains to the solvers' accuracy: the same flight to well below a millimetre
    np.testing.assert_allclose(theirs.final_state["position_m"], ours.final_state["position_m"], atol=1e-6)
    np.testing.assert_allclose(theirs.final_state["euler_deg"], ours.final_state["euler_deg"], atol=1e-5)
    with pytest.raises(ValueError, match="care_solver"):
        FlightCase(care_solver="lapack")


# ---------------------------------------------------------------- sweeps against single flights
def test_roa_limit_is_what_the_individual_flights_say(vehicle, tmp_path, capsys):
    out = tmp_path / "roa"
    code, summary, _ = run_cli(["roa", "--controller", "lqg", "--angles", "30:90:30", "--trials-per-point", "1",
                                "--duration", "4", "--workers", "2", "--out", str(out)], capsys)  # fmt: skip
    assert code == 0
    verdicts = {a: fly(FlightCase(controller="lqg", roll0_deg=a, duration_s=4.0, seed=trial_seed(0, 0)),
                       vehicle).recovered for a in (30.0, 60.0, 90.0)}  # fmt: skip
    assert verdicts[30.0] and not verdicts[90.0]  # the grid straddles the boundary: the limit means something
    expected = None
    for a in sorted(verdicts):
        if not verdicts[a]:
            break
        expected = a
    (row,) = summary["limits"]
    assert row["largest_recovered_deg"] == expected
    assert row["first_failure_deg"] == min(a for a, ok in verdicts.items() if not ok)
    assert {e["angle_deg"]: e["recovered"] == 1 for e in row["curve"]} == verdicts
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert {float(r["roll0_deg"]): r["recovered"] == "True" for r in rows} == verdicts


def test_results_do_not_depend_on_the_number_of_workers(tmp_path, capsys):
    args = ["toss", "--controller", "lqg", "--scales", "0,5,8", "--trials-per-point", "2", "--duration", "3"]
    code1, s1, _ = run_cli([*args, "--workers", "1", "--out", str(tmp_path / "one")], capsys)
    code2, s2, _ = run_cli([*args, "--workers", "2", "--out", str(tmp_path / "two")], capsys)
    assert code1 == code2 == 0
    one, two = store_results(tmp_path / "one"), store_results(tmp_path / "two")
    assert len(one) == 6 and set(one) == set(two)
    assert {k: deterministic(v) for k, v in one.items()} == {k: deterministic(v) for k, v in two.items()}
    assert s1["limits"] == s2["limits"]
    # and the tosses did something: not every trial flew the same
    assert len({v["worst_altitude_loss_m"] for v in one.values()}) > 2


# ---------------------------------------------------------------- resume
@pytest.mark.e2e
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_an_interrupted_sweep_resumes_without_flying_a_finished_trial_again(tmp_path, signum):
    out = tmp_path / "sweep"
    # 13 angles x 2 trials: after the fifth stored trial the interrupt still finds 21 to fly (each a 1 s flight)
    cmd = [*console_script("quad-study"), "roa", "--controller", "lqg", "--angles", "0:60:5", "--trials-per-point",
           "2", "--duration", "1", "--workers", "2", "--no-progress", "--out", str(out)]  # fmt: skip
    total = 26
    store = out / "trials.jsonl"
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline and proc.poll() is None:
            if store.exists() and sum(1 for _ in store.open()) >= 5:
                break
            time.sleep(0.02)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=WAIT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == 130, f"the sweep was not interrupted (exit {proc.returncode}): {err}"
    assert "interrupted" in err and "run the same command again to resume" in err
    kept = {json.loads(line)["id"] for line in store.open()}
    assert 5 <= len(kept) < total
    again = subprocess.run([*cmd, "--json"], capture_output=True, text=True, timeout=WAIT_S)
    assert again.returncode == 0, again.stderr
    run = json.loads(again.stdout)["run"]
    assert run == {**run, "trials": total, "reused": len(kept), "computed": total - len(kept)}
    ids = [json.loads(line)["id"] for line in store.open()]
    assert len(ids) == total and len(set(ids)) == total  # every trial flown exactly once over the two runs


def test_the_store_skips_a_line_cut_short_and_appends_on_a_fresh_line(tmp_path, vehicle):
    plan = RoaStudy(RoaParams(controllers=("lqg",), angles_deg=(0.0, 10.0, 20.0), flight=FlightSettings(trials_per_point=1)), vehicle).plan()
    by_id = {t.trial_id: t for t in plan}
    with TrialStore(tmp_path) as store:
        store.append(by_id, [(plan[0].trial_id, {"recovered": True}), (plan[1].trial_id, {"recovered": False})])
    with open(tmp_path / "trials.jsonl", "a") as f:
        f.write('{"id": "' + plan[2].trial_id + '", "result": {"recov')  # a hard kill mid-write
    with TrialStore(tmp_path) as store:
        assert store.load() == {plan[0].trial_id: {"recovered": True}, plan[1].trial_id: {"recovered": False}}
        assert store.skipped_lines == 1
        store.append(by_id, [(plan[2].trial_id, {"recovered": True})])
        assert set(store.load()) == set(by_id) and store.skipped_lines == 1


def test_two_studies_cannot_share_a_store(tmp_path):
    with TrialStore(tmp_path):
        with pytest.raises(StoreBusyError):
            TrialStore(tmp_path).__enter__()


# ---------------------------------------------------------------- reports
def _png(path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 5000, path


def _csv_rows(path) -> int:
    with open(path, newline="") as f:
        return len(list(csv.DictReader(f)))


def _reproduce(report: str, study: str) -> None:
    assert "## Reproduce" in report and f"\nquad-study {study} --controller" in report
    assert "| numpy |" in report and "| git_commit |" in report


def test_the_roa_map_report(tmp_path, capsys):
    out = tmp_path / "map"
    code, summary, _ = run_cli(["roa", "--controller", "lqg,lqr", "--axis", "roll+pitch", "--angles", "0,40",
                                "--trials-per-point", "1", "--duration", "2", "--out", str(out)], capsys)  # fmt: skip
    assert code == 0 and summary["run"]["trials"] == 8
    report = (out / "report.md").read_text()
    assert ("| controller | estimator | estimator start | initial rate (rad/s) | largest recovered tilt (deg) |"
            in report)  # fmt: skip
    assert "| LQG | kalman | truth | 0 |" in report and "| LQR | truth | truth | 0 |" in report
    assert "| total tilt (deg) | LQG | LQR |" in report and "## Roll × pitch map" in report
    for png in ("success_vs_angle.png", "roa_map.png", "recovery_trajectory.png"):
        _png(out / png)
    assert "agree with the sweep's verdicts" in report
    assert _csv_rows(out / "results.csv") == 8
    _reproduce(report, "roa")
    assert json.loads((out / "summary.json").read_text())["limits"] == summary["limits"]
    for row in summary["limits"]:  # every share with its 95 % Wilson interval, in the JSON and the tables
        for e in row["curve"]:
            low, high = wilson_interval(e["recovered"], e["trials"])
            assert (e["ci95_low"], e["ci95_high"]) == (low, high)
            assert f"| {format_share(e['recovered'], e['trials'])} |" in report


def test_the_toss_drift_and_cost_reports(vehicle, tmp_path, capsys):
    code, toss, _ = run_cli(["toss", "--controller", "lqg", "--scales", "0,6", "--trials-per-point", "1",
                             "--duration", "3", "--out", str(tmp_path / "toss")], capsys)  # fmt: skip
    assert code == 0
    report = (tmp_path / "toss" / "report.md").read_text()
    assert "| controller | estimator | largest survived (× vehicle toss) | torque (N m) |" in report
    assert toss["limits"][0]["curve"][1]["torque_n_m"] == pytest.approx(6 * 0.05)
    _png(tmp_path / "toss" / "success_vs_toss.png")
    _png(tmp_path / "toss" / "toss_trajectory.png")
    _reproduce(report, "toss")
    e = toss["limits"][0]["curve"][1]
    assert (e["ci95_low"], e["ci95_high"]) == wilson_interval(e["survived"], e["trials"])
    assert f"| {format_share(e['survived'], e['trials'])} |" in report

    code, drift, _ = run_cli(["drift", "--duration", "3", "--trials", "1", "--every", "0.5",
                              "--out", str(tmp_path / "drift")], capsys)  # fmt: skip
    assert code == 0
    report = (tmp_path / "drift" / "report.md").read_text()
    assert "| controller | sensors | 1 s | 2 s | 3 s |" in report
    assert "| LQG | IMU + ultrasonic |" in report and "| LQG | IMU + ultrasonic + position sensor |" in report
    _png(tmp_path / "drift" / "drift_vs_time.png")
    assert _csv_rows(tmp_path / "drift" / "drift_trace.csv") == 2 * 6
    # the trace ends where the flight does
    without = next(r for r in drift["rows"] if not r["position_sensor"])
    alone = fly(FlightCase(controller="lqg", duration_s=3.0, seed=trial_seed(0, 0)), vehicle)
    assert without["final_drift_m_median"] == pytest.approx(alone.horizontal_drift_m, rel=1e-12)
    held = without["held_attitude_and_altitude_share"]
    assert (held["ci95_low"], held["ci95_high"]) == wilson_interval(without["held_attitude_and_altitude"], 1)
    assert format_share(without["held_attitude_and_altitude"], 1) in report

    code, cost, _ = run_cli(["cost", "--control-rates", "250,500", "--duration", "0.2", "--roll0", "10",
                             "--out", str(tmp_path / "cost")], capsys)  # fmt: skip
    assert code == 0
    report = (tmp_path / "cost" / "report.md").read_text()
    assert "| controller | largest rate kept (Hz) | first rate missed (Hz) |" in report
    for label in ("LQG", "SDRE, our CARE solver", "SDRE, scipy's CARE solver"):
        assert f"| {label} | 250 |" in report
    assert "75 n³" in report and "54,675 flops" in report
    _png(tmp_path / "cost" / "cost_vs_rate.png")
    assert {(r["controller"], r["control_rate_hz"]) for r in cost["rows"]} >= {("lqg", 250.0), ("sdre", 250.0),
                                                                               ("sdre-scipy", 250.0)}  # fmt: skip


# ---------------------------------------------------------------- bad arguments
@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["roa", "--controller", "lqg,pid"], "--controller"),
        (["roa", "--angles", "90:0:5"], "--angles"),
        (["roa", "--angles", "0:90:0"], "--angles"),
        (["roa", "--angles", "zero:90:5"], "--angles"),
        (["roa", "--angles", "0:200:50"], "--angles"),
        (["roa", "--rates", "1,,2"], "--rates"),
        (["roa", "--axis", "yaw"], "--axis"),
        (["roa", "--estimator", "truth"], "--estimator"),
        (["roa", "--estimator", "ukf"], "--estimator"),
        (["roa", "--rate", "300"], "--rate"),
        (["roa", "--dask", "tcp://127.0.0.1:8786", "--workers", "2"], "--workers"),
        (["roa", "--vehicle", "no-such-vehicle"], "vehicle"),
        (["toss", "--scales=-2:4:1"], "--scales"),
        (["drift", "--duration", "10", "--every", "20"], "--every"),
        (["cost", "--controller", "sdre-octave"], "--controller"),
        (["cost", "--control-rates", "0,500"], "--control-rates"),
    ],
)
def test_bad_arguments_are_named_and_nothing_is_written(args, option, tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert option in err and "error" in err
    assert not out.exists()


@pytest.mark.parametrize(
    "args", [["roa", "--trials-per-point", "0"], ["roa", "--workers", "0"], ["roa", "--seed", "-1"], ["fly"]]
)
def test_argparse_rejects_bad_counts(args, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert (args[-2] if len(args) > 1 else "invalid choice") in err


# ---------------------------------------------------------------- Ctrl-C never changes a stored result
SDRE_SWEEP = ["roa", "--controller", "sdre", "--angles", "0:60:5", "--trials-per-point", "1", "--duration", "2",
              "--workers", "1", "--no-progress"]  # fmt: skip


@pytest.mark.e2e
def test_every_ctrl_c_stops_an_sdre_study_and_only_finished_trials_are_kept(tmp_path, capsys):
    """SIGINT at varying points of an SDRE study flying in the study's own process (where Ctrl-C lands in numba).

    Each interrupt must stop the study with 130 (never swallowed by an SDRE fallback or a trial error), and
    every trial in the store must equal the clean run's: an interrupted trial is never stored.
    """
    started = time.perf_counter()
    code, _, _ = run_cli([*SDRE_SWEEP, "--out", str(tmp_path / "clean")], capsys)
    assert code == 0
    clean = {k: deterministic(v) for k, v in store_results(tmp_path / "clean").items()}
    assert len(clean) == 13
    trial_s = (time.perf_counter() - started) / len(clean)  # this host's pace: the interrupt lands inside a trial
    out = tmp_path / "interrupted"
    store = out / "trials.jsonl"
    cmd = [*console_script("quad-study"), *SDRE_SWEEP, "--out", str(out)]
    rng = np.random.default_rng(13)
    outcomes = []
    for attempt in range(4):  # bounded: each interrupt (a new process) lands at another point of another trial
        before = sum(1 for _ in store.open()) if store.exists() else 0
        if before >= len(clean) - 1:
            break
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + WAIT_S
            while time.monotonic() < deadline and proc.poll() is None:  # until this run has flown a trial
                if store.exists() and sum(1 for _ in store.open()) > before:
                    break
                time.sleep(0.005)
            time.sleep(rng.uniform(0.0, 0.8 * trial_s))  # a varying point of the next trial
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=WAIT_S)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
        outcomes.append(proc.returncode)
        assert proc.returncode == 130, f"attempt {attempt}: Ctrl-C did not stop the study (exit {proc.returncode}): {err}"
        assert "Traceback" not in err and "interrupted" in err
        stored = store_results(out)
        assert set(stored) <= set(clean)
        assert {k: deterministic(v) for k, v in stored.items()} == {k: clean[k] for k in stored}
    assert len(outcomes) >= 3


def test_the_help_builds_without_importing_any_study_or_the_flight_code():
    """``quad-study --help`` answers at once: the parser needs no study module, no flight code and no scipy.stats."""
    code = ("import sys; from autopilot.study import cli; cli.build_parser(); "
            "print(sorted(m for m in ('autopilot.study.ablate', 'autopilot.study.roa', 'autopilot.sitl.headless', "
            "'scipy.stats', 'numba') if m in sys.modules))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
