"""The studies (``bench/studies``, not installed) run as scripts from any folder, and each is documented.

Their imports (the installed ``skillmotion_bench``, never the ``bench`` folder) are checked by
``tests/test_import_graph.py``; here each one is run as a user runs it, by its path from a folder outside
the repository with no ``PYTHONPATH``, so an import that works only from the repository root fails.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parents[1] / "bench" / "studies"


def study_names() -> list[str]:
    return sorted(p.stem for p in STUDIES.glob("*.py"))


def test_every_study_has_a_row_in_the_studies_readme():
    """The README's table names each study once, and names no study that is not there."""
    rows = re.findall(r"^\| `(\w+)\.py` \|", (STUDIES / "README.md").read_text(), re.MULTILINE)
    assert study_names() and sorted(rows) == study_names()


@pytest.mark.slow
def test_every_study_prints_its_usage_from_outside_the_repository(tmp_path):
    """``python bench/studies/X.py --help`` from an empty folder: exit 0 and argparse's usage (about 2 s each,
    all started at once)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    procs = {name: subprocess.Popen([sys.executable, str(STUDIES / f"{name}.py"), "--help"], cwd=tmp_path,
                                    env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for name in study_names()}
    failed = {}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        if proc.returncode != 0 or not out.startswith("usage:"):
            failed[name] = f"exit {proc.returncode}: {err.strip().splitlines()[-1:] or out[:200]}"
    assert not failed, failed
