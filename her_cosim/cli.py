"""``her-cosim`` command line: a thin layer over the Python API.

Commands
--------
build-fmu
    (Re)build ``build/fmu/HER.fmu`` with CMake.
info
    The FMU's variables: name, causality, type, unit, start, description.
demo
    Every built-in scenario with both controllers, printed as a comparison table.
drive
    A short drive on the 0.2 slope with constant torques, printing a few outputs.
list
    The built-in scenarios.
run
    One scenario with one controller: CSV results and/or a JSON object of metrics.

Errors print one line on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from .errors import HerError

__all__ = ["main", "drive", "compare"]


def drive(T1: float = 60.0, T2: float = 60.0, t_end: float = 3.0, h: float = 1e-3, every: float = 0.5,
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


def _cmd_drive(args: argparse.Namespace) -> int:
    drive(T1=args.T1, T2=args.T2, t_end=args.t_end, h=args.h)
    return 0


def _cmd_list(args: argparse.Namespace) -> int:
    from .scenarios import BUILTIN

    print(f"{'id':<11} {'Vd [m/s]':>8} {'x0 [m]':>7} {'t_end [s]':>9}  description")
    for s in BUILTIN.values():
        print(f"{s.id:<11} {s.Vd:8g} {s.x0:7g} {s.t_end:9g}  {s.description}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    import json

    from .metrics import metrics
    from .scenarios import get_scenario
    from .simulate import apply_sets, simulate

    scenario = apply_sets(get_scenario(args.scenario), args.set or [])
    if args.out is not None:  # fail before the run, not after it
        _check_writable(args.out)
    pacer = None
    if args.realtime:
        from .realtime import Pacer

        pacer = Pacer()
    res = simulate(scenario, args.controller, pacer=pacer)
    if args.out is not None:
        res.to_csv(args.out)
    m = metrics(res, scenario.Vd)
    if pacer is not None:
        m["realtime"] = pacer.report().as_dict()
    if args.json:
        print(json.dumps(m))
    else:
        print(f"{scenario.id} / {args.controller or scenario.controller}: {m['end_reason']} at t = {m['t_end']:.3f} s, "
              f"x = {m['x_end']:.3f} m, V_end = {m['V_end']:.3f} m/s, t95 = {m['t95']}, P_ss = {m['P_ss']}, "
              f"ratio_max = {m['ratio_max']}, N2_min = {m['N2_min']:.1f} N")
        if pacer is not None:
            print(pacer.report().summary())
        if args.out is not None:
            print(f"wrote {args.out}")
    return 0


def _check_writable(path: Path) -> None:
    parent = path.resolve().parent
    if not parent.is_dir():
        raise HerError(f"cannot write {str(path)!r}: folder {str(parent)!r} does not exist")
    try:
        with path.open("a"):
            pass
    except OSError as exc:
        raise HerError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None


def compare(out=None) -> list[dict]:
    """Run every built-in scenario with DRTC and TVC and print one comparison table; returns the metrics."""
    from .metrics import metrics
    from .scenarios import BUILTIN
    from .simulate import simulate

    out = out or sys.stdout
    cols = [("t95", "t95 [s]", "8.3f"), ("V_end", "V_end", "6.3f"), ("V_rms_err", "Vrms_err", "8.3f"),
            ("P_mean", "P_mean [W]", "10.1f"), ("P_peak", "P_peak [W]", "10.1f"), ("ratio_max", "ratio_max", "9.3f"),
            ("N1_min", "N1_min [N]", "10.1f"), ("N2_min", "N2_min [N]", "10.1f"), ("slip_fraction", "slip", "5.3f"),
            ("end_reason", "end", "8s")]
    print(f"{'scenario':<11} {'ctrl':<5} " + " ".join(f"{h:>{len(h) if f.endswith('s') else int(f.split('.')[0])}}"
                                                      for _, h, f in cols), file=out)
    rows = []
    for s in BUILTIN.values():
        for c in ("drtc", "tvc"):
            m = metrics(simulate(s, c), s.Vd)
            m.update(scenario=s.id, controller=c)
            rows.append(m)
            cells = []
            for key, head, fmt in cols:
                v = m[key]
                width = len(head) if fmt.endswith("s") else int(fmt.split(".")[0])
                cells.append(f"{'-':>{width}}" if v is None else format(v, fmt).rjust(width))
            print(f"{s.id:<11} {c:<5} " + " ".join(cells), file=out)
    return rows


def _cmd_demo(args: argparse.Namespace) -> int:
    compare()
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with the CLI's error format: one line on stderr, exit status 2 (argparse printed the
    usage block first: four lines for an unknown --controller)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} -h')\n")


def _parser() -> argparse.ArgumentParser:
    from .scenarios import RUNNABLE_CONTROLLERS

    ap = _Parser(prog="her-cosim", description="HER plant FMU co-simulation toolkit")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("build-fmu", help="(re)build build/fmu/HER.fmu with CMake")
    p.set_defaults(func=_cmd_build)
    p = sub.add_parser("info", help="list the FMU's variables with units")
    p.add_argument("--fmu", type=Path, default=None, help="FMU file (default: build/fmu/HER.fmu or $HER_FMU)")
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("demo", help="every built-in scenario with DRTC and TVC: a comparison table")
    p.set_defaults(func=_cmd_demo)
    p = sub.add_parser("list", help="the built-in scenarios")
    p.set_defaults(func=_cmd_list)
    p = sub.add_parser("run", help="run one scenario with one controller")
    p.add_argument("scenario", help="built-in id (see 'list') or a TOML file")
    p.add_argument("--controller", choices=RUNNABLE_CONTROLLERS, default=None,
                   help="controller (default: the scenario's, drtc for built-ins); drtc-native and tvc-native "
                        "are the C++ laws of fmu/control through HERControl.fmu")
    p.add_argument("--out", type=Path, default=None, help="write every recorded signal to this CSV")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.add_argument("--realtime", action="store_true",
                   help="pace the master to the wall clock and report step-start jitter (p50, p99, max), overruns "
                        "and the achieved real-time factor")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override: Vd, t_end, h, x0, plant.NAME (FMU parameter), control.NAME (controller); repeatable")
    p.set_defaults(func=_cmd_run)
    p = sub.add_parser("drive", help="short drive on the 0.2 slope with constant torques")
    p.add_argument("--T1", type=float, default=60.0, help="rear torque, N.m (default %(default)s)")
    p.add_argument("--T2", type=float, default=60.0, help="front torque, N.m (default %(default)s)")
    p.add_argument("--t-end", type=float, default=3.0, help="duration, s (default %(default)s)")
    p.add_argument("--h", type=float, default=1e-3, help="communication step, s (default %(default)s)")
    p.set_defaults(func=_cmd_drive)
    __import__("her_cosim.sweep", fromlist=["add_parser"]).add_parser(sub)
    __import__("her_cosim.report", fromlist=["add_parser"]).add_parser(sub)
    __import__("her_cosim.stability", fromlist=["add_parser"]).add_parser(sub)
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
