"""The telemetry snapshot gathers a costly part only for the messages that read it, and every message still reads fresh values."""

from __future__ import annotations

import dataclasses

import pytest

from autopilot.autopilot import AutopilotOptions
from autopilot.mavlink.telemetry import BUILDERS, PARTS, build
from autopilot.wire._dialect import mavlink as M
from tests.autopilot.flight import Flight


class _Poison:
    """Any use of it raises: a builder that reads a part it does not declare fails loudly."""

    def _fail(self, *args, **kwargs):
        raise AssertionError("a builder read a snapshot part it does not declare in telemetry.PARTS")

    __getattr__ = __float__ = __int__ = __index__ = __bool__ = __iter__ = __len__ = __getitem__ = _fail
    __add__ = __radd__ = __sub__ = __rsub__ = __mul__ = __rmul__ = __truediv__ = __and__ = __rand__ = _fail
    __lt__ = __gt__ = __le__ = __ge__ = __format__ = _fail


@pytest.fixture(scope="module")
def flying():
    f = Flight(__import__("sim.params", fromlist=["load_vehicle"]).load_vehicle("default"),
               AutopilotOptions(position_sensor=True))  # fmt: skip
    f.take_off()
    return f


def _frames(msgs, mav):
    return [m.pack(mav) for m in msgs]


def test_every_builder_reads_only_the_parts_telemetry_declares_for_it(flying):
    telemetry = flying.ap.telemetry
    full = telemetry.snapshot()
    loop = flying.ap.loop_figures()
    fields = {name: tuple(telemetry._gather(name, loop)) for name in PARTS}
    mav = M.MAVLink(None, 1, 1)
    for msg_id in BUILDERS:
        others = {f: _Poison() for name, readers in PARTS.items() if msg_id not in readers for f in fields[name]}
        poisoned = dataclasses.replace(full, **others)
        assert _frames(build(msg_id, poisoned), mav) == _frames(build(msg_id, full), mav), msg_id


def test_a_snapshot_for_a_message_gathers_its_parts_now_and_carries_the_others(flying):
    telemetry, ap = flying.ap.telemetry, flying.ap
    for msg_id in (M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT, M.MAVLINK_MSG_ID_GPS_RAW_INT):
        ap.protocol.streams.set_interval(msg_id, -1)  # nothing gathers these parts meanwhile
    fresh = telemetry.snapshot()  # every part gathered now
    flying.run(1.0)  # the counters rotate, the health bits and the truth move on
    later = telemetry.snapshot([M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_SIM_STATE])
    now = telemetry.snapshot()
    assert later.time_s == now.time_s == ap.time_s > fresh.time_s
    assert (later.sensors_health, later.sensors_present) == (now.sensors_health, now.sensors_present)
    assert (later.truth_position_m == now.truth_position_m).all()
    assert not (later.truth_position_m == fresh.truth_position_m).all()
    # NAMED_VALUE_FLOAT's and GPS_RAW_INT's parts are not due: carried from the snapshot gathered a second ago
    assert later.extra_values == fresh.extra_values != now.extra_values
    assert later.gps is fresh.gps and now.gps is not fresh.gps
    for msg_id in (M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT, M.MAVLINK_MSG_ID_GPS_RAW_INT):
        ap.protocol.streams.set_interval(msg_id, 0)
