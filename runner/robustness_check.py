"""Robustness evidence: how often a tracker gets through an asset under drawn perturbations.

The admission gate's check (``skillmotion_runner.trackability``) executes an asset once, nominally.
Under latency, pushes, noise and weaker motors a tracker falls inside some assets far more often
than inside others of the same label, and a composer that knows the conditions execution will meet
can prefer the ones it survives. This check executes each asset as the gate's check does (from frame 0
to its last frame, then into standing) under ``draws`` seeded draws of a perturbation profile, all
assets and draws as one lockstep batch (``skillmotion_runner.batch``), and records per asset how many
draws it got through to the clip's end (SPEC.md section 7.2). Registered as ``mujoco`` under ``skillmotion.robustness_checks``. A fall after the clip's end, while
leaving into standing, is the exit's matter (section 6) and does not count against the asset.
"""

from __future__ import annotations

from collections.abc import Sequence

from skillmotion_io.ingest.admission import TrackabilityResult
from skillmotion_io.ingest.robustness import ROBUSTNESS_CHECK, RobustnessSpec
from skillmotion_io.model import Evidence, SkillAsset
from skillmotion_io.model.execution import utc_now
from skillmotion_io.version import LIBRARY_VERSION
from skillmotion_runner.batch import EpisodeJob, run_episodes
from skillmotion_runner.episode_config import draw_configs
from skillmotion_runner.perturb import perturbation_profile
from skillmotion_runner.records import EpisodeRecord
from skillmotion_runner.trackability import ExitCheckConfig, ExitTrackabilityCheck


class RobustnessCheck:
    """``skillmotion_io.ingest.robustness.RobustnessCheck``: ``spec.draws`` draws of ``spec.conditions``
    (seeds ``spec.seed`` .. ``spec.seed + draws - 1``) per asset with ``spec.tracker``."""

    def __init__(self, spec: RobustnessSpec) -> None:
        self.validate(spec)
        self.spec = spec
        self._exit = ExitTrackabilityCheck(ExitCheckConfig(tracker=spec.tracker))

    @staticmethod
    def validate(spec: RobustnessSpec) -> None:
        """A usage error naming the profiles where ``spec.conditions`` is none of them."""
        perturbation_profile(spec.conditions)

    def __call__(self, asset: SkillAsset) -> TrackabilityResult:
        return self.check_many([asset])[0]

    def check_many(self, assets: Sequence[SkillAsset]) -> list[TrackabilityResult]:
        """Every asset under every draw, as one batch; results in input order."""
        s = self.spec
        configs = draw_configs(s.conditions, s.draws, s.seed)
        jobs = [EpisodeJob(self._exit.exit_reference(a, a.trajectory.num_frames - 1), config)
                for a in assets for config in configs]
        records = run_episodes(jobs, self._exit.tracker)
        return [self._result(a, records[i * s.draws:(i + 1) * s.draws]) for i, a in enumerate(assets)]

    def _result(self, asset: SkillAsset, records: Sequence[EpisodeRecord]) -> TrackabilityResult:
        s = self.spec
        clip_end = (asset.trajectory.num_frames - 1) / asset.trajectory.fps
        fell_in = [r.fall_time for r in records if not r.success and (r.fall_time is None or r.fall_time <= clip_end)]
        survived = len(records) - len(fell_in)
        errors = [r.mean_joint_error for r in records if r.mean_joint_error == r.mean_joint_error]
        measured: dict = {"tracker": s.tracker, "conditions": s.conditions, "draws": s.draws, "survived": survived,
                          "seeds": [s.seed + j for j in range(s.draws)], "start_frame": 0,
                          "clip_duration_s": round(clip_end, 3),
                          "mean_joint_error": round(sum(errors) / len(errors), 4) if errors else None,
                          "fall_times": [None if t is None else round(t, 3) for t in fell_in]}
        result = "pass" if survived == s.draws else "fail" if survived == 0 else "warn"
        evidence = Evidence(check=ROBUSTNESS_CHECK, result=result, tool=f"skillmotion.runner/{s.tracker}",
                            tool_version=LIBRARY_VERSION, time=utc_now(), measured=measured)
        return TrackabilityResult(evidence=evidence)

