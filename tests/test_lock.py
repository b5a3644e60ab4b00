"""The lock is fresh: it satisfies pyproject.toml, pins every package with hashes, and is what is installed.

A lock that no longer satisfies pyproject.toml (a dependency added or a range moved without `make lock`)
fails here, so CI fails on a stale lock."""

from __future__ import annotations

import os
import re
import tomllib

import pytest
from lockfile import LOCK, REPO, drift, installed, pins
from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

PROJECT = "skillmotion"
LOCKED_EXTRAS = ("all", "dev")  # what `make` installs: .[all,dev]
LOCK_PYTHON = "3.11"  # the Python the lock is made for (Makefile LOCK_ARGS)


def _requirements(extras: tuple[str, ...]) -> list[Requirement]:
    """pyproject's requirements for ``extras``, self-references (skillmotion[gen]) expanded."""
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    optional = project["optional-dependencies"]
    out: list[Requirement] = [Requirement(r) for r in project["dependencies"]]
    todo, seen = list(extras), set()
    while todo:
        extra = todo.pop()
        if extra in seen:
            continue
        seen.add(extra)
        for text in optional[extra]:
            req = Requirement(text)
            if canonicalize_name(req.name) == PROJECT:
                todo.extend(req.extras)
            else:
                out.append(req)
    return out


def _marker_env() -> dict[str, str]:
    env = dict(default_environment())
    env.update(python_version=LOCK_PYTHON, python_full_version=f"{LOCK_PYTHON}.0", sys_platform="linux",
               platform_system="Linux", platform_machine="x86_64")
    return env


def test_the_lock_satisfies_pyproject():
    locked = pins()
    env = _marker_env()
    problems = []
    for req in _requirements(LOCKED_EXTRAS):
        if req.marker is not None and not req.marker.evaluate(env):
            continue
        version = locked.get(canonicalize_name(req.name))
        if version is None:
            problems.append(f"{req} is not in the lock")
        elif not req.specifier.contains(Version(version), prereleases=True):
            problems.append(f"{req} is locked at {version}")
    assert not problems, "the lock is stale (run `make lock`): " + "; ".join(problems)


def test_every_pin_has_a_hash():
    blocks = re.split(r"\n(?=[A-Za-z0-9])", LOCK.read_text().strip())
    pinned = [b for b in blocks if "==" in b.split("\n")[0]]
    assert len(pinned) == len(pins()) > 50
    assert all("--hash=sha256:" in b for b in pinned), [b.split()[0] for b in pinned if "--hash" not in b]


def test_torch_is_the_cpu_build():
    assert pins()["torch"] == "2.13.0+cpu"
    assert not [p for p in pins() if p.startswith("nvidia-")]


@pytest.mark.skipif(bool(os.environ.get("SKM_LATEST")), reason="make test-latest runs newer versions on purpose")
def test_the_environment_is_the_lock():
    assert not drift(), f"installed versions differ from {LOCK.name}: {drift()} (reinstall with `make`)"
    assert installed("mujoco") == pins()["mujoco"]
