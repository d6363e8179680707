"""Every option of every command-line tool, given a bad value: one line naming it, exit 2, never a traceback.

The tools run in this process (their ``main(argv)``): a traceback would be an
exception escaping ``main``.  Each case is a value a user can type: negative,
zero, NaN, inf, huge, not a number, a missing, unwritable or unreadable path,
a directory where a file is expected, a malformed URL.
"""

from __future__ import annotations

import os
import stat

import pytest

from autopilot.sitl.cli import quad_autopilot_main, quad_sim_main
from autopilot.study.cli import main as quad_study_main
from groundstation.cli import quad_mission_main
from groundstation.sitl import main as quad_sitl_main
from groundstation.tui.app import main as quad_gcs_main

MAINS = {"quad-sim": quad_sim_main, "quad-autopilot": quad_autopilot_main, "quad-study": quad_study_main,
         "quad-gcs": quad_gcs_main, "quad-sitl": quad_sitl_main, "quad-mission": quad_mission_main}  # fmt: skip

#: A quad-autopilot that would start anyway stops at once (the test then fails on its exit status, not a hang).
AP_QUICK = ["--duration", "0.01", "--speedup", "max", "--mavlink", "udpout:127.0.0.1:9"]

NUMBERS = ["-1", "0", "nan", "inf", "1e400", "abc"]


