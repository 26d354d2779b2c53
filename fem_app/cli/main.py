"""The ``fem-app`` command: one subcommand per pipeline stage.

Each subcommand lives in its own module ``fem_app.cli.<name>`` exposing
``add_parser(subparsers)``, which registers an argparse sub-parser and sets
``func`` (called with the parsed arguments, returns an exit code). Every command,
including one added later, runs under the guard of :mod:`fem_app.cli._guard`: a user
error (:class:`fem_app.errors.FemAppError`) prints one line and exits with status 2, any
other exception prints one line naming a log file with the traceback and exits with 1,
and under MPI a failure on one rank ends every rank (docs/errors.md).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .. import __version__
from ._guard import run_guarded

SUBCOMMANDS = ("pack", "afm", "precompact", "mesh", "compress", "run", "study")


class _Parser(argparse.ArgumentParser):
    """argparse with the house error format: one line ``fem-app: error: ...``, exit 2, no usage
    dump (sub-parsers inherit the class). Every parser leaves itself in the namespace as
    ``_parser``; the innermost sub-command's wins, so :func:`main` can report an unknown argument
    against that sub-command's help rather than the top level's."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.set_defaults(_parser=self)

    def error(self, message: str) -> None:
        where = self.prog.removeprefix("fem-app").strip()
        sys.stderr.write(f"fem-app: error: {where + ': ' if where else ''}{message}; see '{self.prog} --help'\n")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="fem-app",
        description="Compression of packed particle beds: pack -> mesh -> compress -> study.",
    )
    parser.add_argument("--version", action="version", version=f"fem-app {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"fem_app.cli.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        args._parser.error(f"unrecognized arguments: {' '.join(unknown)}")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    command = " ".join(x for x in (args.command, getattr(args, "study_command", None)) if x)
    return run_guarded(command, args.func, args)


if __name__ == "__main__":
    sys.exit(main())
