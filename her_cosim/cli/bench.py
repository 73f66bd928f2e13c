"""``her-cosim bench``: the benchmarks (``make bench``), written to reports/performance."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["register"]


def _cmd(args: argparse.Namespace) -> int:
    from ..bench import run_all
    from ..fmu import fmu_path

    fmu = args.fmu or fmu_path()
    r = run_all(args.out, fmu, args.repeat, args.native_steps, args.py_steps, args.baseline or None,
                args.paced_s, sweep_terrains=args.sweep_terrains, only=args.only)
    for row in r["targets"]:
        print(f"{'met ' if row['met'] else 'MISS'}  {row['target']}: {row['measured']}")
    print(f"wrote {args.out / 'README.md'} and {args.out / 'results.json'}")
    return 0


def register(subparsers: Any) -> None:
    """Add ``bench`` to the CLI's subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``her-cosim`` parser's subparsers (:func:`her_cosim.cli.build_parser`).
    """
    from ..names import BASELINE_REV, BENCH_SECTIONS
    from .options import GitRev, InFile, Number, OutDir

    count = Number(int, lo=1)

    p = subparsers.add_parser("bench", help="time the plant (C++ and fmpy), controllers and "
                                            "co-simulation: README.md and results.json in --out")
    p.add_argument("--out", type=OutDir(), default=Path("reports/performance"),
                   help="output folder (default %(default)s)")
    p.add_argument("--fmu", type=InFile((".fmu",)), default=None,
                   help="FMU (default: build/fmu/HER.fmu, built when stale)")
    p.add_argument("--repeat", type=count, default=3,
                   help="repeats of each measurement, median reported (default %(default)s)")
    p.add_argument("--native-steps", type=count, default=100_000,
                   help="steps of the C++ plant benchmark (default %(default)s)")
    p.add_argument("--py-steps", type=count, default=100_000,
                   help="steps of the fmpy plant benchmark (default %(default)s)")
    p.add_argument("--baseline", type=GitRev(), default=BASELINE_REV,
                   help="git revision for before/after ('' to skip; default %(default)s)")
    p.add_argument("--paced-s", type=Number(float, lo=0, lo_open=True), default=5.0,
                   help="simulated (= wall) seconds of the paced run (default %(default)s)")
    p.add_argument("--sweep-terrains", type=count, default=20,
                   help="terrains of the reduced study (1) in the sweep section (x 3 speeds x 2 "
                        "laws; "
                        "default %(default)s)")
    p.add_argument("--only", action="append", metavar="SECTION", choices=BENCH_SECTIONS,
                   help="run just this section (repeatable, e.g. sweep) and keep the others from "
                        "OUT/results.json")
    p.set_defaults(func=_cmd)
