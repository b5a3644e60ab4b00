"""The admission gate's physical-trackability check, implemented with the runner.

The asset is executed and then left: from its last frame through a short blend into
standing and a stand (0.5 s + 1.5 s). Measured with TWIST2: jump_degree_level1,
jump_forward_level4 and kick_level3 survive alone only because the clip stops, and
fall 0.1-1.7 s after their end. When leaving at the last frame fails, earlier exit
frames are tried, latest first, so the composer knows where it may still splice out.
``check_many`` checks many assets with lockstep batches of these episodes (``skillmotion_runner.batch``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from skillmotion_io.ingest.admission import TRACKABILITY_CHECK, TrackabilityResult
from skillmotion_io.model import Evidence, ExitFeasibility, SkillAsset
from skillmotion_io.model.execution import utc_now
from skillmotion_io.motion.standing import append_exit_to_standing
from skillmotion_io.version import LIBRARY_VERSION
from skillmotion_runner.batch import EpisodeJob, run_episodes
from skillmotion_runner.episode_config import EpisodeConfig
from skillmotion_runner.records import EpisodeRecord, Segment
from skillmotion_runner.reference import Reference
from skillmotion_runner.trackers import make_tracker


@dataclass(frozen=True, kw_only=True)
class ExitCheckConfig:
    tracker: str = "twist2"
    transition_s: float = 0.5
    stand_s: float = 1.5
    earlier_exits: int = 3  # exit frames tried before the last one when that fails
    earlier_step_s: float = 0.5  # spacing of those tries, going back from the end
    seed: int = 0


class ExitTrackabilityCheck:
    """``TrackabilityCheck`` for the admission gate (see ``skillmotion_io.ingest.admission``)."""

    def __init__(self, config: ExitCheckConfig = ExitCheckConfig()) -> None:
        self.config = config
        self.tracker = make_tracker(config.tracker)

    def exit_reference(self, asset: SkillAsset, frame: int) -> Reference:
        """The asset up to ``frame``, then the blend into standing and the stand."""
        cfg = self.config
        traj, start = append_exit_to_standing(asset.trajectory, asset.execution.embodiment, from_frame=frame,
                                              transition_s=cfg.transition_s, stand_s=cfg.stand_s)
        segments = (Segment(name=asset.id, kind="skill", start_frame=0, end_frame=start),
                    Segment(name="exit to standing", kind="exit", start_frame=start, end_frame=traj.num_frames))
        return Reference(traj, f"{asset.id} (exit at frame {frame})", segments)

    def _run(self, tries: list[tuple[SkillAsset, int]]) -> list[EpisodeRecord]:
        """The exit episodes of (asset, exit frame) pairs, as one lockstep batch."""
        config = EpisodeConfig(seed=self.config.seed)
        return run_episodes([EpisodeJob(self.exit_reference(a, f), config) for a, f in tries], self.tracker)

    def __call__(self, asset: SkillAsset) -> TrackabilityResult:
        return self.check_many([asset])[0]

    def check_many(self, assets: Sequence[SkillAsset]) -> list[TrackabilityResult]:
        """``__call__`` for many assets at once: each round of exit episodes (the last frame for all, then
        earlier frames for those still looking) runs as one batch; results in input order, each the
        same as the asset checked alone."""
        cfg = self.config
        lasts = [a.trajectory.num_frames - 1 for a in assets]
        records = self._run(list(zip(assets, lasts)))
        checked = [[last] for last in lasts]
        latest: list[int | None] = [None] * len(assets)
        clip_end = [last / a.trajectory.fps for a, last in zip(assets, lasts)]
        # the skill itself was tracked; leaving it at the end was not survivable: try earlier exits
        looking = [i for i, r in enumerate(records) if not r.success and r.fall_time is not None
                   and r.fall_time > clip_end[i]]
        for k in range(1, cfg.earlier_exits + 1):
            tries = []
            for i in looking:
                frame = lasts[i] - k * max(int(round(cfg.earlier_step_s * assets[i].trajectory.fps)), 1)
                if frame > 0:
                    checked[i].append(frame)
                    tries.append((i, frame))
            outcomes = self._run([(assets[i], f) for i, f in tries]) if tries else []
            for (i, frame), rec in zip(tries, outcomes):
                if rec.success:
                    latest[i] = frame
            looking = [i for i, _ in tries if latest[i] is None]
            if not looking:
                break
        return [self._result(r, clip_end[i], checked[i], latest[i]) for i, r in enumerate(records)]

    def _result(self, record: EpisodeRecord, clip_end_s: float, checked: list[int],
                latest: int | None) -> TrackabilityResult:
        cfg = self.config
        measured: dict = {"tracker": cfg.tracker, "start_frame": 0,
                          "mean_joint_error": round(record.mean_joint_error, 4),
                          "peak_joint_error": round(record.max_joint_error, 4),
                          "fall_time": record.fall_time, "fall_cause": record.fall_cause,
                          "clip_duration_s": round(clip_end_s, 3)}
        if record.success:
            feasibility = ExitFeasibility(feasible=True, latest_feasible_frame=checked[0], tracker=cfg.tracker,
                                          transition_s=cfg.transition_s, stand_s=cfg.stand_s,
                                          checked_frames=(checked[0],))
            result = "pass"
        elif record.fall_time is not None and record.fall_time > clip_end_s:
            feasibility = ExitFeasibility(feasible=False, latest_feasible_frame=latest, tracker=cfg.tracker,
                                          transition_s=cfg.transition_s, stand_s=cfg.stand_s,
                                          checked_frames=tuple(checked))
            measured["exit_falls_after_clip_s"] = round(record.fall_time - clip_end_s, 3)
            result = "warn"
        else:
            feasibility = None
            result = "fail"
        measured["checked_exit_frames"] = checked
        if feasibility is not None:  # this tracker's own exits (boundary.exit.feasibility keeps one tracker's)
            measured["latest_feasible_exit_frame"] = feasibility.latest_feasible_frame
        evidence = Evidence(check=TRACKABILITY_CHECK, result=result, tool=f"skillmotion.runner/{cfg.tracker}",
                            tool_version=LIBRARY_VERSION, time=utc_now(), measured=measured)
        return TrackabilityResult(evidence=evidence, exit_feasibility=feasibility)


def twist2_check() -> ExitTrackabilityCheck:
    return ExitTrackabilityCheck(ExitCheckConfig(tracker="twist2"))


def holosoma_wbt_ppo_check() -> ExitTrackabilityCheck:
    return ExitTrackabilityCheck(ExitCheckConfig(tracker="holosoma-wbt-ppo"))


def holosoma_loco_check() -> ExitTrackabilityCheck:
    return ExitTrackabilityCheck(ExitCheckConfig(tracker="holosoma-loco"))
