"""``her-cosim terrain``: regenerate the rough terrain table shipped inside the FMU."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["register"]


def _cmd(args: argparse.Namespace) -> int:
    from ..terrain import rough_profile, write_table

    x, y = rough_profile(args.seed, args.amplitude, args.x_min, args.x_max, args.dx)
    out = write_table(args.out, x, y)
    print(f"wrote {out} ({len(x)} samples, x in [{x[0]:g}, {x[-1]:g}] m, "
          f"y in [{y.min():.3f}, {y.max():.3f}] m)")
    return 0


def register(subparsers: Any) -> None:
    """Add ``terrain`` to the CLI's subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``her-cosim`` parser's subparsers (:func:`her_cosim.cli.build_parser`).
    """
    from .options import Number, OutFile, check

    p = subparsers.add_parser("terrain", help="regenerate the rough terrain table "
                                              "(fmu/resources/rough_seed6.csv)")
    p.add_argument("--out", type=OutFile(), default=Path("rough_seed6.csv"),
                   help="output CSV (default: %(default)s in the current folder; the table the "
                        "FMU ships is fmu/resources/rough_seed6.csv)")
    p.add_argument("--seed", type=Number(int, lo=0), default=6,
                   help="random seed (default %(default)s)")
    p.add_argument("--amplitude", type=Number(float, lo=0), default=0.2,
                   help="amplitude, m (default %(default)s)")
    p.add_argument("--x-min", type=Number(float), default=-5.0,
                   help="first x, m (default %(default)s)")
    p.add_argument("--x-max", type=Number(float), default=40.0,
                   help="last x, m (default %(default)s)")
    p.add_argument("--dx", type=Number(float, lo=0, lo_open=True), default=0.005,
                   help="sample spacing, m (default %(default)s)")

    def span(args: argparse.Namespace) -> str | None:
        if not args.x_min + args.dx <= args.x_max:
            return (f"--x-min {args.x_min:g}, --x-max {args.x_max:g}, --dx {args.dx:g}: the table "
                    "needs x-min + dx <= x-max (two samples at least)")
        return None

    check(p, ("--x-min", "--x-max", "--dx"), span, ("--x-min", "5", "--x-max", "1"))
    p.set_defaults(func=_cmd)
