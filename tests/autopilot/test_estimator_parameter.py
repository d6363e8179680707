"""The estimator's switches on the vehicle: ``KF_SWITCHES`` and ``quad-autopilot --estimator``.

The parameter is a bitmask over :data:`autopilot.estimation.options.SWITCHES`; a change rebuilds the
filter from the current estimate while disarmed, and values the vehicle cannot fly on are refused
with the reason (fixed gains cannot fuse a barometer; a switch without one it needs).
"""

from __future__ import annotations

import pytest

from autopilot.autopilot import AutopilotOptions
from autopilot.estimation.options import DEFAULT, PAPER, PRESETS, SWITCHES, from_bits, parse_estimator
from autopilot.wire._dialect import mavlink as M
from tests.autopilot.flight import Flight, texts_of

PAPER_SENSORS = dict(position_sensor=False, barometer=False)


def _param_set(f: Flight, name: str, value: int):
    import struct

    wire = struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return f.send(M.MAVLink_param_set_message(1, 1, name.encode(), wire, M.MAV_PARAM_TYPE_INT32))


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_bits_round_trip_every_preset(preset):
    assert from_bits(PRESETS[preset].bits()) == PRESETS[preset]
    assert PAPER.bits() == 0 and DEFAULT.bits() < 1 << len(SWITCHES)


def test_bits_beyond_the_switches_or_a_missing_need_are_named():
    with pytest.raises(ValueError, match="KF_SWITCHES: .*bits beyond"):
        from_bits(1 << len(SWITCHES))
    with pytest.raises(ValueError, match="KF_SWITCHES: time_varying: needs covariance"):
        from_bits(1)  # time_varying alone


def test_the_vehicle_flies_the_default_filter_unless_told(vehicle):
    f = Flight(vehicle)
    assert f.ap.params.get("KF_SWITCHES") == DEFAULT.bits()
    assert f.ap.onboard.estimator_options == DEFAULT


def test_the_paper_filter_by_option_and_by_parameter(vehicle):
    f = Flight(vehicle, AutopilotOptions(estimator="paper", **PAPER_SENSORS))
    assert f.ap.onboard.estimator_options == PAPER and f.ap.onboard.estimator.kind == "steady"
    f.run(0.1)
    replies = _param_set(f, "KF_SWITCHES", parse_estimator("paper+gyro_bias").bits()) + f.run(0.1)
    assert "Estimator switches: paper+gyro_bias" in texts_of(replies)
    assert f.ap.onboard.estimator_options == parse_estimator("paper+gyro_bias")
    assert f.ap.onboard.estimator.layout.n == 15  # the three gyro-bias states are in the filter now


def test_fixed_gains_with_a_barometer_are_refused_with_the_reason(vehicle):
    with pytest.raises(ValueError, match="estimator: paper's fixed gains cannot fuse the barometer"):
        Flight(vehicle, AutopilotOptions(estimator="paper", position_sensor=True, barometer=True))
    f = Flight(vehicle)  # barometer fitted
    replies = _param_set(f, "KF_SWITCHES", PAPER.bits()) + f.run(0.1)
    assert f.ap.params.get("KF_SWITCHES") == DEFAULT.bits()
    assert any("cannot fuse the barometer" in t for t in texts_of(replies)), texts_of(replies)
    assert any(m.get_type() == "PARAM_ERROR" or m.get_type() == "PARAM_VALUE" for m in replies)


def test_a_switch_without_what_it_needs_is_refused(vehicle):
    f = Flight(vehicle, AutopilotOptions(**PAPER_SENSORS))
    replies = _param_set(f, "KF_SWITCHES", 1) + f.run(0.1)  # time_varying without covariance
    assert f.ap.params.get("KF_SWITCHES") == DEFAULT.bits()
    assert any("needs covariance" in t for t in texts_of(replies)), texts_of(replies)


def test_a_stored_fixed_gain_value_meets_a_barometer(vehicle, tmp_path):
    """Stored by a flight on the paper's sensors, then started with a barometer: default used, announced."""
    params = tmp_path / "params.toml"
    Flight(vehicle, AutopilotOptions(estimator="paper", params_file=params, **PAPER_SENSORS)).ap.stored_params.save(print)
    f = Flight(vehicle, AutopilotOptions(params_file=params, params_skip_bad=True, barometer=True))
    assert f.ap.onboard.estimator_options == DEFAULT
    texts = texts_of(f.run(0.5))
    assert any("KF_SWITCHES skipped" in t and "cannot fuse the barometer" in t for t in texts), texts
