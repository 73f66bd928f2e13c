"""``her-cosim list``, ``run`` and ``demo``: the built-in scenarios and single runs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, TextIO

from ..errors import HerError
from ..names import PLANT_VARIANT_NAMES
from .fmt import num

__all__ = ["register", "compare", "check_writable"]

#: What a run of a variable-step algorithm adds to ``run --json`` (her_cosim.algorithms.driver).
ALGORITHM_STATS = ("algorithm", "plant_steps", "rejected", "controller_calls", "at_h_min",
                   "h_min_used", "h_max_used", "iterations", "iterations_max", "iterations_mean",
                   "unconverged")


def _cmd_list(args: argparse.Namespace) -> int:
    from ..scenarios import BUILTIN

    print(f"{'id':<11} {'Vd [m/s]':>8} {'x0 [m]':>7} {'t_end [s]':>9}  description")
    for s in BUILTIN.values():
        print(f"{s.id:<11} {s.Vd:8g} {s.x0:7g} {s.t_end:9g}  {s.description}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:

    from ..fmu import fmu_path
    from ..metrics import metrics
    from ..scenarios import get_scenario
    from ..simulate import apply_sets, simulate

    options = {k: v for k, v in (("coupling", args.coupling),
                                 ("controller_period", args.controller_period),
                                 ("delay", args.delay), ("algorithm", args.algorithm),
                                 ("tolerance", args.tolerance), ("h_min", args.h_min),
                                 ("h_max", args.h_max), ("order", args.order),
                                 ("plant_variant", args.plant)) if v is not None}
    if str(args.scenario).endswith(".ssp"):
        from .cosim_export import load_ssp_for_run

        scenario, run_ssp_file = load_ssp_for_run(args)
    else:
        scenario = apply_sets(get_scenario(args.scenario), args.set or [])
        run_ssp_file = None
    if options:
        scenario = scenario.with_overrides(**options)
    if args.out is not None:  # fail before the run, not after it
        check_writable(args.out)
    pacer = None
    if args.realtime:
        from ..realtime import Pacer

        pacer = Pacer(spin_s=args.spin_us * 1e-6)
    if run_ssp_file is not None:  # the archive's FMUs in our master (her_cosim.ssp.run_ssp)
        res = run_ssp_file(**options)
        if args.out is not None:
            res.to_csv(args.out)
    else:  # --out: the rows are streamed to the file in chunks as the run goes
        fmu = fmu_path(fmi=args.fmi) if args.fmi != 2 else None
        res = simulate(scenario, args.controller, fmu=fmu, pacer=pacer, diagnostics=args.diag,
                       out=args.out, keep=not args.no_keep)
    if args.no_keep:
        return _report_unkept(res, scenario, args, pacer)
    m = metrics(res, scenario.Vd)
    m.update({k: res.meta[k] for k in ALGORITHM_STATS if k in res.meta})
    tail = (f"V_end = {num(m['V_end'], '.3f', 'm/s')}, t95 = {num(m['t95'], '.3f', 's')}, "
            f"P_ss = {num(m['P_ss'], '.1f', 'W')}, ratio_max = {num(m['ratio_max'], '.3f')}, "
            f"N2_min = {num(m['N2_min'], '.1f', 'N')}")
    return _report(m, tail, scenario, args, pacer)


def _report_unkept(res: Any, scenario: Any, args: argparse.Namespace, pacer: Any) -> int:
    """The summary of a run whose rows were not kept in memory (``--no-keep``): its end, from the
    last row; the metrics need every row, so they are computed from the file afterwards, not
    here."""
    last = res.data[-1] if len(res.data) else None
    m = {"end_reason": res.end_reason, "t_end": float(last["time"]) if last is not None else 0.0,
         "x_end": float(last["x"]) if last is not None else None, "steps": res.steps,
         "wall_s": res.wall_s, "out": str(args.out) if args.out is not None else None}
    return _report(m, f"{res.steps} steps in {res.wall_s:.3f} s (rows not kept in memory)",
                   scenario, args, pacer)


def _report(m: dict[str, Any], tail: str, scenario: Any, args: argparse.Namespace,
            pacer: Any) -> int:
    """Print a run's summary: ``m`` (with the pacer's report) as JSON with ``--json``, else one line
    (its end, then ``tail``), the pacer's summary and the file written."""
    import json

    if pacer is not None:
        m["realtime"] = pacer.report().as_dict()
    if args.json:
        print(json.dumps(m))
    else:
        print(f"{scenario.id} / {args.controller or scenario.controller}: {m['end_reason']} at "
              f"t = {m['t_end']:.3f} s, x = {num(m['x_end'], '.3f', 'm')}, " + tail)
        if pacer is not None:
            print(pacer.report().summary())
        if args.out is not None:
            print(f"wrote {args.out}")
    return 0


