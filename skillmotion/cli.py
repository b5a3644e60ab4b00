"""Entry point of the ``skillmotion`` command.

Subcommands come from the ``skillmotion.commands`` entry-point group alone: each
package (skillmotion_io, composer, runner, sources, viewer, the benchmarks, plug-ins)
registers its own, so this module imports none of them. Ctrl-C is taken over before
anything heavy is imported (:mod:`skillmotion.interrupts`); every failure ends in one
line on stderr with a code and, under ``--json``, one error document on stdout.
"""

from __future__ import annotations

import sys

if sys.argv and sys.argv[0].endswith(("bin/skillmotion", "skillmotion/__main__.py")):  # the command itself:
    import signal  # Ctrl-C while its modules load ends it with the one line (nothing to clean up yet)

    signal.signal(signal.SIGINT, lambda *_: (sys.stderr.write("skillmotion: SKM004 interrupted\n"),
                                             __import__("os")._exit(130)))

import argparse  # noqa: E402
from typing import Any, NoReturn  # noqa: E402

from skillmotion import interrupts  # noqa: E402

COMMANDS_GROUP = "skillmotion.commands"
EXIT_OK, EXIT_INVALID, EXIT_USAGE = 0, 1, 2
CODE_USAGE, CODE_INTERNAL = "SKM000", "SKM009"
EXIT_CODES_TEXT = ("Exit codes: 0 success, 1 invalid input or failed job, 2 usage error (a bad option, a missing "
                   "input, an output that exists or cannot be written), 130 interrupted. Errors are one line on "
                   "stderr with a code (spec/SPEC.md section 15); with --json a failure also prints one JSON "
                   "document on stdout: {ok: false, code, message, path, field, exit_code}.")


class CommandParser(argparse.ArgumentParser):
    """argparse, with a usage error as one coded line (and a JSON document under ``--json``), exit 2."""

    def error(self, message: str) -> NoReturn:
        fail(f"{self.prog}: {message} (see '{self.prog} --help')", code=CODE_USAGE, exit_code=EXIT_USAGE)
        sys.exit(EXIT_USAGE)


