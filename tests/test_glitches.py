"""Edge-glitch trimming on constructed clips and on the real clips known to have edge glitches.

TWIST2 example walks 001, 002, 005, 006, 007 start with a one-frame joint jump of 0.25-0.8 rad and
walks 004, 009, 010 with a 1.2-5 m root jump; ASAP single_foot_balance_level2 ends with a 0.24 m
root jump. A tracker started inside such a glitch falls at once.
"""

from __future__ import annotations

import numpy as np
import pytest

from skillmotion_io.ingest.convert_job import SourceFile, convert_file
from skillmotion_io.motion.glitches import find_edge_glitches


def smooth(n: int = 120):
    t = np.arange(n) / 30.0
    q = 0.4 * np.sin(2 * np.pi * 0.7 * t)[:, None] * np.ones((n, 29))
    root = np.stack([0.5 * t, np.zeros(n), np.full(n, 0.78)], axis=1)
    return q, root


def test_smooth_clip_is_untouched():
    q, root = smooth()
    trim = find_edge_glitches(q, root)
    assert not trim.trimmed and (trim.start, trim.stop) == (0, 120)


def test_leading_joint_snap_and_trailing_root_jump():
    q, root = smooth()
    q[0, 5] += 0.6
    root[-2:, 0] += 0.3
    trim = find_edge_glitches(q, root)
    assert (trim.start, trim.stop) == (1, 118)
    assert "joint jumps" in trim.reasons[0] and "root jumps" in trim.reasons[1]


def test_fast_interior_motion_is_not_a_glitch():
    q, root = smooth()
    q[60:, 3] += 0.5  # a fast step in the middle of the clip: not an edge
    q[0, 3] += 0.1  # below the 0.15 rad floor
    assert not find_edge_glitches(q, root).trimmed


@pytest.mark.slow
def test_the_real_glitches_are_found_and_only_they(shared_motions):
    trimmed = {}
    for path in sorted(shared_motions.rglob("*")):
        if path.suffix not in (".csv", ".npz", ".pkl"):
            continue
        for asset in convert_file(SourceFile(path=path, dataset="x", explicit=True)).assets:
            if asset.semantic.provenance.details["edge_glitches_trimmed"]:
                trimmed[path.stem] = asset.semantic.provenance.source_frame_range
    expected_start = {f"0807_yanjie_walk_{i:03d}": 1 for i in (1, 2, 5, 6, 7, 9, 10)} | {"0807_yanjie_walk_004": 2}
    balance = "0-motions_raw_tairantestbed_smpl_video_single_foot_balance_level2_filter_amass"
    assert set(trimmed) == set(expected_start) | {balance}
    for stem, start in expected_start.items():
        assert trimmed[stem][0] == start
    assert trimmed[balance][0] == 0  # trimmed at the end
