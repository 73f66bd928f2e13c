"""``her-cosim build-fmu``, ``info`` and ``drive``: the plant FMU on its own."""

from __future__ import annotations

import argparse
import sys
from typing import Any, TextIO

__all__ = ["register", "drive"]


def drive(T1: float = 60.0, T2: float = 60.0, t_end: float = 3.0, h: float = 1e-3,
          every: float = 0.5, slope: float = 0.2, out: TextIO | None = None) -> dict[str, float]:
    """Drive on a constant slope with constant torques, printing t, x, V_L, N1, N2 every ``every``.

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
    out : text stream, optional
        Where to print (default: stdout).

    Returns
    -------
    dict[str, float]
        The outputs at the end of the drive.
    """
    from ..master import check_steps
    from ..plant import Plant

    out = out or sys.stdout
    n_every = max(1, int(round(every / h)))
    n_steps = check_steps(t_end, h)
    with Plant({"terrain.kind": 1, "terrain.slope": slope}) as plant:
        plant.set_torques(T1, T2)
        print(f"slope {slope:g}, T1 = {T1:g} N.m, T2 = {T2:g} N.m, h = {h:g} s", file=out)
        print(f"{'t [s]':>7} {'x [m]':>9} {'V_L [m/s]':>10} {'N1 [N]':>9} {'N2 [N]':>9}", file=out)

        def row(o: dict[str, float]) -> None:
            print(f"{plant.time:7.3f} {o['x']:9.4f} {o['V_L']:10.4f} {o['wheel1.N']:9.2f} "
                  f"{o['wheel2.N']:9.2f}", file=out)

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
    from ..fmu import fmu_path

    print(fmu_path(rebuild=True))
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from ..fmu import describe_variables

    rows = describe_variables(args.fmu)
    cols = ["name", "causality", "type", "unit", "start", "description"]
    widths = {c: max(len(c), *(len(r[c]) for r in rows)) for c in cols[:-1]}
    print("  ".join(c.ljust(widths[c]) for c in cols[:-1]) + "  description")
    for r in rows:
        print("  ".join(r[c].ljust(widths[c]) for c in cols[:-1]) + "  " + r["description"])
    return 0


def _cmd_drive(args: argparse.Namespace) -> int:
    drive(T1=args.T1, T2=args.T2, t_end=args.t_end, h=args.h)
    return 0


def register(subparsers: Any) -> None:
    """Add ``build-fmu``, ``info`` and ``drive`` to the CLI's subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``her-cosim`` parser's subparsers (:func:`her_cosim.cli.build_parser`).
    """
    from ..errors import HerError
    from ..timegrid import check_steps
    from .options import InFile, Number, check

    p = subparsers.add_parser("build-fmu", help="(re)build build/fmu/HER.fmu with CMake")
    p.set_defaults(func=_cmd_build)
    p = subparsers.add_parser("info", help="list the FMU's variables with units")
    p.add_argument("--fmu", type=InFile((".fmu",)), default=None,
                   help="FMU file (default: build/fmu/HER.fmu or $HER_FMU)")
    p.set_defaults(func=_cmd_info)
    p = subparsers.add_parser("drive", help="short drive on the 0.2 slope with constant torques")
    p.add_argument("--T1", type=Number(float), default=60.0,
                   help="rear torque, N.m (default %(default)s)")
    p.add_argument("--T2", type=Number(float), default=60.0,
                   help="front torque, N.m (default %(default)s)")
    p.add_argument("--t-end", type=Number(float, lo=0, lo_open=True), default=3.0,
                   help="duration, s (default %(default)s)")
    p.add_argument("--h", type=Number(float, lo=0, lo_open=True), default=1e-3,
                   help="communication step, s (default %(default)s)")

    def whole_steps(args: argparse.Namespace) -> str | None:
        try:
            check_steps(args.t_end, args.h)
        except HerError as exc:
            return f"--h, --t-end: {exc}"
        return None

    check(p, ("--h", "--t-end"), whole_steps, ("--h", "0.3", "--t-end", "1"))
    p.set_defaults(func=_cmd_drive)
