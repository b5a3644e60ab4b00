"""``skillmotion catalogue LIB -o DIR``: a whole library as a static site, optionally served."""

from __future__ import annotations

import argparse
import functools
import http.server
from pathlib import Path

from skillmotion_io.cli import args as args_
from skillmotion_io.cli.common import EXIT_OK, add_json_flag, no_input, print_json
from skillmotion_io.core.errors import LibraryError, UsageError
from skillmotion_io.library.store import Library, is_library


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "catalogue", help="write a library's catalogue: a static site with every asset, its evidence and a preview",
        description="Write a static site showing every asset of LIB: a card per asset (id, label, aliases, dataset, "
                    "licence, source, duration, fps, admission status with its codes and reasons), the gate's "
                    "evidence per tracker (result, mean and peak tracking error, latest feasible exit), quality "
                    "flags from the motion checks (floating, ground penetration, foot skating, joint-limit "
                    "contact, glitches), an animated stick figure from forward kinematics (hover or click, with "
                    "a scrubber), segment tables of composed assets, links to recorded runs, faceted filters, "
                    "search and sorting, and the skillmotion command for the assets selected. The site needs no "
                    "network: open DIR/index.html from disk or serve DIR with any static file server. DIR is "
                    "written as a whole when the build succeeds; an earlier catalogue there is replaced with "
                    "--force, any other folder is refused.",
        epilog="Examples: skillmotion catalogue demo_out/library.skm-lib -o demo_out/catalogue  |  "
               "skillmotion catalogue lib.skm-lib -o site --runs runs/ --serve")
    p.add_argument("library", type=Path, metavar="LIB", help="the library to show")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="where the site is written")
    p.add_argument("--runs", type=Path, metavar="DIR",
                   help="link each asset's recorded runs: the .rrd and .mcap logs under DIR that 'skillmotion run' "
                        "named after it")
    p.add_argument("--force", action="store_true", help="replace an earlier catalogue at DIR")
    p.add_argument("--serve", action="store_true", help="serve the site on localhost after writing it")
    p.add_argument("--port", type=args_.PORT, default=8000, help="port for --serve (default 8000; 0: any free port)")
    p.add_argument("--workers", type=args_.WORKERS, default=None, help="parallel worker processes (default: CPU count)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="build on a Dask distributed scheduler instead")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from skillmotion_io.cli.outputs import check_output
    from skillmotion_viewer.catalogue.build import build_catalogue, find_runs, refuse_foreign

    if not args.library.exists():
        raise no_input(args.library)
    if not is_library(args.library):
        raise LibraryError("not a SkillMotion library (no index.json)", path=args.library, code="SKM601")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1 (got {args.workers})", field="workers")
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port must be 0-65535 (got {args.port})", field="port")
    refuse_foreign(args.output)
    check_output(args.output, force=args.force, option="-o", kind="folder", inputs=[args.library])
    runs = None
    if args.runs is not None:
        with Library(args.library) as lib:
            runs = find_runs(args.runs, lib.ids())
    summary = build_catalogue(args.library, args.output, runs=runs, workers=args.workers, scheduler=args.scheduler)
    server = listen(args.output, args.port) if args.serve else None
    url = f"http://127.0.0.1:{server.server_address[1]}/" if server is not None else None
    if args.json:
        print_json({**summary.to_dict(), "url": url})
    else:
        statuses = ", ".join(f"{n} {s}" for s, n in summary.by_status.items()) or "no assets"
        flagged = ", ".join(f"{n} {f.replace('_', ' ')}" for f, n in summary.flagged.items() if n) or "none"
        print(f"catalogue of {summary.assets} assets ({statuses}) written to {summary.site} in "
              f"{summary.seconds:.1f} s, {summary.size_bytes / 1e6:.1f} MB; flagged: {flagged}")
        print(f"open it with: xdg-open {Path(summary.site) / 'index.html'}   "
              f"(or: skillmotion catalogue {args.library} -o {args.output} --serve)")
    if server is not None:
        if not args.json:
            print(f"serving the catalogue at {url} (Ctrl+C stops)", flush=True)
        serve(server)
    return EXIT_OK


def listen(site: Path, port: int) -> http.server.ThreadingHTTPServer:
    """A static file server of ``site`` on 127.0.0.1 (port 0: any free one)."""
    handler = functools.partial(QuietHandler, directory=str(site))
    try:
        return http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)
    except OSError as exc:
        raise UsageError(f"--port {port}: cannot listen there ({exc.strerror})", field="port") from None


def serve(server: http.server.ThreadingHTTPServer) -> None:
    """Serve until interrupted."""
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:  # noqa: A002 (the base class's name)
        return
