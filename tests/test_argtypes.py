"""The argparse types every command-line tool shares: good values pass, bad ones say what is wrong."""

from __future__ import annotations

import argparse

import pytest

from autopilot.wire.argtypes import finite_float, int_in_range, non_negative_float, positive_float, probability


@pytest.mark.parametrize(
    "parse, text, value",
    [
        (finite_float, "-2.5", -2.5),
        (positive_float, "1e-3", 1e-3),
        (non_negative_float, "0", 0.0),
        (probability, "0.3", 0.3),
        (int_in_range(1, 254), "254", 254),
        (int_in_range(0), "12", 12),
    ],
)
def test_good_values(parse, text, value):
    assert parse(text) == value


@pytest.mark.parametrize(
    "parse, text, words",
    [
        (finite_float, "abc", "not a number: 'abc'"),
        (finite_float, "inf", "must be finite: 'inf'"),
        (positive_float, "0", "must be a finite number > 0, got '0'"),
        (positive_float, "nan", "must be a finite number > 0, got 'nan'"),
        (positive_float, "x", "not a number: 'x'"),
        (non_negative_float, "-1", "must be a finite number >= 0, got '-1'"),
        (probability, "1", "must be in [0, 1), got '1'"),
        (int_in_range(1, 254), "255", "must be in 1..254, got '255'"),
        (int_in_range(1, 254), "1.5", "not an integer: '1.5'"),
        (int_in_range(1), "0", "must be >= 1, got '0'"),
    ],
)
def test_bad_values_say_what_is_wrong(parse, text, words):
    with pytest.raises(argparse.ArgumentTypeError) as err:
        parse(text)
    assert str(err.value) == words


def test_argparse_names_the_option():
    p = argparse.ArgumentParser(prog="x", exit_on_error=False)
    p.add_argument("--sysid", type=int_in_range(1, 254))
    with pytest.raises(argparse.ArgumentError, match="argument --sysid: must be in 1..254, got '0'"):
        p.parse_args(["--sysid", "0"])


def test_the_shared_parser_prints_one_line_without_the_usage(capsys):
    from autopilot.wire.argtypes import Parser

    p = Parser(prog="x")
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("fly").add_argument("--seed", type=int_in_range(0))
    with pytest.raises(SystemExit) as exc:
        p.parse_args(["fly", "--seed", "-1"])
    assert exc.value.code == 2
    assert capsys.readouterr().err == "x fly: error: argument --seed: must be >= 0, got '-1' (see x fly --help)\n"
