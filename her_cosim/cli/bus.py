"""``her-cosim hil SCENARIO --bus can``: the controller in an ECU process behind the CAN FD bus.

Adds ``--bus`` and its options to the ``hil`` subcommand (the native bench loop's): with ``--bus``
the plant runs in this process and the ``--controller`` (default ``drtc-native``, the C++ law) in
the ECU process.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from .fmt import num

__all__ = ["register"]


def _cmd_bus(args: argparse.Namespace) -> int:
    from ..bus import run_bus
    from ..metrics import metrics
    from ..scenarios import get_scenario
    from ..simulate import apply_sets
    from .runs import check_writable

    scenario = apply_sets(get_scenario(args.scenario), args.set or [])
    out = args.out
    if out is not None:
        check_writable(out)
    br = run_bus(scenario, args.controller, latency=args.latency, loss=args.loss, signals=args.bus,
                 seed=args.seed,
                 timeout=args.bus_timeout)
    if out is not None:
        br.result.to_csv(out)
    m = metrics(br.result, scenario.Vd)
    m["bus"] = {**br.options, **br.stats.summary()}
    if args.json:
        print(json.dumps(m))
    else:
        f = m["bus"]["frames"]
        lat = m["bus"]["latency_samples"]
        print(f"{scenario.id} / {br.options['controller']} over the {args.bus} bus: "
              f"{m['end_reason']} at "
              f"t = {m['t_end']:.3f} s, V_end = {m['V_end']:.3f} m/s, "
              f"t95 = {num(m['t95'], '.3f', 's')}; "
              "Bench_Sensors "
              f"sent {f['Bench_Sensors']['sent']} lost {f['Bench_Sensors']['lost']}, ECU_Torque "
              "received "
              f"{f['ECU_Torque']['received']} lost {f['ECU_Torque']['lost']}; latency "
              f"{lat['min']}..{lat['max']} "
              f"periods (mean {num(lat['mean'], '.2f')})")
    return 0


def _cmd_bus_report(args: argparse.Namespace) -> int:
    from ..bus.report import collect, write_report

    print(f"wrote {write_report(collect(args.t_end), args.out)}")
    return 0


def register(subparsers: Any) -> None:
    """Add ``--bus`` and its options to the ``hil`` subcommand (registered before, by
    ``cli.hil``).

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``her-cosim`` parser's subparsers (:func:`her_cosim.cli.build_parser`).
    """
    from ..names import BUS_TIMEOUT as DEFAULT_TIMEOUT
    from .options import Number, OutDir, excludes, needs

    p = subparsers.choices["hil"]
    p.add_argument("--bus", choices=("can", "float"), default=None,
                   help="run the controller in a separate ECU process that exchanges the her.dbc "
                        "CAN FD frames "
                        "with the bench over 127.0.0.1 (float: the same frames with unquantised "
                        "doubles)")
    p.add_argument("--latency", type=Number(int, lo=0), default=0, metavar="N",
                   help="--bus: periods from a sensor frame to the command acting on the plant "
                        "(default 0)")
    p.add_argument("--loss", type=Number(float, lo=0, hi=1, hi_open=True), default=0.0, metavar="P",
                   help="--bus: probability that a frame is lost, each direction (default 0)")
    p.add_argument("--seed", type=Number(int, lo=0), default=0,
                   help="--bus: seed of the frame-loss draws (default 0)")
    p.add_argument("--bus-timeout", type=Number(int, lo=1), default=DEFAULT_TIMEOUT, metavar="N",
                   help="--bus: periods without a frame before zero torque (default "
                        f"{DEFAULT_TIMEOUT})")
    for option in ("--latency", "--loss", "--seed", "--bus-timeout"):
        needs(p, option, "--bus")
    for option in ("--realtime", "--write-config"):
        excludes(p, "--bus", option, "--bus runs unpaced in lock step; --realtime and "
                 "--write-config are for the native loop",
                 ("--bus", "can", option, *(("{folder}/b.cfg",) if option != "--realtime" else ())))
    native = p.get_default("func")

    def dispatch(args: argparse.Namespace) -> int:
        return _cmd_bus(args) if args.bus else native(args)

    p.set_defaults(func=dispatch)
    p = subparsers.add_parser("bus-report", help="the loopback-bus runs (latency, loss, CAN vs "
                              "float): reports/bus (make bus-report)")
    p.add_argument("--out", type=OutDir(), default=Path("reports/bus"),
                   help="report folder (default %(default)s)")
    p.add_argument("--t-end", type=Number(float, lo=0, lo_open=True), default=None,
                   help="shorten every run (s), for a quick look")
    p.set_defaults(func=_cmd_bus_report)
