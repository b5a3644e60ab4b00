"""The admission gate's physical-trackability check, implemented with the runner.

The asset is executed and then left: from its last frame through a short blend into
standing and a stand (0.5 s + 1.5 s). Measured with TWIST2: jump_degree_level1,
jump_forward_level4 and kick_level3 survive alone only because the clip stops, and
fall 0.1-1.7 s after their end. When leaving at the last frame fails, earlier exit
frames are tried, latest first, so the composer knows where it may still splice out.
"""

from __future__ import annotations

from dataclasses import dataclass

from runner.execute import EpisodeConfig, run_episode
from runner.records import Segment
from runner.reference import Reference
from runner.trackers import make_tracker
from skillmotion_io.admission import TrackabilityResult
from skillmotion_io.model import Evidence, ExitFeasibility, SkillAsset
from skillmotion_io.model.execution import utc_now
from skillmotion_io.standing import append_exit_to_standing
from skillmotion_io.version import LIBRARY_VERSION


@dataclass(frozen=True, kw_only=True)
class ExitCheckConfig:
    tracker: str = "twist2"
    transition_s: float = 0.5
    stand_s: float = 1.5
    earlier_exits: int = 3  # exit frames tried before the last one when that fails
    earlier_step_s: float = 0.5  # spacing of those tries, going back from the end
    seed: int = 0


class ExitTrackabilityCheck:
    """``TrackabilityCheck`` for the admission gate (see ``skillmotion_io.admission``)."""

    def __init__(self, config: ExitCheckConfig = ExitCheckConfig()) -> None:
        self.config = config
        self.tracker = make_tracker(config.tracker)

    def _leave_at(self, asset: SkillAsset, frame: int):
        cfg = self.config
        traj, start = append_exit_to_standing(asset.trajectory, asset.execution.embodiment, from_frame=frame,
                                              transition_s=cfg.transition_s, stand_s=cfg.stand_s)
        segments = (Segment(name=asset.id, kind="skill", start_frame=0, end_frame=start),
                    Segment(name="exit to standing", kind="exit", start_frame=start, end_frame=traj.num_frames))
        ref = Reference(traj, f"{asset.id} (exit at frame {frame})", segments)
        return run_episode(ref, self.tracker, EpisodeConfig(seed=cfg.seed)), start

    def __call__(self, asset: SkillAsset) -> TrackabilityResult:
        cfg = self.config
        last = asset.trajectory.num_frames - 1
        clip_end_s = last / asset.trajectory.fps
        record, _ = self._leave_at(asset, last)
        measured: dict = {"tracker": cfg.tracker, "start_frame": 0,
                          "mean_joint_error": round(record.mean_joint_error, 4),
                          "peak_joint_error": round(record.max_joint_error, 4),
                          "fall_time": record.fall_time, "fall_cause": record.fall_cause,
                          "clip_duration_s": round(clip_end_s, 3)}
        checked = [last]
        if record.success:
            feasibility = ExitFeasibility(feasible=True, latest_feasible_frame=last, tracker=cfg.tracker,
                                          transition_s=cfg.transition_s, stand_s=cfg.stand_s, checked_frames=(last,))
            result = "pass"
        elif record.fall_time is not None and record.fall_time > clip_end_s:
            # the skill itself was tracked; leaving it at the end was not survivable: try earlier exits
            latest = None
            step = max(int(round(cfg.earlier_step_s * asset.trajectory.fps)), 1)
            for k in range(1, cfg.earlier_exits + 1):
                frame = last - k * step
                if frame <= 0:
                    break
                checked.append(frame)
                rec, _ = self._leave_at(asset, frame)
                if rec.success:
                    latest = frame
                    break
            feasibility = ExitFeasibility(feasible=False, latest_feasible_frame=latest, tracker=cfg.tracker,
                                          transition_s=cfg.transition_s, stand_s=cfg.stand_s,
                                          checked_frames=tuple(checked))
            measured["exit_falls_after_clip_s"] = round(record.fall_time - clip_end_s, 3)
            result = "warn"
        else:
            feasibility = None
            result = "fail"
        measured["checked_exit_frames"] = checked
        evidence = Evidence(check="physical_trackability", result=result, tool=f"skillmotion.runner/{cfg.tracker}",
                            tool_version=LIBRARY_VERSION, time=utc_now(), measured=measured)
        return TrackabilityResult(evidence=evidence, exit_feasibility=feasibility)


def twist2_check() -> ExitTrackabilityCheck:
    return ExitTrackabilityCheck(ExitCheckConfig(tracker="twist2"))


def holosoma_wbt_ppo_check() -> ExitTrackabilityCheck:
    return ExitTrackabilityCheck(ExitCheckConfig(tracker="holosoma-wbt-ppo"))


def holosoma_loco_check() -> ExitTrackabilityCheck:
    return ExitTrackabilityCheck(ExitCheckConfig(tracker="holosoma-loco"))