def check_writable(path: Path) -> None:
    """Fail before a run, not after it, when ``path`` cannot be written.

    Parameters
    ----------
    path : Path
        The output file (created empty when missing).

    Raises
    ------
    HerError
        Its folder does not exist or the file cannot be opened for writing.
    """
    parent = path.resolve().parent
    if not parent.is_dir():
        raise HerError(f"cannot write {str(path)!r}: folder {str(parent)!r} does not exist")
    try:
        with path.open("a"):
            pass
    except OSError as exc:
        raise HerError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None


def compare(out: TextIO | None = None) -> list[dict]:
    """Run every built-in scenario with DRTC and TVC and print one comparison table.

    Parameters
    ----------
    out : text stream, optional
        Where to print (default: stdout).

    Returns
    -------
    list of dict
        The metrics of each run (:func:`her_cosim.metrics.metrics`) plus ``scenario`` and
        ``controller``.
    """
    from ..metrics import metrics
    from ..scenarios import BUILTIN
    from ..simulate import simulate

    out = out or sys.stdout
    cols = [("t95", "t95 [s]", "8.3f"), ("V_end", "V_end", "6.3f"),
            ("V_rms_err", "Vrms_err", "8.3f"),
            ("P_mean", "P_mean [W]", "10.1f"), ("P_peak", "P_peak [W]", "10.1f"),
            ("ratio_max", "ratio_max", "9.3f"), ("N1_min", "N1_min [N]", "10.1f"),
            ("N2_min", "N2_min [N]", "10.1f"), ("slip_fraction", "slip", "5.3f"),
            ("end_reason", "end", "8s")]

    def width(head: str, fmt: str) -> int:
        return len(head) if fmt.endswith("s") else int(fmt.split(".")[0])

    print(f"{'scenario':<11} {'ctrl':<5} " + " ".join(f"{h:>{width(h, f)}}" for _, h, f in cols),
          file=out)
    rows = []
    for s in BUILTIN.values():
        for c in ("drtc", "tvc"):
            m = metrics(simulate(s, c), s.Vd)
            m.update(scenario=s.id, controller=c)
            rows.append(m)
            cells = []
            for key, head, fmt in cols:
                v = m[key]
                w = width(head, fmt)
                cells.append(f"{'-':>{w}}" if v is None else format(v, fmt).rjust(w))
            print(f"{s.id:<11} {c:<5} " + " ".join(cells), file=out)
    return rows


def _cmd_demo(args: argparse.Namespace) -> int:
    compare()
    return 0


