"""``her-cosim export-fmu`` (DRTC.fmu / TVC.fmu) and ``export-ssp`` (the closed loop as SSP 1.0)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..errors import HerError

__all__ = ["register"]


def _control_sets(items: list[str]) -> tuple[dict[str, Any], float | None]:
    """``--set control.NAME=VALUE`` / ``Vd=VALUE`` items -> (parameter starts, Vd start)."""
    from ..simulate import parse_set

    control: dict[str, Any] = {}
    vd = None
    for item in items:
        name, value = parse_set(item)
        if name == "Vd" and isinstance(value, (int, float)) and not isinstance(value, bool):
            vd = float(value)
        elif name.startswith("control."):
            control[name[len("control.") :]] = value
        else:
            raise HerError(
                f"--set {item!r}: export-fmu takes control.NAME=VALUE (a parameter) or Vd=VALUE"
            )
    return control, vd


def _cmd_export_fmu(args: argparse.Namespace) -> int:
    try:
        from ..controller_fmu import build_controller_fmu
    except ImportError as exc:
        raise HerError(f"export-fmu needs pythonfmu (pip install -e '.[cosim]'): {exc}") from None
    control, vd = _control_sets(args.set or [])
    path = build_controller_fmu(
        args.controller, args.out, control=control, vd=1.0 if vd is None else vd
    )
    print(path)
    return 0


def _cmd_export_ssp(args: argparse.Namespace) -> int:
    from ..names import NATIVE_CONTROLLERS
    from ..scenarios import get_scenario
    from ..simulate import apply_sets
    from ..ssp import export_ssp
    from ..ssp.starts import NO_STARTS

    scenario = apply_sets(get_scenario(args.scenario), args.set or [])
    print(export_ssp(scenario, args.out, controller=args.controller))
    if (args.controller or scenario.controller) in NATIVE_CONTROLLERS:
        print(f"her-cosim: notice: {args.out}: {NO_STARTS}", file=sys.stderr)
    return 0


def register(subparsers: Any) -> None:
    """Add ``export-fmu`` and ``export-ssp`` to the CLI's subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``her-cosim`` parser's subparsers (:func:`her_cosim.cli.build_parser`).
    """
    from .options import NameValue, OutDir, OutFile, ScenarioRef

    p = subparsers.add_parser(
        "export-fmu", help="build DRTC.fmu or TVC.fmu from controllers/ (pythonfmu)"
    )
    p.add_argument("controller", choices=("drtc", "tvc"), help="the controller class")
    p.add_argument("--out", type=OutDir(), default=Path("."),
                   help="output folder (default: the current folder)")
    p.add_argument(
        "--set",
        action="append",
        type=NameValue(names=("Vd",), prefixes=("control.",)),
        metavar="NAME=VALUE",
        help="start value of a parameter, control.NAME=VALUE (m, mu, sf, Kp, ..., DRTC's "
        "tie_break), or of the input Vd=VALUE (m/s); repeatable",
    )
    p.set_defaults(func=_cmd_export_fmu)
    from ..names import RUNNABLE_CONTROLLERS

    p = subparsers.add_parser(
        "export-ssp", help="write a scenario's closed loop (HER.fmu + controller FMU) as SSP 1.0"
    )
    p.add_argument("scenario", type=ScenarioRef(), help="built-in id (see 'list') or a TOML file")
    p.add_argument(
        "--controller",
        choices=RUNNABLE_CONTROLLERS,
        default=None,
        help="controller (default: the scenario's): DRTC.fmu, TVC.fmu, or HERControl.fmu for the "
        "-native ones",
    )
    p.add_argument("--out", type=OutFile((".ssp",)), required=True, help="the .ssp file to write")
    p.add_argument(
        "--set",
        action="append",
        type=NameValue(),
        metavar="NAME=VALUE",
        help="scenario override as for 'run' (Vd, t_end, h, x0, plant.NAME, control.NAME)",
    )
    p.set_defaults(func=_cmd_export_ssp)


def load_ssp_for_run(args: argparse.Namespace) -> tuple[Any, Any]:
    """``run FILE.ssp``: the SSP's scenario (for the metrics) and ``run(**master options)``,
    which returns the RunResult.

    Parameters
    ----------
    args : argparse.Namespace
        The ``run`` arguments (``scenario`` is the .ssp path).

    Returns
    -------
    scenario : Scenario
        The SSP's scenario.
    run : callable
        ``run(**master options) -> RunResult``; it closes the SSP.

    Raises
    ------
    HerError
        ``--controller`` other than the SSP's law (the options that do not apply to an SSP are
        refused while parsing: ``run``'s rules).
    """
    from ..ssp import load_ssp, run_ssp

    system = load_ssp(args.scenario)
    if args.controller is not None and args.controller != system.law:
        system.close()
        raise HerError(
            f"run {args.scenario}: the SSP's controller is {system.law}, not {args.controller}"
        )
    scenario = system.scenario()

    def run(**options: Any) -> Any:
        try:
            return run_ssp(system, **options)
        finally:
            system.close()

    return scenario, run
