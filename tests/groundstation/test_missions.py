"""Tests for groundstation.missions: QGC WPL 110, QGroundControl .plan, MISSION_ITEM_INT."""

from __future__ import annotations

import copy
import json
import math
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from groundstation import missions as ms
from groundstation.cli import quad_mission_main
from groundstation.missions import (
    Home,
    Mission,
    MissionFileError,
    MissionItem,
    format_plan,
    format_wpl,
    from_mission_item_int,
    global_to_local,
    local_to_global,
    mavlink,
    parse_plan,
    parse_wpl,
    read_mission,
    to_mission_item_int,
    validate,
    write_mission,
)

NAN = math.nan


def wp(lat, lon, alt, hold=0.0, radius=2.0, yaw=NAN, frame=3):
    return MissionItem(16, frame, hold, radius, 0.0, yaw, lat, lon, alt)


HOME = Home(47.3977419, 8.545594, 487.989)
MISSION = Mission(
    (
        MissionItem(22, 3, 0.0, 0.0, 0.0, NAN, 47.3977419, 8.545594, 20.0),
        MissionItem(178, 2, 1.0, 5.0, -1.0, 0.0, 0.0, 0.0, 0.0),
        wp(47.3985099, 8.5451002, 30.0, hold=5.0, radius=NAN),
        MissionItem(19, 3, 10.0, 0.0, 0.0, 1.0, 47.399, 8.546, 30.0, autocontinue=False),
        MissionItem(16, 1, NAN, NAN, 0.0, 90.0, 10.5, -3.25, -15.0),
        MissionItem(21, 3, 0.0, 0.0, 0.0, NAN, 47.3977419, 8.545594, 0.0),
        MissionItem(20, 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    ),
    HOME,
)


def same(a: float, b: float, tol: float = 0.0) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= tol


# --------------------------------------------------------------------------
# Data model
# --------------------------------------------------------------------------


def test_equality_treats_nan_as_equal_and_hashes():
    a = MissionItem(16, 3, NAN, 0, 0, NAN, 1, 2, 3)
    b = MissionItem(16, 3, float("nan"), 0.0, 0.0, float("nan"), 1.0, 2.0, 3.0)
    assert a == b and hash(a) == hash(b)
    assert a != MissionItem(16, 3, 0, 0, 0, NAN, 1, 2, 3)
    assert Mission((a,), HOME) == Mission([b], HOME)
    assert isinstance(Mission([a]).items, tuple)


def test_constructor_rejects_wrong_types():
    with pytest.raises(TypeError):
        MissionItem(16.5, 3, 0, 0, 0, 0, 0, 0, 0)
    with pytest.raises(TypeError):
        MissionItem(16, 3, "1", 0, 0, 0, 0, 0, 0)
    with pytest.raises(TypeError):
        Mission(("not an item",))


def test_sample_mission_is_valid():
    assert validate(MISSION) == []


def test_validate_reports_index_and_field():
    bad = Mission((wp(47, 8, 10), wp(95, 8, 10, hold=-1)), Home(100, 0, 0))
    problems = validate(bad)
    got = {(p.index, p.field) for p in problems}
    assert got == {(None, "latitude_deg"), (1, "x"), (1, "param1")}
    assert any("item 1: x:" in str(p) for p in problems)


def test_validate_mission_frame_only_for_non_positional():
    assert validate(Mission((MissionItem(16, 2, 0, 0, 0, 0, 47, 8, 10),)))[0].field == "frame"
    assert validate(Mission((MissionItem(20, 2, 0, 0, 0, 0, 0, 0, 0),))) == []
    # Mission Planner writes DO_ items and RTL in the mission's global frame
    assert validate(Mission((MissionItem(178, 3, 1, 5, -1, 0, 0, 0, 0),))) == []


def test_camera_gimbal_and_delay_items_as_mavsdk_writes_them_are_valid_and_round_trip(tmp_path):
    """The items MAVSDK's mission plugin adds for a camera action, a gimbal angle and a loiter time (the vehicle's)."""
    items = (
        wp(47.3985099, 8.5451002, 10.0),
        MissionItem(1001, 2, -2, -2, -1, -1, 0, 0, 0),  # DO_GIMBAL_MANAGER_CONFIGURE
        MissionItem(1000, 2, 20.0, 60.0, NAN, NAN, 12, 0, 0),  # DO_GIMBAL_MANAGER_PITCHYAW (x: flags)
        MissionItem(93, 2, 2.0, -1, -1, -1, 0, 0, 0),  # NAV_DELAY 2 s
        MissionItem(2000, 2, 0, 0, 1, 0, 0, 0, 0),  # IMAGE_START_CAPTURE, one photo
        MissionItem(2500, 2, 0, 0, NAN, NAN, 0, 0, 0),  # VIDEO_START_CAPTURE
    )
    mission = Mission(items, HOME)
    assert validate(mission) == []
    for name in ("m.plan", "m.waypoints"):
        write_mission(mission, tmp_path / name)
        assert read_mission(tmp_path / name).items == items
    bad = validate(Mission((MissionItem(93, 2, -1, 12, 0, 0, 0, 0, 0),)))  # a delay until 12:00: not flown
    assert [(p.index, p.field) for p in bad] == [(0, "param1")]


def test_do_jump_as_mavproxys_wp_loop_writes_it_is_valid_and_its_numbers_are_checked():
    loop = MissionItem(177, 2, 1, -1, 0, 0, 0, 0, 0)  # back to item 1 for ever (MAVProxy's `wp loop`)
    assert validate(Mission((wp(47.39, 8.54, 10.0), wp(47.391, 8.54, 10.0), loop))) == []
    bad = validate(Mission((MissionItem(177, 2, 0.5, -2, 0, 0, 0, 0, 0),)))
    assert [(p.field, "must be" in p.message) for p in bad] == [("param1", True), ("param2", True)]


def test_validate_local_range_fits_int32():
    assert validate(Mission((MissionItem(16, 1, 0, 0, 0, 0, 214_000.0, 0, -10),))) == []
    assert validate(Mission((MissionItem(16, 1, 0, 0, 0, 0, 215_000.0, 0, -10),)))[0].field == "x"


# --------------------------------------------------------------------------
# Round trips
# --------------------------------------------------------------------------


def test_wpl_round_trip_with_nan_and_home(tmp_path):
    path = tmp_path / "m.waypoints"
    write_mission(MISSION, path)
    text = path.read_text()
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110"
    assert lines[1] == "\t".join("0 1 0 16 0.0 0.0 0.0 0.0 47.3977419 8.545594 487.989 1".split())
    assert all(len(line.split("\t")) == 12 for line in lines[1:])
    assert "NaN" in text
    back = read_mission(path)
    assert back == MISSION
    assert math.isnan(back.items[0].param4)


def test_plan_round_trip_with_nan_and_home(tmp_path):
    path = tmp_path / "m.plan"
    write_mission(MISSION, path)
    doc = json.loads(path.read_text())
    assert doc["fileType"] == "Plan" and doc["version"] == 1
    assert doc["mission"]["version"] == 2
    assert doc["mission"]["plannedHomePosition"] == [47.3977419, 8.545594, 487.989]
    assert doc["mission"]["items"][0]["params"][3] is None
    assert [it["doJumpId"] for it in doc["mission"]["items"]] == list(range(1, len(MISSION.items) + 1))
    assert read_mission(path) == MISSION


def test_round_trip_without_home():
    m = Mission(MISSION.items, None)
    assert parse_wpl(format_wpl(m)) == m
    assert parse_plan(format_plan(m)) == m
    assert format_wpl(m).splitlines()[1].split("\t")[8:11] == ["0.0", "0.0", "0.0"]


def test_empty_mission_round_trips():
    m = Mission((), HOME)
    assert parse_wpl(format_wpl(m)) == m
    assert parse_plan(format_plan(m)) == m


def test_given_home_overrides_mission_home(tmp_path):
    other = Home(-35.363262, 149.165237, 584.09)
    path = tmp_path / "m.txt"
    write_mission(MISSION, path, home=other)
    assert read_mission(path).home == other
    assert parse_plan(format_plan(MISSION, other)).home == other


def test_wpl_floats_are_positional_and_exact():
    m = Mission((wp(1e-7, -1e-5, 12345.678901234567),), HOME)
    text = format_wpl(m)
    assert "e-" not in text and "E" not in text
    assert "0.0000001" in text
    assert parse_wpl(text) == m


def test_format_selection(tmp_path):
    write_mission(MISSION, tmp_path / "a.mission", format="plan")
    assert read_mission(tmp_path / "a.mission") == MISSION  # detected by content
    write_mission(MISSION, tmp_path / "b.dat", format="wpl")
    assert read_mission(tmp_path / "b.dat") == MISSION
    with pytest.raises(ValueError, match="suffix"):
        write_mission(MISSION, tmp_path / "c.json")
    with pytest.raises(ValueError, match="format"):
        write_mission(MISSION, tmp_path / "c.plan", format="kml")


def test_write_refuses_invalid_mission(tmp_path):
    bad = Mission((wp(47, 8, 10, hold=-3),), HOME)
    with pytest.raises(ValueError, match="param1"):
        write_mission(bad, tmp_path / "bad.plan")
    assert not (tmp_path / "bad.plan").exists()


# --------------------------------------------------------------------------
# Files written by other tools
# --------------------------------------------------------------------------

# Laid out as QGroundControl writes a plan: keys sorted, 4-space indent, the
# display-only AMSLAltAboveTerrain/Altitude/AltitudeMode keys on items, null
# for NaN (yaw), non-positional items in frame 2, doJumpId from 1.
QGC_PLAN = """{
    "fileType": "Plan",
    "geoFence": {
        "circles": [
        ],
        "polygons": [
        ],
        "version": 2
    },
    "groundStation": "QGroundControl",
    "mission": {
        "cruiseSpeed": 15,
        "firmwareType": 12,
        "globalPlanAltitudeMode": 1,
        "hoverSpeed": 5,
        "items": [
            {
                "AMSLAltAboveTerrain": null,
                "Altitude": 50,
                "AltitudeMode": 1,
                "autoContinue": true,
                "command": 22,
                "doJumpId": 1,
                "frame": 3,
                "params": [
                    15,
                    0,
                    0,
                    null,
                    47.3985099,
                    8.5451002,
                    50
                ],
                "type": "SimpleItem"
            },
            {
                "autoContinue": true,
                "command": 178,
                "doJumpId": 2,
                "frame": 2,
                "params": [
                    1,
                    8,
                    -1,
                    0,
                    0,
                    0,
                    0
                ],
                "type": "SimpleItem"
            },
            {
                "AMSLAltAboveTerrain": null,
                "Altitude": 50,
                "AltitudeMode": 1,
                "autoContinue": true,
                "command": 16,
                "doJumpId": 3,
                "frame": 3,
                "params": [
                    0,
                    0,
                    0,
                    null,
                    47.3991523,
                    8.5461231,
                    50
                ],
                "type": "SimpleItem"
            },
            {
                "AMSLAltAboveTerrain": null,
                "Altitude": 50,
                "AltitudeMode": 1,
                "autoContinue": true,
                "command": 19,
                "doJumpId": 4,
                "frame": 3,
                "params": [
                    30,
                    0,
                    0,
                    1,
                    47.3987721,
                    8.5470198,
                    50
                ],
                "type": "SimpleItem"
            },
            {
                "autoContinue": true,
                "command": 20,
                "doJumpId": 5,
                "frame": 2,
                "params": [
                    0,
                    0,
                    0,
                    0,
                    0,
                    0,
                    0
                ],
                "type": "SimpleItem"
            }
        ],
        "plannedHomePosition": [
            47.3977419,
            8.545594,
            487.989
        ],
        "vehicleType": 2,
        "version": 2
    },
    "rallyPoints": {
        "points": [
        ],
        "version": 2
    },
    "version": 1
}
"""


def test_read_qgc_written_plan(tmp_path):
    path = tmp_path / "qgc.plan"
    path.write_text(QGC_PLAN)
    m = read_mission(path)
    assert m.home == Home(47.3977419, 8.545594, 487.989)
    assert [it.command for it in m.items] == [22, 178, 16, 19, 20]
    assert [it.frame for it in m.items] == [3, 2, 3, 3, 2]
    takeoff = m.items[0]
    assert takeoff.param1 == 15 and math.isnan(takeoff.param4)
    assert (takeoff.x, takeoff.y, takeoff.z) == (47.3985099, 8.5451002, 50.0)
    assert m.items[1].params[:3] == (1.0, 8.0, -1.0)
    assert m.items[3].param1 == 30
    assert validate(m) == []


def test_plan_geofence_and_rally_are_ignored_with_warning():
    doc = json.loads(QGC_PLAN)
    doc["geoFence"]["circles"] = [{"circle": {"center": [47.39, 8.54], "radius": 100}, "inclusion": True, "version": 1}]
    doc["rallyPoints"]["points"] = [[47.39, 8.54, 20]]
    with pytest.warns(UserWarning) as record:
        m = parse_plan(json.dumps(doc))
    assert len(record) == 2
    assert len(m.items) == 5
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parse_plan(QGC_PLAN)


# As Mission Planner saves a .waypoints file: CRLF line ends, 8 decimals for
# params and lat/lon, 6 for altitude, home row 0 in frame 0 (AMSL) with
# current=1, mission items in frame 3, takeoff at lat/lon 0 ("here").
MP_WAYPOINTS = (
    "QGC WPL 110\r\n"
    "0\t1\t0\t16\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t-35.36326210\t149.16523740\t584.090000\t1\r\n"
    "1\t0\t3\t22\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t20.000000\t1\r\n"
    "2\t0\t3\t16\t3.00000000\t0.00000000\t0.00000000\t0.00000000\t-35.36160210\t149.16512060\t30.000000\t1\r\n"
    "3\t0\t3\t178\t1.00000000\t6.00000000\t-1.00000000\t0.00000000\t0.00000000\t0.00000000\t0.000000\t1\r\n"
    "4\t0\t3\t16\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t-35.36200000\t149.16700000\t30.000000\t1\r\n"
    "5\t0\t3\t20\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t0.000000\t1\r\n"
)


def test_read_mission_planner_wpl_with_home_row(tmp_path):
    path = tmp_path / "mp.waypoints"
    path.write_bytes(MP_WAYPOINTS.encode())
    m = read_mission(path)
    assert m.home == Home(-35.3632621, 149.1652374, 584.09)
    assert len(m.items) == 5  # the home row is not an item
    assert [it.command for it in m.items] == [22, 16, 178, 16, 20]
    assert m.items[0].z == 20.0 and m.items[1].param1 == 3.0
    assert (m.items[1].x, m.items[1].y) == (-35.3616021, 149.1651206)
    assert validate(m) == []


def test_wpl_comments_blank_lines_and_spaces():
    text = "QGC WPL 110\n# home\n0 1 0 16 0 0 0 0 47.0 8.0 400 1\n\n# first\n1 0 3 16 0 0 0 0 47.1 8.1 10 1\n"
    m = parse_wpl(text)
    assert m.home == Home(47.0, 8.0, 400.0) and m.items == (wp(47.1, 8.1, 10.0, radius=0.0, yaw=0.0),)


def test_wpl_home_row_with_command_zero_and_zero_home():
    m = parse_wpl("QGC WPL 110\n0\t1\t0\t0\t0\t0\t0\t0\t0\t0\t0\t1\n")
    assert m.home is None and m.items == ()


# --------------------------------------------------------------------------
# Interoperability with pymavlink's MAVWPLoader
# --------------------------------------------------------------------------


def test_mavwploader_reads_our_wpl(tmp_path):
    from pymavlink import mavwp

    path = tmp_path / "ours.waypoints"
    write_mission(MISSION, path)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(MISSION.items) + 1
    assert loader.count() == len(MISSION.items) + 1
    home = loader.wp(0)
    assert (home.seq, home.command, home.frame, home.current) == (0, 16, 0, 1)
    assert (home.x, home.y, home.z) == (HOME.latitude_deg, HOME.longitude_deg, HOME.altitude_m)
    for seq, item in enumerate(MISSION.items, start=1):
        w = loader.wp(seq)
        assert (w.seq, w.command, w.frame, w.current, w.autocontinue) == (
            seq, item.command, item.frame, 0, int(item.autocontinue),
        )  # fmt: skip
        got = (w.param1, w.param2, w.param3, w.param4, w.x, w.y, w.z)
        assert all(same(a, b) for a, b in zip(got, item.params, strict=True)), (got, item.params)


def test_we_read_mavwploader_save(tmp_path):
    from pymavlink import mavutil, mavwp

    loader = mavwp.MAVWPLoader()
    msg = mavutil.mavlink.MAVLink_mission_item_message
    loader.add(msg(0, 0, 0, 0, 16, 1, 1, 0, 0, 0, 0, HOME.latitude_deg, HOME.longitude_deg, HOME.altitude_m))
    for item in MISSION.items:
        loader.add(msg(0, 0, 0, item.frame, item.command, 0, int(item.autocontinue), *item.params))
    path = tmp_path / "pymavlink.waypoints"
    loader.save(str(path))  # writes %f: 6 decimals, "nan" for NaN
    m = read_mission(path)
    assert len(m.items) == len(MISSION.items)
    assert m.home is not None
    assert same(m.home.latitude_deg, HOME.latitude_deg, 1e-6)
    assert same(m.home.altitude_m, HOME.altitude_m, 1e-6)
    for got, want in zip(m.items, MISSION.items, strict=True):
        assert (got.command, got.frame, got.autocontinue) == (want.command, want.frame, want.autocontinue)
        assert all(same(a, b, 1e-6) for a, b in zip(got.params, want.params, strict=True)), (got, want)


# --------------------------------------------------------------------------
# Bad WPL files
# --------------------------------------------------------------------------

HOME_ROW = "0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t400\t1"


def wpl_with(row: str) -> str:
    return f"QGC WPL 110\n{HOME_ROW}\n1\t0\t3\t16\t0\t0\t0\t0\t47.1\t8.1\t10\t1\n{row}\n"


def wpl_error(text: str, tmp_path, name: str = "bad.waypoints") -> MissionFileError:
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(MissionFileError) as info:
        read_mission(path)
    err = info.value
    assert err.path == str(path)
    s = str(err)
    assert str(path) in s and f"line {err.location}" in s and f": {err.field}:" in s and err.message in s
    return err


@pytest.mark.parametrize("header", ["QGC WPL 100", "QGC WPL 120", "QGC WPL PB 110", "QGC  WPL", "INDEX\tCURRENT"])
def test_wpl_wrong_header(tmp_path, header):
    err = wpl_error(f"{header}\n{HOME_ROW}\n", tmp_path)
    assert (err.location, err.field) == (1, "header")


def test_wpl_empty_file(tmp_path):
    err = wpl_error("", tmp_path)
    assert (err.location, err.field) == (1, "header")


def test_wpl_wrong_column_count(tmp_path):
    err = wpl_error(wpl_with("2\t0\t3\t16\t0\t0\t0\t0\t47.2\t8.2\t10"), tmp_path)
    assert (err.location, err.field) == (4, "row")
    assert "12" in err.message and "11" in err.message


@pytest.mark.parametrize(
    ("row", "field"),
    [
        ("2\t0\t3\t16\t0\t0\tabc\t0\t47.2\t8.2\t10\t1", "param3"),
        ("2\t0\t3\t16\t0\t0\t0\t0\t47,2\t8.2\t10\t1", "x"),
        ("2\t0\t3\tWAYPOINT\t0\t0\t0\t0\t47.2\t8.2\t10\t1", "command"),
        ("2\t0\t3.0\t16\t0\t0\t0\t0\t47.2\t8.2\t10\t1", "frame"),
        ("2\t0\t3\t16\t0\t0\t0\t0\t47.2\t8.2\t1_0\t1", "z"),
    ],
)
def test_wpl_non_numeric_field(tmp_path, row, field):
    err = wpl_error(wpl_with(row), tmp_path)
    assert (err.location, err.field) == (4, field)


def test_wpl_unknown_command(tmp_path):
    err = wpl_error(wpl_with("2\t0\t3\t18\t0\t0\t0\t0\t47.2\t8.2\t10\t1"), tmp_path)
    assert (err.location, err.field) == (4, "command")
    assert "18" in err.message  # NAV_LOITER_TURNS: not flown


def test_wpl_unsupported_frame(tmp_path):
    err = wpl_error(wpl_with("2\t0\t10\t16\t0\t0\t0\t0\t47.2\t8.2\t10\t1"), tmp_path)
    assert (err.location, err.field) == (4, "frame")


def test_wpl_latitude_out_of_range(tmp_path):
    err = wpl_error(wpl_with("2\t0\t3\t16\t0\t0\t0\t0\t91.5\t8.2\t10\t1"), tmp_path)
    assert (err.location, err.field) == (4, "x")
    assert "latitude" in err.message
    err = wpl_error(wpl_with("2\t0\t3\t16\t0\t0\t0\t0\t47.5\t-180.5\t10\t1"), tmp_path)
    assert (err.location, err.field) == (4, "y")


def test_wpl_home_latitude_out_of_range(tmp_path):
    err = wpl_error("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t-90.01\t8\t400\t1\n", tmp_path)
    assert (err.location, err.field) == (2, "x")


def test_wpl_negative_hold_time(tmp_path):
    err = wpl_error(wpl_with("2\t0\t3\t16\t-1\t0\t0\t0\t47.2\t8.2\t10\t1"), tmp_path)
    assert (err.location, err.field) == (4, "param1")
    assert "hold" in err.message


@pytest.mark.parametrize(
    ("row", "field"),
    [
        ("2\t0\t3\t16\t0\t0\t0\t0\tnan\t8.2\t10\t1", "x"),  # lat of a nav item
        ("2\t0\t3\t21\t0\t0\t0\t0\t47.2\t8.2\tNaN\t1", "z"),  # alt of a nav item
        ("2\t0\t3\t16\t0\t0\t0\tinf\t47.2\t8.2\t10\t1", "param4"),  # yaw may be NaN, not inf
        ("2\t0\t3\t19\tnan\t0\t0\t0\t47.2\t8.2\t10\t1", "param1"),  # loiter time
        ("2\t0\t2\t178\t1\tnan\t-1\t0\t0\t0\t0\t1", "param2"),  # speed
    ],
)
def test_wpl_non_finite(tmp_path, row, field):
    err = wpl_error(wpl_with(row), tmp_path)
    assert (err.location, err.field) == (4, field)
    assert "finite" in err.message


def test_wpl_nan_allowed_for_yaw_and_hold():
    m = parse_wpl(wpl_with("2\t0\t3\t16\tnan\t0\t0\tnan\t47.2\t8.2\t10\t1"))
    assert math.isnan(m.items[1].param1) and math.isnan(m.items[1].param4)


def test_wpl_index_out_of_sequence(tmp_path):
    err = wpl_error(wpl_with("5\t0\t3\t16\t0\t0\t0\t0\t47.2\t8.2\t10\t1"), tmp_path)
    assert (err.location, err.field) == (4, "index")


def test_wpl_row_zero_must_be_home(tmp_path):
    err = wpl_error("QGC WPL 110\n0\t1\t3\t22\t0\t0\t0\t0\t0\t0\t20\t1\n", tmp_path)
    assert (err.location, err.field) == (2, "command")
    assert "home" in err.message


def test_parse_wpl_default_path():
    with pytest.raises(MissionFileError, match=r"^<string>: line 1: header:"):
        parse_wpl("nope")


# --------------------------------------------------------------------------
# Bad .plan files
# --------------------------------------------------------------------------


def plan_error(doc_or_text, tmp_path) -> MissionFileError:
    text = doc_or_text if isinstance(doc_or_text, str) else json.dumps(doc_or_text)
    path = tmp_path / "bad.plan"
    path.write_text(text)
    with pytest.raises(MissionFileError) as info:
        read_mission(path)
    err = info.value
    assert err.path == str(path)
    s = str(err)
    assert str(path) in s and str(err.location) in s and err.field in s and err.message in s
    assert s.count(f"{err.field}:") == 1  # the field once, not "version: version: ..."
    return err


def qgc_doc():
    return copy.deepcopy(json.loads(QGC_PLAN))


def test_a_plan_error_names_its_json_path_once(tmp_path):
    doc = qgc_doc()
    del doc["version"]
    err = plan_error(doc, tmp_path)
    assert str(err) == f"{tmp_path / 'bad.plan'}: version: missing required key 'version'"


def test_plan_not_json(tmp_path):
    err = plan_error('{"fileType": "Plan", "version": 1,,}', tmp_path)
    assert err.field == "json" and err.location == "line 1, column 35"
    err = plan_error("[1, 2]", tmp_path)
    assert err.field == "json"
    err = plan_error('{"fileType": "Plan", "x": NaN}', tmp_path)
    assert err.field == "json"


def test_plan_wrong_file_type(tmp_path):
    doc = qgc_doc()
    doc["fileType"] = "GeoFence"
    err = plan_error(doc, tmp_path)
    assert (err.location, err.field) == ("fileType", "fileType")


@pytest.mark.parametrize(
    ("delete", "location"),
    [
        (("fileType",), "fileType"),
        (("version",), "version"),
        (("groundStation",), "groundStation"),
        (("mission",), "mission"),
        (("mission", "version"), "mission.version"),
        (("mission", "firmwareType"), "mission.firmwareType"),
        (("mission", "items"), "mission.items"),
        (("mission", "plannedHomePosition"), "mission.plannedHomePosition"),
        (("mission", "items", 2, "params"), "mission.items[2].params"),
        (("mission", "items", 0, "command"), "mission.items[0].command"),
        (("mission", "items", 1, "frame"), "mission.items[1].frame"),
        (("mission", "items", 4, "autoContinue"), "mission.items[4].autoContinue"),
        (("mission", "items", 3, "type"), "mission.items[3].type"),
    ],
)
def test_plan_missing_keys(tmp_path, delete, location):
    doc = qgc_doc()
    parent = doc
    for key in delete[:-1]:
        parent = parent[key]
    del parent[delete[-1]]
    err = plan_error(doc, tmp_path)
    assert (err.location, err.field) == (location, delete[-1])
    assert "missing" in err.message


def test_plan_unsupported_versions(tmp_path):
    doc = qgc_doc()
    doc["version"] = 2
    assert plan_error(doc, tmp_path).location == "version"
    doc = qgc_doc()
    doc["mission"]["version"] = 1
    assert plan_error(doc, tmp_path).location == "mission.version"


def test_plan_complex_item(tmp_path):
    doc = qgc_doc()
    doc["mission"]["items"].insert(
        1,
        {
            "TransectStyleComplexItem": {},
            "angle": 0,
            "complexItemType": "survey",
            "entryLocation": 0,
            "flyAlternateTransects": False,
            "polygon": [[47.39, 8.54], [47.40, 8.54], [47.40, 8.55]],
            "type": "ComplexItem",
            "version": 4,
        },
    )
    err = plan_error(doc, tmp_path)
    assert (err.location, err.field) == ("mission.items[1].type", "type")
    assert "ComplexItem" in err.message and "survey" in err.message


@pytest.mark.parametrize(
    ("index", "key", "value", "location", "field"),
    [
        (2, "params", [0, 0, 0, None, 91.0, 8.5, 50], "mission.items[2].params[4]", "x"),  # latitude
        (2, "params", [-2, 0, 0, None, 47.4, 8.5, 50], "mission.items[2].params[0]", "param1"),  # hold
        (2, "params", [0, 0, 0, None, None, 8.5, 50], "mission.items[2].params[4]", "x"),  # NaN lat
        (2, "params", [0, 0, "abc", None, 47.4, 8.5, 50], "mission.items[2].params[2]", "param3"),
        (2, "params", [0, 0, 0, None, 47.4, 8.5], "mission.items[2].params", "params"),  # 6 entries
        (2, "command", 18, "mission.items[2].command", "command"),
        (2, "command", "16", "mission.items[2].command", "command"),
        (2, "frame", 10, "mission.items[2].frame", "frame"),
        (0, "autoContinue", 1, "mission.items[0].autoContinue", "autoContinue"),
    ],
)
def test_plan_bad_item_fields(tmp_path, index, key, value, location, field):
    doc = qgc_doc()
    doc["mission"]["items"][index][key] = value
    err = plan_error(doc, tmp_path)
    assert (err.location, err.field) == (location, field)


def test_plan_bad_home(tmp_path):
    doc = qgc_doc()
    doc["mission"]["plannedHomePosition"] = [47.39, 190.0, 400]
    err = plan_error(doc, tmp_path)
    assert (err.location, err.field) == ("mission.plannedHomePosition[1]", "longitude")


def test_plan_unknown_item_type(tmp_path):
    doc = qgc_doc()
    doc["mission"]["items"][0]["type"] = "FancyItem"
    assert plan_error(doc, tmp_path).location == "mission.items[0].type"


# --------------------------------------------------------------------------
# MISSION_ITEM_INT
# --------------------------------------------------------------------------


def pack_and_decode(msg):
    sender = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    buf = msg.pack(sender)
    assert buf[0] == 0xFD  # MAVLink 2 frame
    receiver = mavlink.MAVLink(None)
    decoded = receiver.decode(bytearray(buf))
    assert decoded.get_type() == "MISSION_ITEM_INT"
    return decoded


@pytest.mark.parametrize(
    "item",
    [
        wp(89.9999999, -179.9999999, 1234.5, hold=3.0),
        wp(-89.9999999, 179.9999999, -20.0, frame=6),
        wp(47.3977419, 8.545594, 487.989, frame=0),
        MissionItem(22, 3, 0, 0, 0, NAN, 47.3985099, 8.5451002, 50.0),
    ],
)
def test_mission_item_int_round_trip_global(item):
    msg = to_mission_item_int(item, seq=3, target_system=1, target_component=1)
    assert msg.x == round(item.x * 1e7) and msg.y == round(item.y * 1e7)
    back = from_mission_item_int(pack_and_decode(msg))
    assert (back.command, back.frame, back.autocontinue) == (item.command, item.frame, item.autocontinue)
    assert same(back.x, item.x, 0.5e-7) and same(back.y, item.y, 0.5e-7)
    assert same(back.z, item.z, abs(item.z) * 1e-7)
    for a, b in zip(back.params[:4], item.params[:4], strict=True):
        assert same(a, b, 1e-6)


@pytest.mark.parametrize(
    "item",
    [
        MissionItem(16, 1, 2.0, 0.5, 0.0, 90.0, 10.5, -3.25, -15.0),
        MissionItem(16, 1, NAN, NAN, 0.0, NAN, 214_748.0, -214_748.0, -100.0),
        MissionItem(21, 1, 0.0, 0.0, 0.0, NAN, 0.00005, -0.00005, 0.0),
    ],
)
def test_mission_item_int_round_trip_local(item):
    msg = item.to_mission_item_int(seq=1, target_system=1, target_component=1, mission_type=0)
    assert msg.x == round(item.x * 1e4) and msg.y == round(item.y * 1e4)
    back = MissionItem.from_mission_item_int(pack_and_decode(msg))
    assert back.frame == 1
    assert same(back.x, item.x, 0.5e-4) and same(back.y, item.y, 0.5e-4)
    assert same(back.z, item.z, 1e-5)
    for a, b in zip(back.params[:4], item.params[:4], strict=True):
        assert same(a, b, 1e-6)


def test_mission_item_int_exact_for_7_decimal_degrees():
    item = wp(47.3977419, 8.545594, 30.0)
    back = from_mission_item_int(pack_and_decode(item.to_mission_item_int(0, 1, 1)))
    assert (back.x, back.y) == (item.x, item.y)


def test_mission_item_int_non_positional_and_nan_xy():
    item = MissionItem(20, 2, 0, 0, 0, 0, NAN, NAN, 0.0)
    msg = item.to_mission_item_int(0, 1, 1)
    assert msg.x == msg.y == ms.INT32_MAX
    back = from_mission_item_int(pack_and_decode(msg))
    assert math.isnan(back.x) and math.isnan(back.y)
    speed = MissionItem(178, 2, 1, 5, -1, 0, 0, 0, 0)
    assert from_mission_item_int(pack_and_decode(speed.to_mission_item_int(1, 1, 1))) == speed


def test_mission_item_int_rejects_overflow_and_bad_frame():
    with pytest.raises(ValueError, match="int32"):
        MissionItem(16, 1, 0, 0, 0, 0, 300_000.0, 0, 0).to_mission_item_int(0, 1, 1)
    with pytest.raises(ValueError, match="frame"):
        MissionItem(16, 10, 0, 0, 0, 0, 47, 8, 0).to_mission_item_int(0, 1, 1)


# --------------------------------------------------------------------------
# Local <-> global
# --------------------------------------------------------------------------


def test_local_to_global_flat_earth():
    home = Home(0.0, 10.0, 100.0)
    local = Mission((MissionItem(16, 1, 0, 0, 0, 0, 1000.0, 1000.0, -20.0), MissionItem(20, 2, 0, 0, 0, 0, 0, 0, 0)))
    g = local_to_global(local, home)
    it = g.items[0]
    assert it.frame == 3 and g.home == home
    deg_per_m = 180.0 / (math.pi * ms.EARTH_RADIUS_M)
    assert it.x == pytest.approx(1000.0 * deg_per_m, rel=1e-12)
    assert it.y == pytest.approx(10.0 + 1000.0 * deg_per_m, rel=1e-12)
    assert it.z == 20.0
    assert g.items[1] == local.items[1]  # non-positional kept
    assert validate(g) == []


def test_global_local_round_trip():
    local = global_to_local(MISSION)
    assert all(it.frame in (1, 2) for it in local.items)
    again = local_to_global(local)
    for a, b in zip(again.items, MISSION.items, strict=True):
        if b.is_positional and b.frame == 3:
            assert a.x == pytest.approx(b.x, abs=1e-12) and a.y == pytest.approx(b.y, abs=1e-12)
            assert a.z == pytest.approx(b.z)
    takeoff = local.items[0]
    assert takeoff.x == pytest.approx(0.0, abs=1e-9) and takeoff.z == -20.0


def test_global_to_local_absolute_altitude_and_antimeridian():
    home = Home(10.0, 179.9999, 50.0)
    m = Mission((MissionItem(16, 0, 0, 0, 0, 0, 10.0, -179.9999, 80.0),), home)
    it = global_to_local(m).items[0]
    assert it.z == pytest.approx(-30.0)
    assert it.y == pytest.approx(math.radians(0.0002) * ms.EARTH_RADIUS_M * math.cos(math.radians(10.0)))
    back = local_to_global(Mission((it,), home)).items[0]
    assert back.y == pytest.approx(-179.9999)


def test_conversions_need_home():
    with pytest.raises(ValueError, match="home"):
        local_to_global(Mission(MISSION.items))


# --------------------------------------------------------------------------
# Property: any valid mission round-trips through both formats
# --------------------------------------------------------------------------


def finite(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def nan_or(s):
    return st.one_of(st.just(NAN), s)


ANY_PARAM = nan_or(finite(-1e6, 1e6))


@st.composite
def mission_items(draw):
    command = draw(st.sampled_from(sorted(ms.COMMAND_NAMES)))
    positional = command in ms.POSITIONAL_COMMANDS
    frame = draw(st.sampled_from([0, 1, 3, 6] if positional else [0, 1, 2, 3, 6]))
    if command == 16:
        params = [nan_or(finite(0, 3600)), nan_or(finite(0, 100)), ANY_PARAM, nan_or(finite(-360, 360))]
    elif command in (19, 93):  # NAV_LOITER_TIME, NAV_DELAY: param1 seconds
        params = [finite(0, 3600), ANY_PARAM, ANY_PARAM, ANY_PARAM]
    elif command == 177:  # DO_JUMP: an item number, a repeat count (-1: for ever)
        params = [st.integers(0, 50).map(float), st.integers(-1, 65535).map(float), ANY_PARAM, ANY_PARAM]
    elif command == 178:
        params = [st.sampled_from([0.0, 1.0, 2.0, 3.0]), st.one_of(finite(0, 50), st.sampled_from([-1.0, -2.0])),
                  ANY_PARAM, ANY_PARAM]  # fmt: skip
    else:
        params = [ANY_PARAM] * 4
    if frame == 1:
        xy = [finite(-2e5, 2e5), finite(-2e5, 2e5)]
        z = finite(-1e4, 1e4)
    elif frame == 2:
        xy = [ANY_PARAM, ANY_PARAM]
        z = ANY_PARAM
    else:
        xy = [finite(-90, 90), finite(-180, 180)]
        z = finite(-500, 1e4)
    if not positional:
        xy = [nan_or(s) for s in xy]
        z = nan_or(z)
    values = [draw(s) for s in params + xy + [z]]
    return MissionItem(command, frame, *values, autocontinue=draw(st.booleans()))


homes = st.one_of(
    st.none(),
    st.builds(Home, finite(-90, 90), finite(-180, 180), finite(-500, 9000)).filter(
        lambda h: not (h.latitude_deg == 0 and h.longitude_deg == 0)
    ),
)
missions = st.builds(Mission, st.lists(mission_items(), max_size=12).map(tuple), homes)


@settings(max_examples=300, suppress_health_check=[HealthCheck.too_slow])
@given(missions)
def test_property_valid_missions_round_trip(mission):
    assert validate(mission) == []
    assert parse_wpl(format_wpl(mission)) == mission
    assert parse_plan(format_plan(mission)) == mission


@settings(max_examples=100)
@given(mission_items())
def test_property_mission_item_int_round_trip(item):
    back = from_mission_item_int(pack_and_decode(item.to_mission_item_int(1, 1, 1)))
    assert (back.command, back.frame, back.autocontinue) == (item.command, item.frame, item.autocontinue)
    tol = 0.5e-7 if item.frame in (0, 3, 6) else 0.5e-4 if item.frame == 1 else 0.5
    assert same(back.x, item.x, tol) and same(back.y, item.y, tol)


# --------------------------------------------------------------------------
# MAVProxy-written files: AMSL frames, DO_LAND_START
# --------------------------------------------------------------------------

MAVPROXY_WPL = """QGC WPL 110
0\t1\t0\t16\t0.000000\t0.000000\t0.000000\t0.000000\t47.397742\t8.545594\t488.000000\t1
1\t0\t3\t16\t0.000000\t0.000000\t0.000000\t0.000000\t47.397800\t8.545594\t3.000000\t1
2\t0\t5\t16\t0.000000\t0.000000\t0.000000\t0.000000\t47.397800\t8.545650\t491.000000\t1
3\t0\t2\t189\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1
4\t0\t3\t21\t0.000000\t0.000000\t0.000000\t0.000000\t47.397742\t8.545650\t0.000000\t1
"""


def test_mavproxy_file_with_amsl_int_frame_and_land_start_reads_and_round_trips(tmp_path):
    mission = ms.parse_wpl(MAVPROXY_WPL)
    assert mission.home.altitude_m == pytest.approx(488.0)
    assert [(it.command, it.frame) for it in mission.items] == [(16, 3), (16, 5), (189, 2), (21, 3)]
    assert ms.validate(mission) == []
    path = tmp_path / "mavproxy.waypoints"
    ms.write_mission(mission, path)
    assert ms.read_mission(path) == mission


def test_global_int_amsl_altitude_converts_with_the_home_altitude():
    """MAV_FRAME_GLOBAL_INT (5) is AMSL as MAV_FRAME_GLOBAL (0): 491 m AMSL with home at 488 m is 3 m up."""
    local = ms.global_to_local(ms.parse_wpl(MAVPROXY_WPL))
    amsl_int, relative = local.items[1], local.items[0]
    assert amsl_int.frame == ms.FRAME_LOCAL_NED and amsl_int.z == pytest.approx(-3.0)
    assert relative.z == pytest.approx(-3.0)


# ---------------------------------------------------------------------- DO_JUMP's target: files count home as 0
JUMP_WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.0\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t3\t1
2\t0\t3\t16\t0\t0\t0\t0\t47.39775\t8.5456\t3\t1
3\t0\t3\t16\t0\t0\t0\t0\t47.39777\t8.5456\t3\t1
4\t0\t0\t177\t2\t1\t0\t0\t0\t0\t0\t1
5\t0\t3\t21\t0\t0\t0\t0\t0\t0\t0\t1
"""


def test_a_do_jump_to_a_wpl_row_targets_that_item_as_uploaded_and_writes_back_as_the_row(tmp_path):
    """MAVProxy's and Mission Planner's rows count home as row 0; PX4 counts uploaded items from 0 (QGC subtracts 1)."""
    path = tmp_path / "loop.waypoints"
    path.write_text(JUMP_WPL)
    mission = read_mission(path)
    jump = mission.items[3]
    assert jump.command == 177 and jump.param1 == 1.0 and jump.param2 == 1.0  # row 2 is items[1], the first waypoint
    assert mission.items[1].command == 16 and mission.items[1].x == pytest.approx(47.39775)
    assert to_mission_item_int(jump, 3, 1, 1).param1 == 1.0  # uploaded as PX4 reads it: seq 1
    out = tmp_path / "out.waypoints"
    write_mission(mission, out)
    assert out.read_text().splitlines()[5].split("\t")[3:6] == ["177", "2.0", "1.0"]  # written as the row again
    plan = tmp_path / "out.plan"
    write_mission(mission, plan)
    doc = json.loads(plan.read_text())["mission"]["items"]
    assert [i["doJumpId"] for i in doc] == [1, 2, 3, 4, 5] and doc[3]["params"][0] == 2  # QGC's doJumpId of row 2
    assert read_mission(plan).items == mission.items


def test_a_do_jump_to_home_and_an_infeasible_one_are_refused_with_their_place(tmp_path, capsys):
    home_jump = tmp_path / "home.waypoints"
    home_jump.write_text(JUMP_WPL.replace("4\t0\t0\t177\t2", "4\t0\t0\t177\t0"))
    with pytest.raises(MissionFileError, match=r"line 6: param1: DO_JUMP to row 0: row 0 is the home position"):
        read_mission(home_jump)
    forward = tmp_path / "forward.waypoints"
    forward.write_text(JUMP_WPL.replace("4\t0\t0\t177\t2", "4\t0\t0\t177\t5"))
    mission = read_mission(forward)
    assert validate(mission) == []  # every item valid on its own...
    assert [str(p) for p in ms.jump_problems(mission)] == [
        "item 3: param1: DO_JUMP does not go back to an earlier item (PX4 refuses to fly it)"]  # ...the jump not
    assert quad_mission_main(["validate", str(forward)]) == 2
    assert "DO_JUMP does not go back to an earlier item" in capsys.readouterr().err
    loop = tmp_path / "loop.waypoints"
    loop.write_text(JUMP_WPL)
    assert ms.jump_problems(read_mission(loop)) == []
    takeoff = read_mission(loop).items[0]
    speed = MissionItem(178, 2, 1, 2.0, -1, 0, 0, 0, 0)  # DO_CHANGE_SPEED: no position
    no_waypoint = Mission((takeoff, speed, MissionItem(177, 2, 1, 1, 0, 0, 0, 0, 0)))  # a loop over the speed alone
    assert "loops without a waypoint" in str(ms.jump_problems(no_waypoint)[0])
