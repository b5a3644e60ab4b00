"""Damaged real files in a folder given to ``skillmotion convert``: reported, never skipped or a traceback.

Real CSV, NPZ and PKL clips from ../shared/motions are damaged with seeded byte flips, cuts,
zeroed runs and injected text. Each damaged file either fails with a stable code and the
parser's reason, or (where the damage left it readable) converts into assets that validate;
the library written alongside validates, and only the README and LICENSE are skipped.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from skillmotion_io.library.store import Library
from skillmotion_io.validation.validator import validate_path

# small real clips, one per format family (and both pickle formats)
CLIPS = (
    "protomotions_kimodo/g1-kimodo-generated/output_jumpjack.csv",  # Kimodo CSV, 30 fps
    "g1_moves/bonus/B_Fence2/training/B_Fence2.npz",  # BeyondMimic NPZ
    "gmt/motions/walk_stand.pkl",  # GMR pickle
    "asap/g1_29dof_anneal_23dof/TairanTestbed/singles/"
    "0-motions_raw_tairantestbed_smpl_video_side_jump_level4_filter_amass.pkl",  # PHC joblib pickle
)
KINDS = ("flip", "cut", "zero", "inject")
SEEDS = (0, 1, 2)  # 4 clips x 4 kinds x 3 seeds = 48 damaged files
TEXT = (b"hello, world\n", b"nan", b"<html><body>404</body></html>", b"\x00\xff garbage \xfe",
        b"-1e309,", b"\n\n\n", b"# comment\n")
CODE = re.compile(r"^SKM\d{3} ")


def damage(data: bytes, kind: str, rng: np.random.Generator) -> bytes:
    buf = bytearray(data)
    n = len(buf)
    if kind == "flip":  # 1-8 bytes XORed with a non-zero mask
        for i in rng.integers(0, n, size=int(rng.integers(1, 9))):
            buf[i] ^= int(rng.integers(1, 256))
        return bytes(buf)
    if kind == "cut":
        return bytes(buf[: int(n * rng.uniform(0.02, 0.95))])
    if kind == "zero":
        start = int(rng.integers(0, n))
        stop = min(n, start + int(rng.integers(16, 4097)))
        buf[start:stop] = bytes(stop - start)
        return bytes(buf)
    if kind == "inject":
        at = int(rng.integers(0, n))
        return bytes(buf[:at]) + TEXT[int(rng.integers(0, len(TEXT)))] + bytes(buf[at:])
    raise ValueError(kind)


@pytest.mark.slow
def test_damaged_files_are_reported_with_a_code_and_the_library_validates(shared_motions, tmp_path):
    src = tmp_path / "src" / "fuzzed"
    src.mkdir(parents=True)
    damaged: dict[str, bool] = {}  # file name -> whether its bytes differ from the original
    for k, rel in enumerate(CLIPS):
        original = (shared_motions / rel).read_bytes()
        shutil.copy(shared_motions / rel, src / Path(rel).name)  # the intact clip converts beside them
        for kind in KINDS:
            for seed in SEEDS:
                rng = np.random.default_rng([seed, k, KINDS.index(kind)])
                data = damage(original, kind, rng)
                name = f"{kind}{seed}_{Path(rel).name}"
                (src / name).write_bytes(data)
                damaged[name] = data != original
    (src / "README.md").write_text("damaged copies of real clips\n")
    (src / "LICENSE").write_text("MIT License\n")
    lib_path = tmp_path / "lib.skm-lib"

    res = subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", "convert", str(tmp_path / "src"),
                          "-o", str(lib_path), "--json", "--workers", "1"], capture_output=True, text=True)
    assert "Traceback" not in res.stderr + res.stdout
    report = json.loads(res.stdout)
    failed = {Path(f["path"]).name: f for f in report["failed"]}
    converted = {Path(a["source"]).name for a in report["assets_detail"]}
    assert sorted(Path(s["path"]).name for s in report["skipped"]) == ["LICENSE", "README.md"]
    for name in damaged:
        if name in failed:
            f = failed[name]
            assert CODE.match(f["error"]) and f["code"] == f["error"].split()[0], f
            assert "unexpected" not in f["error"], f  # a parser's own reason, not a reader bug
        else:
            assert name in converted, f"{name}: neither failed nor converted"
    for rel in CLIPS:  # the intact originals convert
        assert Path(rel).name in converted and Path(rel).name not in failed
    assert report["failed"], "no damaged file failed: the damage is too mild to test anything"
    assert res.returncode == 1, "a failed file makes the job fail"
    print(f"\n{len(damaged)} damaged files: {len(failed)} failed with a code, "
          f"{len(damaged) - len(failed)} still readable and converted; codes "
          f"{sorted({f['code'] for f in failed.values()})}")

    lib = Library(lib_path)
    # every converted file is in the library: as an asset, or (a copy whose damage left the clip as it
    # was) merged into the asset it repeats, under provenance.also_from
    provs = [e.metadata["semantic"]["provenance"] for e in lib.entries.values()]
    assert {Path(src["original_file"]).name for p in provs for src in (p, *p.get("also_from", ()))} == converted
    reports = validate_path(lib_path)
    assert len(reports) == len(lib) and all(r.is_valid() for r in reports), \
        [(r.path, r.codes) for r in reports if not r.is_valid()]
    check = subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", "validate", str(lib_path), "--json"],
                           capture_output=True, text=True)
    assert check.returncode == 0 and "Traceback" not in check.stderr, check.stderr


@pytest.mark.parametrize(("name", "content", "claimed"), [
    ("cut.csv", b"0.1,0.2,0.3\n0.1,0.2", "csv"),
    ("broken.npz", b"PK\x03\x04" + bytes(40), "npz"),
    ("x.data", b"PK\x03\x04\x14\x00\x00\x00\x00\x00" + bytes(16) + b"\x0d\x00\x00\x00joint_pos.npy", "npz"),
    ("notes.pickle", b"\x80\x04\x95\x10", "pkl"),
])
@pytest.mark.slow
def test_a_damaged_file_in_a_folder_fails_and_unknown_ones_are_skipped(tmp_path, name, content, claimed):
    d = tmp_path / "d"
    d.mkdir()
    (d / name).write_bytes(content)
    (d / "README").write_text("no motion here")
    (d / "torch.motion").write_bytes(b"PK\x03\x04" + bytes(22) + b"\x10\x00\x00\x00archive/data.pkl")
    res = subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", "convert", str(d), "-o",
                          str(tmp_path / "lib.skm-lib"), "--json", "--no-levelling"], capture_output=True, text=True)
    assert res.returncode == 1, res.stderr
    report = json.loads(res.stdout)
    [f] = report["failed"]
    assert Path(f["path"]).name == name and f["code"] == "SKM701" and not f["named"]
    assert "damaged" in f["error"] and claimed in f["error"]
    assert sorted(Path(s["path"]).name for s in report["skipped"]) == ["README", "torch.motion"]
