"""``her-cosim hil``: a scenario on the native bench loop ``build/hil/her-hil`` (docs/hil.md)."""

from __future__ import annotations

import argparse
import json
from typing import Any

from .fmt import num

__all__ = ["register"]


def _cmd_hil(args: argparse.Namespace) -> int:
    from ..native import hil_path, run_hil, write_bundle
    from ..scenarios import get_scenario
    from ..simulate import apply_sets
    from .runs import check_writable

    scenario = apply_sets(get_scenario(args.scenario), args.set or [])
    if args.write_config is not None:
        cfg = write_bundle(
            args.write_config,
            scenario,
            args.controller,
            realtime=args.realtime,
            out=args.out,
            spin_us=args.spin_us,
        )
        print(f"wrote {cfg} and {cfg.name}.fmus/ (run: {hil_path()} {cfg})")
        return 0
    if args.out is not None:
        check_writable(args.out)
    r = run_hil(
        scenario, args.controller, realtime=args.realtime, out=args.out, spin_us=args.spin_us
    )
    d = r.as_dict()
    if args.json:
        print(json.dumps(d))
        return 0
    m, t = r.metrics, r.report["timing"]
    print(
        f"{scenario.id} / {args.controller} on her-hil: {m['end_reason']} at t = {m['t_end']:.3f} "
        "s, "
        f"x = {m['x_end']:.3f} m, V_end = {m['V_end']:.3f} m/s, "
        f"P_ss = {num(m['P_ss'], '.1f', 'W')}, "
        f"N2_min = {m['N2_min']:.1f} N"
    )
    line = (
        f"{m['steps']} steps of {t['h_s'] * 1e3:g} ms: execution p50 {t['exec_p50_us']:.2f} us, "
        f"p99 {t['exec_p99_us']:.2f} us, p99.9 {t['exec_p999_us']:.2f} us, max "
        f"{t['exec_max_us']:.1f} us"
    )
    if t["paced"]:
        line += (
            f"; step-start jitter p50 {t['jitter_p50_us']:.1f} us, p99 {t['jitter_p99_us']:.1f} "
            "us, "
            f"p99.9 {t['jitter_p999_us']:.1f} us, max {t['jitter_max_us']:.1f} us; overruns "
            f"{t['overruns']}"
        )
    print(line)
    print(
        f"real-time factor {d['real_time_factor']:.1f} (wall), "
        f"{r.report['real_time_factor_cpu']:.1f} (CPU time)"
    )
    if args.out is not None:
        print(f"wrote {args.out}")
    return 0


def _cmd_equality(args: argparse.Namespace) -> int:
    from ..native.equality import print_tables

    return print_tables(args.scenarios or ())


def register(subparsers: Any) -> None:
    """Add ``hil`` and ``native-equality`` to the CLI's subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``her-cosim`` parser's subparsers (:func:`her_cosim.cli.build_parser`).
    """
    from ..names import NATIVE_CONTROLLERS, SPIN_US
    from .options import NameValue, Number, OutFile, ScenarioRef, excludes, needs

    p = subparsers.add_parser(
        "hil",
        help="run a scenario on the native bench loop her-hil (C++ plant and "
        "controller FMUs through the FMI 2.0 C API, no Python per step)",
    )
    p.add_argument("scenario", type=ScenarioRef(), help="built-in id (see 'list') or a TOML file")
    p.add_argument(
        "--controller",
        choices=tuple(NATIVE_CONTROLLERS),
        default="drtc-native",
        help="the law of HERControl.fmu (default %(default)s)",
    )
    p.add_argument(
        "--realtime",
        action="store_true",
        help="pace every step start to the wall clock (clock_nanosleep on CLOCK_MONOTONIC, "
        "mlockall and SCHED_FIFO where permitted)",
    )
    p.add_argument(
        "--spin-us",
        type=Number(float, lo=0, hi=1e6),
        default=SPIN_US,
        metavar="US",
        help="with --realtime: spin the last US microseconds before each step instead of sleeping "
        "(default %(default)g, as run --realtime)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object: run's metrics, real_time_factor, timing, rt",
    )
    p.add_argument("--out", type=OutFile(), default=None,
                   help="write every recorded signal to this CSV")
    p.add_argument(
        "--set",
        action="append",
        type=NameValue(),
        metavar="NAME=VALUE",
        help="override: Vd, t_end, h, x0, plant.NAME, control.NAME (as for run); repeatable",
    )
    p.add_argument(
        "--write-config",
        type=OutFile(make_folder=True),
        default=None,
        metavar="FILE",
        help="do not run: write her-hil's configuration FILE and the extracted FMUs beside it "
        "(FILE.fmus/), a bundle her-hil runs on its own",
    )
    needs(p, "--spin-us", "--realtime")
    excludes(p, "--write-config", "--json", "--write-config writes the bundle and does not run",
             ("--write-config", "{folder}/b.cfg", "--json"))
    p.set_defaults(func=_cmd_hil)
    p = subparsers.add_parser(
        "native-equality",
        help="the C++ laws (HERControl.fmu, her-hil) against the Python "
        "classes: equality tables (markdown)",
    )
    p.add_argument("scenarios", nargs="*", type=ScenarioRef(files=False), metavar="SCENARIO",
                   help="built-in scenario ids (default: all)")
    p.set_defaults(func=_cmd_equality)
