"""The ``skillmotion`` command under its former module name (``python -m skillmotion_io.cli.main``).

The command belongs to the application layer (:mod:`skillmotion.cli`), which loads every
subcommand from the ``skillmotion.commands`` entry-point group. This module finds it
through the ``skillmotion`` console-script entry point, as the CLI finds its commands,
so that skillmotion_io imports nothing above itself.
"""

from __future__ import annotations

import sys
from importlib.metadata import entry_points

from skillmotion_io.cli.common import EXIT_USAGE, error

CONSOLE_SCRIPT = "skillmotion"


def main(argv: list[str] | None = None) -> int:
    found = list(entry_points(group="console_scripts", name=CONSOLE_SCRIPT))
    if not found:
        error("the skillmotion distribution is not installed (pip install -e .): its commands come from its "
              "entry points")
        return EXIT_USAGE
    return int(found[0].load()(argv))


if __name__ == "__main__":
    sys.exit(main())
