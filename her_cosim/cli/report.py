"""``her-cosim report``: the paper-reproduction report (HTML and Markdown)."""

from __future__ import annotations

import argparse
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


def _cmd_sine_search(args: argparse.Namespace) -> int:
    from ..sine_search import GRID, best, search, write_report

    grid = ((0.2, 0.35), (3.0,), (0.0,)) if args.quick else GRID
    scores = search(args.plant, grid, jobs=args.jobs, progress=not args.quiet)
    readme = write_report(scores, args.out)
    for v in args.plant:
        b = best(scores, v)
        print(f"{v}: best A = {b.amplitude:g} m, l = {b.wavelength:g} m, phase = {b.phase:.3f} "
              f"rad: score {b.score:g} of 6")
    print(f"wrote {readme}")
    return 0


def register(subparsers: Any) -> None:
    """Add ``report`` to the CLI's subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``her-cosim`` parser's subparsers (:func:`her_cosim.cli.build_parser`).
    """
    from .options import InFile, Number, OutDir

    p = subparsers.add_parser("report",
                              help="run the paper's scenarios (or a TOML scenario) and write "
                                             "an HTML/Markdown report with figures and the claims "
                                             "table")
    p.add_argument("scenario", nargs="?", default=None, metavar="TOML", type=InFile((".toml",)),
                   help="a user scenario file (default: the paper's scenarios and claims)")
    p.add_argument("--out", type=OutDir(), default=None,
                   help="output folder (default: reports/paper, or reports/<id> for a TOML "
                        "scenario)")
    p.add_argument("--jobs", type=Number(int, lo=1), default=2,
                   help="worker processes (default %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--plant", choices=PLANT_VARIANT_NAMES, default=None,
                   help="plant variant (docs/model.md): a TOML scenario runs on it; the paper "
                        "report sets its claims beside the paper robot's (default: extended)")
    p.set_defaults(func=_cmd_report)

    p = subparsers.add_parser("sine-search",
                              help="the sine terrain that best meets the paper's sine claims, per "
                                   "plant variant: reports/sine-search (make sine-search)")
    p.add_argument("--out", type=OutDir(), default="reports/sine-search",
                   help="report folder (default %(default)s)")
    p.add_argument("--plant", nargs="+", choices=PLANT_VARIANT_NAMES,
                   default=list(PLANT_VARIANT_NAMES),
                   help="plant variants to search (default: all)")
    p.add_argument("--jobs", type=Number(int, lo=1), default=2,
                   help="worker processes (default %(default)s)")
    p.add_argument("--quick", action="store_true",
                   help="a 2-terrain grid instead of the 80-terrain one (for tests)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sine_search)
