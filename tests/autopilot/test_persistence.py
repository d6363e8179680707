"""Parameters persist per instance, as PX4 SITL's parameters.bson and ArduPilot SITL's eeprom.bin do."""

from __future__ import annotations

import os

import pytest

from autopilot.sitl.state_dir import default_state_dir, instance_params_path
from autopilot.autopilot import AutopilotOptions
from autopilot.sitl.simulated_vehicle import SimulatedVehicle, SimulatorOptions
from tests.autopilot.test_autopilot_e2e import AutopilotProcess, param_name


def test_state_dir_follows_xdg_and_never_the_real_home_in_tests(tmp_path):
    assert default_state_dir({"XDG_STATE_HOME": "/s", "HOME": "/h"}) == default_state_dir({"XDG_STATE_HOME": "/s"})
    assert str(default_state_dir({"XDG_STATE_HOME": "/s"})) == "/s/quadpilot"
    assert str(default_state_dir({"XDG_STATE_HOME": "relative", "HOME": "/h"})) == "/h/.local/state/quadpilot"
    assert instance_params_path(tmp_path, 2) == tmp_path / "instance-2" / "params.toml"
    with pytest.raises(ValueError, match="instance"):
        instance_params_path(tmp_path, -1)
    # tests/conftest.py points every process of the suite at a temporary state directory
    assert not str(default_state_dir()).startswith(os.path.expanduser("~/"))


def test_scheduled_faults_are_not_stored_and_bad_stored_entries_are_skipped(vehicle, tmp_path):
    path = tmp_path / "instance-0" / "params.toml"
    sim = SimulatedVehicle(vehicle, AutopilotOptions(params_file=path),
                           simulator=SimulatorOptions(faults=((0.0, "SIM_SONAR_FAIL", 1.0),)))
    ap = sim.autopilot
    ap.params.set("MIS_TAKEOFF_ALT", 4.0)
    sim.step()  # the fault fires: in effect, but not a setting to keep
    assert ap.params.get("SIM_SONAR_FAIL") == 1
    text = path.read_text()
    assert "MIS_TAKEOFF_ALT = 4.0" in text and "SIM_SONAR_FAIL = 0" in text
    # an upgrade may rename or re-range a parameter: the stored file's bad entries are skipped, not fatal
    path.write_text(text + "NO_LONGER_EXISTS = 1\n")
    again = SimulatedVehicle(vehicle, AutopilotOptions(params_file=path, params_skip_bad=True)).autopilot
    assert again.params.get("MIS_TAKEOFF_ALT") == 4.0
    wiped = SimulatedVehicle(vehicle, AutopilotOptions(params_file=path, wipe_params=True)).autopilot
    assert wiped.params.get("MIS_TAKEOFF_ALT") == 2.5 and "MIS_TAKEOFF_ALT = 2.5" in path.read_text()


def _read(ap: AutopilotProcess, name: str) -> float:
    ap.connect()
    ap.gcs.mav.param_request_read_send(1, 1, name.encode(), -1)
    return ap.gcs.wait("PARAM_VALUE", lambda m: param_name(m) == name, 10).param_value


@pytest.mark.e2e  # real processes (see pyproject's markers)
def test_a_parameter_set_over_mavlink_survives_a_restart_and_wipe_params_resets_it(tmp_path):
    """Real processes, one state directory: set, stop, start again, read; then --wipe-params."""
    first = AutopilotProcess(tmp_path, speedup=1, log_dir=False)
    try:
        first.connect()
        echo = first.gcs.set_param("MIS_TAKEOFF_ALT", 4.5)
        assert echo.param_value == pytest.approx(4.5)
    finally:
        first.stop()
    stored = instance_params_path(tmp_path / "state", 0)
    assert "MIS_TAKEOFF_ALT = 4.5" in stored.read_text()
    second = AutopilotProcess(tmp_path, speedup=1, log_dir=False)
    try:
        assert _read(second, "MIS_TAKEOFF_ALT") == pytest.approx(4.5)
    finally:
        second.stop()
    third = AutopilotProcess(tmp_path, "--wipe-params", speedup=1, log_dir=False)
    try:
        assert _read(third, "MIS_TAKEOFF_ALT") == pytest.approx(2.5)
    finally:
        third.stop()
    assert "MIS_TAKEOFF_ALT = 2.5" in stored.read_text()
