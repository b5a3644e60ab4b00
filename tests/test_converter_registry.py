"""The converter registry is the ``skillmotion.converters`` entry-point group, in priority order."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

from skillmotion_io.converters import registry
from skillmotion_io.converters.base import ENTRY_POINT_GROUP
from skillmotion_io.converters.npz_formats import HdmiNpzConverter
from skillmotion_io.core import plugins
from skillmotion_io.core.errors import UsageError

ROOT = Path(__file__).resolve().parents[1]


def test_the_builtins_are_the_pyproject_entry_points_in_detection_order():
    table = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"][ENTRY_POINT_GROUP]
    found = registry.available_converters()
    assert set(table) <= set(found)
    for name, cls in found.items():
        if name in table:
            assert table[name] == f"{cls.__module__}:{cls.__qualname__}"
    builtin = [n for n in found if n in table]
    # a refining format first: HDMI is BeyondMimic's arrays plus a meta.json
    assert builtin == ["unitree-csv", "kimodo-csv", "hdmi-npz", "holosoma-npz", "beyondmimic-npz", "phc-pkl",
                       "gmr-pkl"]


@dataclass
class _Dist:
    name: str


@dataclass
class _EntryPoint:
    """What the registry reads of an importlib.metadata.EntryPoint: name, load() and dist."""

    name: str
    value: str
    dist: _Dist
    group: str = ENTRY_POINT_GROUP

    def load(self) -> object:
        return EntryPoint(self.name, self.value, self.group).load()


def _ep(name: str, value: str, dist: str) -> _EntryPoint:
    return _EntryPoint(name, value, _Dist(dist))


def test_plugins_load_after_builtins_and_never_replace_them(monkeypatch):
    eps = [
        _ep("zz-plugin", "json:JSONDecoder", "someone-else"),  # any class: no subclass check, priority 100
        _ep("hdmi-npz", "json:JSONEncoder", "someone-else"),  # shadows a built-in: ignored
        _ep("broken", "no_such_module_here:Nothing", "someone-else"),  # fails to load: left out
        _ep("hdmi-npz", "skillmotion_io.converters.npz_formats:HdmiNpzConverter", "skillmotion"),
    ]
    monkeypatch.setattr(plugins, "entry_points", lambda group: [e for e in eps if e.group == group])
    registry._registered.cache_clear()
    try:
        found = registry.available_converters()
        assert list(found) == ["hdmi-npz", "zz-plugin"]
        assert found["hdmi-npz"] is HdmiNpzConverter
        with pytest.raises(UsageError, match="unknown format 'broken'"):
            registry.get_converter("broken")
    finally:
        registry._registered.cache_clear()


def test_a_builtin_that_fails_to_load_raises(monkeypatch):
    eps = [_ep("unitree-csv", "no_such_module_here:Nothing", "skillmotion")]
    monkeypatch.setattr(plugins, "entry_points", lambda group: eps)
    registry._registered.cache_clear()
    try:
        with pytest.raises(ModuleNotFoundError):
            registry.available_converters()
    finally:
        registry._registered.cache_clear()
