"""``her-cosim`` command line: a thin layer over the Python API.

Commands
--------
build-fmu
    (Re)build ``build/fmu/HER.fmu`` with CMake.
info
    The FMU's variables: name, causality, type, unit, start, description.
demo
    A short drive on the 0.2 slope with constant torques, printing a few outputs.

Errors print one line on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .errors import HerError

__all__ = ["main", "demo"]


def demo(T1: float = 60.0, T2: float = 60.0, t_end: float = 3.0, h: float = 1e-3, every: float = 0.5,
         slope: float = 0.2, out=None) -> dict[str, float]:
    """Drive on a constant slope with constant torques and print t, x, V_L, N1, N2 every ``every`` s.

    Parameters
    ----------
    T1, T2 : float
        Rear / front motor torques (N.m).
    t_end : float
        Duration (s).
    h : float
        Communication step (s).
    every : float
        Print interval (s).
    slope : float
        Terrain slope dy/dx.

    Returns
    -------
    dict[str, float]
        The outputs at the end of the drive.
    """
    from .plant import Plant

    out = out or sys.stdout
    n_every = max(1, int(round(every / h)))
    n_steps = int(round(t_end / h))
    with Plant({"terrain.kind": 1, "terrain.slope": slope}) as plant:
        plant.set_torques(T1, T2)
        print(f"slope {slope:g}, T1 = {T1:g} N.m, T2 = {T2:g} N.m, h = {h:g} s", file=out)
        print(f"{'t [s]':>7} {'x [m]':>9} {'V_L [m/s]':>10} {'N1 [N]':>9} {'N2 [N]':>9}", file=out)

        def row(o: dict[str, float]) -> None:
            print(f"{plant.time:7.3f} {o['x']:9.4f} {o['V_L']:10.4f} {o['wheel1.N']:9.2f} {o['wheel2.N']:9.2f}",
                  file=out)

        o = plant.outputs()
        row(o)
        for k in range(1, n_steps + 1):
            if not plant.step(h):
                print(f"run ended at t = {plant.time:.3f} s: {plant.end_reason}", file=out)
                break
            o = plant.outputs()
            if k % n_every == 0:
                row(o)
        return o


def _cmd_build(args: argparse.Namespace) -> int:
    from .fmu import fmu_path

    print(fmu_path(rebuild=True))
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from .fmu import describe_variables

    rows = describe_variables(args.fmu)
    cols = ["name", "causality", "type", "unit", "start", "description"]
    widths = {c: max(len(c), *(len(r[c]) for r in rows)) for c in cols[:-1]}
    print("  ".join(c.ljust(widths[c]) for c in cols[:-1]) + "  description")
    for r in rows:
        print("  ".join(r[c].ljust(widths[c]) for c in cols[:-1]) + "  " + r["description"])
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    demo(T1=args.T1, T2=args.T2, t_end=args.t_end, h=args.h)
    return 0


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="her-cosim", description="HER plant FMU co-simulation toolkit")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("build-fmu", help="(re)build build/fmu/HER.fmu with CMake")
    p.set_defaults(func=_cmd_build)
    p = sub.add_parser("info", help="list the FMU's variables with units")
    p.add_argument("--fmu", type=Path, default=None, help="FMU file (default: build/fmu/HER.fmu or $HER_FMU)")
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("demo", help="short drive on the 0.2 slope with constant torques")
    p.add_argument("--T1", type=float, default=60.0, help="rear torque, N.m (default %(default)s)")
    p.add_argument("--T2", type=float, default=60.0, help="front torque, N.m (default %(default)s)")
    p.add_argument("--t-end", type=float, default=3.0, help="duration, s (default %(default)s)")
    p.add_argument("--h", type=float, default=1e-3, help="communication step, s (default %(default)s)")
    p.set_defaults(func=_cmd_demo)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``her-cosim`` console script; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (HerError, ValueError, OSError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"her-cosim: error: {first}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("her-cosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
