"""SkillMotion's import names cannot collide with packages its users already have.

Every installed top-level name is unique to this project (``skillmotion``, ``skillmotion_io``,
``skillmotion_spec``, ``skillmotion_bench``, ``skillmotion_composer``, ``skillmotion_runner``,
``skillmotion_viewer``, ``skillmotion_sources``); the folders keep the design's short names
(``composer/``, ``runner/``, ...) and ``pyproject.toml``'s package-dir maps them. The collision test
installs, into a venv of its own, a throwaway distribution whose top-level modules are ``composer``,
``runner``, ``sources`` and ``viewer`` (the registry's MosaicML Composer, ``runner`` and ``sources``
use the first three), then SkillMotion, and checks that both work: the throwaway modules import
as themselves, and convert, compose and run go through with them installed. The third-party
dependencies come from the project's own venv through a path file (they are not what is tested),
so the venv holds exactly two distributions of its own.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TAKEN = ("composer", "runner", "sources", "viewer")  # names registry packages or common tools already install
CLIPS = ("g1_moves/dance/J_Dance2_Salsa/retarget/J_Dance2_Salsa.csv",
         "g1_moves/karate/B_BowKarate/retarget/B_BowKarate.csv")


def installed_names() -> set[str]:
    """The top-level import names ``pyproject.toml`` installs."""
    tool = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    return {p.split(".")[0] for p in tool["packages"]}


def test_every_installed_name_is_the_projects_own():
    names = installed_names()
    assert names == {"skillmotion", "skillmotion_io", "skillmotion_spec", "skillmotion_bench", "skillmotion_composer",
                     "skillmotion_runner", "skillmotion_viewer", "skillmotion_sources"}, names
    assert not names & set(TAKEN)


def test_every_package_folder_is_installed():
    """A package folder (one with ``__init__.py``) that ``packages`` leaves out would be missing from a wheel."""
    tool = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    folder_of = {k: v for k, v in tool["package-dir"].items() if k}
    listed = set(tool["packages"])
    for name, folder in [*folder_of.items(), *((n, n) for n in ("skillmotion", "skillmotion_io"))]:
        for init in (REPO / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(REPO / folder)
            if "studies" in rel.parts or "__pycache__" in rel.parts:
                continue
            dotted = ".".join([name, *rel.parts])
            assert dotted in listed, f"{init.parent.relative_to(REPO)} is a package but pyproject.toml does not list {dotted}"


def _throwaway_wheel(out: Path) -> Path:
    """A real wheel (zip, dist-info, RECORD) of distribution ``throwaway-names`` with the taken modules."""
    files = {f"{n}/__init__.py": f"WHO = 'throwaway {n}'\n" for n in TAKEN}
    dist = "throwaway_names-1.0.dist-info"
    files[f"{dist}/METADATA"] = "Metadata-Version: 2.1\nName: throwaway-names\nVersion: 1.0\n"
    files[f"{dist}/WHEEL"] = "Wheel-Version: 1.0\nGenerator: skillmotion-tests\nRoot-Is-Purelib: true\nTag: py3-none-any\n"
    record = []
    for name, text in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(text.encode()).digest()).rstrip(b"=").decode()
        record.append(f"{name},sha256={digest},{len(text.encode())}")
    files[f"{dist}/RECORD"] = "\n".join([*record, f"{dist}/RECORD,,"]) + "\n"
    wheel = out / "throwaway_names-1.0-py3-none-any.whl"
    with zipfile.ZipFile(wheel, "w") as z:
        for name, text in files.items():
            z.writestr(name, text)
    return wheel


@pytest.fixture(scope="module")
def collision_venv(tmp_path_factory) -> Path:
    uv = Path(sys.executable).parent / "uv"
    if not uv.exists():
        pytest.skip("uv is not in this venv (make installs it from requirements/bootstrap.txt)")
    root = tmp_path_factory.mktemp("collision")
    venv = root / "venv"
    subprocess.run([str(uv), "venv", "--quiet", "--python", sys.executable, str(venv)], check=True)
    py = venv / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    ours = subprocess.run([sys.executable, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    (Path(site) / "skillmotion_test_dependencies.pth").write_text(ours + "\n")
    env = {**os.environ, "UV_NO_PROGRESS": "1"}
    subprocess.run([str(uv), "pip", "install", "--quiet", "--python", str(py), str(_throwaway_wheel(root))],
                   check=True, env=env)
    subprocess.run([str(uv), "pip", "install", "--quiet", "--python", str(py), "--no-deps", "-e", str(REPO)],
                   check=True, env=env)
    return venv


def _in(venv: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    """A command of the collision venv, run away from the repository (whose folders would shadow on ``sys.path``)."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return subprocess.run(args, capture_output=True, text=True, cwd=cwd, env={**env, "VIRTUAL_ENV": str(venv)})


@pytest.mark.slow
def test_the_throwaway_modules_stay_themselves_beside_skillmotion(collision_venv, tmp_path):
    py = str(collision_venv / "bin" / "python")
    code = ("import json, composer, runner, sources, viewer, skillmotion_composer.api, skillmotion_runner.execute, "
            "skillmotion_viewer.cli, skillmotion_sources.rl_policy, skillmotion.cli; "
            "print(json.dumps({m.__name__: getattr(m, 'WHO', None) for m in (composer, runner, sources, viewer)}))")
    res = _in(collision_venv, py, "-c", code, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout) == {n: f"throwaway {n}" for n in TAKEN}
    res = _in(collision_venv, str(collision_venv / "bin" / "skillmotion"), "demo", "--help", cwd=tmp_path)
    assert res.returncode == 0 and "usage: skillmotion demo" in res.stdout, res.stderr


@pytest.mark.slow
def test_convert_compose_and_run_with_the_taken_names_installed(collision_venv, shared_motions, tmp_path):
    skm = str(collision_venv / "bin" / "skillmotion")
    lib = tmp_path / "lib.skm-lib"
    res = _in(collision_venv, skm, "convert", *(str(shared_motions / c) for c in CLIPS), "-o", str(lib), "--json",
              cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (json.loads(res.stdout)["assets"], json.loads(res.stdout)["admitted"]) == (2, 2), res.stdout
    out = tmp_path / "seq.skm.zip"
    res = _in(collision_venv, skm, "compose", "-L", str(lib), "--plan", "dance,karate", "-o", str(out), "--json",
              cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["plan"]["labels"] == ["dance", "karate"] and len(doc["composition"]["boundaries"]) == 1, doc
    assert out.is_file()
    res = _in(collision_venv, skm, "run", str(out), "--tracker", "pd", "--log", "none", "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    [record] = json.loads(res.stdout)
    assert record["tracker"] == "pd" and record["duration_s"] > 0 and Path(record["source"]["path"]).name == out.name
