"""Plotting a flight from its logs: ``quad-log plot`` on the flight log, pymavlink's mavgraph.py on the tlog."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from autopilot.sitl.flight_log import FlightLog
from autopilot.sitl.log_plot import PANELS, main, plot, read_log
from autopilot.autopilot import AutopilotOptions
from tests.autopilot.flight import Flight
from tests.processes import venv_script

TLOG = Path(__file__).resolve().parents[1] / "groundstation" / "tui_data" / "flight.tlog"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def flight_log(vehicle, tmp_path_factory) -> Path:
    """The flight log of a take-off (Parquet, merged on close)."""
    path = tmp_path_factory.mktemp("plot") / "takeoff.parquet"
    f = Flight(vehicle, AutopilotOptions(position_sensor=True))
    log = FlightLog(path, origin_m=f.ap.protocol.origin_m)
    step = f.sim.step

    def logged(link_now_s=None):
        out = step(link_now_s)
        log.write(f.sim)
        return out

    f.sim.step = logged
    f.take_off()
    log.close()
    return path


def test_quad_log_plot_writes_a_png_with_every_panel(flight_log, tmp_path):
    out = tmp_path / "flight.png"
    assert main(["plot", str(flight_log), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == PNG_MAGIC and out.stat().st_size > 20_000
    fig = plot(read_log(flight_log))
    titles = [ax.get_title(loc="left") for ax in fig.axes]
    assert titles == list(PANELS)
    altitude = fig.axes[0]
    labels = [line.get_label() for line in altitude.get_lines()]
    assert labels == ["truth", "estimate", "setpoint"]
    assert max(altitude.get_lines()[0].get_ydata()) > 1.5  # altitude up: the take-off climbs
    assert len(fig.axes[4].get_lines()) == 4  # the four rotors


def test_quad_log_plot_refuses_a_missing_or_foreign_file_in_one_line(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nope.parquet")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "does not exist" in err
    bogus = tmp_path / "bogus.csv"
    bogus.write_text("a,b\n1,2\n")
    assert main(["plot", str(bogus)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no column time_s" in err


@pytest.mark.e2e
def test_mavgraph_from_the_pinned_pymavlink_plots_a_tlog(tmp_path):
    """pymavlink's own grapher works with the matplotlib the pins allow (it calls Axes.plot_date)."""
    out = tmp_path / "graph.png"
    proc = subprocess.run([*venv_script("mavgraph.py"), "--output", str(out), str(TLOG), "LOCAL_POSITION_NED.z",
                           "ATTITUDE.roll"], env=dict(os.environ, MPLBACKEND="Agg"), capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert out.read_bytes()[:8] == PNG_MAGIC
    assert "Traceback" not in proc.stderr


@pytest.mark.e2e
def test_quad_log_is_a_console_script():
    script = Path(sys.executable).with_name("quad-log")
    if not script.exists():
        pytest.skip("quad-log not installed next to the interpreter (pip install -e .)")
    proc = subprocess.run([str(script), "plot", "--help"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "--out" in proc.stdout
