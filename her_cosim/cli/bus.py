"""``her-cosim hil SCENARIO --bus can``: the controller in an ECU process behind the CAN FD bus.

Adds ``--bus`` and its options to the ``hil`` subcommand when another module registered it (the native
bench loop), or registers ``hil`` for the bus runs alone.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

__all__ = ["register"]


def _cmd_bus(args: argparse.Namespace) -> int:
    from ..bus import run_bus
    from ..errors import HerError
    from ..metrics import metrics
    from ..scenarios import get_scenario
    from ..simulate import apply_sets

    controller = getattr(args, "controller", None)
    if controller is not None and controller not in ("drtc", "tvc"):
        raise HerError(f"--bus: the ECU runs the Python laws: use --controller drtc or tvc, not {controller}")
    scenario = apply_sets(get_scenario(args.scenario), getattr(args, "set", None) or [])
    out = getattr(args, "out", None)
    if out is not None and not Path(out).resolve().parent.is_dir():
        raise HerError(f"cannot write {str(out)!r}: its folder does not exist")
    br = run_bus(scenario, controller, latency=args.latency, loss=args.loss, signals=args.bus, seed=args.seed,
                 timeout=args.bus_timeout)
    if out is not None:
        br.result.to_csv(out)
    m = metrics(br.result, scenario.Vd)
    m["bus"] = {**br.options, **br.stats.summary()}
    if getattr(args, "json", False):
        print(json.dumps(m))
    else:
        f = m["bus"]["frames"]
        lat = m["bus"]["latency_samples"]
        print(f"{scenario.id} / {br.options['controller']} over the {args.bus} bus: {m['end_reason']} at "
              f"t = {m['t_end']:.3f} s, V_end = {m['V_end']:.3f} m/s, t95 = {m['t95']}; Bench_Sensors "
              f"sent {f['Bench_Sensors']['sent']} lost {f['Bench_Sensors']['lost']}, ECU_Torque received "
              f"{f['ECU_Torque']['received']} lost {f['ECU_Torque']['lost']}; latency {lat['min']}..{lat['max']} "
              f"periods (mean {lat['mean']})")
    return 0


def _add(p: argparse.ArgumentParser, *names: str, **kw: Any) -> None:
    """Add an option unless the parser has it already (the native loop's ``--json``, ``--set`` ...)."""
    if not any(n in p._option_string_actions for n in names):
        p.add_argument(*names, **kw)


def _latency(text: str) -> int:
    n = int(text)
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, not {n}")
    return n


def _probability(text: str) -> float:
    p = float(text)
    if not 0.0 <= p < 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1), not {p}")
    return p


def register(subparsers: Any) -> None:
    """Add the bus options to ``hil`` (registering ``hil`` if no other module did)."""
    from ..bus.bench import DEFAULT_TIMEOUT

    p = subparsers.choices.get("hil")
    native = p is not None
    if p is None:
        p = subparsers.add_parser("hil", help="a bench run: the controller in an ECU process behind the bus")
        p.add_argument("scenario", help="built-in id (see 'list') or a TOML file")
    p.add_argument("--bus", choices=("can", "float"), default=None, required=not native,
                   help="run the controller in a separate ECU process that exchanges the her.dbc CAN FD frames "
                        "with the bench over 127.0.0.1 (float: the same frames with unquantised doubles)")
    p.add_argument("--latency", type=_latency, default=0, metavar="N",
                   help="--bus: periods from a sensor frame to the command acting on the plant (default 0)")
    p.add_argument("--loss", type=_probability, default=0.0, metavar="P",
                   help="--bus: probability that a frame is lost, each direction (default 0)")
    p.add_argument("--seed", type=int, default=0, help="--bus: seed of the frame-loss draws (default 0)")
    p.add_argument("--bus-timeout", type=int, default=DEFAULT_TIMEOUT, metavar="N",
                   help=f"--bus: periods without a frame before zero torque (default {DEFAULT_TIMEOUT})")
    _add(p, "--controller", choices=("drtc", "tvc"), default=None, help="the ECU's controller (default: the scenario's)")
    _add(p, "--json", action="store_true", help="print the metrics and the bus figures as one JSON object")
    _add(p, "--out", type=Path, default=None, help="write every recorded signal to this CSV")
    _add(p, "--set", action="append", metavar="NAME=VALUE", help="override, as for 'run'; repeatable")
    if native:
        native_func = p.get_default("func")

        def dispatch(args: argparse.Namespace) -> int:
            return _cmd_bus(args) if args.bus else native_func(args)

        p.set_defaults(func=dispatch)
    else:
        p.set_defaults(func=_cmd_bus)
