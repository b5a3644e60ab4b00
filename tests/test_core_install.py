"""The core install: validate, convert, info and export work without the optional extras.

Each command runs in a subprocess whose imports of the extras' modules (MuJoCo, Rerun,
matplotlib, onnxruntime, torch, Dask) fail as they would where those packages are not
installed: a ``sitecustomize`` on ``PYTHONPATH`` puts a meta-path finder in front that
raises ``ModuleNotFoundError`` for them, in every process the command starts. Commands
that do need an extra must say which, exit 2 and print no traceback.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from skillmotion_io.extras import EXTRA_OF_MODULE, MissingExtra, require

REPO = Path(__file__).resolve().parents[1]
BLOCKED = ("mujoco", "rerun", "matplotlib", "onnxruntime", "torch", "onnx", "dask", "distributed")  # pyarrow is core
CLIP = "g1_moves/dance/J_Dance2_Salsa/retarget/J_Dance2_Salsa.csv"

SITECUSTOMIZE = f'''
import sys

BLOCKED = {set(BLOCKED)!r}


class _Absent:
    """The extras' packages, as if not installed."""

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None


sys.meta_path.insert(0, _Absent())
'''


@pytest.fixture(scope="module")
def core_env(tmp_path_factory) -> dict[str, str]:
    site = tmp_path_factory.mktemp("core_site")
    (site / "sitecustomize.py").write_text(SITECUSTOMIZE)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), *filter(None, [env.get("PYTHONPATH")])])
    return env


def core(env: dict[str, str], *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "skillmotion", *args], capture_output=True, text=True, env=env,
                          cwd=cwd or REPO)


def test_the_extras_are_really_absent_there(core_env):
    for module in BLOCKED:
        res = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True, text=True,
                             env=core_env)
        assert res.returncode == 1 and "ModuleNotFoundError" in res.stderr, module


@pytest.mark.slow
def test_validate_the_conformance_vectors_without_extras(core_env):
    valid = sorted(p for p in (REPO / "spec" / "conformance" / "valid").iterdir()
                   if p.name.endswith((".skm.zarr", ".skm.zip", ".mcap", ".skm-lib")))
    assert len(valid) >= 10
    res = core(core_env, "validate", *map(str, valid), "--json")
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    assert len(report) >= len(valid) and all(r["valid"] for r in report), [r for r in report if not r["valid"]]
    assert "Traceback" not in res.stderr and "failed to load" not in res.stderr


@pytest.fixture(scope="module")
def core_library(core_env, shared_motions, tmp_path_factory) -> Path:
    """A real clip converted by the core install (levelling and contacts take forward kinematics)."""
    lib = tmp_path_factory.mktemp("core_lib") / "lib.skm-lib"
    res = core(core_env, "convert", str(shared_motions / CLIP), "-o", str(lib), "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert (summary["assets"], summary["admitted"]) == (1, 1), summary
    return lib


@pytest.mark.slow
def test_convert_validate_info_export_a_real_clip_without_extras(core_env, core_library, tmp_path):
    res = core(core_env, "validate", str(core_library), "--motion", "--json")
    assert res.returncode == 0, res.stderr
    assert [r["valid"] for r in json.loads(res.stdout)] == [True]
    res = core(core_env, "info", str(core_library), "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)
    res = core(core_env, "export", str(core_library), "--format", "beyondmimic-npz", "-o", str(tmp_path / "out"),
               "--json")
    assert res.returncode == 0, res.stderr
    [exported] = json.loads(res.stdout)["exported"]
    with np.load(exported["path"]) as npz:  # every body of the model, from forward kinematics
        assert npz["body_pos_w"].shape == (exported["frames"], 30, 3)
        assert np.isfinite(npz["body_lin_vel_w"]).all()


@pytest.mark.slow
@pytest.mark.parametrize("command", ["run", "view"])
def test_a_command_needing_an_extra_names_it(core_env, command):
    res = core(core_env, command, "anything.skm.zarr", "--json")
    extra = {"run": "sim", "view": "view"}[command]
    assert res.returncode == 2, res.stderr
    assert f"skillmotion {command} needs the [{extra}] extra: pip install 'skillmotion[{extra}]'" in res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    doc = json.loads(res.stdout)  # --json: one error document on stdout, for scripts
    assert doc["ok"] is False and doc["exit_code"] == 2 and f"[{extra}] extra" in doc["message"]


def test_require_names_the_extra():
    assert require("numpy", command="x") is np
    with pytest.raises(MissingExtra, match=r"skillmotion x needs the \[sim\] extra"):
        require("skillmotion_no_such_module", command="x", extra="sim")
    assert set(EXTRA_OF_MODULE) >= set(BLOCKED)


def test_numpy_kinematics_agree_with_mujoco(core_library):
    """The core install's forward kinematics (MJCF read with NumPy) and MuJoCo's, on a real clip."""
    pytest.importorskip("mujoco")
    from skillmotion_io.kinematics import MjcfKinematics, MujocoKinematics
    from skillmotion_io.library.store import Library

    library = Library(core_library)
    traj = library.get(library.ids()[0]).trajectory
    mj, mjcf = MujocoKinematics(), MjcfKinematics()
    assert (mj.joint_qpos, mj.joint_dof, mj.body_names, mj.geometry.geom_names) == (
        mjcf.joint_qpos, mjcf.joint_dof, mjcf.body_names, mjcf.geometry.geom_names)
    a, b = mj.collision_fk(traj), mjcf.collision_fk(traj)
    np.testing.assert_allclose(b.foot_low_z, a.foot_low_z, atol=1e-12)
    np.testing.assert_allclose(b.foot_pos, a.foot_pos, atol=1e-12)
    np.testing.assert_allclose(b.other_low_z, a.other_low_z, atol=1e-12)
    q = mj.qpos(traj.joint_names, np.asarray(traj.joint_pos), np.asarray(traj.root_pos), traj.root_quat_wxyz())
    v = mj.qvel(traj.joint_names, np.asarray(traj.joint_vel), traj.root_quat_wxyz(), np.asarray(traj.root_lin_vel),
                np.asarray(traj.root_ang_vel))
    sa, sb = mj.body_states(q, v), mjcf.body_states(q, v)
    for name in ("pos", "quat_wxyz", "lin_vel", "ang_vel"):
        np.testing.assert_allclose(getattr(sb, name), getattr(sa, name), atol=1e-10, err_msg=name)
