"""Entry point of the ``skillmotion`` command.

Subcommands come from the ``skillmotion.commands`` entry-point group alone: each
package (skillmotion_io, composer, runner, sources, viewer, the benchmarks, plug-ins)
registers its own, so this module imports none of them.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from importlib.metadata import entry_points

from skillmotion_io.cli.common import EXIT_INVALID, EXIT_USAGE, error
from skillmotion_io.errors import SkillMotionError, UsageError
from skillmotion_io.extras import MissingExtra, missing_extra
from skillmotion_io.version import FORMAT_VERSION, LIBRARY_VERSION

COMMANDS_GROUP = "skillmotion.commands"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="skillmotion",
        description="Store, check, compose and execute humanoid skills in the SkillMotion format "
                    f"(format {FORMAT_VERSION}).",
        epilog="Exit codes: 0 success, 1 invalid input or failed job, 2 usage error. "
               "Run 'skillmotion COMMAND --help' for each command.",
    )
    parser.add_argument("--version", action="version", version=f"skillmotion {LIBRARY_VERSION} (format {FORMAT_VERSION})")
    parser.add_argument("--debug", action="store_true", help="show tracebacks for unexpected errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for ep in sorted(entry_points(group=COMMANDS_GROUP), key=lambda e: e.name):
        try:
            ep.load()(sub)
        except Exception as exc:  # a broken plug-in must not break the other commands
            missing = missing_extra(exc, ep.name)
            if missing is None:
                error(f"warning: command plug-in {ep.name!r} failed to load: {exc}")
            else:
                _add_missing_extra_command(sub, missing)
    return parser


def _add_missing_extra_command(sub: argparse._SubParsersAction, missing: MissingExtra) -> None:
    """A command whose module needs an extra that is not installed: it says which, whatever its arguments."""
    p = sub.add_parser(missing.command, add_help=False, help=f"(needs the [{missing.extra}] extra)",
                       prefix_chars="\0")
    p.add_argument("arguments", nargs=argparse.REMAINDER)

    def refuse(args: argparse.Namespace) -> int:
        raise missing

    p.set_defaults(func=refuse)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args.func(args) or 0)
    except UsageError as exc:
        error(str(exc))
        return EXIT_USAGE
    except SkillMotionError as exc:
        error(str(exc))
        return EXIT_INVALID
    except BrokenPipeError:  # the reader of our output went away (e.g. `| head`): not an error of ours
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        error("interrupted")
        return 130
    except Exception as exc:
        missing = missing_extra(exc, args.command)  # an optional extra's module, imported as the command ran
        if missing is not None:
            error(str(missing))
            return EXIT_USAGE
        if args.debug:
            traceback.print_exc()
        else:
            error(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for a traceback)")
        return EXIT_INVALID


if __name__ == "__main__":
    sys.exit(main())
