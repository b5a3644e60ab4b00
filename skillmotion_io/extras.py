"""Which optional extra provides which third-party module, and the one error for a missing one.

The core install reads, writes, validates, converts and exports assets. Simulation, the
viewer, the generative model's training and the benchmarks need packages of their own,
installed as extras (pyproject.toml). A command that needs one and finds it missing says
which extra to install, once, and exits with the usage code (2), never with a traceback.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from skillmotion_io.core.errors import UsageError

# each extra -> the top-level modules its packages provide (pyproject.toml [project.optional-dependencies])
EXTRA_MODULES: dict[str, tuple[str, ...]] = {
    "sim": ("mujoco", "onnxruntime"),
    "view": ("rerun", "pyarrow", "mujoco"),  # the viewer draws the model's meshes through MuJoCo
    "gen": ("torch", "onnx"),
    "bench": ("matplotlib", "dask", "distributed", "psutil"),
}
# top-level module -> the first extra that provides it
EXTRA_OF_MODULE: dict[str, str] = {}
for _extra, _modules in EXTRA_MODULES.items():
    for _module in _modules:
        EXTRA_OF_MODULE.setdefault(_module, _extra)
# a command whose own extra provides a module names that extra for it (view: [view], not [sim])
COMMAND_EXTRA: dict[str, str] = {"run": "sim", "view": "view", "bench": "bench", "generate": "sim"}


class MissingExtra(UsageError):
    """A command needs a module that only an optional extra installs."""

    def __init__(self, command: str, extra: str, module: str) -> None:
        self.command, self.extra, self.module = command, extra, module
        super().__init__(f"skillmotion {command} needs the [{extra}] extra: pip install 'skillmotion[{extra}]' "
                         f"(module {module!r} is not installed)")

    def __str__(self) -> str:  # the one line a user sees: no path or code to show
        return self.message


def extra_for(module: str, command: str | None = None) -> str | None:
    """The extra that provides ``module`` (any dotted name under a known top-level module),
    preferring ``command``'s own extra where that provides it too."""
    top = module.split(".")[0]
    own = COMMAND_EXTRA.get(command or "")
    if own and top in EXTRA_MODULES[own]:
        return own
    return EXTRA_OF_MODULE.get(top)


def missing_extra(exc: BaseException, command: str) -> MissingExtra | None:
    """``exc`` as a :class:`MissingExtra` when it is the import of an extra's module failing, else None."""
    if isinstance(exc, MissingExtra):
        return exc
    if not isinstance(exc, ModuleNotFoundError) or not exc.name:
        return None
    extra = extra_for(exc.name, command)
    return MissingExtra(command, extra, exc.name.split(".")[0]) if extra else None


def require(module: str, *, command: str, extra: str | None = None) -> ModuleType:
    """Import ``module``, or raise :class:`MissingExtra` naming the extra that installs it."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        top = (exc.name or "").split(".")[0]
        name = extra if extra and top == module.split(".")[0] else extra_for(top, command)
        if not name:
            raise
        raise MissingExtra(command, name, top) from exc
