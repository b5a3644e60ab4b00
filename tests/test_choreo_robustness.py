"""CHOREO's robustness: relative bounds, seams at joint stops, evidence-aware ranking, supported entries,
composition without a standing asset."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from skillmotion_composer.choreo import SeamChecker
from skillmotion_composer.clip import Clip
from skillmotion_composer.compose import Composer
from skillmotion_composer.config import DEFAULT_CONFIG, EntryConfig
from skillmotion_composer.entry import supported_frames
from skillmotion_composer.evidence import ExecutionEvidence, asset_penalty
from skillmotion_composer.validation import JointBounds, check_frames
from skillmotion_io.cli.main import main as skillmotion
from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_io.ingest.admission import admit
from skillmotion_io.ingest.convert_job import SourceFile, convert_file
from skillmotion_io.model import Evidence
from skillmotion_io.model.boundary import ExitFeasibility

PROFILE = "unitree_g1_29dof"
WALKS = ["twist2/example_motions/0807_yanjie_walk_003.pkl", "twist2/example_motions/0807_yanjie_walk_008.pkl"]
SQUAT = "gmt/motions/squat.pkl"


def _real(shared_motions, rel: str, label: str):
    res = convert_file(SourceFile(path=shared_motions / rel, dataset=rel.split("/")[0], licence=None, explicit=True))
    assert res.error is None, res.error
    return [a.replace(semantic=replace(a.semantic, label=label)) for a in res.assets]


@pytest.fixture(scope="module")
def walks(shared_motions):
    return [a for rel in WALKS for a in _real(shared_motions, rel, "walk")]


@pytest.fixture(scope="module")
def squat(shared_motions):
    return _real(shared_motions, SQUAT, "squat")[0]


def _bounds(asset) -> JointBounds:
    return JointBounds.of(get_profile(PROFILE), asset.trajectory.joint_names)


def test_a_seam_between_endpoints_at_a_joint_limit_passes_and_stays_inside(squat):
    """Endpoints already at an ankle's stop: the absolute rule rejected every such seam; a seam that
    adds nothing beyond its endpoints passes, and one that would overshoot is bent back to the stop."""
    b = _bounds(squat)
    j = b.names.index("left_ankle_roll_joint")
    q0 = np.asarray(squat.trajectory.joint_pos[0], dtype=np.float64).copy()
    q1 = np.asarray(squat.trajectory.joint_pos[-1], dtype=np.float64).copy()
    q0[j], q1[j] = b.upper[j], b.upper[j] - 0.02  # the exit sits exactly at the stop
    qd0 = np.zeros_like(q0)
    qd0[j] = 1.5  # and still moves into it: an unconstrained quintic overshoots
    z = np.zeros_like(q0)
    checker = SeamChecker(b, DEFAULT_CONFIG, 30.0)
    frames = checker.frames((q0[None], qd0[None], z[None]), (q1[None], z[None], z[None]), 15)[0]
    assert frames[:, j].max() <= b.upper[j] + 1e-12  # never past the stop
    assert frames[0, j] == b.upper[j] and frames[-1, j] == q1[j]  # endpoints untouched
    plans = checker.check((q0[None], qd0[None], z[None]), (q1[None], z[None], z[None]),
                          (np.array([0.75]), np.array([0.75])))
    assert plans[0].excess == 0.0 and not plans[0].problems
    # the same frames judged against their endpoints pass; pushed 0.05 rad further past the stop, they do not
    assert check_frames(frames, 30.0, b, DEFAULT_CONFIG.bounds).ok
    worse = frames.copy()
    worse[5:10, j] = b.upper[j] + 0.05
    res = check_frames(worse, 30.0, b, DEFAULT_CONFIG.bounds)
    assert not res.ok and "left_ankle_roll_joint" in res.problems[0] and res.excess == pytest.approx(
        (0.05 - DEFAULT_CONFIG.bounds.limit_tolerance) / 0.1)


def _with_evidence(asset, *, mean: float, peak: float, result: str = "pass", tracker: str = "twist2",
                   extra: dict | None = None):
    ev = Evidence(check="physical_trackability", result=result, tool=f"skillmotion.runner/{tracker}",
                  tool_version="test", time="2026-01-01T00:00:00Z",
                  measured={"tracker": tracker, "start_frame": 0, "mean_joint_error": mean, "peak_joint_error": peak,
                            **(extra or {})})
    adm = replace(asset.execution.admission, evidence=asset.execution.admission.evidence + (ev,))
    return asset.replace(execution=replace(asset.execution, admission=adm))


def test_execution_evidence_changes_which_asset_is_chosen(walks, squat):
    """Two walks; whichever the tracker followed badly is passed over, and the boundary records why."""
    clips = lambda a, b: {"squat": [Clip(squat)], "walk": [Clip(a), Clip(b)]}  # noqa: E731
    w0, w1 = walks[0], walks[1]
    plain = Composer(clips(w0, w1), standing=None, profile=PROFILE).compose(["squat", "walk"])
    picked = plain.chosen[1]
    bad = [w for w in (w0, w1) if w.id == picked][0]
    good = [w for w in (w0, w1) if w.id != picked][0]
    informed = Composer(clips(_with_evidence(bad, mean=0.16, peak=0.5), _with_evidence(good, mean=0.06, peak=0.12)),
                        standing=None, profile=PROFILE).compose(["squat", "walk"])
    assert informed.chosen[1] == good.id != picked
    b = informed.boundaries[0]
    assert b.tracker == "twist2" and b.score is not None and b.score >= b.d
    # evidence for another tracker is no evidence for this one: both walks are equally unproven again
    other = Composer(clips(_with_evidence(bad, mean=0.16, peak=0.5, tracker="holosoma-wbt-ppo"), good),
                     standing=None, profile=PROFILE).compose(["squat", "walk"])
    assert other.chosen[1] == picked and "missing" in other.boundaries[0].evidence


def _with_robustness(asset, *, survived: int, draws: int = 4, conditions: str = "sim2real", tracker: str = "twist2"):
    ev = Evidence(check="perturbed_trackability", result="warn" if 0 < survived < draws else "pass" if survived else
                  "fail", tool=f"skillmotion.runner/{tracker}", tool_version="test", time="2026-01-01T00:00:00Z",
                  measured={"tracker": tracker, "conditions": conditions, "draws": draws, "survived": survived})
    adm = replace(asset.execution.admission, evidence=asset.execution.admission.evidence + (ev,))
    return asset.replace(execution=replace(asset.execution, admission=adm))


def test_robustness_evidence_changes_the_choice_only_under_its_conditions(walks, squat):
    """Both walks pass the gate's check; under sim2real the tracker fell in every draw of the one CHOREO
    picks nominally. Composed for sim2real the other is chosen and the boundary records the term; nominally,
    and for another profile, the choice is the nominal one (SPEC.md section 7.2)."""
    w0, w1 = (_with_evidence(w, mean=0.06, peak=0.12) for w in walks[:2])

    def pick(a, b, conditions: str) -> tuple[str, dict]:
        cfg = replace(DEFAULT_CONFIG, conditions=conditions)
        out = Composer({"squat": [Clip(squat)], "walk": [Clip(a), Clip(b)]}, standing=None, profile=PROFILE,
                       config=cfg).compose(["squat", "walk"])
        return out.chosen[1], out.boundaries[0].evidence

    picked, _ = pick(w0, w1, "nominal")
    bad, good = (w0, w1) if w0.id == picked else (w1, w0)
    fragile, robust = _with_robustness(bad, survived=0), _with_robustness(good, survived=4)
    chosen, terms = pick(fragile, robust, "sim2real")
    assert chosen == good.id != picked and "perturbed_falls" not in terms
    assert pick(fragile, robust, "nominal")[0] == picked
    assert pick(fragile, robust, "push")[0] == picked  # no evidence for push: nothing to charge
    chosen, terms = pick(_with_robustness(bad, survived=3), good, "sim2real")  # one fall in four: a quarter price
    if chosen == bad.id:
        assert terms["perturbed_falls"] == pytest.approx(DEFAULT_CONFIG.evidence.perturbed_falls * 0.25)
    else:
        assert chosen == good.id and "perturbed_falls" not in terms


def test_evidence_penalty_terms():
    cfg = DEFAULT_CONFIG.evidence
    none = ExecutionEvidence("twist2", None, None, None, None, ())
    assert asset_penalty(none, cfg) == {"missing": cfg.missing}
    easy = ExecutionEvidence("twist2", "pass", 0.05, 0.1, True, (0,))
    assert asset_penalty(easy, cfg) == {}
    hard = ExecutionEvidence("twist2", "warn", 0.12, 0.4, False, (0,))
    terms = asset_penalty(hard, cfg)
    assert terms["exit_infeasible"] == cfg.exit_infeasible
    assert terms["mean_error"] == pytest.approx((0.12 - cfg.mean_ref) / cfg.mean_scale)
    assert terms["peak_error"] == pytest.approx(cfg.w_peak * (0.4 - cfg.peak_ref) / cfg.peak_scale)


def test_entry_is_restricted_to_supported_frames(walks, squat):
    """A walk whose opening frames are made airborne (no foot contact, falling at 1 m/s) may be entered
    only at its first frame, however well the pose there matches."""
    walk = walks[0]
    traj = walk.trajectory
    contacts = np.asarray(traj.contacts, dtype=np.float32).copy()
    conf = np.ones_like(contacts)
    k = walk.boundary.entry.candidates
    contacts[1:k[-1] + 1] = 0.0
    airborne = walk.replace(trajectory=traj.with_arrays(contacts=contacts, contact_confidence=conf))
    clip = Clip(airborne)
    clip.vel = clip.vel.copy()
    clip.vel[1:k[-1] + 1, 2] = -1.0
    sup = supported_frames(clip, EntryConfig())
    assert not sup[list(k[1:])].any()
    result = Composer({"squat": [Clip(squat)], "walk": [clip]}, standing=None, profile=PROFILE).compose(
        ["squat", "walk"])
    assert result.boundaries[0].entry_frame == 0
    unrestricted = replace(DEFAULT_CONFIG, entry=EntryConfig(contact=0.0, max_vertical_speed=1e9))
    free = Composer({"squat": [Clip(squat)], "walk": [Clip(airborne)]}, standing=None, profile=PROFILE,
                    config=unrestricted).compose(["squat", "walk"])
    assert free.boundaries[0].score <= result.boundaries[0].score  # the restriction costs match quality, by design


def test_composing_a_freshly_converted_library_needs_no_standing_asset(shared_motions, tmp_path, capsys):
    lib = tmp_path / "lib.skm-lib"
    files = [str(shared_motions / WALKS[0]), str(shared_motions / SQUAT)]
    assert skillmotion(["convert", *files, "-o", str(lib), "--json"]) == 0
    capsys.readouterr()
    out = tmp_path / "out.skm.zip"
    labels = sorted({a.semantic.label for rel in (WALKS[0], SQUAT)
                     for a in convert_file(SourceFile(path=shared_motions / rel, dataset="x", licence=None,
                                                      explicit=True)).assets})
    assert skillmotion(["compose", "--plan", ",".join(labels), "-L", str(lib), "-o", str(out), "--json"]) == 0
    assert out.exists()
    capsys.readouterr()
    # a bridge is called for (delta 0) and there is no standing asset: a seam, and the boundary says how to fix it
    assert skillmotion(["compose", "--plan", ",".join(labels), "-L", str(lib), "-o", str(out), "--delta", "0",
                        "--force"]) == 0  # replacing the first composition
    from skillmotion_io.io import read_asset

    b = read_asset(out).semantic.provenance.composition.boundaries[0]
    assert b.decision == "seam" and any("add-standing" in w for w in b.warnings)


def test_an_empty_library_is_reported_as_empty_with_what_to_do(tmp_path, capsys):
    from skillmotion_io.library.store import Library

    lib = tmp_path / "empty.skm-lib"
    with Library(lib, mode="a"):
        pass
    assert skillmotion(["compose", "--plan", "walk,squat", "-L", str(lib), "-o", str(tmp_path / "x.skm.zip")]) == 1
    err = capsys.readouterr().err
    assert "SKM802" in err and "no admitted assets" in err and "skillmotion convert" in err


def test_hundreds_of_candidates_are_checked_in_one_pass(walks, squat):
    """Every walk entry x every squat exit, checked at once; at least the 256 best are built."""
    stand = admit(squat)
    many = [Clip(w.replace(id=f"{w.id}/{i}")) for i in range(30) for w in walks]
    comp = Composer({"squat": [Clip(stand)], "walk": many}, standing=None, profile=PROFILE)
    result = comp.compose(["squat", "walk"])
    n_pairs = len(Clip(stand).exit_frames) * sum(len(c.entry_frames) for c in many)
    assert n_pairs >= 256 and result.boundaries[0].decision in ("seam", "bridge")


def test_candidates_without_evidence_are_verified_by_simulation(walks, squat, twist2_policy):
    """The runner's MuJoCo verifier (an entry point the composer loads) executes the top candidates
    briefly; TWIST2 survives the first one; a PD controller with no policy survives none, and the
    boundary says the ranking stood."""
    from skillmotion_composer.transition_verifier import load_verifier

    verifier = load_verifier()
    clips = {"squat": [Clip(squat)], "walk": [Clip(w) for w in walks]}
    cfg = replace(DEFAULT_CONFIG, verify=replace(DEFAULT_CONFIG.verify, candidates=2))
    b = Composer(clips, standing=None, profile=PROFILE, config=cfg, verifier=verifier).compose(
        ["squat", "walk"]).boundaries[0]
    assert b.verification is not None and b.verification["tried"] == 1 and b.verification["chosen"] == 0
    assert b.verification["wall_s"] > 0
    pd = Composer(clips, standing=None, profile=PROFILE, config=replace(cfg, tracker="pd"), verifier=verifier)
    bp = pd.compose(["squat", "walk"]).boundaries[0]
    assert bp.verification == {**bp.verification, "tried": 2, "survived": 0, "chosen": -1}
    assert any("verified by simulation survived" in w for w in bp.warnings)
    off = Composer(clips, standing=None, profile=PROFILE, verifier=verifier).compose(["squat", "walk"]).boundaries[0]
    assert off.verification is None  # candidates = 0: no simulation


def test_the_configured_standing_label_finds_the_bridge_asset(walks, squat, tmp_path):
    """A library whose standing asset carries another label ('idle pose'): with ``bridge.stand_label`` set to
    it, a boundary that calls for a bridge (delta 0) is bridged; with the default label the composer finds
    no standing asset and seams, saying how to add one."""
    from skillmotion_composer.api import plan_and_compose
    from skillmotion_io.library.store import Library
    from skillmotion_io.motion.standing import STANDING_LABEL, make_standing_asset

    stand = make_standing_asset()
    assert stand.semantic.label == STANDING_LABEL == DEFAULT_CONFIG.bridge.stand_label
    lib = tmp_path / "lib.skm-lib"
    with Library(lib, mode="a") as store:
        store.add_many([admit(a, motion=True) for a in (walks[0], squat)])
        store.add(admit(stand.replace(semantic=replace(stand.semantic, label="idle pose")), motion=True))
    bridging = replace(DEFAULT_CONFIG, delta=0.0)
    own = replace(bridging, bridge=replace(bridging.bridge, stand_label="idle pose"))
    b = plan_and_compose(lib, labels=["walk", "squat"], config=own).composed.asset.semantic.provenance.composition
    assert b.boundaries[0].decision == "bridge" and "idle pose" not in b.plan
    d = plan_and_compose(lib, labels=["walk", "squat"], config=bridging).composed.asset.semantic.provenance.composition
    assert d.boundaries[0].decision == "seam" and any("add-standing" in w for w in d.boundaries[0].warnings)


def test_exits_follow_the_executing_trackers_own_exit_check(walks, squat):
    """The walk's boundary feasibility is TWIST2's (every exit survivable); WBT's own entry says leaving
    survived only from an early frame. Routed to WBT, the walk is left there; routed to TWIST2, it is
    left inside its exit window as before (SPEC.md section 7.1)."""
    from skillmotion_composer.config import RoutingConfig
    from skillmotion_composer.evidence import feasible_exits

    walk = walks[0]
    last, early = walk.trajectory.num_frames - 1, walk.boundary.exit.candidates[0] - 20
    feas = ExitFeasibility(feasible=True, latest_feasible_frame=last, tracker="twist2", transition_s=0.5,
                           stand_s=1.5, checked_frames=(last,))
    walk = walk.replace(boundary=replace(walk.boundary, exit=replace(walk.boundary.exit, feasibility=feas)))
    walk = _with_evidence(walk, mean=0.06, peak=0.12, extra={"checked_exit_frames": [last],
                                                              "latest_feasible_exit_frame": last})
    walk = _with_evidence(walk, mean=0.06, peak=0.12, result="warn", tracker="holosoma-wbt-ppo",
                          extra={"checked_exit_frames": [last, early], "latest_feasible_exit_frame": early})
    clip = Clip(walk)
    wbt, twist2 = ExecutionEvidence.of(walk, "holosoma-wbt-ppo"), ExecutionEvidence.of(walk, "twist2")
    assert wbt.exits_recorded and wbt.latest_feasible_exit == early
    assert feasible_exits(clip, wbt) == (early,) and feasible_exits(clip, twist2) == clip.exit_frames
    old = replace(wbt, exits_recorded=False, latest_feasible_exit=None)  # an entry from before the field
    assert feasible_exits(clip, old) == clip.exit_frames

    def left_at(tracker: str) -> int:
        cfg = replace(DEFAULT_CONFIG, tracker=tracker, routing=RoutingConfig(trackers=(tracker,)))
        out = Composer({"walk": [Clip(walk)], "squat": [Clip(squat)]}, standing=None, profile=PROFILE,
                       config=cfg).compose(["walk", "squat"])
        return out.boundaries[0].exit_frame

    assert left_at("holosoma-wbt-ppo") == early
    assert left_at("twist2") in walk.boundary.exit.candidates
