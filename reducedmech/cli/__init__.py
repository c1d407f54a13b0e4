"""Command line: ``reducedmech [demo|derive|solve|generate|simulate|torque|cycle|sweep|
members|prune|draw|bench|cache] [SPEC] ...``; plain ``reducedmech`` runs ``demo``, the main job.

One module per subcommand, each with ``add_parser(subparsers)`` and ``run(args) -> int``;
``_common`` holds what they share. Every user mistake is one line on stderr and exit code
2, no traceback; every number is checked before any work; every output file appears
complete or not at all, and an interrupt (SIGINT, SIGTERM) leaves no temporary behind.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from . import replay
from ._common import PROG, Parser, print_error, run_command

__all__ = ["main", "entry", "build_parser", "COMMANDS", "version"]

#: The subcommands, in the order of the help.
COMMANDS = ("demo", "derive", "solve", "generate", "simulate", "torque", "cycle", "sweep", "members", "prune", "draw",
            "bench", "cache")
DEFAULT_COMMAND = "demo"


def version() -> str:
    """The installed distribution's version (the package's own when it is not installed)."""
    from importlib import metadata

    try:
        return metadata.version("reducedmech")
    except metadata.PackageNotFoundError:
        from .. import __version__

        return __version__


def build_parser() -> Parser:
    """The ``reducedmech`` parser with every subcommand."""
    p = Parser(prog=PROG, description="Partial reduced mechanisms of planar linkages "
                                      f"(plain '{PROG}' runs '{PROG} {DEFAULT_COMMAND}')")
    p.add_argument("--version", action="version", version=f"{PROG} {version()}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").add_parser(sub)
    return p


def _with_command(argv: list[str]) -> list[str]:
    """Plain ``reducedmech [SPEC] [--out DIR]`` is ``reducedmech demo ...``."""
    if not argv or (argv[0] not in COMMANDS and argv[0] not in ("-h", "--help", "--version")):
        return [DEFAULT_COMMAND] + argv
    return argv


def _keep_handlers() -> None:
    pass


def entry() -> None:
    """The ``reducedmech`` program: :func:`main` on the process's command line, then the
    process ends at once with its code (after flushing the output). Interpreter
    finalization is skipped on purpose: it puts the default signal actions back, so a
    SIGINT in that window would kill the finished process with the signal instead of
    ending it as the handlers do."""
    code = main()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code if isinstance(code, int) else 1)


def main(argv=None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    Run as the process's own command line (``argv`` None) the signal handlers stay until
    the process exits: a signal after the last file is written, while the interpreter
    shuts down, still ends in one line and 130 or 143, not in a KeyboardInterrupt."""
    from ..errors import ReducedMechError
    from ..io import install_signal_cleanup

    restore = install_signal_cleanup()
    if argv is None:
        restore = _keep_handlers
    try:
        argv = _with_command(list(sys.argv[1:] if argv is None else argv))
        answer_key = replay.key(argv)
        answer = replay.lookup(answer_key)
        if answer is not None:  # printed as a command prints (a closed pipe included)
            return run_command(argparse.Namespace(run=lambda _: answer.emit()))
        try:
            args = build_parser().parse_args(argv)
        except ReducedMechError as exc:
            print_error(exc.format())
            return 2
        except SystemExit as exc:  # --help, --version
            return exc.code if isinstance(exc.code, int) else 0
        with replay.recording(answer_key) as rec:
            code = run_command(args)
            if rec is not None and replay.key(argv) == answer_key:  # the spec did not change meanwhile
                rec.store(code)
        return code
    finally:
        restore()
