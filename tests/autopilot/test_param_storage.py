"""MAV_CMD_PREFLIGHT_STORAGE as PX4 takes it: read, write, reset to defaults (QGroundControl's reset), in-process."""

from __future__ import annotations

from autopilot.autopilot import AutopilotOptions
from tests.autopilot.flight import Flight, M


def test_preflight_storage_resets_reads_and_writes_the_parameters_as_px4(vehicle, tmp_path):
    path = tmp_path / "params.toml"
    f = Flight(vehicle, AutopilotOptions(position_sensor=True, params_file=path))
    f.run(2.1)
    f.set_param("MIS_TAKEOFF_ALT", 4.5)
    f.set_param("CAL_ACC0_XOFF", 0.2)

    def storage(action):
        acks, texts = f.command(M.MAV_CMD_PREFLIGHT_STORAGE, action)
        return acks[0].result, texts

    assert storage(3)[0] == M.MAV_RESULT_ACCEPTED  # the sensor calibrations only
    assert f.ap.params.get("CAL_ACC0_XOFF") == 0.0 and f.ap.params.get("MIS_TAKEOFF_ALT") == 4.5
    result, _ = storage(2)  # everything (QGroundControl's "Reset all to firmware's defaults")
    out = f.run(0.2)
    assert result == M.MAV_RESULT_ACCEPTED and f.ap.params.get("MIS_TAKEOFF_ALT") == 2.5
    assert "MIS_TAKEOFF_ALT = 2.5" in path.read_text()
    assert any(m.get_type() == "PARAM_VALUE" and m.param_id == "MIS_TAKEOFF_ALT" and m.param_value == 2.5
               for m in out)  # the ground stations hear the new value  # fmt: skip
    path.write_text(path.read_text().replace("MIS_TAKEOFF_ALT = 2.5", "MIS_TAKEOFF_ALT = 3.0"))
    assert storage(0)[0] == M.MAV_RESULT_ACCEPTED and f.ap.params.get("MIS_TAKEOFF_ALT") == 3.0  # read again
    result, texts = storage(7)
    assert result == M.MAV_RESULT_DENIED and any("param1 must be 0-4" in t for t in texts)
    acks, _ = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED
    result, texts = storage(2)
    assert result == M.MAV_RESULT_DENIED and any("not while armed" in t for t in texts)
    assert f.ap.params.get("MIS_TAKEOFF_ALT") == 3.0
    assert storage(1)[0] == M.MAV_RESULT_ACCEPTED  # writing is fine in flight
