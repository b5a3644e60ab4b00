"""RL-policy rollouts as SkillMotion assets: a policy is a motion source like a dataset.

A pretrained policy (:mod:`~skillmotion_sources.rl_policy.policy`, any runner tracker that reads a
velocity command; default holosoma LOCO) is rolled out in MuJoCo under a command
schedule (:mod:`~skillmotion_sources.rl_policy.schedule`) by :mod:`~skillmotion_sources.rl_policy.simulate`;
:mod:`~skillmotion_sources.rl_policy.assets` makes the recording a canonical asset and gates it;
:mod:`~skillmotion_sources.rl_policy.rollout_set` reads named, seeded sets (``loco_rollouts.json``
is the fixed LOCO set); :mod:`~skillmotion_sources.rl_policy.convert` runs a set into a library
through :mod:`skillmotion_sources.source_intake`; ``skillmotion rollout`` (:mod:`~skillmotion_sources.rl_policy.cli`)
is the command. Importing this package loads MuJoCo (the runner's scene).
"""

from skillmotion_sources.rl_policy.assets import CONVERTER, SOURCE_KIND, admit_rollout, rollout, to_asset
from skillmotion_sources.rl_policy.convert import PolicyRollout, convert_rollouts, run_rollout_job
from skillmotion_sources.rl_policy.policy import DEFAULT_POLICY, PolicySource, cached_source
from skillmotion_sources.rl_policy.rollout_set import (
           DEFAULT_SET,
           RolloutSet,
           RolloutSpec,
           load_rollout_set,
           select_rollouts,
)
from skillmotion_sources.rl_policy.schedule import (
           Command,
           CommandReference,
           CommandSchedule,
           describe,
           kind_of,
)
from skillmotion_sources.rl_policy.simulate import Recording, achieved_velocity, simulate

__all__ = ["CONVERTER", "DEFAULT_POLICY", "DEFAULT_SET", "SOURCE_KIND", "Command", "CommandReference",
           "CommandSchedule", "PolicyRollout", "PolicySource", "Recording", "RolloutSet", "RolloutSpec", "achieved_velocity", "admit_rollout", "cached_source", "convert_rollouts",
           "describe", "kind_of", "load_rollout_set", "rollout", "run_rollout_job", "select_rollouts", "simulate",
           "to_asset"]