def register(subparsers: Any) -> None:
    """Add ``demo``, ``list`` and ``run`` to the CLI's subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``her-cosim`` parser's subparsers (:func:`her_cosim.cli.build_parser`).
    """
    from ..names import ALGORITHM_NAMES, RUNNABLE_CONTROLLERS, SPIN_US
    from .options import NameValue, Number, OutFile, ScenarioRef, check, needs

    p = subparsers.add_parser("demo",
                              help="every built-in scenario with DRTC and TVC: a comparison table")
    p.set_defaults(func=_cmd_demo)
    p = subparsers.add_parser("list", help="the built-in scenarios")
    p.set_defaults(func=_cmd_list)
    p = subparsers.add_parser("run", help="run one scenario with one controller")
    p.add_argument("scenario", type=ScenarioRef(ssp=True),
                   help="built-in id (see 'list'), a TOML file or an SSP archive (.ssp)")
    p.add_argument("--controller", choices=RUNNABLE_CONTROLLERS, default=None,
                   help="controller (default: the scenario's, drtc for built-ins); drtc-native and "
                        "tvc-native "
                        "are the C++ laws of fmu/control through HERControl.fmu")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="drive the FMI 2.0 plant FMU (build/fmu/HER.fmu, default) or the FMI 3.0 "
                        "one (build/fmu/fmi3/HER.fmu, $HER_FMU3); the results are the same")
    p.add_argument("--out", type=OutFile(), default=None,
                   help="stream every recorded signal to this file as the run goes: CSV, or "
                        "Parquet "
                        "for a .parquet name (needs pyarrow)")
    p.add_argument("--no-keep", action="store_true",
                   help="do not keep the rows in memory (flat memory for long runs, with --out): "
                        "prints "
                        "the end of the run, not the metrics")
    p.add_argument("--diag", action=argparse.BooleanOptionalAction, default=True,
                   help="record the controller diagnostics (ctrl.* columns; default: yes)")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.add_argument("--realtime", action="store_true",
                   help="pace the master to the wall clock and report step-start jitter (p50, p99, "
                        "max), overruns and the achieved real-time factor")
    p.add_argument("--spin-us", type=Number(float, lo=0, hi=1e6), default=SPIN_US, metavar="US",
                   help="with --realtime: spin the last US microseconds before each step instead "
                        "of sleeping (default %(default)g, as hil --realtime)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", type=NameValue(),
                   help="override: Vd, t_end, h, x0, plant.NAME (FMU parameter), control.NAME "
                        "(controller); repeatable")
    p.add_argument("--coupling", choices=("gauss-seidel", "jacobi"), default=None,
                   help="master coupling: gauss-seidel applies the command from y(t_k) from t_k, "
                        "jacobi from t_k+1 (default: the scenario's, gauss-seidel)")
    p.add_argument("--controller-period", type=Number(float, lo=0, lo_open=True), default=None,
                   metavar="SECONDS",
                   help="call the controller every SECONDS (a multiple of h) and hold its command "
                        "(default: h)")
    p.add_argument("--delay", type=Number(int, lo=0), default=None, metavar="N",
                   help="actuation delay in master steps: the command reaches the plant N h later "
                        "(default 0)")
    p.add_argument("--plant", choices=PLANT_VARIANT_NAMES, default=None,
                   help="plant variant (docs/model.md): paper (massless wheels, ideal motors), "
                        "inertial (wheel spin, ideal motors), extended (wheel spin, DC drives); "
                        "default: the scenario's, paper")
    p.add_argument("--algorithm", choices=ALGORITHM_NAMES, default=None,
                   help="master algorithm (default: the scenario's, fixed): adaptive steps with "
                        "rollback (adaptive-doubling, adaptive-energy), torque extrapolation, "
                        "iterative coupling (docs/master-algorithms.md)")
    p.add_argument("--tolerance", type=Number(float, lo=0, lo_open=True), default=None,
                   help="the algorithm's tolerance (adaptive-doubling: relative state error, "
                        "default 1e-4; adaptive-energy: relative energy residual, 1e-2; "
                        "iterative: torque change in N.m, 1e-6)")
    p.add_argument("--h-min", type=Number(float, lo=0, lo_open=True), default=None,
                   metavar="SECONDS",
                   help="smallest adaptive step (default h/10)")
    p.add_argument("--h-max", type=Number(float, lo=0, lo_open=True), default=None,
                   metavar="SECONDS",
                   help="largest adaptive step (default 10 h; at most the controller period)")
    p.add_argument("--order", type=Number(int, lo=0, hi=3), default=None,
                   help="degree of the torque extrapolation (extrapolated, 0..3, default 1)")

    def not_for_ssp(args: argparse.Namespace) -> str | None:
        if not str(args.scenario).endswith(".ssp"):
            return None
        given = [flag for flag, on in (("--set", args.set), ("--realtime", args.realtime),
                                       ("--fmi 3", args.fmi == 3), ("--no-keep", args.no_keep),
                                       ("--no-diag", not args.diag)) if on]
        if given:
            return (f"{given[0]} does not apply to an SSP archive (it runs the archive's FMUs as "
                    "exported: edit the scenario and export it again)")
        return None

    needs(p, "--spin-us", "--realtime")
    check(p, ("--set", "--realtime", "--fmi", "--no-keep", "--diag"), not_for_ssp,
          ("{folder}/x.ssp", "--no-keep"))
    p.set_defaults(func=_cmd_run)
