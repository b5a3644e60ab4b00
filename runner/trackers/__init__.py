"""The registered trackers, by name; a ``.json`` path names a declarative tracker spec."""

from __future__ import annotations

from pathlib import Path

from skillmotion_runner.trackers.base import Proprio, Tracker, TrackerSpec

TRACKERS: dict[str, str] = {
    "twist2": "TWIST2 general motion tracker (ONNX)",
    "holosoma-wbt-ppo": "holosoma whole-body tracking, PPO (ONNX)",
    "holosoma-wbt-fastsac": "holosoma whole-body tracking, FastSAC (ONNX)",
    "holosoma-loco": "holosoma velocity-command walking (ONNX): follows the reference root only",
    "pd": "joint PD toward the reference, no policy (baseline)",
    "kinematic": "state set from the reference, no dynamics",
}


def is_spec_file(name: str) -> bool:
    """A tracker named by a declarative spec file (``my_tracker.json``) rather than a built-in name."""
    return name.endswith(".json")


def make_tracker(name: str, policy_path: Path | None = None) -> Tracker:
    """A fresh tracker instance (trackers keep per-episode state); policies load on first use."""
    from skillmotion_io.core.errors import UsageError

    if is_spec_file(name):
        from skillmotion_runner.trackers.declarative import DeclarativeTracker

        return DeclarativeTracker(Path(name), policy_path)
    if name not in TRACKERS:
        raise UsageError(f"unknown tracker {name!r}; known: {', '.join(TRACKERS)}", field="tracker")
    if name == "twist2":
        from skillmotion_runner.trackers.twist2 import Twist2Tracker

        return Twist2Tracker(policy_path)
    if name.startswith("holosoma-wbt-"):
        from skillmotion_runner.trackers.holosoma import HolosomaWbtTracker

        return HolosomaWbtTracker(name, policy_path)
    if name == "holosoma-loco":
        from skillmotion_runner.trackers.holosoma import HolosomaLocoTracker

        return HolosomaLocoTracker(name, policy_path)
    from skillmotion_runner.trackers.simple import KinematicTracker, PdTracker

    return PdTracker() if name == "pd" else KinematicTracker()


__all__ = ["TRACKERS", "Proprio", "Tracker", "TrackerSpec", "is_spec_file", "make_tracker"]
