"""Two further arms of ``bench long-horizon``: CHOREO with tracker routing, and CHOREO with recovery.

* ``routing``: CHOREO composing with ``RoutingConfig(trackers=ROUTING_TRACKERS)``: each skill goes to
  the tracker whose admission evidence for its asset is best, and the episode hands over between
  trackers inside transitions (``skillmotion_runner.routing`` driven by ``skillmotion_runner.routed``). The benchmark
  library is gated with TWIST2 alone, so every asset carries TWIST2 evidence only; the others pay
  the missing-evidence penalty and TWIST2 wins every skill: on that library the arm is CHOREO with
  TWIST2 (no switch), and it separates from CHOREO only on a library built with several trackers
  (``skillmotion convert --check-tracking twist2,holosoma-wbt-ppo,holosoma-loco``).
* ``recovery``: CHOREO's composition executed with a fall predictor watching every step; on a
  prediction the tracker in control settles to a stand (``skillmotion_runner.recovery.controllers.settle``), and once stable the rest
  of the plan is composed again by CHOREO from the measured state (``skillmotion.library_replanner.LibraryReplanner`` on the same library)
  and the episode goes on (or, when the robot is stable near the interrupted reference, its tracker resumes it
  without a replan). Every prediction takes over (``RecoveryPolicy``'s default).
  Success is unchanged: every skill of the task's plan completes.

Both run one episode at a time (the supervisor's single-episode path), never in a lockstep batch.
The report adds, for the recovery arm, the recovery rate (predicted falls caught: stable within the
timeout) and the false-alarm rate (episodes with a takeover among those the plain CHOREO run of the
same task and seed completes).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

ROUTING_TRACKERS = ("twist2", "holosoma-wbt-ppo", "holosoma-loco")
ARMS = ("routing", "recovery")


def arm_config(variant: str, config: Any) -> Any:
    """The composer settings of arm ``variant`` from the benchmark's CHOREO settings."""
    if variant == "routing":
        from skillmotion_composer.config import RoutingConfig

        return replace(config, routing=RoutingConfig(trackers=ROUTING_TRACKERS))
    return config


def run_arm(variant: str, asset: Any, source: Any, config: Any, episode_config: Any, tracker: str, *,
            policy: Any = None, make_predictor: Any = None) -> dict[str, Any]:
    """One episode of arm ``variant`` on the composed ``asset``: the episode record (a dict) with the
    supervisor's ``routing`` or ``recovery`` part; SKM803 (a tracker that cannot be made) as ``error``.
    ``policy``: the recovery arm's ``RecoveryPolicy`` (default: the supervisor's; the study
    ``bench/studies/recovery_trial.py`` gives others); ``make_predictor``: makes the fall predictor instead (``skillmotion_runner.recovery.supervise.Supervisor``)."""
    from skillmotion.library_replanner import LibraryReplanner
    from skillmotion_runner.jobs import is_routed, tracker_for
    from skillmotion_runner.recovery.config import DEFAULT_POLICY
    from skillmotion_runner.recovery.predict import FallPredictor
    from skillmotion_runner.recovery.recover_jobs import recovery_tracker_for
    from skillmotion_runner.recovery.supervise import Supervisor
    from skillmotion_runner.reference import Reference
    from skillmotion_runner.routed import run_routed
    from skillmotion_runner.routing import RoutedTracker, RoutingError

    reference = Reference.of_asset(asset)
    plan = list(asset.semantic.provenance.composition.plan)
    if variant == "routing":
        runner_tracker: Any = tracker_for(tracker)
        if is_routed(asset, tracker):
            try:
                runner_tracker = RoutedTracker.for_asset(asset, reference, default=tracker,
                                                         make=lambda n: tracker_for(n).fork())
            except RoutingError as exc:
                return {"error": f"{exc.code} {exc.message}"}
        return run_routed(reference, runner_tracker, episode_config).to_dict()
    policy = policy or DEFAULT_POLICY
    replanner = LibraryReplanner(source, config=config)
    return Supervisor(reference, tracker_for(tracker).fork(), episode_config, policy=policy,
                      replanner=replanner, plan=plan,
                      recovery_tracker=recovery_tracker_for(policy.recovery.controller),
                      make_predictor=make_predictor or FallPredictor).run().to_dict()


def rescore(record: dict[str, Any], episode: dict[str, Any]) -> None:
    """After replans, score the record by the original plan: progress is the share of planned skills
    completed, and a boundary whose two skills both completed (in any phase) is a successful switch.
    A routed episode's record keeps which trackers its segments name and how many hand-overs it made."""
    routing = episode.get("routing")
    if routing is not None:
        record["routing"] = {"trackers": sorted(set(routing["segment_trackers"]) - {None}),
                             "switches": len(routing["switches"])}
    rec = episode.get("recovery")
    if rec is None:
        return
    done = rec["plan_completed"]
    record["recovery"] = {k: rec.get(k, 0) for k in ("predictions", "unconfirmed", "takeovers", "caught", "failed",
                                                      "handbacks", "replans")}
    record["progress"] = sum(done) / len(done) if done else 0.0
    if not (rec["replans"] or rec.get("handbacks")):
        return
    for b in record.get("boundaries", []):
        if done[b["index"]] and done[b["index"] + 1]:
            b.update(reached=True, transition_completed=True, entered=True, success=True, fall_attributed=False)


