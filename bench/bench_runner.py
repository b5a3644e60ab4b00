"""Runner throughput, logging overhead and memory on a real TWIST2 walk, against the targets below.

    taskset -c 1 python bench/bench_runner.py [--repeats 7] [--json] [--no-memory] [--no-profile]

What is measured, all in one run on one core, on ../shared/motions/twist2/example_motions/
0807_yanjie_walk_003.pkl converted by the project's pipeline (``convert_file``, 492 frames,
16.4 s) and tracked by ``twist2`` (50 Hz control, 20 physics steps per control step):

* **bare loop**: the same physics and policy without the runner's machinery: scene from
  ``TWIST2_SPEC.scene_config()``, ``initial_state``, a ``Proprio`` read from MjData each step,
  ``tracker.act``, ``d.ctrl``, ``mj_step(nstep=decimation)``; no contacts, records, fall
  detection or logging. Real-time factor (RTF) = simulated s / wall s.
* **runner**: ``run_episode`` with no loggers, MCAP only, Rerun only, and MCAP + Rerun (files in a
  temporary directory). Wall time is the whole ``run_episode`` call, loggers' ``open`` and
  ``close`` (file finalisation) included; the in-loop time the record reports (``wall_s``) is
  printed beside it. Every configuration is run ``--repeats`` times, interleaved (the order
  rotated each repeat), after one untimed warm-up each; the best run counts. Because a shared
  virtual machine's speed drifts by tens of per cent from one second to the next, two cross-checks
  are printed beside the best-of figures: the median over repeats of the ratio between runs made
  back to back (paired), and process CPU time (which leaves out time the process was not
  running; background threads, i.e. Rerun's, are counted and shown separately).
* **memory**: peak traced Python memory (tracemalloc) and peak RSS growth (getrusage maxrss)
  during one episode with MCAP + Rerun logging, for the walk (16 s) and for the walk repeated
  4 times (65 s, each copy turned and moved onto the previous one's end; TWIST2 walks it). Each
  is measured in a fresh child process after a 1 s warm-up episode, so caches are not counted.
* **profile**: the bare loop with timers around each piece (mj_step, observation, ONNX,
  Proprio), the runner's wall split the same way, and ``cProfile`` of ``run_episode`` with
  logging on (top functions by cumulative time; cProfile inflates Python-level calls).

Targets (read from the figures; the script always exits 0): runner with logging on >= 0.8x the
bare loop's RTF; logging overhead wall(on) / wall(off) - 1 <= 15 %; memory bounded (the 4x
longer episode's peak ~1x the short one's, not ~4x).

One script (over the project's 400 lines on purpose): the four measurements share the walk, the
tracker and the interleaved repeats, and the report reads them together.
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import json
import os
import platform
import pstats
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from runner.execute import EpisodeConfig, initial_state, run_episode  # noqa: E402
from runner.logs.mcap_log import McapEpisodeLogger  # noqa: E402
from runner.logs.rerun_log import RerunEpisodeLogger  # noqa: E402
from runner.reference import Reference  # noqa: E402
from runner.scene import build_scene  # noqa: E402
from runner.trackers import make_tracker  # noqa: E402
from runner.trackers.base import PolicyTracker, Proprio, Tracker  # noqa: E402
from runner.trackers.twist2 import TWIST2_SPEC  # noqa: E402
from skillmotion_io import rotations  # noqa: E402
from skillmotion_io.build import make_trajectory  # noqa: E402
from skillmotion_io.model import Trajectory  # noqa: E402

DEFAULT_MOTIONS = ROOT.parent / "shared" / "motions"
DEFAULT_CLIP = "twist2/example_motions/0807_yanjie_walk_003.pkl"
LONG_REPEATS = 4
RATIO_TARGET = 0.8
OVERHEAD_TARGET = 0.15
MEMORY_RATIO_LIMIT = 1.5  # "bounded": well under the 4x that per-step retention would give


# -- reference ------------------------------------------------------------------------------------


def load_walk(motions: Path, clip: str) -> tuple[Trajectory, str]:
    from skillmotion_io.convert_job import SourceFile, convert_file, licence_for

    path = (motions / clip).resolve()
    if not path.is_file():
        raise SystemExit(f"no motion at {path}: nothing to measure (pass --motions)")
    result = convert_file(SourceFile(path=path, dataset=Path(clip).parts[0], explicit=True, licence=licence_for(path)))
    if result.error or not result.assets:
        raise SystemExit(f"{path}: conversion failed: {result.error}")
    asset = result.assets[0]
    return asset.trajectory, asset.id


def repeat_walk(traj: Trajectory, n: int) -> Trajectory:
    """The walk ``n`` times: each copy turned (yaw) and moved so its first frame is the previous copy's last."""
    q = np.asarray(traj.joint_pos, dtype=np.float64)
    pos = np.asarray(traj.root_pos, dtype=np.float64)
    quat = traj.root_quat_wxyz()
    qs, ps, rs = [q], [pos], [quat]
    for _ in range(n - 1):
        end_pos, end_quat = ps[-1][-1], rs[-1][-1]
        turn = rotations.yaw_quat(rotations.yaw(end_quat) - rotations.yaw(quat[0]))
        rel = pos - pos[0]
        rel[:, 2] = 0.0
        moved = rotations.quat_rotate(np.broadcast_to(turn, rel.shape[:-1] + (4,)), rel)
        moved[:, :2] += end_pos[:2]
        moved[:, 2] = pos[:, 2]
        turned = rotations.quat_mul(np.broadcast_to(turn, quat.shape), quat)
        qs.append(q[1:])
        ps.append(moved[1:])
        rs.append(turned[1:])
    return make_trajectory(fps=traj.fps, joint_names=traj.joint_names, joint_pos=np.concatenate(qs),
                           root_pos=np.concatenate(ps), root_quat_wxyz=np.concatenate(rs))


