"""The recovery controllers, one per ``RecoveryConfig.controller``: ``tracker`` (the tracker in control
settles to a stand, ``settle``, the default), ``loco`` (holosoma LOCO steps, ``loco``) and ``auto`` (LOCO
where a push carries the robot off, else settling, ``auto``). Each takes the robot over
(``takeover``), steps until it is stable or the recovery has failed, and hands it back (``hand_back``)."""

from __future__ import annotations

from skillmotion_runner.recovery.config import RecoveryConfig
from skillmotion_runner.recovery.controllers.auto import ChoosingController
from skillmotion_runner.recovery.controllers.loco import RecoveryController
from skillmotion_runner.recovery.controllers.settle import SettleController
from skillmotion_runner.trackers.base import Tracker


def make_controller(config: RecoveryConfig, loco: Tracker | None = None) -> RecoveryController:
    """The recovery controller ``config.controller`` names (``loco``: LOCO's tracker, made when None)."""
    if config.controller == "tracker":
        return SettleController(config)
    if config.controller == "auto":
        return ChoosingController(config, loco)
    return RecoveryController(loco, config)
