"""The ``sgdstat`` console script: ``sgdstat COMMAND [options]``.

Subcommands are the modules of :mod:`sgdstat.commands` (see its docstring for the
contract a command module fulfils). Usage errors and user mistakes produce one line on
stderr and a non-zero exit status (2 for bad options, 1 for errors while running), never
a traceback. The ``sgdstat`` loggers' records (progress at INFO, :mod:`sgdstat.log`) go
to stderr as ``sgdstat COMMAND: message``.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from types import ModuleType

from sgdstat import __version__, commands
from sgdstat.commands import UserError
from sgdstat.log import configure

__all__ = ["command_modules", "build_parser", "main"]


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line (``PROG: error: MESSAGE``)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def command_modules() -> list[ModuleType]:
    """The subcommand modules of :mod:`sgdstat.commands`, sorted by name."""
    names = sorted(
        m.name for m in pkgutil.iter_modules(commands.__path__) if not m.name.startswith("_")
    )
    return [importlib.import_module(f"sgdstat.commands.{name}") for name in names]


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one subparser per command module."""
    parser = _Parser(prog="sgdstat", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"sgdstat {__version__}")
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=_Parser
    )
    for module in command_modules():
        p = sub.add_parser(
            module.NAME,
            help=module.HELP,
            description=module.__doc__,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    from sgdstat.data.dataset import DatasetError
    from sgdstat.data.merl_io import MerlFormatError

    return (UserError, MerlFormatError, DatasetError, OSError)


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror}"
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    """Run ``sgdstat`` with ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    args = build_parser().parse_args(argv)
    undo_logging = configure(sys.stderr, f"sgdstat {args.command}: %(message)s")
    try:
        return int(args._run(args))
    except _user_errors() as exc:
        print(f"sgdstat {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    finally:
        undo_logging()


if __name__ == "__main__":
    sys.exit(main())
