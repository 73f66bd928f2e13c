"""``her-cosim sweep`` and ``sweep-report``: parameter sweeps and their summary report."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["register"]


def _cmd_sweep(args: argparse.Namespace) -> int:
    from ..sweep import load_spec, on_native, run_sweep

    spec = load_spec(args.spec)
    if args.native:
        spec = on_native(spec)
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
    from .options import Address, InDir, Number, OutDir, StudyRef, excludes

    p = subparsers.add_parser("sweep",
                              help="run a parameter sweep / Monte Carlo study from a TOML spec",
                              description="Run every combination of a sweep spec's axes for each "
                                          "controller; resumes an interrupted sweep in the same "
                                          "--out "
                                          "folder.")
    p.add_argument("spec", type=StudyRef(), help="sweep spec (TOML; see docs/sweeps.md) or a "
                   "built-in study by name (mu_mismatch, rough_terrains)")
    p.add_argument("--workers", type=Number(int, lo=1), default=None,
                   help="local worker processes (default: CPU count)")
    p.add_argument("--scheduler", type=Address(), default=None, metavar="ADDRESS",
                   help="dask.distributed scheduler address (tcp://host:8786) instead of local "
                        "processes")
    p.add_argument("--out", type=OutDir(), default=None, metavar="DIR",
                   help="output folder (default: build/sweeps/NAME under the current folder)")
    p.add_argument("--native", action="store_true",
                   help="run drtc/tvc as drtc-native/tvc-native: the C++ laws on the native loop "
                        "her-hil (same results, no Python per step; no noise axes)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    excludes(p, "--workers", "--scheduler", "the cluster's workers run the sweep",
             ("mu_mismatch", "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"))
    p.set_defaults(func=_cmd_sweep)
    p = subparsers.add_parser("sweep-report",
                              help="summarise finished sweeps: REPORT_DIR/README.md "
                                                   "and figures from sweep output folders")
    p.add_argument("dirs", nargs="+", type=InDir(), metavar="DIR", help="sweep output folders")
    p.add_argument("--out", type=OutDir(), required=True, metavar="REPORT_DIR",
                   help="report folder")
    p.add_argument("--intro", default="", help="a paragraph put under the report's title")
    p.set_defaults(func=_cmd_report)
