"""Every numeric option of every command takes its type from ``skillmotion_io.cli.args``, and each refuses
nan, inf and out-of-range values alike (exit 2, one coded line, a JSON document under --json)."""

from __future__ import annotations

import argparse
import json
import math

import pytest
from cli_robust_support import call

from skillmotion.cli import build_parser
from skillmotion_io.cli import args as cli_args

TRIED = ("nan", "inf", "-inf", "-1", "0", "1e9", "2.5", "x")
NOT_COMMANDS = ("bench",)  # the benchmark suite's options are its own experiment settings


def _subparsers(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                if sub is not parser:
                    yield (*path, name), sub
                    yield from _subparsers(sub, (*path, name))


def _numeric_options() -> list[tuple[tuple[str, ...], str, object]]:
    found = []
    for path, sub in _subparsers(build_parser()):
        if path[0] in NOT_COMMANDS:
            continue
        for action in sub._actions:
            if action.option_strings and action.type is not None:
                found.append((path, action.option_strings[-1], action.type))
    return found


def test_no_command_takes_a_bare_int_or_float():
    options = _numeric_options()
    assert len(options) >= 20
    bare = [(p, o) for p, o, t in options if t in (int, float)]
    assert not bare, f"options with no range: {bare}"


def _expected(kind: object, text: str) -> bool:
    """Whether ``kind`` should accept ``text`` by its own declared range."""
    try:
        value = float(text)
    except ValueError:
        return False
    if not math.isfinite(value):
        return False
    if isinstance(kind, cli_args.IntRange):
        if value != int(value) or "." in text or "e" in text:
            return text.lstrip("-").isdigit() and (kind.low is None or int(text) >= kind.low) and (
                kind.high is None or int(text) <= kind.high)
        v = int(value)
        return (kind.low is None or v >= kind.low) and (kind.high is None or v <= kind.high)
    assert isinstance(kind, cli_args.FloatRange)
    low_ok = kind.low is None or (value > kind.low if kind.low_open else value >= kind.low)
    return low_ok and (kind.high is None or value <= kind.high)


@pytest.mark.parametrize("value", TRIED)
def test_each_numeric_option_accepts_exactly_its_range(value):
    for path, option, kind in _numeric_options():
        if not isinstance(kind, cli_args.NUMERIC_TYPES):
            continue
        try:
            kind(value)  # type: ignore[operator]
            accepted = True
        except argparse.ArgumentTypeError:
            accepted = False
        assert accepted == _expected(kind, value), (path, option, value)


@pytest.mark.parametrize("argv", [
    ["run", "x.skm.zip", "--limit", "0"], ["run", "x.skm.zip", "--limit", "-1"], ["run", "x.skm.zip", "--seed", "-1"],
    ["run", "x.skm.zip", "--noise", "nan"], ["run", "x.skm.zip", "--noise", "-1"], ["run", "x.skm.zip", "--workers", "0"],
    ["validate", "x", "--workers", "-3"], ["convert", "x", "-o", "y.skm-lib", "--workers", "0"],
    ["convert", "x", "-o", "y.skm-lib", "--fps", "nan"], ["compose", "squat", "-L", "l", "--delta", "nan"],
    ["compose", "squat", "-L", "l", "--delta", "-1"], ["compose", "squat", "-L", "l", "--verify", "-3"],
    ["library", "add-standing", "l", "--seconds", "nan"], ["library", "add-standing", "l", "--seconds", "1e9"],
    ["library", "add-standing", "l", "--seconds", "-3"], ["library", "add-standing", "l", "--seconds", "0"],
    ["demo", "--clips", "0"], ["rollout", "-o", "l", "--workers", "0"], ["generate", "-o", "l", "--workers", "-3"],
])
def test_refused_values_from_the_report(argv, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = call(capsys, *argv, "--json")
    assert code == 2 and err.count("\n") == 1 and "SKM000" in err and "Traceback" not in err
    doc = json.loads(out)
    assert doc["ok"] is False and doc["exit_code"] == 2 and doc["code"] == "SKM000"
    assert list(tmp_path.iterdir()) == []


def test_add_standing_refusal_keeps_the_standing_asset(shared_motions, tmp_path, capsys):
    from cli_robust_support import build_library, digest

    lib = build_library(shared_motions, tmp_path)
    before = digest(lib)
    for seconds in ("-3", "0", "nan", "1e9"):
        assert call(capsys, "library", "add-standing", str(lib), "--seconds", seconds)[0] == 2
    assert digest(lib) == before


def test_a_second_add_standing_needs_force(shared_motions, tmp_path, capsys):
    """The library already holds the standing asset (build_library adds it): replacing it takes --force."""
    from cli_robust_support import build_library, digest

    lib = build_library(shared_motions, tmp_path)
    before = digest(lib)
    code, _, err = call(capsys, "library", "add-standing", str(lib), "--seconds", "2")
    assert code == 2 and "SKM002" in err and "--force" in err
    assert digest(lib) == before
    assert call(capsys, "library", "add-standing", str(lib), "--seconds", "2", "--force")[0] == 0
