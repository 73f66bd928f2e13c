"""``her-cosim report``: the paper-reproduction report (HTML and Markdown)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..names import PLANT_VARIANT_NAMES

__all__ = ["register"]


def _cmd_report(args: argparse.Namespace) -> int:
    from ..claims import CLAIMS, VERDICTS
    from ..report import build_report

    rep = build_report(args.out, args.scenario, jobs=args.jobs, progress=not args.quiet,
                       plant=args.plant)
    print(f"wrote {rep.index} and {rep.readme} ({len(rep.figures)} figures) in {rep.wall_s:.1f} s")
    if rep.claims:
        counts = {v: sum(r.verdict == v for r in rep.claims) for v in VERDICTS}
        print(f"claims: {counts['reproduced']} reproduced, {counts['partly']} partly, "
              f"{counts['not']} not (of {len(CLAIMS)})")
    return 0


def register(subparsers: Any) -> None:
    """Add ``report`` to the CLI's subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``her-cosim`` parser's subparsers (:func:`her_cosim.cli.build_parser`).
    """
    p = subparsers.add_parser("report",
                              help="run the paper's scenarios (or a TOML scenario) and write "
                                             "an HTML/Markdown report with figures and the claims "
                                             "table")
    p.add_argument("scenario", nargs="?", default=None, metavar="TOML",
                   help="a user scenario file (default: the paper's scenarios and claims)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: reports/paper, or reports/<id> for a TOML "
                        "scenario)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--plant", choices=PLANT_VARIANT_NAMES, default=None,
                   help="plant variant (docs/model.md): a TOML scenario runs on it; the paper "
                        "report sets its claims beside the paper robot's (default: extended)")
    p.set_defaults(func=_cmd_report)
