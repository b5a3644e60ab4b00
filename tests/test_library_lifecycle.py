"""A library opened through the Python API and never closed leaves the interpreter quietly."""

from __future__ import annotations

import subprocess
import sys

from skillmotion_io.library.store import Library


def test_an_unclosed_library_says_nothing_at_interpreter_exit(wave, tmp_path):
    lib = tmp_path / "lib.skm-lib"
    with Library(lib, mode="a") as store:
        store.add_many([wave])
    code = f"from skillmotion_io.library.store import Library\nlib = Library({str(lib)!r})\nprint(len(lib.ids()))\n"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and res.stdout.strip() == "1", res.stderr
    assert "Exception ignored" not in res.stderr and "Error" not in res.stderr, res.stderr
