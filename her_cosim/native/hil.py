"""The native bench loop ``build/hil/her-hil`` from Python: configuration, run, metrics.

:func:`run_hil` writes her-hil's ``KEY = VALUE`` configuration for a scenario (the extracted plant
and controller FMUs, h, t_end, the plant's parameters and terrain, the controller's model, law,
tie-break and Vd), runs the executable, and computes the ``her-cosim run`` metrics from the CSV it
writes (:func:`her_cosim.metrics.metrics`). her-hil itself never runs Python (docs/hil.md).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import fmpy
import numpy as np

from controllers.params import RobotModel

from ..errors import HerError
from ..fmu import default_fmu_file, fmu_path, unpack
from ..master import RunResult
from ..metrics import metrics
from ..names import SPIN_US
from ..scenarios import Scenario
from .controller import LAW_CLASSES, NATIVE_CONTROLLERS, built_file, control_fmu_path

__all__ = ["HilResult", "hil_config", "hil_path", "hil_result", "run_hil", "write_bundle"]


def hil_path() -> Path:
    """The bench loop: ``build/hil/her-hil`` (or ``$HER_HIL``), built when missing or stale.

    Returns
    -------
    Path
        The her-hil executable; :func:`~her_cosim.native.controller.built_file` raises
        ``FMUBuildError`` when it is missing and cannot be built, or ``$HER_HIL`` names no file.
    """
    return built_file("HER_HIL", default_fmu_file().parent.parent / "hil" / "her-hil")


@dataclass
class HilResult:
    """One her-hil run.

    Attributes
    ----------
    metrics : dict
        The ``her-cosim run --json`` metrics computed from the recorded CSV; ``wall_s`` is her-hil's
        loop time.
    report : dict
        her-hil's JSON: ``end_reason``, ``t_end``, ``steps``, ``wall_s``, ``real_time_factor``,
        ``timing`` (``exec_*_us`` per-step execution time and, paced, ``jitter_*_us`` step-start
        lateness at p50, p99, p99.9, max and mean, ``overruns``) and ``rt`` (whether mlockall and
        SCHED_FIFO were granted).
    result : RunResult
        The recorded signals (the columns of ``her-cosim run --out``).
    notices : list of str
        her-hil's one-line notices (e.g. SCHED_FIFO not permitted).
    """

    metrics: dict[str, Any]
    report: dict[str, Any]
    result: RunResult
    notices: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        """The JSON object of ``her-cosim hil --json``.

        Returns
        -------
        dict
            The metrics, then ``real_time_factor``, ``timing`` and ``rt``.
        """
        return {
            **self.metrics,
            "real_time_factor": self.report["real_time_factor"],
            "timing": self.report["timing"],
            "rt": self.report["rt"],
        }


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if "\n" in text or "#" in text:
        raise HerError(f"her-hil configuration values cannot hold '#' or a newline: {text!r}")
    return text


def hil_config(
    scenario: Scenario,
    controller: str = "drtc-native",
    *,
    realtime: bool = False,
    out: Path | str | None = None,
    spin_us: float = SPIN_US,
    plant_dir: Path | None = None,
    control_dir: Path | None = None,
    diag: bool = True,
    record: Sequence[str] | None = None,
    timing: bool = True,
) -> str:
    """her-hil's configuration text for ``scenario`` with the native ``controller``.

    Parameters
    ----------
    scenario, controller, realtime, out, spin_us
        As :func:`run_hil`.
    plant_dir, control_dir : Path, optional
        Extracted FMU folders (default: this process's extraction of ``build/fmu/HER.fmu`` and
        ``HERControl.fmu``, removed when the process exits).
    diag : bool
        Record the ``ctrl.*`` columns (the metrics need none).
    record : sequence of str, optional
        The plant outputs to record (default: every one; ``time``, ``T1`` and ``T2`` always are),
        e.g. :data:`her_cosim.metrics.SIGNALS` for the metrics.
    timing : bool
        Measure the per-step execution times (False: ``exec_*`` are None).

    Returns
    -------
    str
        ``KEY = VALUE`` lines.

    Raises
    ------
    HerError
        A controller other than ``drtc-native``/``tvc-native``, or master options her-hil does not
        have (her-hil couples Gauss-Seidel at every step, like ``run`` by default).
    """
    if controller not in NATIVE_CONTROLLERS:
        raise HerError(
            f"her-hil runs the native laws only: --controller must be one of "
            f"{', '.join(NATIVE_CONTROLLERS)}, not {controller!r}"
        )
    extra = {
        k: v
        for k, v in getattr(scenario, "master_options", {}).items()
        if v not in (None, 0, "gauss-seidel")
    }
    if extra:
        raise HerError(
            f"her-hil couples Gauss-Seidel at every step; scenario options {', '.join(extra)} are "
            f"for 'her-cosim run'"
        )
    law = NATIVE_CONTROLLERS[controller]
    control = dict(scenario.control)
    tie_break = control.pop("tie_break", "utilisation")
    try:
        model = RobotModel(**control)
    except (TypeError, ValueError) as exc:
        raise HerError(f"bad controller parameter for {controller}: {exc}") from None
    plant_dir = plant_dir or unpack(fmu_path()).directory
    ctrl_dir = control_dir or unpack(control_fmu_path()).directory
    lines = [
        f"# her-hil configuration for scenario {scenario.id} with {controller}",
        f"plant = {plant_dir}",
        f"controller = {ctrl_dir}",
        f"h = {scenario.h!r}",
        f"t_end = {scenario.t_end!r}",
        f"realtime = {1 if realtime else 0}",
        f"spin_us = {spin_us!r}",
        f"diag = {','.join(LAW_CLASSES[law].diag_names) if diag else ''}",
    ]
    if record is not None:
        always = ("time", "T1", "T2")
        lines.append(f"record = {','.join(_text(n) for n in record if n not in always)}")
    if not timing:
        lines.append("timing = 0")
    if out is not None:
        lines.append(f"out = {Path(out).resolve()}")
    lines += [f"plant.{k} = {_text(v)}" for k, v in scenario.fmu_parameters().items()]
    lines += [
        f"controller.{f.name} = {getattr(model, f.name)!r}" for f in dataclasses.fields(RobotModel)
    ]
    lines += [
        f"controller.law = {law}",
        f"controller.tie_break = {_text(tie_break)}",
        f"controller.Vd = {float(scenario.Vd)!r}",
    ]
    return "\n".join(lines) + "\n"


def write_bundle(
    config: Path | str,
    scenario: Scenario,
    controller: str = "drtc-native",
    *,
    realtime: bool = False,
    out: Path | str | None = None,
    spin_us: float = SPIN_US,
) -> Path:
    """Write her-hil's configuration ``config`` and the extracted FMUs in ``<config>.fmus/``.

    The bundle runs without Python: ``her-hil CONFIG`` (or on a bench target with its own build of
    the binaries, given as ``plant_binary=`` and ``controller_binary=``).

    Parameters
    ----------
    config : path
        The configuration file to write (its folder is made when missing).
    scenario, controller, realtime, out, spin_us
        As :func:`run_hil`.

    Returns
    -------
    Path
        The configuration file.

    Raises
    ------
    HerError
        The folder cannot be made, or :func:`hil_config` refuses the scenario or controller.
    """
    config = Path(config).resolve()
    try:  # a bundle is a folder's worth of files: its folder is made, as a report's is
        config.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HerError(f"cannot write {str(config)!r}: {exc.strerror or exc}") from None
    fmus = config.with_name(config.name + ".fmus")
    dirs = {}
    for name, fmu in (("HER", fmu_path()), ("HERControl", control_fmu_path())):
        target = fmus / name
        if target.exists():
            shutil.rmtree(target)
        fmpy.extract(str(fmu), str(target))
        dirs[name] = target
    text = hil_config(
        scenario,
        controller,
        realtime=realtime,
        out=out,
        spin_us=spin_us,
        plant_dir=dirs["HER"],
        control_dir=dirs["HERControl"],
    )
    config.write_text(text, encoding="utf-8")
    return config


def run_hil(
    scenario: Scenario,
    controller: str = "drtc-native",
    *,
    realtime: bool = False,
    out: Path | str | None = None,
    spin_us: float = SPIN_US,
    timeout: float | None = None,
    fmu: Path | None = None,
) -> HilResult:
    """Run ``scenario`` on the native bench loop and return its metrics and timing.

    Parameters
    ----------
    scenario : Scenario
        The run (plant parameters, terrain, controller model, Vd, h, t_end).
    controller : {"drtc-native", "tvc-native"}
        The law of HERControl.fmu.
    realtime : bool
        Pace each step to the wall clock (``clock_nanosleep`` on CLOCK_MONOTONIC), with mlockall and
        SCHED_FIFO where permitted.
    out : path, optional
        Keep the recorded CSV here (otherwise a temporary file).
    spin_us : float
        Paced: spin the last ``spin_us`` microseconds before each due time instead of sleeping
        (default :data:`her_cosim.names.SPIN_US`, as ``run --realtime``'s Pacer).
    timeout : float, optional
        Seconds before her-hil is stopped.
    fmu : path, optional
        The plant FMU (default :func:`her_cosim.fmu.fmu_path`).

    Returns
    -------
    HilResult
        Metrics, her-hil's report (timing, real-time factor) and the recorded signals.

    Raises
    ------
    HerError
        her-hil failed; the message is its one error line.
    """
    exe = hil_path()
    with tempfile.TemporaryDirectory(prefix="her-hil-") as tmp:
        npy = Path(tmp) / "run.npy"  # read back without parsing text; out= adds the CSV
        cfg = Path(tmp) / "run.cfg"
        plant_dir = unpack(fmu).directory if fmu is not None else None
        cfg.write_text(
            hil_config(
                scenario,
                controller,
                realtime=realtime,
                out=out,
                spin_us=spin_us,
                plant_dir=plant_dir,
            )
            + f"out_npy = {npy}\n",
            encoding="utf-8",
        )
        try:
            proc = subprocess.run(
                [str(exe), str(cfg)], capture_output=True, text=True, timeout=timeout
            )
        except subprocess.TimeoutExpired:
            raise HerError(f"her-hil did not finish within {timeout} s") from None
        lines = proc.stderr.strip().splitlines()
        notices = [
            ln.removeprefix("her-hil: notice: ")
            for ln in lines
            if ln.startswith("her-hil: notice: ")
        ]
        if proc.returncode != 0:
            errors = (
                [ln for ln in lines if ln.startswith("her-hil: error: ")]
                or lines[-1:]
                or ["(no message)"]
            )
            raise HerError(f"{errors[0]} (exit status {proc.returncode})")
        try:
            report = json.loads(proc.stdout)
        except json.JSONDecodeError:
            raise HerError(f"her-hil printed no JSON report: {proc.stdout[:200]!r}") from None
        table = np.load(npy)
    if report["timing"]["paced"]:  # what run --realtime's report says too
        report["timing"]["spin_us"] = float(spin_us)
    for line in notices:
        print(f"her-hil: notice: {line}", file=sys.stderr)
    return hil_result(report, table, scenario, controller, notices)


def hil_result(
    report: dict[str, Any],
    table: np.ndarray,
    scenario: Scenario,
    controller: str,
    notices: list[str] | None = None,
) -> HilResult:
    """A :class:`HilResult` from her-hil's JSON ``report`` and its ``out_npy`` ``table``.

    Parameters
    ----------
    report : dict
        her-hil's JSON report (with ``columns``).
    table : numpy.ndarray
        The recorded rows x columns (float64).
    scenario : Scenario
        The run's scenario (Vd for the metrics, ids for ``meta``).
    controller : str
        ``drtc-native`` or ``tvc-native``.
    notices : list of str, optional
        her-hil's notices.

    Returns
    -------
    HilResult
    """
    names = report["columns"]
    dtype = [(n, table.dtype) for n in names]
    if len(table):  # the rows as records, without a copy (the .npy is C-ordered rows x columns)
        data = np.ascontiguousarray(table).view(dtype).reshape(len(table))
    else:
        data = np.zeros(0, dtype)
    res = RunResult(data=data, end_reason=report["end_reason"])
    res.steps = int(report["steps"])
    res.wall_s = float(report["wall_s"])
    res.meta = {
        "scenario": scenario.id,
        "controller": controller,
        "Vd": scenario.Vd,
        "h": scenario.h,
        "t_end": scenario.t_end,
        "loop": "her-hil",
    }
    return HilResult(metrics(res, scenario.Vd), report, res, list(notices or []))