def recovery_rates(records: list[dict[str, Any]], arm: str = "recovery", plain: str = "choreo") -> dict[str, Any]:
    """Recovery rate (predicted falls caught) and false-alarm rate (episodes with a takeover among those the
    plain run of the same task, tracker and seed completes), with 95 % Wilson intervals."""
    from skillmotion_bench.stats import rate

    key = lambda r: (r["task_id"], r["tracker"], r["seed"])  # noqa: E731
    mine = [r for r in records if r["variant"] == arm and "recovery" in r]
    plain_ok = {key(r) for r in records if r["variant"] == plain and r.get("success")}
    plain_run = {key(r) for r in records if r["variant"] == plain}
    name = lambda r: f"{r['task_id']} seed {r['seed']}"  # noqa: E731
    saved = sorted(name(r) for r in mine if r.get("success") and key(r) in plain_run - plain_ok)
    lost = sorted(name(r) for r in mine if not r.get("success") and key(r) in plain_ok)
    predicted = sum(r["recovery"]["takeovers"] for r in mine)
    caught = sum(r["recovery"]["caught"] for r in mine)
    alarms = [r for r in mine if key(r) in plain_ok]
    total = lambda k: sum(r["recovery"].get(k, 0) for r in mine)  # noqa: E731
    return {"episodes": len(mine), "takeovers": predicted, "caught": caught, "replans": total("replans"),
            "handbacks": total("handbacks"), "unconfirmed": total("unconfirmed"),
            "recovery_rate": rate(caught, predicted),
            "false_alarm_rate": rate(sum(1 for r in alarms if r["recovery"]["takeovers"]), len(alarms)),
            "saved": len(saved), "saved_episodes": saved, "lost": len(lost), "lost_episodes": lost}


def recovery_markdown(rates: dict[str, Any]) -> str:
    """The report's paragraph on the recovery arm."""
    def pct(q: dict[str, Any]) -> str:
        if q["rate"] is None:
            return "-"
        lo, hi = q["ci95"]
        return f"{q['k']}/{q['n']} = {100 * q['rate']:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"

    return ("\nRecovery arm (CHOREO with the fall predictor, the tracker settling to a stand and CHOREO replanning from the "
            f"measured state): {rates['episodes']} episodes, {rates['takeovers']} takeovers, "
            f"{rates.get('unconfirmed', 0)} predictions the confirmation rule did not confirm, "
            f"{rates.get('handbacks', 0)} hand-backs, {rates['replans']} replans. Recovery rate (predicted falls caught): {pct(rates['recovery_rate'])}. False-alarm rate "
            f"(episodes with a takeover among those plain CHOREO completes on the same task and seed): "
            f"{pct(rates['false_alarm_rate'])}. Episodes completed only with recovery: {rates['saved']}"
            + _named(rates.get("saved_episodes", ())) + "; completed only without it: "
            + f"{rates.get('lost', 0)}" + _named(rates.get("lost_episodes", ())) + ".\n")


def _named(episodes: Any) -> str:
    return f" ({', '.join(episodes)})" if episodes else ""


def routing_summary(records: list[dict[str, Any]], arm: str = "routing") -> dict[str, Any]:
    """How many routing episodes handed over at all, the hand-overs, and the episodes by tracker named."""
    mine = [r for r in records if r["variant"] == arm]
    by_tracker: dict[str, int] = {}
    for r in mine:
        for name in r.get("routing", {}).get("trackers", []):
            by_tracker[name] = by_tracker.get(name, 0) + 1
    return {"episodes": len(mine), "with_switches": sum(1 for r in mine if r.get("routing", {}).get("switches")),
            "switches": sum(r.get("routing", {}).get("switches", 0) for r in mine),
            "episodes_naming": dict(sorted(by_tracker.items())),
            "unrouted": sum(1 for r in mine if "routing" not in r)}


def routing_markdown(summary: dict[str, Any]) -> str:
    """The report's paragraph on the routing arm."""
    named = ", ".join(f"{k} {v}" for k, v in summary["episodes_naming"].items()) or "none"
    return (f"\nRouting arm: {summary['episodes']} episodes, {summary['with_switches']} with a tracker hand-over "
            f"({summary['switches']} hand-overs); episodes whose segments name each tracker: {named}; "
            f"compositions naming no tracker (routing chose the default for every skill, or no record of it): "
            f"{summary['unrouted']}.\n")
