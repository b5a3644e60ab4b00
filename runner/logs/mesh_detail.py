"""How much of the robot a Rerun recording carries: the choices, in a module that imports nothing heavy, so
that the commands offering ``--meshes`` build their parsers without loading Rerun or MuJoCo."""

from __future__ import annotations

MESH_DETAILS = ("full", "simplified", "none")
DEFAULT_MESHES = "simplified"
