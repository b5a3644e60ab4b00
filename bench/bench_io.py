"""I/O and validation benchmarks for skillmotion_io, against the targets below.

    python bench/bench_io.py [--assets 1000] [--json] [--save bench/results/io.json]

Prints measured figures only; every ratio is against a baseline measured in the same
run on the same data. Targets (checked by reading the figures, never by asserting):
validate >= 200 assets/s per core (300-frame assets); reading one asset from a
library <= 3x np.load of the same arrays from .npy files; writing 1000 assets to a
library < 5 s; MCAP writing >= 50k frames/s.
"""

from __future__ import annotations

import argparse
import io
import json
import platform
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from skillmotion_bench.stats import best_time
from skillmotion_io.codecs import load_raw, write_asset
from skillmotion_io.codecs.mcap_asset import write_mcap
from skillmotion_io.environment_stamp import stamp_dict
from skillmotion_io.library.store import Library
from skillmotion_io.motion.synthetic import SKILLS, generated_clip
from skillmotion_io.validation.validator import validate_asset, validate_path, validate_raw

FRAMES = 300


def make_assets(n: int):
    seconds = (FRAMES - 1) / 30.0
    return [generated_clip(SKILLS[i % 3], seconds=seconds, seed=i, created="2026-01-01T00:00:00Z")
            .replace(id=f"bench/{i:05d}") for i in range(n)]


