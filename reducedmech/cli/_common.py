"""What every subcommand shares: the argument parser with one-line errors, the parent
parsers (the SPEC positional, ``--set``), loading the mechanism, and running a command
so that a user's mistake is one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import os
import re
import sys
from typing import NoReturn

from ..errors import ReducedMechError

__all__ = ["PROG", "Parser", "UsageError", "OutputError", "spec_parent", "set_parent", "load_mechanism",
           "one_line", "print_error", "run_command"]

PROG = "reducedmech"


class UsageError(ReducedMechError):
    """The command line does not parse: an unknown option, a missing or malformed value."""


class OutputError(ReducedMechError):
    """The output (``--out``) cannot be written."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, ``reducedmech: error: COMMAND:
    OPTION: MESSAGE (WHAT TO DO)``, raised as :class:`UsageError` (exit code 2).

    A value that starts with a minus and a digit (``--dt -1e-3``) is a value, not an
    option, so that it reaches the range check and its message.
    """

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self._negative_number_matcher = re.compile(r"-\.?\d")

    def error(self, message: str) -> NoReturn:
        command = self.prog[len(PROG):].strip()
        if message.startswith("argument "):
            message = message[len("argument "):]
        if not message.rstrip().endswith(")"):
            message += f" (see '{self.prog} --help')"
        raise UsageError(one_line(message), source=command or None)


def spec_parent() -> argparse.ArgumentParser:
    """The optional SPEC positional: a spec file or a bundled example's name."""
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("spec", nargs="?", default=None,
                   help="spec file or bundled example (default: the bundled paper five-bar)")
    return p


def set_parent() -> argparse.ArgumentParser:
    """``--set NAME=VALUE`` (repeatable): a parameter, or rates.X, angles.X, displacements.X, guess.X."""
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a parameter or rates.X, angles.X, displacements.X, guess.X (a decimal number)")
    return p


def load_mechanism(spec):
    """The :class:`~reducedmech.mechanism.Mechanism` of a spec file or bundled name."""
    from ..mechanism import load

    return load(spec)


def one_line(text) -> str:
    """The message on one line (a value in it may hold a newline)."""
    return " ".join(str(text).split())


def print_error(text) -> None:
    print(f"{PROG}: error: {one_line(text)}", file=sys.stderr)


def run_command(args: argparse.Namespace) -> int:
    """Run ``args.run(args)``; a :class:`ReducedMechError` is one line and exit code 2.

    A command that writes (``args.writes`` is ``"folder"`` or ``"file"``) and fails to
    write its output names it in one line too.
    """
    try:
        return args.run(args)
    except ReducedMechError as exc:
        print_error(exc.format())
        return 2
    except BrokenPipeError:
        # The reader of stdout went away (``reducedmech solve | head``): no traceback, and
        # none at exit when Python flushes stdout (the recipe of the ``signal`` docs).
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 1
    except OSError as exc:
        kind = getattr(args, "writes", None)
        if kind is None or not exc.filename:
            raise
        print_error(f"{exc.filename}: cannot write the output: {exc.strerror or exc} "
                    f"(--out must name a {kind} you can write to)")
        return 2
