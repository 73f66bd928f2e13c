"""``her-cosim master-algorithms-report``: reports/master-algorithms (make master-algorithms)."""

from __future__ import annotations

import argparse
import platform
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

__all__ = ["register"]


def _cmd_report(args: argparse.Namespace) -> int:
    from ..algorithms.report import campaign, write_report

    results = campaign(tuple(args.scenarios), bound=args.bound, max_halvings=args.halvings,
                       engines=not args.no_engines)
    results["halvings"] = args.halvings
    results["date"] = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    results["host"] = f"{platform.node()}, {platform.machine()}"
    print(write_report(args.out, results))
    return 0


def register(subparsers: Any) -> None:
    """Add ``master-algorithms-report`` to the CLI's subparsers."""
    from .options import Number, OutDir, ScenarioRef

    p = subparsers.add_parser("master-algorithms-report",
                              help="every master algorithm against a converged reference: error, "
                                   "order, cost (reports/master-algorithms)")
    p.add_argument("scenarios", nargs="*", default=["flat", "rough"], type=ScenarioRef(files=False),
                   help="scenarios of the convergence tables (default: flat rough)")
    p.add_argument("--out", type=OutDir(), default=Path("reports/master-algorithms"),
                   help="report folder (default %(default)s)")
    p.add_argument("--bound", type=Number(float, lo=0, lo_open=True), default=1e-5,
                   help="halve the reference's step until the change is below this (default "
                        "%(default)s)")
    p.add_argument("--halvings", type=Number(int, lo=1), default=8,
                   help="at most this many halvings of 1 ms (default %(default)s)")
    p.add_argument("--no-engines", action="store_true", help="skip the other engines' runs")
    p.set_defaults(func=_cmd_report)