def head(traj: Trajectory, seconds: float) -> Trajectory:
    n = int(seconds * traj.fps) + 1
    return make_trajectory(fps=traj.fps, joint_names=traj.joint_names, joint_pos=np.asarray(traj.joint_pos)[:n],
                           root_pos=np.asarray(traj.root_pos)[:n], root_quat_wxyz=traj.root_quat_wxyz()[:n])


# -- the bare loop --------------------------------------------------------------------------------


class _TimedPolicy:
    """Wraps a tracker's policy to add up the time spent in it (ONNX session + float32 casts)."""

    def __init__(self, policy: Callable[..., np.ndarray]) -> None:
        self.policy, self.seconds = policy, 0.0

    def __call__(self, *args, **kwargs) -> np.ndarray:
        t = time.perf_counter()
        out = self.policy(*args, **kwargs)
        self.seconds += time.perf_counter() - t
        return out


def bare_loop(reference: Reference, tracker: PolicyTracker, phases: bool = False) -> dict:
    """Physics + policy only. With ``phases`` each piece is timed (adds a few perf_counter calls)."""
    spec = tracker.spec
    scene = build_scene(spec.scene_config())
    m, d = scene.model, scene.new_data()
    jq, jd, torso = scene.joint_qpos, scene.joint_dof, scene.torso_body
    initial_state(scene, d, reference, np.random.default_rng(0), 0.0)

    def proprio() -> Proprio:
        return Proprio(q=d.qpos[jq].copy(), qd=d.qvel[jd].copy(), root_pos=d.qpos[0:3].copy(),
                       root_quat=d.qpos[3:7].copy(), root_lin_vel=d.qvel[0:3].copy(),
                       root_ang_vel_body=d.qvel[3:6].copy(), torso_quat=d.xquat[torso].copy())

    dt, nstep = spec.control_dt, spec.decimation
    n_steps = int(np.floor(reference.duration_s / dt + 1e-9))
    p = proprio()
    tracker.reset(reference, p)
    timed = None
    if phases:
        timed = _TimedPolicy(tracker.policy)
        tracker.policy = timed
    t_step = t_act = t_prop = 0.0
    try:
        cpu, main_cpu, wall = time.process_time(), time.thread_time(), time.perf_counter()
        if not phases:
            for k in range(n_steps):
                target, _ = tracker.act(k * dt, p)
                d.ctrl[:] = target
                mujoco.mj_step(m, d, nstep=nstep)
                p = proprio()
        else:
            clock = time.perf_counter
            for k in range(n_steps):
                t0 = clock()
                target, _ = tracker.act(k * dt, p)
                t1 = clock()
                d.ctrl[:] = target
                mujoco.mj_step(m, d, nstep=nstep)
                t2 = clock()
                p = proprio()
                t3 = clock()
                t_act += t1 - t0
                t_step += t2 - t1
                t_prop += t3 - t2
        wall = time.perf_counter() - wall
        cpu, main_cpu = time.process_time() - cpu, time.thread_time() - main_cpu
    finally:
        if timed is not None:
            tracker.policy = timed.policy
    sim = n_steps * dt
    final_ref = reference.at(sim)
    out = {"wall_s": wall, "cpu_s": cpu, "other_threads_cpu_s": cpu - main_cpu, "sim_s": sim, "steps": n_steps,
           "rtf": sim / wall,
           "root_drift_m": float(np.linalg.norm(p.root_pos[:2] - final_ref.root_pos[:2])),
           "final_root_z_m": float(p.root_pos[2])}
    if phases:
        assert timed is not None
        out.update(mj_step_s=t_step, act_s=t_act, onnx_s=timed.seconds, observation_s=t_act - timed.seconds,
                   proprio_s=t_prop, loop_other_s=wall - t_step - t_act - t_prop)
    return out


