"""Motion sources other than datasets, turned into SkillMotion assets through the same gate.

``rl_policy``: a pretrained RL policy rolled out in MuJoCo under a command schedule
(``schedule``); ``loco_rollouts.json`` is the fixed, seeded set for the holosoma LOCO
walking policy; ``skillmotion rollout`` (``cli``) runs a set into a library.

``generative``: a small label-conditioned motion diffusion model (``models/``, sampled
with onnxruntime; trained by ``train_diffusion``, which needs torch), whose samples go
through the same gate; ``skillmotion generate`` (``generative_cli``) writes them into a
library. This package re-exports only the RL-policy names.
"""

from runner.sources.rl_policy import (
    DEFAULT_SET,
    PolicySource,
    Recording,
    RolloutReport,
    RolloutSet,
    RolloutSpec,
    admit_rollout,
    convert_rollouts,
    load_rollout_set,
    rollout,
    simulate,
    to_asset,
)
from runner.sources.schedule import Command, CommandReference, CommandSchedule, describe, kind_of

__all__ = ["DEFAULT_SET", "Command", "CommandReference", "CommandSchedule", "PolicySource", "Recording",
           "RolloutReport", "RolloutSet", "RolloutSpec", "admit_rollout", "convert_rollouts", "describe",
           "kind_of", "load_rollout_set", "rollout", "simulate", "to_asset"]
