"""``her-cosim stability``: margins and largest stable Kp of the sampled speed loops."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["register"]


def _cmd(args: argparse.Namespace) -> int:
    from ..scenarios import get_scenario
    from ..stability import DEFAULT_H, analyze, summary_text, write_report

    scenarios = [get_scenario(n) for n in (args.scenario or ["flat", "rough"])]
    delays = sorted({0, int(args.delay)})
    hs = tuple(args.h) if args.h else DEFAULT_H
    kps = tuple(args.kp) if args.kp else None
    analyses = [analyze(s, hs=hs, kps=kps, delays=delays) for s in scenarios]
    if args.json:
        print(json.dumps({a.scenario.id: a.to_json() for a in analyses}))
    else:
        for an in analyses:
            print(summary_text(an))
    if args.out is not None or not args.json:
        out = Path(args.out) if args.out is not None else Path("reports/stability")
        cmd = "her-cosim stability " + " ".join(sys.argv[2:]) if len(sys.argv) > 1 else ""
        index = write_report(analyses, out, cmd.strip())
        print(f"report: {index}", file=sys.stderr if args.json else sys.stdout)
    return 0


def register(subparsers: Any) -> None:
    """Add ``stability`` to the CLI's subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``her-cosim`` parser's subparsers (:func:`her_cosim.cli.build_parser`).
    """
    from ..names import DEFAULT_H
    from .options import Number, OutDir, ScenarioRef

    positive = Number(float, lo=0, lo_open=True)
    p = subparsers.add_parser("stability",
                              help="margins and largest stable Kp of the sampled speed loops",
                              description="Linearize the FMU (Model Exchange) and both "
                                          "controllers, "
                                          "close the sampled loop (ZOH at h, optional delay) and "
                                          "report "
                                          "margins, the largest stable Kp per h, "
                                          "Bode/Nyquist/root-locus "
                                          "figures.")
    p.add_argument("scenario", nargs="*", metavar="SCENARIO|TOML", type=ScenarioRef(),
                   help="built-in scenario ids or TOML files (default: flat rough)")
    p.add_argument("--h", type=positive, nargs="+", default=None, metavar="H",
                   help="master steps in s; the first is used for the margins "
                        f"(default {' '.join(map(str, DEFAULT_H))})")
    p.add_argument("--kp", type=positive, nargs="+", default=None, metavar="KP",
                   help="speed gains for the margins table, 1/s (default: the scenario's, 2.45)")
    p.add_argument("--delay", type=Number(int, lo=0), default=1, metavar="N",
                   help="extra samples of delay analysed besides none (default %(default)s)")
    p.add_argument("--json", action="store_true", help="print the margins table as one JSON object")
    p.add_argument("--out", type=OutDir(), default=None, metavar="DIR",
                   help="report folder (default reports/stability; with --json only when given)")
    p.set_defaults(func=_cmd)
