"""``her-cosim`` command line: a thin layer over the Python API.

Each subcommand group is a module of this package with a ``register(subparsers)`` function;
:data:`MODULES` lists them in help order. Errors print one line on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from .. import __version__
from ..errors import HerError
from .options import apply_rules
from .plant import drive
from .runs import compare

__all__ = ["main", "drive", "compare", "MODULES"]

#: The subcommand modules (``her_cosim.cli.<name>``), each with ``register(subparsers) -> None``.
MODULES = ["plant", "runs", "report", "stability", "sweep", "terrain", "bench", "cosim_export",
           "hil", "cosim", "bus",  # bus after hil: it adds --bus to the hil subcommand
           "algorithms"]


class _Parser(argparse.ArgumentParser):
    """argparse with the CLI's error format: one line on stderr, exit status 2 (argparse printed the
    usage block first: four lines for an unknown --controller)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} -h')\n")

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        """Parse, then check the rules between this (sub)command's options
        (:func:`her_cosim.cli.options.apply_rules`)."""
        ns, extras = super().parse_known_args(args, namespace)
        apply_rules(self, ns)
        return ns, extras


def build_parser() -> argparse.ArgumentParser:
    """The ``her-cosim`` parser with every subcommand of :data:`MODULES` registered.

    Returns
    -------
    argparse.ArgumentParser
        Each subcommand sets ``func(args) -> int`` as its default.
    """
    ap = _Parser(prog="her-cosim", description="HER plant FMU co-simulation toolkit")
    ap.add_argument("--version", action="version", version=f"her-cosim {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``her-cosim`` console script.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 on success (``--help`` and ``--version`` included), 2 on an error (one line
        on stderr; a bad argument is one before any work starts), 130 when interrupted.
    """
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse: --help, --version or a bad argument (already printed)
        return exc.code if isinstance(exc.code, int) else 0
    try:
        return int(args.func(args))
    except (HerError, ValueError, OSError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"her-cosim: error: {first}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("her-cosim: interrupted", file=sys.stderr)
        return 130