def _cases():
    c = []

    def add(tool, argv, option, bad=NUMBERS):
        for value in bad:
            c.append((tool, [a.replace("{}", value) for a in argv], option.replace("{value}", value)))

    # quad-sim
    for opt in ("--roll0", "--pitch0", "--yaw0", "--wind"):
        add("quad-sim", ["fly", opt, "{}"], opt, ["nan", "inf", "-inf", "abc", "1e400"])
    add("quad-sim", ["fly", "--rates0", "{}"], "--rates0", ["1,2", "1,2,nan", "a,b,c", "1,2,inf"])
    for opt in ("--alt0", "--duration", "--rate", "--plant-rate"):
        add("quad-sim", ["fly", opt, "{}"], opt)
    add("quad-sim", ["fly", "--rate", "300"], "--rate", ["x"])
    add("quad-sim", ["fly", "--alt0", "0.1"], "--alt0", ["x"])
    add("quad-sim", ["fly", "--tosses", "{}"], "--tosses", ["-1", "nan", "inf", "abc"])
    add("quad-sim", ["fly", "--seed", "{}"], "--seed", ["-1", "1.5", "abc"])
    add("quad-sim", ["fly", "--controller", "{}"], "--controller", ["pid"])
    add("quad-sim", ["fly", "--estimator", "{}"], "--estimator", ["ukf"])
    for sub in ("fly", "trim"):
        add("quad-sim", [sub, "--vehicle", "{}"], "vehicle", ["no-such-vehicle", "{ro}", "{missing}/v.toml", "{file}"])
    add("quad-sim", ["fly", "--log", "{}"], "--log", ["{missing}/log.csv", "{dir}", "{ro}/log.csv", ""])
    add("quad-sim", ["fly", "--estimator-start", "{}"], "--estimator-start",
        ["", "guess", "error:", "error:roll=1", "error:roll_deg=x", "error:roll_deg=nan", "error:gyro_bias=no"])
    add("quad-sim", ["fly", "--tolerance-deg", "{}"], "--tolerance-deg")
    # quad-autopilot
    for opt in ("--rate", "--plant-rate", "--duration"):
        add("quad-autopilot", [opt, "{}", *AP_QUICK], opt)
    add("quad-autopilot", ["--rate", "300", *AP_QUICK], "--rate", ["x"])
    add("quad-autopilot", ["--controller", "{}"], "--controller", ["lqr"])
    add("quad-autopilot", ["--estimator", "{}"], "--estimator", ["truth", "ukf", "paper+nope", "default-"])
    add("quad-autopilot", ["--estimator", "{}", *AP_QUICK], "--estimator", ["paper", "default-time_varying"])
    add("quad-autopilot", ["--sysid", "{}"], "--sysid", ["0", "255", "-1", "abc", "1e3"])
    add("quad-autopilot", ["--instance", "{}"], "--instance", ["-1", "abc", "1.5"])
    add("quad-autopilot", ["--sysid", "250", "--instance", "10", *AP_QUICK], "--instance", ["x"])
    add("quad-autopilot", ["--speedup", "{}"], "--speedup", ["0", "-1", "nan", "inf", "abc"])
    add("quad-autopilot", ["--mavlink", "{}", "--duration", "0.01"], "--mavlink",
        ["udpx:1.2.3.4:5", "udpout:127.0.0.1:99999", "udpout:127.0.0.1", "tcp:x", "udpout::5", "udpin:256.1.1.1:5"])
    add("quad-autopilot", ["--params", "{}", *AP_QUICK], "--params", ["{dir}", "{file_bad}", "{missing}/p.params"])
    add("quad-autopilot", ["--log-dir", "{}", *AP_QUICK], "--log-dir", ["{file}", "{file}/sub", "{ro}/sub"])
    add("quad-autopilot", ["--home", "{}"], "--home", ["1,2", "91,0,0", "0,181,0", "nan,0,0", "a,b,c", "0,0,inf"])
    add("quad-autopilot", ["--radio-loss", "{}"], "--radio-loss", ["-0.1", "1", "nan", "abc"])
    add("quad-autopilot", ["--radio-latency", "{}"], "--radio-latency", ["-1", "nan", "inf", "abc"])
    add("quad-autopilot", ["--radio-baud", "{}"], "--radio-baud", ["-1", "abc", "1.5"])
    add("quad-autopilot", ["--identity", "{}"], "--identity", ["ardupilot"])
    add("quad-autopilot", ["--signing-key", "{}", *AP_QUICK], "--signing-key",
        ["{missing}/k", "{dir}", "{file_bad}", "{unreadable}"])
    add("quad-autopilot", ["--fault", "{}", *AP_QUICK], "--fault",
        ["X", "SIM_SONAR_FAIL=1", "SIM_SONAR_FAIL=1@-1", "SIM_SONAR_FAIL=x@1", "NO_SUCH=1@1", "SIM_SONAR_FAIL=1@nan"])
    add("quad-autopilot", ["--seed", "{}"], "--seed", ["-1", "abc", "1.5"])
    add("quad-autopilot", ["--vehicle", "{}"], "vehicle", ["no-such-vehicle", "{dir}"])
    # quad-study (every study's options)
    for study in ("roa", "toss", "drift", "cost"):
        add("quad-study", [study, "--seed", "{}"], "--seed", ["-1", "abc"])
        add("quad-study", [study, "--workers", "{}"], "--workers", ["0", "-1", "abc"])
        add("quad-study", [study, "--duration", "{}"], "--duration")
        add("quad-study", [study, "--alt0", "{}"], "--alt0")
        add("quad-study", [study, "--controller", "{}"], "--controller", ["pid", ""])
        add("quad-study", [study, "--out", "{}"], "--out", ["{file}", "{file}/sub", "{ro}/sub"])
        add("quad-study", [study, "--vehicle", "{}"], "vehicle", ["no-such-vehicle"])
        add("quad-study", [study, "--estimator", "{}"], "--estimator", ["ukf"])
        add("quad-study", [study, "--dask", "{}", "--workers", "2"], "--workers", ["tcp://127.0.0.1:1"])
    for study in ("roa", "toss", "drift"):
        add("quad-study", [study, "--rate", "{}"], "--rate")
        add("quad-study", [study, "--plant-rate", "{}"], "--plant-rate")
    for study in ("roa", "toss", "cost"):
        add("quad-study", [study, "--trials-per-point", "{}"], "--trials-per-point", ["0", "-1", "abc"])
    add("quad-study", ["roa", "--angles", "{}"], "--angles", ["nan", "0:90:0", "90:0:5", "a:b:c", "0:1e9:1e-3", "1,,2"])
    add("quad-study", ["roa", "--rates", "{}"], "--rates", ["inf", "x"])
    add("quad-study", ["roa", "--axis", "{}"], "--axis", ["yaw"])
    for study in ("roa", "ablate"):
        add("quad-study", [study, "--estimator-start", "{}"], "--estimator-start",
            ["guess", "error:roll=1", "truth,,truth", "error:alt_m=inf"])
        for opt in ("--tolerance-deg", "--yaw-tolerance-deg", "--altitude-tolerance-m"):
            add("quad-study", [study, opt, "{}"], opt)
        add("quad-study", [study, "--tolerance-deg", "{}"], "--tolerance-deg", ["181"])
    add("quad-study", ["roa", "--axis", "tilt", "--angles", "{}"], "--angles", ["0,95", "-10"])
    add("quad-study", ["toss", "--scales", "{}"], "--scales", ["-2:4:1", "nan", "x"])
    add("quad-study", ["toss", "--tosses-per-trial", "{}"], "--tosses-per-trial", ["0", "abc"])
    add("quad-study", ["drift", "--trials", "{}"], "--trials", ["0", "abc"])
    add("quad-study", ["drift", "--every", "{}"], "--every")
    add("quad-study", ["cost", "--control-rates", "{}"], "--control-rates", ["0,500", "-1", "nan", "x"])
    add("quad-study", ["cost", "--roll0", "{}"], "--roll0", ["nan", "inf", "abc", "200"])
    # quad-gcs
    add("quad-gcs", ["--connect", "{}"], "--connect", ["udpin:1.2.3.4", "udpin:0.0.0.0:99999", "nonsense", "", "udpin:256.1.1.1:5", "tcp:127.0.0.1:0"])
    add("quad-gcs", ["--sysid", "{}"], "--sysid", ["0", "256", "-1", "abc"])
    add("quad-gcs", ["--signing-key", "{}"], "--signing-key", ["{missing}/k", "{dir}", "{file_bad}", "{unreadable}"])
    # quad-sitl (its own options; the autopilot's are quad-autopilot's, above)
    add("quad-sitl", ["--gcs-port", "{}"], "--gcs-port", ["-1", "65536", "abc"])
    add("quad-sitl", ["--autopilot-log", "{}"], "--autopilot-log", ["{missing}/a.log", "{dir}"])
    add("quad-sitl", ["--signing-key", "{}"], "--signing-key", ["{missing}/k", "{dir}", "{file_bad}"])
    # quad-mission
    for sub in ("run", "upload", "download", "clear"):
        file = ["{mission}"] if sub != "clear" else []
        if sub == "download":
            file = ["{tmp}/out.plan"]
        add("quad-mission", [sub, *file, "--connect", "{}"], "--connect", ["udpx:1.2.3.4:5", "udpin:0.0.0.0:0x", "", "udpin:300.0.0.1:5"])
        add("quad-mission", [sub, *file, "--connect-timeout", "{}"], "--connect-timeout")
        add("quad-mission", [sub, *file, "--sysid", "{}"], "--sysid", ["0", "256", "abc"])
        add("quad-mission", [sub, *file, "--own-sysid", "{}"], "--own-sysid", ["0", "256", "abc"])
        add("quad-mission", [sub, *file, "--signing-key", "{}"], "--signing-key", ["{missing}/k", "{dir}"])
    add("quad-mission", ["run", "{mission}", "--timeout", "{}"], "--timeout")
    for sub in ("run", "upload", "validate"):
        add("quad-mission", [sub, "{}"], "{value}", ["{missing}/m.plan", "{dir}", "{file_bad}", "{unreadable}"])
    add("quad-mission", ["download", "{}"], "{value}", ["{missing}/m.plan", "{dir}", "{ro}/m.plan"])
    return c