# -- the runner -----------------------------------------------------------------------------------

LOGGERS: dict[str, Callable[[Path], tuple]] = {
    "off": lambda d: (),
    "mcap": lambda d: (McapEpisodeLogger(d / "episode.mcap"),),
    "rerun": lambda d: (RerunEpisodeLogger(d / "episode.rrd"),),
    "both": lambda d: (McapEpisodeLogger(d / "episode.mcap"), RerunEpisodeLogger(d / "episode.rrd")),
}


def runner_once(reference: Reference, tracker: Tracker, logging: str, work: Path) -> dict:
    out_dir = work / logging
    shutil.rmtree(out_dir, ignore_errors=True)
    out_dir.mkdir(parents=True)
    loggers = LOGGERS[logging](out_dir)
    cpu, main_cpu, t = time.process_time(), time.thread_time(), time.perf_counter()
    rec = run_episode(reference, tracker, EpisodeConfig(), loggers)
    wall = time.perf_counter() - t
    cpu, main_cpu = time.process_time() - cpu, time.thread_time() - main_cpu
    sizes = {p.suffix.lstrip("."): p.stat().st_size for p in out_dir.iterdir()}
    return {"wall_s": wall, "cpu_s": cpu, "other_threads_cpu_s": cpu - main_cpu, "loop_wall_s": rec.wall_s,
            "sim_s": rec.duration_s, "success": rec.success,
            "fall_cause": rec.fall_cause, "root_drift_m": rec.root_drift_m, "file_bytes": sizes}


# -- memory (child processes) ---------------------------------------------------------------------


def memory_child(which: str, motions: Path, clip: str) -> dict:
    walk, name = load_walk(motions, clip)
    traj = walk if which == "short" else repeat_walk(walk, LONG_REPEATS)
    reference = Reference(traj, f"{name} x{1 if which == 'short' else LONG_REPEATS}")
    tracker = make_tracker("twist2")
    work = Path(tempfile.mkdtemp(prefix="skm-bench-runner-mem-"))
    try:
        runner_once(Reference(head(walk, 1.0), "warm-up"), tracker, "both", work)  # caches, meshes, rerun start-up
        gc.collect()
        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        tracemalloc.start()
        res = runner_once(reference, tracker, "both", work)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    finally:
        shutil.rmtree(work, ignore_errors=True)
    kb = 1024  # ru_maxrss is in KiB on Linux
    return {"which": which, "sim_s": res["sim_s"], "success": res["success"], "tracemalloc_peak_bytes": peak,
            "maxrss_before_bytes": rss0 * kb, "maxrss_after_bytes": rss1 * kb, "rss_growth_bytes": (rss1 - rss0) * kb,
            "file_bytes": res["file_bytes"]}


def run_memory_child(which: str, args: argparse.Namespace) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--memory-child", which, "--motions", str(args.motions),
           "--clip", args.clip]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        return {"which": which, "error": res.stderr.strip().splitlines()[-1] if res.stderr.strip() else "failed"}
    return json.loads(res.stdout.strip().splitlines()[-1])


# -- profile --------------------------------------------------------------------------------------

