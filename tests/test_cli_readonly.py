"""Commands that change a library on a read-only filesystem: one coded line naming the library, nothing changed.

Needs a read-only mount (tmpfs, as root); skipped with the reason where the test cannot make one."""

from __future__ import annotations

import shutil
import subprocess

import pytest
from cli_robust_support import call

from skillmotion_io.library.store import Library


@pytest.fixture
def read_only_library(wave, tmp_path):
    mnt = tmp_path / "ro"
    mnt.mkdir()
    if shutil.which("mount") is None or subprocess.run(["mount", "-t", "tmpfs", "tmpfs", str(mnt)],
                                                        capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        lib = mnt / "lib.skm-lib"
        with Library(lib, mode="a") as store:
            store.add_many([wave])
        subprocess.run(["mount", "-o", "remount,ro", str(mnt)], check=True)
        yield lib
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


@pytest.mark.parametrize("argv", [["library", "add-standing", "LIB"], ["library", "rm", "LIB", "ID"],
                                  ["library", "compact", "LIB"]])
def test_changing_a_read_only_library_is_one_coded_line(read_only_library, wave, argv, capsys):
    argv = [str(read_only_library) if a == "LIB" else wave.id if a == "ID" else a for a in argv]
    code, _, err = call(capsys, *argv)
    assert code == 2 and err.count("\n") == 1 and "SKM003" in err and "read-only filesystem" in err, err
    assert str(read_only_library) in err and "internal error" not in err
    with Library(read_only_library) as lib:  # it still opens for reading, unchanged
        assert lib.ids() == [wave.id]
