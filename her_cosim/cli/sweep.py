"""``her-cosim sweep`` and ``sweep-report``: parameter sweeps and their summary report."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..errors import HerError

__all__ = ["register"]


def _cmd_sweep(args: argparse.Namespace) -> int:
    from ..sweep import load_spec, on_native, run_sweep

    spec = load_spec(args.spec)
    if args.native:
        spec = on_native(spec)
    if args.workers is not None and args.workers < 1:
        raise HerError(f"--workers must be >= 1, not {args.workers}")
    res = run_sweep(spec, out=args.out, workers=args.workers, scheduler=args.scheduler,
                    progress=not args.quiet)
    n_ok = sum(1 for r in res.rows if r.get("success"))
    print(f"{spec.name}: {len(res.rows)} runs ({res.ran} run now in {res.wall_s:.1f} s"
          f"{' on ' + res.executor if res.executor else ''}, {res.reused} reused), {n_ok} succeeded"
          f"{f', {res.errors} could not start' if res.errors else ''}")
    print(f"table:  {res.table}")
    print(f"report: {res.report}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from ..sweep import write_studies_report

    print(write_studies_report(args.dirs, args.out, intro=args.intro))
    return 0


def register(subparsers: Any) -> None:
    """Add ``sweep`` and ``sweep-report`` to the CLI's subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``her-cosim`` parser's subparsers (:func:`her_cosim.cli.build_parser`).
    """
    p = subparsers.add_parser("sweep",
                              help="run a parameter sweep / Monte Carlo study from a TOML spec",
                              description="Run every combination of a sweep spec's axes for each "
                                          "controller; resumes an interrupted sweep in the same "
                                          "--out "
                                          "folder.")
    p.add_argument("spec", type=Path, help="sweep spec (TOML; see docs/sweeps.md)")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: CPU count)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask.distributed scheduler address (tcp://host:8786) instead of local "
                        "processes")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default: build/sweeps/NAME)")
    p.add_argument("--native", action="store_true",
                   help="run drtc/tvc as drtc-native/tvc-native: the C++ laws on the native loop "
                        "her-hil (same results, no Python per step; no noise axes)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)
    p = subparsers.add_parser("sweep-report",
                              help="summarise finished sweeps: REPORT_DIR/README.md "
                                                   "and figures from sweep output folders")
    p.add_argument("dirs", nargs="+", type=Path, metavar="DIR", help="sweep output folders")
    p.add_argument("--out", type=Path, required=True, metavar="REPORT_DIR", help="report folder")
    p.add_argument("--intro", default="", help="a paragraph put under the report's title")
    p.set_defaults(func=_cmd_report)
