"""Subcommands of the ``sgdstat`` console script, one module per subcommand.

Every public module of this package (a name not starting with ``_``) is a subcommand;
:func:`sgdstat.cli.main` discovers them, so adding a subcommand means adding a module.
A command module defines

* ``NAME`` - the subcommand name (``sgdstat NAME ...``);
* ``HELP`` - a one-line summary shown by ``sgdstat --help``;
* ``add_arguments(parser)`` - adds its options to an ``argparse.ArgumentParser``;
* ``run(args) -> int`` - does the work and returns the exit status.

The module docstring becomes the subcommand's ``--help`` description. Keep imports of
heavy dependencies inside ``run`` so that ``sgdstat --help`` stays fast.

For user mistakes (a bad file, an unknown material, inconsistent options) ``run`` raises
:class:`UserError` (or lets :class:`~sgdstat.data.merl_io.MerlFormatError`,
:class:`~sgdstat.data.dataset.DatasetError` or an ``OSError`` about a file through); the
console script prints them as one line on stderr and exits with status 1. Anything else
is a bug and keeps its traceback. Progress on long steps is logged at INFO to the
module's logger (``logging.getLogger(__name__)``), which :func:`sgdstat.cli.main` prints
on stderr as ``sgdstat NAME: message``, like the library's own progress lines; results go
to stdout or to files.
"""

from __future__ import annotations

__all__ = ["UserError"]


class UserError(Exception):
    """A mistake of the user; printed as ``sgdstat CMD: error: MESSAGE`` without traceback."""