CASES = _cases()


@pytest.fixture
def paths(tmp_path):
    """The placeholders' paths: a missing directory, a plain file, a directory, read-only and unreadable ones."""
    (tmp_path / "dir").mkdir()
    (tmp_path / "file").write_text("not what the option wants\n")
    (tmp_path / "file_bad").write_text("not what the option wants\n")
    ro = tmp_path / "ro"
    ro.mkdir()
    unreadable = tmp_path / "unreadable"
    unreadable.write_text("secret")
    mission = tmp_path / "m.waypoints"
    mission.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.3977\t8.5456\t488\t1\n"
                       "1\t0\t3\t16\t0\t0\t0\t0\t47.3978\t8.5456\t10\t1\n")  # fmt: skip
    out = {"{tmp}": str(tmp_path), "{missing}": str(tmp_path / "missing"), "{file}": str(tmp_path / "file"),
           "{file_bad}": str(tmp_path / "file_bad"), "{dir}": str(tmp_path / "dir"), "{ro}": str(ro),
           "{unreadable}": str(unreadable), "{mission}": str(mission)}  # fmt: skip
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
    unreadable.chmod(0)
    yield out
    ro.chmod(stat.S_IRWXU)
    unreadable.chmod(stat.S_IRWXU)


def _fill(argv, paths):
    out = []
    for a in argv:
        for key, value in paths.items():
            a = a.replace(key, value)
        out.append(a)
    return out


ROOT = os.geteuid() == 0


@pytest.mark.parametrize(("tool", "argv", "option"), CASES, ids=[f"{t} {' '.join(a)}" for t, a, _ in CASES])
def test_a_bad_value_is_one_line_naming_the_option_and_exit_2(tool, argv, option, paths, capsys, monkeypatch):
    def no_ui(self, *args, **kwargs):
        raise AssertionError("the full-screen UI opened on a bad value")

    monkeypatch.setattr("groundstation.tui.app.GcsApp.run", no_ui)
    if ROOT and any(p in " ".join(argv) for p in ("{ro}", "{unreadable}")):
        pytest.skip("root may write a read-only directory and read an unreadable file")
    argv = _fill(argv, paths)
    option = _fill([option], paths)[0]  # a positional FILE is named by its path
    try:
        code = MAINS[tool](argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, f"exit {code}: {err}"
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith(f"{tool}: note:")]
    assert len(lines) == 1, err
    assert option in lines[0] and "error" in lines[0], err


def test_a_reader_that_leaves_early_is_no_traceback():
    """``quad-sim fly ... | head -1``: the pipe closes under the report; exit 1, no traceback."""
    import subprocess
    import sys

    from tests.processes import console_script

    proc = subprocess.Popen(console_script("quad-sim") + ["fly", "--duration", "0.5"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)  # fmt: skip
    proc.stdout.close()  # the reader leaves before the report is written: every write meets a closed pipe
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 1 and "Traceback" not in err, (sys.executable, err)


@pytest.mark.parametrize("argv", [["--fault", "NO_SUCH=1@1"], ["--estimator", "paper"], ["--params", "{file_bad}"]],
                         ids=["fault", "estimator", "params"])  # fmt: skip
def test_a_bad_option_on_a_cold_compile_cache_is_still_one_line(argv, paths, tmp_path):
    """The options are checked before anything compiles: no "compiling flight code" line before the error."""
    import subprocess

    from tests.processes import console_script

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty-cache"))
    proc = subprocess.run(console_script("quad-autopilot") + _fill(argv, paths) + AP_QUICK, env=env,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "error" in lines[0], proc.stderr
