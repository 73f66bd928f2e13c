"""``her-cosim cosim FILE.ssp --engine NAME``: an SSP's closed loop in another master."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

__all__ = ["register"]


def _cmd_cosim(args: argparse.Namespace) -> int:
    from ..engines import get_engine, run_system
    from ..metrics import metrics
    from .runs import check_writable

    engine = get_engine(args.engine)  # an unknown engine fails before anything runs
    if args.out is not None:
        check_writable(args.out)
    res = run_system(args.ssp, engine.name, coupling=args.coupling, t_end=args.t_end, out=args.out)
    m = metrics(res, res.meta["Vd"])
    if args.json:
        print(json.dumps(m))
    else:
        print(
            f"{args.ssp} / {engine.name} {res.meta['version']} ({res.meta['coupling']}): "
            f"{m['end_reason']} at "
            f"t = {m['t_end']:.3f} s, x = {m['x_end']:.3f} m, V_end = {m['V_end']:.3f} m/s, "
            f"{res.wall_s / max(res.steps, 1) * 1e6:.0f} us/step"
        )
        if args.out is not None:
            print(f"wrote {args.out}")
    return 0


def _cmd_masters_report(args: argparse.Namespace) -> int:
    from ..engines.report import write_report

    print(write_report(args.out, args.t_end) / "README.md")
    return 0


def register(subparsers: Any) -> None:
    """Add ``cosim`` to the CLI's subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``her-cosim`` parser's subparsers (:func:`her_cosim.cli.build_parser`).
    """
    from ..names import COUPLINGS, ENGINE_TABLE
    from .options import InFile, Number, OutDir, OutFile, check

    p = subparsers.add_parser(
        "cosim",
        help="run an SSP's closed loop in another master (libcosim, fmpy, Ecos, "
        "an FMU container) or ours",
    )
    p.add_argument("ssp", type=InFile((".ssp",)), help="a zipped SSP (her-cosim export-ssp)")
    p.add_argument(
        "--engine",
        default="her",
        choices=[row[0] for row in ENGINE_TABLE],
        metavar="NAME",
        help="; ".join(f"{name}: {summary} ({', '.join(couplings)})"
                       for name, couplings, _, _, _, summary in ENGINE_TABLE)
        + " (default %(default)s)",
    )
    p.add_argument(
        "--coupling",
        choices=COUPLINGS,
        default=None,
        help="default: the engine's first; an engine refuses a coupling it does not implement",
    )
    p.add_argument(
        "--t-end", type=Number(float, lo=0, lo_open=True), default=None,
        help="stop time, s (default: the SSP's stopTime)"
    )
    p.add_argument(
        "--out",
        type=OutFile(),
        default=None,
        help="write every recorded signal to this CSV (as run --out)",
    )
    p.add_argument(
        "--json", action="store_true", help="print the metrics as one JSON object (as run --json)"
    )
    couplings = {row[0]: row[1] for row in ENGINE_TABLE}

    def coupling_of_engine(args: argparse.Namespace) -> str | None:
        if args.coupling is not None and args.coupling not in couplings[args.engine]:
            return (f"--engine {args.engine} implements --coupling "
                    f"{' or '.join(couplings[args.engine])}, not {args.coupling}")
        return None

    check(p, ("--engine", "--coupling"), coupling_of_engine,
          ("{folder}/x.ssp", "--engine", "libcosim", "--coupling", "gauss-seidel"))
    p.set_defaults(func=_cmd_cosim)
    p = subparsers.add_parser("masters-report", help="every engine on flat and rough with DRTC and "
                              "TVC: reports/masters (make masters)")
    p.add_argument("--out", type=OutDir(), default=Path("reports/masters"),
                   help="report folder (default %(default)s)")
    p.add_argument("--t-end", type=Number(float, lo=0, lo_open=True), default=None,
                   help="shorten every case to this stop time, s")
    p.set_defaults(func=_cmd_masters_report)
