"""``skillmotion bench scale --assets N``: a library of N distinct assets, and what opening, listing, adding to
and composing from it cost.

The library is built from the segmented real clips of ../shared/motions (converted once into
``OUT/scale_base.skm-lib``, kept for later runs): asset k is real clip ``k mod R`` with seeded
joint-position noise of 1e-4 rad (its own content checksum) under its own id, and keeps its
clip's label, so each label is served by proportionally more assets. It is added 1,000 assets
per commit, without the physical gate. Then, each in a fresh process (spawned, so a measure
includes no state of the build): opening the library, ``library ls --select LABEL`` (the
command's own query and rows), and the 8-skill composition of ``bench_compose`` including the
open (after one warm-up composition: the composer's modules and robot model load once a process),
then again from one open library (what each further plan of ``compose --plans`` costs), with that
process's peak RSS; in this process: adding one asset (five times, median) and
1,000 assets, each one commit. Index bytes are those of ``index/`` and ``meta/``; for N up to
3,000 the format-0.2 ``index.json`` of the same assets is written beside it and opened too, as
the baseline. Figures are recorded in ``bench/results/scale.json`` and ``scale.md``
(:mod:`skillmotion_bench.scale_record`).
"""

from __future__ import annotations

import multiprocessing
import resource
import shutil
import statistics
import time
from pathlib import Path
from queue import Empty
from typing import Any

import numpy as np

DEFAULT_MOTIONS = Path(__file__).resolve().parents[1].parent / "shared" / "motions"
COMMIT = 1000  # assets per commit while building
NOISE_RAD = 1e-4
LABEL = "walk"
BASELINE_MOST = 3000  # the 0.2 baseline is written up to this size (its index.json is ~8 KB an asset)
COMPOSE_TARGET_MS = {500: 100.0, 3000: 100.0, 100000: 500.0}  # composing 8 skills, open included
ADD_1_TARGET_MS = 50.0
OPEN_TARGET_MS_100000 = 100.0
PEAK_RSS_TARGET_MIB_100000 = 1024.0
RESULTS = Path(__file__).resolve().parent / "results"  # where a checkout records the figures


def base_library(motions: Path, out: Path) -> Path:
    """The real segmented clips, converted once (kept in ``out``)."""
    from skillmotion.pipeline import convert_into_library

    base = out / "scale_base.skm-lib"
    if not base.exists():
        report = convert_into_library([motions], base, segment=True, workers=2)
        if report["failed"]:
            raise SystemExit(f"converting {motions} failed: {report['failed'][:2]}")
    return base


def _real(base: Path) -> list[Any]:
    from skillmotion_io.library.store import Library

    with Library(base) as lib:
        ids = [e.id for e in lib.entries.values() if e.status in ("admitted", "repaired") and e.label != "stand"]
        return lib.get_many(sorted(ids))


def variant(real: list[Any], k: int, prefix: str = "scale") -> Any:
    """Asset k: real clip k mod R with seeded joint noise, under its own id."""
    src = real[k % len(real)]
    rng = np.random.default_rng(k)
    q = np.asarray(src.trajectory.joint_pos)
    q = q + rng.normal(0.0, NOISE_RAD, q.shape).astype(q.dtype)
    return src.replace(id=f"{prefix}/{k:06d}/{src.id}", trajectory=src.trajectory.with_arrays(joint_pos=q))


def build(n: int, real: list[Any], path: Path) -> float:
    """A library of ``n`` variants and the standing asset; the seconds it took."""
    from skillmotion_io.ingest.admission import admit
    from skillmotion_io.library.store import Library
    from skillmotion_io.motion.standing import make_standing_asset

    started = time.perf_counter()
    with Library(path, mode="a") as lib:
        for lo in range(0, n, COMMIT):
            lib.add_many([variant(real, k) for k in range(lo, min(n, lo + COMMIT))])
        lib.add(admit(make_standing_asset(), motion=True))
    return time.perf_counter() - started


def _index_bytes(path: Path) -> int:
    return sum(f.stat().st_size for d in ("index", "meta") for f in (path / d).rglob("*") if f.is_file())