KEY_FUNCTIONS = (  # (label, file suffix, function name); None file: a builtin matched by name
    ("mujoco.mj_step", None, "mj_step"),
    ("Twist2Tracker.act", "trackers/twist2.py", "act"),
    ("  Twist2Tracker.observation", "trackers/twist2.py", "observation"),
    ("  ONNX InferenceSession.run", None, "run' of 'onnxruntime"),
    ("Reference.at (runner + tracker)", "runner/reference.py", "at"),
    ("proprio_of", "runner/execute.py", "proprio_of"),
    ("ContactClassifier.classify", "runner/execute.py", "classify"),
    ("FallDetector.condition + update", "runner/falls.py", ("condition", "update")),
    ("McapEpisodeLogger.step", "logs/mcap_log.py", "step"),
    ("RerunEpisodeLogger.step", "logs/rerun_log.py", "step"),
    ("  RerunEpisodeLogger._flush_chunk", "logs/rerun_log.py", "_flush_chunk"),
    ("    _reference_poses (mj_kinematics)", "logs/rerun_log.py", "_reference_poses"),
    ("logger open (MCAP + Rerun)", "runner/logs/", "open"),
    ("logger close (MCAP + Rerun)", "runner/logs/", "close"),
)


def profile_runner(reference: Reference, tracker: Tracker, work: Path, logging: str) -> dict:
    prof = cProfile.Profile()
    out_dir = work / f"profile-{logging}"
    shutil.rmtree(out_dir, ignore_errors=True)
    out_dir.mkdir(parents=True)
    loggers = LOGGERS[logging](out_dir)
    prof.enable()
    run_episode(reference, tracker, EpisodeConfig(), loggers)
    prof.disable()
    stats = pstats.Stats(prof)
    table: dict[Any, Any] = stats.stats  # type: ignore[attr-defined]  # pstats' table, untyped
    total = max(ct for (_, _, fn), (_, _, _, ct, _) in table.items() if fn == "run_episode")
    rows = sorted(table.items(), key=lambda kv: kv[1][3], reverse=True)
    top = []
    for (file, line, fn), (_, nc, tt, ct, _) in rows:
        if fn in ("run_episode", "profile_runner") or (file == "~" and fn == "<built-in method builtins.exec>"):
            continue
        where = fn if file == "~" else f"{Path(file).parent.name}/{Path(file).name}:{line}({fn})"
        top.append({"function": where, "calls": nc, "cumtime_s": ct, "tottime_s": tt, "fraction": ct / total})
        if len(top) == 8:
            break
    keys = []
    for label, suffix, names in KEY_FUNCTIONS:
        wanted: tuple[str, ...] = names if isinstance(names, tuple) else (names,)
        ct = calls = 0.0
        for (file, _, fn), (_, nc, _, c, _) in table.items():
            if suffix is None:
                hit = file == "~" and any(n in fn for n in wanted)
            else:
                hit = file.replace("\\", "/").endswith(suffix) or (suffix.endswith("/") and suffix in file)
                hit = hit and fn in wanted
            if hit:
                ct += c
                calls += nc
        keys.append({"label": label, "calls": int(calls), "cumtime_s": ct, "fraction": ct / total})
    run_self = sum(tt for (file, _, fn), (_, _, tt, _, _) in table.items() if fn == "run_episode")
    return {"logging": logging, "total_s": total, "run_episode_self_s": run_self, "top": top, "key": keys}


# -- main -----------------------------------------------------------------------------------------


