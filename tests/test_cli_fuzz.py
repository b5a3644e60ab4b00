"""A property-based fuzz of the CLI: hypothesis draws a command, its inputs (good, damaged, missing, of the
wrong kind), its options and their values (nan, inf, negative, zero, huge, not numbers) and its outputs
(fresh, existing, inside a library, equal to an input). For every draw:

- no internal error and no traceback;
- the exit code is one of the documented set (SPEC.md section 15);
- with --json, stdout is exactly one JSON document, and on failure it is the error document;
- the libraries and files it was given are unchanged (their digests before and after);
- nothing is left in the working directory but the outputs it was asked for.

The examples are bounded (``FUZZ_EXAMPLES``) so that the suite runs within ``make test`` in well under a minute.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import pytest
from cli_robust_support import EXIT_CODES, build_library, digest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from skillmotion_io.cli.main import main
from skillmotion_io.library.store import Library

pytestmark = pytest.mark.shared

FUZZ_EXAMPLES = int(os.environ.get("SKILLMOTION_FUZZ_EXAMPLES", "45"))
NUMBERS = ("nan", "inf", "-inf", "-1", "0", "1", "2", "0.5", "30", "1e9", "x", "")
INPUTS = ("{lib}", "{lib}#gmt/squat.pkl", "{lib}#nope", "{file}", "{damaged}", "{damaged}#gmt/basic_walk.pkl",
          "nope.skm.zip", "nope.skm-lib", "nope.skm-lib#gmt/squat.pkl", "{text}", "{emptydir}", "{badlog}",
          "{badlog}#gmt/squat.pkl", "{badpart}", "{badchunk}", "{badmeta}")
# index files of the wrong shape or cut short (SKM601 expected, never an internal error): (name, glob, bytes)
INDEX_DAMAGE = (("badlog", "index/log/*.json", b"[]"), ("badpart", "index/partitions/*.json", b'{"columns": "x"}'),
                ("badchunk", "index/chunks/*.parquet", b"PAR1 cut"), ("badmeta", "meta/*.parquet", b"x"))
OUTPUTS = ("out.skm.zip", "out.skm.zarr", "out.mcap", "out.csv", "outdir", "{lib}/x.skm.zip", "{lib}/index.json",
           "{textdir}/x.csv", "existing.skm.zip", "existing.csv", "existing.json", "existingdir", "existing.skm.zarr")


@st.composite
def _input(draw: Any) -> str:
    return draw(st.sampled_from(INPUTS))


def _output() -> st.SearchStrategy[str]:
    return st.sampled_from(OUTPUTS)


def _num() -> st.SearchStrategy[str]:
    return st.sampled_from(NUMBERS)


# command -> (positional arguments, {option: values strategy}); options are drawn as a subset
COMMANDS: dict[str, tuple[Any, dict[str, Any]]] = {
    "info": (st.lists(_input(), min_size=1, max_size=2), {}),
    "validate": (st.lists(_input(), min_size=1, max_size=2), {"--workers": _num(), "--strict": None,
                                                             "--select": st.sampled_from(["SKM1", "SKM9", "x"])}),
    "convert-codec": (st.tuples(_input(), _output()), {"--force": None}),
    "export": (st.lists(_input(), min_size=1, max_size=2),
               {"-f": st.sampled_from(["unitree-csv", "beyondmimic-npz", "bogus"]), "-o": _output(),
                "--fps": _num(), "--select": st.sampled_from(["gmt/*", "x"]), "--force": None}),
    "compose": (st.sampled_from([["squat"], ["walk, then squat"], ["fly"], []]),
                {"-L": _input(), "-o": _output(), "--delta": _num(), "--verify": st.sampled_from(["0", "-3", "x"]),
                 "--tracker": st.sampled_from(["twist2", "bogus"]), "--plan": st.sampled_from(["squat", "x"]),
                 "--force": None}),
    "convert": (st.lists(st.sampled_from(["{clip}", "nope.pkl", "{emptydir}", "{text}", "*.nothing"]),
                         min_size=1, max_size=2),
                {"-o": _output(), "--fps": _num(), "--workers": _num(), "--report": _output(),
                 "--no-levelling": None}),
    "run": (st.lists(_input(), min_size=1, max_size=1),
            {"--limit": _num(), "--seed": _num(), "--noise": _num(), "--workers": _num(),
             "--tracker": st.sampled_from(["kinematic", "bogus"]), "--rrd": _output(), "--log": st.just("none")}),
}
ALWAYS = {"run": ["--tracker", "kinematic", "--log", "none"]}  # keep episodes short and logs off unless drawn


@st.composite
def invocations(draw: Any) -> list[str]:
    command = draw(st.sampled_from(sorted(COMMANDS)))
    positional, options = COMMANDS[command]
    argv = [command, *draw(positional)]
    for option in draw(st.lists(st.sampled_from(sorted(options)), unique=True, max_size=4)) if options else []:
        values = options[option]
        argv += [option] if values is None else [option, draw(values)]
    if command == "compose" and "-L" not in argv:
        argv += ["-L", "{lib}"]
    if command in ("convert",) and "-o" not in argv:
        argv += ["-o", "out.skm-lib"]
    if command == "export" and "-o" not in argv:
        argv += ["-o", "outdir"]
    if command == "export" and "-f" not in argv:
        argv += ["-f", "unitree-csv"]
    argv += ALWAYS.get(command, [])
    if draw(st.booleans()):
        argv.append("--json")
    return argv


@pytest.fixture(scope="module")
def world(shared_motions, tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("fuzz")
    lib = build_library(shared_motions, root)
    file = root / "squat.skm.zip"
    assert main(["convert-codec", f"{lib}#gmt/squat.pkl", str(file)]) == 0
    damaged = root / "damaged.skm-lib"
    shutil.copytree(lib, damaged)
    with Library(damaged) as store:
        e = store.entry("gmt/basic_walk.pkl")
        frames = store._frames(e.partition)
        last = (e.offset + e.length - 1) // frames.chunks[0]
        (Path(frames.store.root) / frames.path / frames.metadata.encode_chunk_key((last, 0))).unlink()
    found = {}
    for name, pattern, data in INDEX_DAMAGE:
        copy = root / f"{name}.skm-lib"
        shutil.copytree(lib, copy)
        targets = sorted(copy.glob(pattern))
        if targets:
            targets[-1].write_bytes(data)
        found[name] = copy
    text = root / "notes.txt"
    text.write_text("not an asset")
    (root / "emptydir").mkdir()
    (root / "textdir").write_text("a file where a folder would go")
    return {"lib": lib, "file": file, "damaged": damaged, "text": text, "emptydir": root / "emptydir",
            "textdir": root / "textdir", "clip": shared_motions / "gmt/motions/squat.pkl", **found}


def _fill(argv: list[str], world: dict[str, Path]) -> list[str]:
    return [a.format(**{k: str(v) for k, v in world.items()}) for a in argv]


def _allowed_outputs(argv: list[str]) -> set[str]:
    """Top-level names a command may leave in the working directory: what it was told to write, what was
    there, and its documented default logs (run: runs/)."""
    names = {Path(a).parts[0] for a in argv if a.startswith(("out", "existing"))}
    return names | set(EXISTING) | {"runs"}


EXISTING = ("existing.skm.zip", "existing.csv", "existing.json", "existingdir", "existing.skm.zarr")


def _snapshot(cwd: Path) -> dict[str, str]:
    """Digests of the user data placed by :func:`_existing` (in existingdir: only the file that was there)."""
    out = {n: digest(cwd / n) for n in EXISTING if n != "existingdir" and (cwd / n).exists()}
    thesis = cwd / "existingdir" / "sub" / "thesis.txt"
    if thesis.exists():
        out["existingdir"] = digest(thesis)
    return out


def _existing(cwd: Path, world: dict[str, Path]) -> None:
    """User data already in the working directory, that no command may replace without --force."""
    shutil.copy(world["file"], cwd / "existing.skm.zip")
    (cwd / "existing.csv").write_text("my,table\n")
    (cwd / "existing.json").write_text('{"my": "notes"}')  # the sidecar of existing.csv or of out.csv's name
    (cwd / "existingdir" / "sub").mkdir(parents=True)
    (cwd / "existingdir" / "sub" / "thesis.txt").write_text("thesis")
    (cwd / "existing.skm.zarr" / "sub").mkdir(parents=True)
    (cwd / "existing.skm.zarr" / "keep.txt").write_text("keep")


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, derandomize=os.environ.get("SKILLMOTION_FUZZ_RANDOM") is None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@pytest.mark.slow
@given(draw=invocations())
def test_fuzzed_commands_fail_cleanly_and_change_nothing_given(world, draw):
    argv = _fill(draw, world)
    watched = {k: digest(world[k]) for k in ("lib", "file", "damaged", "text", "emptydir", "textdir",
                                             *(name for name, _, _ in INDEX_DAMAGE))}
    cwd = Path(tempfile.mkdtemp(prefix="skm-fuzz-"))
    _existing(cwd, world)
    existing = _snapshot(cwd)
    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    try:
        os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(argv)
            except SystemExit as exc:
                code = int(exc.code or 0)
        left = {p.name for p in cwd.iterdir()}
        kept = _snapshot(cwd)
    finally:
        os.chdir(here)
        shutil.rmtree(cwd, ignore_errors=True)
    stderr = err.getvalue()
    assert code in EXIT_CODES, (argv, code, stderr)
    assert "internal error" not in stderr and "Traceback" not in stderr, (argv, stderr)
    if "--json" in argv:
        doc = json.loads(out.getvalue())  # exactly one document
        if code != 0 and isinstance(doc, dict) and "ok" in doc:
            assert doc["exit_code"] == code and doc["code"].startswith("SKM"), (argv, doc)
    for name, before in watched.items():
        assert digest(world[name]) == before, (argv, f"{name} changed")
    if "--force" not in argv:  # into an existing folder new files may go; nothing that was there may change
        assert kept == existing, (argv, "existing user data replaced or removed without --force")
    stray = left - _allowed_outputs(argv)
    assert not stray, (argv, f"stray files in the working directory: {sorted(stray)}")