def fail(message: str, *, code: str, exit_code: int, path: str | None = None, field: str | None = None,
         where: str | None = None) -> int:
    """Report a failure: one line on stderr; with ``--json`` one document on stdout unless one was printed."""
    shown = f"{where}: {code} {message}" if where else f"{code} {message}"
    sys.stderr.write(f"skillmotion: {shown}\n")
    if interrupts._state["json"] and not interrupts.document_printed():
        import json

        sys.stdout.write(json.dumps({"ok": False, "code": code, "message": message, "path": path, "field": field,
                                     "exit_code": exit_code}) + "\n")
        interrupts.mark_document_printed()
    return exit_code


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or, given ``argv`` naming one, of that command alone: each command's
    module imports what it runs (the composer, the runner, the viewer), and one command needs only its own
    (about 0.6 s of CPU less for ``compose``)."""
    from importlib.metadata import entry_points

    from skillmotion_io.extras import missing_extra
    from skillmotion_io.version import FORMAT_VERSION, LIBRARY_VERSION

    parser = CommandParser(
        prog="skillmotion",
        description="Store, check, compose and execute humanoid skills in the SkillMotion format "
                    f"(format {FORMAT_VERSION}).",
        epilog=EXIT_CODES_TEXT + " Run 'skillmotion COMMAND --help' for each command.",
    )
    parser.add_argument("--version", action="version", version=f"skillmotion {LIBRARY_VERSION} (format {FORMAT_VERSION})")
    parser.add_argument("--debug", action="store_true", help="show tracebacks for unexpected errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    plugins = sorted(entry_points(group=COMMANDS_GROUP), key=lambda e: e.name)
    named = next((a for a in argv or () if not a.startswith("-")), None)
    if named is not None and any(ep.name == named for ep in plugins):
        plugins = [ep for ep in plugins if ep.name == named]
    for ep in plugins:
        try:
            ep.load()(sub)
        except Exception as exc:  # a broken plug-in must not break the other commands
            missing = missing_extra(exc, ep.name)
            if missing is None:
                sys.stderr.write(f"skillmotion: warning: command plug-in {ep.name!r} failed to load: {exc}\n")
            else:
                _add_missing_extra_command(sub, missing)
    return parser


def _add_missing_extra_command(sub: argparse._SubParsersAction, missing: Any) -> None:
    """A command whose module needs an extra that is not installed: it says which, whatever its arguments."""
    p = sub.add_parser(missing.command, add_help=False, help=f"(needs the [{missing.extra}] extra)",
                       prefix_chars="\0")
    p.add_argument("arguments", nargs=argparse.REMAINDER)

    def refuse(args: argparse.Namespace) -> int:
        raise missing

    p.set_defaults(func=refuse)


def main(argv: list[str] | None = None) -> int:
    process_entry = argv is None  # the console script (its process ends with us), not a caller in-process
    argv = list(sys.argv[1:] if argv is None else argv)
    previous = interrupts.install(json_output="--json" in argv)
    try:
        return _main(argv)
    except KeyboardInterrupt:
        interrupts.report()
        if interrupts.interrupted():  # a real SIGINT: end the workers now; the watchdog bounds the teardown
            interrupts.end_children()
        return interrupts.EXIT_INTERRUPTED
    finally:
        interrupts.restore(previous)
        if process_entry and not interrupts.interrupted():
            interrupts.ignore_after_the_command()


def _main(argv: list[str]) -> int:
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return fail("no command given", code=CODE_USAGE, exit_code=EXIT_USAGE)
    return _run(args)


def _run(args: argparse.Namespace) -> int:
    from skillmotion_io.cli.outputs import redirect_mujoco_log
    from skillmotion_io.core.errors import SkillMotionError, UsageError

    redirect_mujoco_log()
    try:
        return int(args.func(args) or 0)
    except SkillMotionError as exc:
        exit_code = EXIT_USAGE if isinstance(exc, UsageError) else EXIT_INVALID
        return fail(exc.message, code=exc.code, exit_code=exit_code, path=exc.path, field=exc.field,
                    where=_where(exc))
    except BrokenPipeError:  # the reader of our output went away (e.g. `| head`): not an error of ours
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        raise
    except OSError as exc:
        unwritable = _unwritable(exc)
        if unwritable is None:
            return _internal(exc, args)
        return fail(unwritable[1], code="SKM003", exit_code=EXIT_USAGE, path=unwritable[0], where=unwritable[0])
    except Exception as exc:
        return _internal(exc, args)


def _unwritable(exc: OSError) -> tuple[str, str] | None:
    """(the place, the problem) for a write the filesystem refused mid-command (SKM003, as the output policy
    reports it up front); the place is the folder when the file was one of our own (``.skm-*``, ``*.tmp-*``,
    a library's ``.lock``), which the user never named."""
    import errno

    reasons = {errno.EACCES: "permission denied", errno.EPERM: "permission denied",
               errno.EROFS: "read-only filesystem", errno.ENOSPC: "no space left on the device",
               errno.EDQUOT: "disk quota exceeded"}
    if exc.errno not in reasons:
        return None
    name = str(exc.filename or "")
    base = name.rstrip("/").rsplit("/", 1)[-1]
    if base.startswith(".skm-") or ".tmp-" in base or base == ".lock":
        name = name.rstrip("/").rsplit("/", 1)[0] if "/" in name.rstrip("/") else "."
    return name or "?", f"cannot write: {reasons[exc.errno]}"


def _internal(exc: Exception, args: argparse.Namespace) -> int:
    import traceback

    from skillmotion_io.extras import missing_extra

    missing = missing_extra(exc, args.command)  # an optional extra's module, imported as the command ran
    if missing is not None:
        return fail(missing.message, code=missing.code, exit_code=EXIT_USAGE, where=_where(missing))
    if args.debug:
        traceback.print_exc()
    return fail(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for a traceback)",
                code=CODE_INTERNAL, exit_code=EXIT_INVALID)


def _where(exc: Any) -> str | None:
    field = f" [{exc.field}]" if exc.field else ""
    return f"{exc.path}{field}" if exc.path else (f"[{exc.field}]" if exc.field else None)


if __name__ == "__main__":
    sys.exit(main())