def best(runs: list[dict], key: str = "wall_s") -> dict:
    return min(runs, key=lambda r: r[key])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed runs per configuration (best counts)")
    parser.add_argument("--motions", type=Path, default=DEFAULT_MOTIONS)
    parser.add_argument("--clip", default=DEFAULT_CLIP, help="a TWIST2 .pkl under --motions")
    parser.add_argument("--no-memory", action="store_true")
    parser.add_argument("--no-profile", action="store_true")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--memory-child", choices=("short", "long"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.memory_child:
        print(json.dumps(memory_child(args.memory_child, args.motions, args.clip)))
        return

    started = time.perf_counter()
    walk, name = load_walk(args.motions, args.clip)
    reference = Reference(walk, name)
    tracker = cast(PolicyTracker, make_tracker("twist2"))  # TWIST2 is a policy tracker (the bare loop wraps its policy)
    spec = TWIST2_SPEC
    affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    r: dict = {"clip": name, "reference_s": reference.duration_s, "frames": reference.num_frames,
               "control_hz": 1 / spec.control_dt, "decimation": spec.decimation, "repeats": args.repeats,
               "cpu": platform.processor() or platform.machine(), "python": platform.python_version(),
               "mujoco": mujoco.__version__, "cpu_affinity": affinity}
    work = Path(tempfile.mkdtemp(prefix="skm-bench-runner-"))
    try:
        # -- throughput: warm-up, then interleaved repeats ----------------------------------
        configs = ("off", "mcap", "rerun", "both")
        bare_loop(reference, tracker)
        for c in configs:
            runner_once(reference, tracker, c, work)
        names = ("bare", *configs)
        runs: dict[str, list[dict]] = {c: [] for c in names}
        for i in range(args.repeats):  # interleaved, the order rotated each repeat so no config always follows another
            for c in names[i % len(names):] + names[:i % len(names)]:
                runs[c].append(bare_loop(reference, tracker) if c == "bare"
                               else runner_once(reference, tracker, c, work))
        for c in names:
            b = best(runs[c])
            r[c if c == "bare" else f"runner_{c}"] = {
                **b, "rtf": b["sim_s"] / b["wall_s"], "best_cpu_s": best(runs[c], "cpu_s")["cpu_s"],
                "all_wall_s": [x["wall_s"] for x in runs[c]], "all_cpu_s": [x["cpu_s"] for x in runs[c]],
                "all_success": all(x.get("success", True) for x in runs[c])}
        bare = r["bare"]
        for c in configs:
            x = r[f"runner_{c}"]
            x["loop_rtf"] = x["sim_s"] / best(runs[c], "loop_wall_s")["loop_wall_s"]
            x["ratio_to_bare"] = x["rtf"] / bare["rtf"]
            x["ratio_to_bare_cpu"] = bare["best_cpu_s"] / x["best_cpu_s"]
            x["ratio_to_bare_paired_median"] = float(np.median([a["wall_s"] / y["wall_s"]
                                                                for a, y in zip(runs["bare"], runs[c])]))
        off = r["runner_off"]
        for c in ("mcap", "rerun", "both"):
            x = r[f"runner_{c}"]
            x["logging_overhead"] = x["wall_s"] / off["wall_s"] - 1
            x["logging_overhead_cpu"] = x["best_cpu_s"] / off["best_cpu_s"] - 1
            x["logging_overhead_paired_median"] = float(np.median([y["wall_s"] / o["wall_s"] - 1
                                                                   for y, o in zip(runs[c], runs["off"])]))
        steps = bare["steps"]
        r["per_step_us"] = {"bare": bare["wall_s"] / steps * 1e6,
                            **{c: r[f"runner_{c}"]["wall_s"] / steps * 1e6 for c in configs}}

        # -- profile ------------------------------------------------------------------------
        if not args.no_profile:
            phase_runs = [bare_loop(reference, tracker, phases=True) for _ in range(max(1, min(3, args.repeats)))]
            r["phases"] = best(phase_runs)
            r["profile"] = profile_runner(reference, tracker, work, "both")
            r["profile_off"] = profile_runner(reference, tracker, work, "off")

        # -- memory -------------------------------------------------------------------------
        if not args.no_memory:
            r["memory"] = {w: run_memory_child(w, args) for w in ("short", "long")}
    finally:
        shutil.rmtree(work, ignore_errors=True)
    r["bench_wall_s"] = time.perf_counter() - started

    # -- verdicts -------------------------------------------------------------------------------
    both = r["runner_both"]
    verdicts = [("runner + logging RTF / bare RTF", f"{both['ratio_to_bare']:.2f}x", f">= {RATIO_TARGET}",
                 both["ratio_to_bare"] >= RATIO_TARGET,
                 f"paired median {both['ratio_to_bare_paired_median']:.2f}x, CPU time {both['ratio_to_bare_cpu']:.2f}x"),
                ("logging overhead (MCAP + Rerun)", f"{both['logging_overhead'] * 100:+.1f} %",
                 f"<= {OVERHEAD_TARGET * 100:.0f} %", both["logging_overhead"] <= OVERHEAD_TARGET,
                 f"paired median {both['logging_overhead_paired_median'] * 100:+.1f} %, "
                 f"CPU time {both['logging_overhead_cpu'] * 100:+.1f} %")]
    mem = r.get("memory")
    if mem and "error" not in mem["short"] and "error" not in mem["long"]:
        ratio = mem["long"]["tracemalloc_peak_bytes"] / max(mem["short"]["tracemalloc_peak_bytes"], 1)
        mem["tracemalloc_ratio"] = ratio
        mem["peak_rss_ratio"] = mem["long"]["maxrss_after_bytes"] / max(mem["short"]["maxrss_after_bytes"], 1)
        verdicts.append(("memory, 4x longer episode / short", f"{ratio:.2f}x", f"~1 (<= {MEMORY_RATIO_LIMIT})",
                         ratio <= MEMORY_RATIO_LIMIT, f"peak RSS {mem['peak_rss_ratio']:.2f}x"))
    r["verdicts"] = [{"check": a, "value": v, "target": t, "pass": bool(p), "cross_check": x}
                     for a, v, t, p, x in verdicts]

    if args.json:
        print(json.dumps(r, indent=2, default=str))
        return
    report(r)