def _reads(path: str, repeats: int, queue: Any) -> None:
    """In a fresh process: open, ls --select, compose (medians), and the peak RSS."""
    from skillmotion_bench.bench_compose import compose_from_disk
    from skillmotion_io.cli.library_cmd import _row
    from skillmotion_io.library.store import Library

    opens, lists, composes, parts, cpu_open, cpu_list = [], [], [], [], [], []
    compose_from_disk(Path(path))  # warm-up: the composer's modules and the robot model, loaded once a process
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        with Library(path) as lib:
            len(lib)
            opens.append((time.perf_counter() - t0) * 1e3)
            cpu_open.append((time.process_time() - c0) * 1e3)
        t0, c0 = time.perf_counter(), time.process_time()
        with Library(path) as lib:
            rows = [_row(e) for e in lib.query(label=LABEL)]
        lists.append((time.perf_counter() - t0) * 1e3)
        cpu_list.append((time.process_time() - c0) * 1e3)
        _, figures = compose_from_disk(Path(path))
        composes.append(figures["total_ms"])
        parts.append(figures)
    mid = sorted(parts, key=lambda f: f["total_ms"])[(len(parts) - 1) // 2]
    again = [_compose_again(path) for _ in range(repeats)]
    queue.put({"open_ms": statistics.median(opens), "open_cpu_ms": statistics.median(cpu_open),
               "ls_select_ms": statistics.median(lists), "ls_select_cpu_ms": statistics.median(cpu_list),
               "ls_select_rows": len(rows), "compose_ms": statistics.median(composes),
               "compose_cpu_ms": mid["cpu_ms"], "compose_parts_ms": {k: round(float(v), 1) for k, v in mid.items()},
               "compose_again_ms": statistics.median(a[0] for a in again),
               "compose_again_cpu_ms": statistics.median(a[1] for a in again),
               "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024})


def _compose_again(path: str) -> tuple[float, float]:
    """Composing the 8 skills a second time from one open library (its labels screened by the first): what
    each further plan of ``compose --plans`` costs. Wall and CPU milliseconds."""
    from skillmotion_bench.bench_compose import INSTRUCTION
    from skillmotion_composer.api import compose_labels
    from skillmotion_composer.library_source import LibrarySkills
    from skillmotion_composer.planner import OfflinePlanner
    from skillmotion_io.library.store import Library

    with Library(path) as lib:
        skills = LibrarySkills(lib)
        labels = OfflinePlanner().plan(INSTRUCTION, skills.vocabulary).labels
        compose_labels(labels, skills.source(set(labels)))
        t0, c0 = time.perf_counter(), time.process_time()
        labels = OfflinePlanner().plan(INSTRUCTION, skills.vocabulary).labels
        compose_labels(labels, skills.source(set(labels)))
        return (time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3


def _in_child(path: Path, repeats: int) -> dict[str, Any]:
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_reads, args=(str(path), repeats, queue))
    proc.start()
    while True:
        try:
            out = queue.get(timeout=5)
            break
        except Empty:
            if not proc.is_alive():
                raise SystemExit(f"the measuring process failed (exit code {proc.exitcode})") from None
    proc.join()
    return out


def _adds(path: Path, real: list[Any], n: int) -> dict[str, float]:
    from skillmotion_io.library.store import Library

    ones, cpu = [], []
    for j in range(5):
        asset = variant(real, n + j, prefix="added")
        with Library(path, mode="a") as lib:
            t0, c0 = time.perf_counter(), time.process_time()
            lib.add(asset)
            ones.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.process_time() - c0) * 1e3)
    batch = [variant(real, n + 10 + j, prefix="added") for j in range(1000)]
    with Library(path, mode="a") as lib:
        t0 = time.perf_counter()
        lib.add_many(batch)
        thousand = (time.perf_counter() - t0) * 1e3
    return {"add_1_ms": statistics.median(ones), "add_1_cpu_ms": statistics.median(cpu), "add_1_max_ms": max(ones),
            "add_1000_ms": thousand}


def _baseline_open(path: Path) -> dict[str, float]:
    """The same entries as a format-0.2 index.json, and opening it (the previous format, in this process)."""
    import orjson

    from skillmotion_io.library.legacy import legacy_document
    from skillmotion_io.library.store import Library

    legacy = path.with_name(path.name.replace(".skm-lib", "-0.2.skm-lib"))
    shutil.rmtree(legacy, ignore_errors=True)
    legacy.mkdir()
    (legacy / "parts").symlink_to((path / "parts").resolve())
    with Library(path) as lib:
        doc = legacy_document(lib.generation, lib.partitions, lib.entries.values())
    (legacy / "index.json").write_bytes(orjson.dumps(doc))
    opens = []
    for _ in range(3):
        t0 = time.perf_counter()
        with Library(legacy) as lib:
            len(lib)
        opens.append((time.perf_counter() - t0) * 1e3)
    size = (legacy / "index.json").stat().st_size
    shutil.rmtree(legacy)
    return {"open_ms": round(statistics.median(opens), 1), "index_bytes": size}


def run_scale(n: int, *, out: Path, motions: Path = DEFAULT_MOTIONS, repeats: int = 3, keep: bool = False,
              record: Path | None = RESULTS) -> dict[str, Any]:
    """Build a library of ``n`` assets under ``out`` and measure it (the library is deleted unless ``keep``);
    the figures are recorded under ``record`` (``scale.json`` and ``scale.md``) where that folder exists."""
    import os

    out.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()[0]
    real = _real(base_library(motions, out))
    path = out / f"scale{n}.skm-lib"
    shutil.rmtree(path, ignore_errors=True)
    try:
        built_s = build(n, real, path)
        index_bytes = _index_bytes(path)
        result: dict[str, Any] = {"assets": n, "real_clips": len(real), "build_s": round(built_s, 1),
                                  "index_bytes": index_bytes, "index_bytes_per_asset": round(index_bytes / n, 1),
                                  **_in_child(path, repeats)}
        result.update(_adds(path, real, n))
        if n <= BASELINE_MOST:
            result["baseline_0_2"] = _baseline_open(path)
    finally:
        if not keep:
            shutil.rmtree(path, ignore_errors=True)
    result["targets"] = _verdicts(result)
    result["load_avg_1min"] = [round(load_before, 1), round(os.getloadavg()[0], 1)]  # at start and end (2 cores)
    result = {k: round(v, 1) if isinstance(v, float) else v for k, v in result.items()}
    if record is not None and record.is_dir():
        from skillmotion_bench.scale_record import record_result

        record_result(result, record)
    return result


def _verdicts(r: dict[str, Any]) -> dict[str, str]:
    """Each target that applies at this size: met, or missed by how much."""
    def verdict(value: float, limit: float) -> str:
        return f"met ({value:.1f} < {limit:g})" if value < limit else f"missed by {value - limit:.1f} ({value:.1f})"

    n, out = r["assets"], {}
    if n in COMPOSE_TARGET_MS:
        out["compose_ms"] = verdict(r["compose_ms"], COMPOSE_TARGET_MS[n])
    out["add_1_ms"] = verdict(r["add_1_ms"], ADD_1_TARGET_MS)
    if n >= 100000:
        out["open_ms"] = verdict(r["open_ms"], OPEN_TARGET_MS_100000)
        out["peak_rss_mib"] = verdict(r["peak_rss_mib"], PEAK_RSS_TARGET_MIB_100000)
    return out


def summary(r: dict[str, Any]) -> str:
    lines = [f"{r['assets']} assets ({r['real_clips']} real clips varied), built in {r['build_s']} s; index "
             f"{r['index_bytes'] / 1e6:.2f} MB ({r['index_bytes_per_asset']} B an asset)",
             f"  open                 {r['open_ms']:8.1f} ms (CPU {r.get('open_cpu_ms', 0):.1f})",
             f"  ls --select {LABEL:<8} {r['ls_select_ms']:8.1f} ms ({r['ls_select_rows']} rows; CPU "
             f"{r.get('ls_select_cpu_ms', 0):.1f})",
             f"  add 1 asset          {r['add_1_ms']:8.1f} ms (median of 5; max {r['add_1_max_ms']:.1f}; CPU "
             f"{r['add_1_cpu_ms']:.1f})",
             f"  add 1,000 assets     {r['add_1000_ms']:8.1f} ms",
             f"  compose 8 skills     {r['compose_ms']:8.1f} ms incl. open (open {r['compose_parts_ms']['open_ms']}, "
             f"screen {r['compose_parts_ms']['screen_ms']}, compose {r['compose_parts_ms']['compose_ms']}; "
             f"{r['compose_parts_ms']['candidates']:.0f} candidates; CPU {r['compose_parts_ms']['cpu_ms']})",
             f"  peak RSS             {r['peak_rss_mib']:8.1f} MiB (the reading process)"]
    if "baseline_0_2" in r:
        b = r["baseline_0_2"]
        lines.append(f"  format 0.2 baseline: open {b['open_ms']:.1f} ms, index.json {b['index_bytes'] / 1e6:.2f} MB "
                     f"({b['open_ms'] / max(r['open_ms'], 1e-9):.0f}x the open)")
    lines += [f"  target {k}: {v}" for k, v in r["targets"].items()]
    return "\n".join(lines)