def bench_library_write(work: Path, assets: list, results: dict[str, Any]) -> Path:
    """Writing every asset to one library, against a Zarr group per asset (a tenth of them)."""
    n = len(assets)
    lib_path = work / "bench.skm-lib"
    t_lib = best_time(lambda: Library(lib_path, mode="a").add_many(assets))
    sample = assets[: max(1, n // 10)]
    t_groups = best_time(lambda: [write_asset(a, work / "groups" / f"{i}.skm.zarr") for i, a in enumerate(sample)])
    results["library_write_s"] = t_lib
    results["group_per_asset_write_s_per_asset"] = t_groups / len(sample)
    results["library_write_speedup_vs_groups"] = (t_groups / len(sample)) / (t_lib / n)
    return lib_path


def bench_read_one(work: Path, assets: list, lib_path: Path, results: dict[str, Any]) -> None:
    """Reading one asset from the library, against np.load of the same arrays from .npy files."""
    n = len(assets)
    lib = Library(lib_path)
    npy_dir = work / "npy"
    picks = [assets[i].id for i in np.random.default_rng(0).choice(n, size=min(200, n), replace=False)]
    for asset_id in picks:
        d = npy_dir / asset_id.replace("/", "_")
        d.mkdir(parents=True)
        for name, arr in lib.get(asset_id).trajectory.arrays().items():
            np.save(d / f"{name}.npy", arr)
    lib.read_arrays(picks[0])  # open the array once, as any reader does

    def read_lib():
        for asset_id in picks:
            lib.read_arrays(asset_id)

    def read_npy():
        for asset_id in picks:
            d = npy_dir / asset_id.replace("/", "_")
            {p.stem: np.load(p) for p in d.iterdir()}

    t_read_lib = best_time(read_lib, repeats=5) / len(picks)
    t_read_npy = best_time(read_npy, repeats=5) / len(picks)
    results["read_one_library_ms"] = t_read_lib * 1e3
    results["read_one_npy_ms"] = t_read_npy * 1e3
    results["read_one_ratio_library_over_npy"] = t_read_lib / t_read_npy


def bench_validation(work: Path, assets: list, lib_path: Path, results: dict[str, Any]) -> None:
    """Validation throughput on one core: checks alone, from the library store, from each file codec."""
    n = len(assets)
    subset = assets[: min(300, n)]
    t_mem = best_time(lambda: [validate_asset(a) for a in subset]) / len(subset)
    t_libval = best_time(lambda: validate_path(lib_path)) / n
    files = {}
    for suffix in (".skm.zarr", ".skm.zip", ".mcap"):
        paths = [write_asset(a, work / "files" / f"{i}{suffix}") for i, a in enumerate(subset[:150])]
        files[suffix] = best_time(lambda paths=paths: [validate_raw(load_raw(p)) for p in paths]) / len(paths)
    results["validate_checks_only_assets_per_s"] = 1 / t_mem
    results["validate_from_library_assets_per_s"] = 1 / t_libval
    for suffix, t in files.items():
        results[f"validate_from{suffix.replace('.', '_')}_files_assets_per_s"] = 1 / t


def bench_mcap(work: Path, assets: list, results: dict[str, Any]) -> None:
    """MCAP writing, in memory and to atomic files, against np.save of the same values."""
    mcap_assets = assets[: min(100, len(assets))]
    frames = sum(a.trajectory.num_frames for a in mcap_assets)

    def write_all_mcap():
        for a in mcap_assets:
            write_mcap(a, io.BytesIO())

    t_mcap = best_time(write_all_mcap, repeats=3)
    def np_save_all() -> None:
        for a in mcap_assets:
            np.save(io.BytesIO(), np.concatenate([x.reshape(FRAMES, -1) for x in a.trajectory.arrays().values()],
                                                 axis=1))

    t_npsave = best_time(np_save_all, repeats=3)
    results["mcap_write_frames_per_s"] = frames / t_mcap
    results["mcap_write_file_frames_per_s"] = frames / best_time(
        lambda: [write_asset(a, work / "mcap" / f"{i}.mcap") for i, a in enumerate(mcap_assets)])
    results["mcap_write_slowdown_vs_np_save"] = t_mcap / t_npsave


def print_table(r: dict[str, Any]) -> None:
    """The figures against their targets, one line each."""
    n = r["assets"]
    print(f"skillmotion_io benchmarks: {n} assets x {FRAMES} frames, one core ({r['cpu']}, Python {r['python']})")
    rows = [
        ("validate, checks only (in memory)", f"{r['validate_checks_only_assets_per_s']:.0f} assets/s", ">= 200"),
        ("validate, from a library store", f"{r['validate_from_library_assets_per_s']:.0f} assets/s", ">= 200"),
        ("validate, from .skm.zarr files", f"{r['validate_from_skm_zarr_files_assets_per_s']:.0f} assets/s", ""),
        ("validate, from .skm.zip files", f"{r['validate_from_skm_zip_files_assets_per_s']:.0f} assets/s", ""),
        ("validate, from .mcap files", f"{r['validate_from_mcap_files_assets_per_s']:.0f} assets/s", ""),
        ("read one asset from the library", f"{r['read_one_library_ms']:.3f} ms", ""),
        ("np.load of the same arrays (.npy)", f"{r['read_one_npy_ms']:.3f} ms", ""),
        ("  ratio library / np.load", f"{r['read_one_ratio_library_over_npy']:.2f}x", "<= 3x"),
        (f"write {n} assets to a library", f"{r['library_write_s']:.2f} s", "< 5 s"),
        ("  a Zarr group per asset instead", f"{r['group_per_asset_write_s_per_asset'] * 1e3:.1f} ms/asset", ""),
        ("  library speed-up over groups", f"{r['library_write_speedup_vs_groups']:.1f}x", ""),
        ("MCAP write (in memory)", f"{r['mcap_write_frames_per_s']:.0f} frames/s", ">= 50000"),
        ("MCAP write (atomic files)", f"{r['mcap_write_file_frames_per_s']:.0f} frames/s", ""),
        ("  MCAP / np.save of the same values", f"{r['mcap_write_slowdown_vs_np_save']:.1f}x slower", ""),
    ]
    width = max(len(a) for a, _, _ in rows)
    for name, value, target in rows:
        print(f"  {name:<{width}}  {value:>18}  {('target ' + target) if target else ''}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--assets", type=int, default=1000)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--save", type=Path)
    args = parser.parse_args()
    n = args.assets
    assets = make_assets(n)
    assert all(a.trajectory.num_frames == FRAMES for a in assets[:3])
    work = Path(tempfile.mkdtemp(prefix="skm-bench-"))
    results: dict[str, Any] = {"assets": n, "frames_per_asset": FRAMES, "cpu": platform.processor() or
                               platform.machine(), "cores_used": 1, "python": platform.python_version()}
    try:
        lib_path = bench_library_write(work, assets, results)
        bench_read_one(work, assets, lib_path, results)
        bench_validation(work, assets, lib_path, results)
        bench_mcap(work, assets, results)
    finally:
        shutil.rmtree(work, ignore_errors=True)

    results["environment"] = stamp_dict()
    if args.save:
        args.save.parent.mkdir(parents=True, exist_ok=True)
        args.save.write_text(json.dumps(results, indent=2) + "\n")
    if args.json:
        print(json.dumps(results, indent=2))
        return
    print_table(results)


if __name__ == "__main__":
    main()
