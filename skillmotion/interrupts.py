"""Ctrl-C for the ``skillmotion`` command: one line, exit 130, within two seconds, whatever is running.

Installed before anything heavy is imported, so that an interruption during start-up is caught too.
The first SIGINT raises KeyboardInterrupt in the main thread of the command's own process, so that
``finally`` blocks run (temporary files of atomic writes are removed; committed data is already
renamed into place and stays valid). A watchdog then ends the process if unwinding takes longer than
``GRACE_S`` (a pool joining its workers, a Dask client closing), and a second SIGINT ends it at once.
Worker processes forked from the command inherit the handler and ignore the signal: the command
terminates them itself, so they print nothing. Only the standard library is imported here.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import warnings
from types import FrameType
from typing import Any

EXIT_INTERRUPTED = 130
CODE_INTERRUPTED = "SKM004"
GRACE_S = 1.5
MESSAGE = "interrupted"

_state: dict[str, Any] = {"pid": None, "interrupted": False, "reported": False, "json": False}


def install(*, json_output: bool = False) -> Any:
    """Take over SIGINT for this process (the command's main process only); returns what :func:`restore`
    needs to put the previous handlers back (for callers of ``main()`` inside a longer-lived process)."""
    _state.update(pid=os.getpid(), interrupted=False, reported=False, json=json_output, document_printed=False,
                  documents_before=_documents_printed())
    previous = (signal.getsignal(signal.SIGINT), threading.excepthook)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _on_sigint)
    threading.excepthook = _thread_excepthook
    return previous


def restore(previous: Any) -> None:
    """The handlers from before :func:`install`, unless an interruption is being handled (its watchdog stays)."""
    if _state["interrupted"]:
        return
    handler, hook = previous
    if threading.current_thread() is threading.main_thread() and handler is not None:
        signal.signal(signal.SIGINT, handler)
    threading.excepthook = hook


def ignore_after_the_command() -> None:
    """Ignore SIGINT once the command has finished, in a process about to exit: the interpreter's teardown
    resets a Python handler to the default action, so a Ctrl-C in those last milliseconds would kill the
    process by the signal, without the one line; the work is done by then and nothing is left to stop."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def interrupted() -> bool:
    return bool(_state["interrupted"])


def _on_sigint(signum: int, frame: FrameType | None) -> None:
    if os.getpid() != _state["pid"]:
        return  # a forked worker: the command ends it
    if _state["interrupted"]:
        finish()  # a second Ctrl-C: stop waiting
    _state["interrupted"] = True
    timer = threading.Timer(GRACE_S, finish)
    timer.daemon = True
    timer.start()
    raise KeyboardInterrupt


def _thread_excepthook(args: threading.ExceptHookArgs) -> None:
    """After an interruption, errors of threads being torn down (futures set twice, closed pipes) are noise."""
    if _state["interrupted"]:
        return
    sys.__excepthook__(args.exc_type, args.exc_value, args.exc_traceback)  # type: ignore[arg-type]


def report() -> None:
    """The one line (and, with ``--json``, the one document) an interruption prints."""
    if _state["reported"]:
        return
    _state["reported"] = True
    # after the one line, nothing: an async write abandoned mid-flight (zarr's) warns as it is collected
    # that its coroutine "was never awaited", which is noise once the user has stopped the command
    warnings.filterwarnings("ignore", message="coroutine .* was never awaited", category=RuntimeWarning)
    try:
        sys.stderr.write(f"skillmotion: {CODE_INTERRUPTED} {MESSAGE}\n")
        sys.stderr.flush()
        if _state["json"] and not document_printed():
            import json

            sys.stdout.write(json.dumps({"ok": False, "code": CODE_INTERRUPTED, "message": MESSAGE, "path": None,
                                         "field": None, "exit_code": EXIT_INTERRUPTED}) + "\n")
            sys.stdout.flush()
    except (OSError, ValueError):
        pass


def mark_document_printed() -> None:
    _state["document_printed"] = True


def _documents_printed() -> int:
    common = sys.modules.get("skillmotion_io.cli.common")
    return int(common.documents_printed()) if common is not None else 0


def document_printed() -> bool:
    """Whether this command put a JSON document on stdout already (its own, or an error document)."""
    return bool(_state.get("document_printed") or _documents_printed() > _state.get("documents_before", 0))


def finish() -> None:
    """End the process now with exit 130: report, end worker processes, skip interpreter teardown
    (which would join pools and threads that may never return)."""
    report()
    end_children()
    os._exit(EXIT_INTERRUPTED)


def end_children() -> None:
    if "multiprocessing" not in sys.modules:
        return
    import multiprocessing

    for child in multiprocessing.active_children():
        try:
            child.kill()
        except (OSError, ValueError, AttributeError):
            pass