def report(r: dict) -> None:
    mb = lambda b: b / 2**20  # noqa: E731
    print(f"skillmotion runner benchmark: {r['clip']} ({r['reference_s']:.2f} s, {r['frames']} frames), twist2 "
          f"{r['control_hz']:.0f} Hz x {r['decimation']} physics steps")
    print(f"  one process, CPU affinity {r['cpu_affinity']}, {r['cpu']}, Python {r['python']}, MuJoCo {r['mujoco']}; "
          f"best of {r['repeats']} after a warm-up")
    b = r["bare"]
    labels = {"off": "runner, logging off", "mcap": "runner, MCAP only", "rerun": "runner, Rerun only",
              "both": "runner, MCAP + Rerun"}
    print("\nThroughput (RTF = simulated s / wall s; wall = the whole run_episode call, open/close included;")
    print("  /bare and overhead from the best runs; 'paired' = median over repeats of back-to-back ratios)")
    print(f"  {'configuration':<26} {'wall s':>6} {'RTF':>6} {'/bare':>5} {'paired':>6} {'overhead':>8} "
          f"{'paired':>7} {'us/step':>7} {'CPU s':>6} {'CPU ovh':>7} {'bg CPU':>6} {'loop RTF':>8}")
    print(f"  {'bare loop (physics+policy)':<26} {b['wall_s']:6.3f} {b['rtf']:6.2f} {1.0:5.2f} {'':>6} {'':>8} "
          f"{'':>7} {r['per_step_us']['bare']:7.0f} {b['best_cpu_s']:6.3f} {'':>7} {b['other_threads_cpu_s']:6.3f}")
    for c, label in labels.items():
        x = r[f"runner_{c}"]
        pct = lambda key, x=x: f"{x[key] * 100:+.1f}%" if key in x else ""  # noqa: E731
        ok = "" if x["all_success"] else f"  (FELL: {x['fall_cause']})"
        print(f"  {label:<26} {x['wall_s']:6.3f} {x['rtf']:6.2f} {x['ratio_to_bare']:5.2f} "
              f"{x['ratio_to_bare_paired_median']:6.2f} {pct('logging_overhead'):>8} "
              f"{pct('logging_overhead_paired_median'):>7} {r['per_step_us'][c]:7.0f} {x['best_cpu_s']:6.3f} "
              f"{pct('logging_overhead_cpu'):>7} {x['other_threads_cpu_s']:6.3f} {x['loop_rtf']:8.2f}{ok}")
    print("  all runs, wall s (in the order made):")
    for c, x in [("bare", b)] + [(c, r[f"runner_{c}"]) for c in labels]:
        print(f"    {c:<6} {' '.join(f'{w:.3f}' for w in x['all_wall_s'])}")
    spreads = [max(x) / min(x) - 1 for x in [b["all_wall_s"]] + [r[f"runner_{c}"]["all_wall_s"] for c in labels]]
    if max(spreads) > 0.2:
        print(f"  noisy: runs of one configuration differ by up to {max(spreads) * 100:.0f} % (a shared machine); "
              f"read the best-of figures with the paired and CPU-time ones beside them")
    off = r["runner_off"]
    print(f"  same trajectory: root drift bare {b['root_drift_m']:.6f} m, runner {off['root_drift_m']:.6f} m")
    steps = b["steps"]
    print(f"  runner machinery: {(off['wall_s'] - b['wall_s']) / steps * 1e6:+.0f} us/step; logging: MCAP "
          f"{(r['runner_mcap']['wall_s'] - off['wall_s']) / steps * 1e6:+.0f}, Rerun "
          f"{(r['runner_rerun']['wall_s'] - off['wall_s']) / steps * 1e6:+.0f}, both "
          f"{(r['runner_both']['wall_s'] - off['wall_s']) / steps * 1e6:+.0f} us/step")
    fb = r["runner_both"]["file_bytes"]
    sim = r["runner_both"]["sim_s"]
    print("  files (MCAP + Rerun run): " + ", ".join(
        f".{k} {mb(v):.1f} MiB ({v / sim / 1e3:.0f} kB per simulated s)" for k, v in sorted(fb.items())))

    if "phases" in r:
        p = r["phases"]
        w = p["wall_s"]
        print(f"\nProfile: bare loop, timed pieces ({p['steps']} control steps, {w:.3f} s, "
              f"{w / p['steps'] * 1e6:.0f} us/step)")
        for label, key in (("mj_step x20 (physics + PD actuators)", "mj_step_s"), ("tracker.act", "act_s"),
                           ("  ONNX policy (session.run + casts)", "onnx_s"),
                           ("  observation + action post-processing", "observation_s"),
                           ("Proprio from MjData", "proprio_s"), ("loop / timers", "loop_other_s")):
            print(f"  {label:<40} {p[key]:7.3f} s {p[key] / w * 100:6.1f} %  {p[key] / p['steps'] * 1e6:6.0f} us/step")
        print("  runner wall split with these (same physics and policy work):")
        for c in ("off", "both"):
            x = r[f"runner_{c}"]
            rest = x["wall_s"] - p["mj_step_s"] - p["act_s"]
            print(f"    {labels[c]:<26} mj_step {p['mj_step_s'] / x['wall_s'] * 100:5.1f} %   tracker.act "
                  f"{p['act_s'] / x['wall_s'] * 100:5.1f} %   everything else {rest / x['wall_s'] * 100:5.1f} % "
                  f"({rest / steps * 1e6:.0f} us/step)")
        for prof in (r["profile"], r["profile_off"]):
            print(f"\ncProfile of run_episode, logging {prof['logging']} ({prof['total_s']:.3f} s under the "
                  f"profiler; run_episode's own lines {prof['run_episode_self_s'] / prof['total_s'] * 100:.1f} %)")
            if prof["logging"] == "both":
                print("  top 8 by cumulative time:")
                for t in prof["top"]:
                    print(f"    {t['cumtime_s']:7.3f} s {t['fraction'] * 100:5.1f} %  {t['calls']:>7} calls  "
                          f"{t['function']}")
                print("  key functions:")
            for k in prof["key"]:
                if k["calls"]:
                    print(f"    {k['label']:<38} {k['cumtime_s']:7.3f} s {k['fraction'] * 100:5.1f} %  "
                          f"{k['calls']:>7} calls")

    if "memory" in r:
        m = r["memory"]
        print("\nMemory, MCAP + Rerun logging on (fresh process each, after a 1 s warm-up episode)")
        for w in ("short", "long"):
            x = m[w]
            if "error" in x:
                print(f"  {w}: failed: {x['error']}")
                continue
            print(f"  {w:<5} {x['sim_s']:6.2f} s simulated{'' if x['success'] else ' (FELL)'}: tracemalloc peak "
                  f"{mb(x['tracemalloc_peak_bytes']):6.2f} MiB, RSS growth {mb(x['rss_growth_bytes']):6.1f} MiB "
                  f"(peak RSS {mb(x['maxrss_after_bytes']):.0f} MiB), files "
                  + ", ".join(f".{k} {mb(v):.0f} MiB" for k, v in sorted(x["file_bytes"].items())))
        if "tracemalloc_ratio" in m:
            s, lg = m["short"], m["long"]
            print(f"  long / short: tracemalloc peak {m['tracemalloc_ratio']:.2f}x "
                  f"({mb(lg['tracemalloc_peak_bytes'] - s['tracemalloc_peak_bytes']):+.2f} MiB), peak RSS "
                  f"{m['peak_rss_ratio']:.2f}x ({mb(lg['maxrss_after_bytes'] - s['maxrss_after_bytes']):+.1f} MiB), "
                  f"for {lg['sim_s'] / s['sim_s']:.1f}x the steps")

    print(f"\nSummary (benchmark took {r['bench_wall_s']:.0f} s)")
    for v in r["verdicts"]:
        print(f"  {'PASS' if v['pass'] else 'FAIL'}  {v['check']:<34} {v['value']:>8}  target {v['target']:<13} "
              f"({v['cross_check']})")


if __name__ == "__main__":
    main()
