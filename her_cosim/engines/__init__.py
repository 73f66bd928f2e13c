"""The closed loop of an SSP in several co-simulation masters, behind one "run this system" call.

>>> res = run_system("build/ssp/rough_drtc.ssp", "libcosim", t_end=1.0)   # doctest: +SKIP

Each engine is an adapter module (``her``, ``libcosim``, ``fmpy_ssp``, ``ecos``, ``container``) with
``simulate(system, coupling, n_steps) -> RunResult``; :data:`ENGINES` declares each one's couplings
and package. Every engine runs in a child process (:mod:`.worker`), so a crash in one of them (a C++
``std::terminate``, a ``free()`` abort, a segfault in a Python FMU's host) is reported as one line
instead of ending ours. Every engine returns the same columns as ``her-cosim run --out``
(:mod:`.base`).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from ..master import RunResult
from ..names import ENGINE_TABLE
from .base import Engine, package_version
from .system import EngineError, System, load_system

__all__ = [
    "ENGINES",
    "Engine",
    "EngineError",
    "System",
    "get_engine",
    "load_system",
    "package_version",
    "run_system",
    "simulate_system",
]

#: The engines, by ``--engine`` name.
ENGINES: dict[str, Engine] = {row[0]: Engine(*row) for row in ENGINE_TABLE}


def get_engine(name: str) -> Engine:
    """The engine called ``name``.

    Parameters
    ----------
    name : str
        A key of :data:`ENGINES`.

    Returns
    -------
    Engine

    Raises
    ------
    EngineError
        An unknown name (the message lists the known ones).
    """
    try:
        return ENGINES[name]
    except KeyError:
        raise EngineError(f"unknown engine {name!r}: use one of {', '.join(ENGINES)}") from None


def simulate_system(
    eng: Engine, system: System, coupling: str | None, t_end: float | None
) -> RunResult:
    """Run a loaded ``system`` in this process with ``eng``'s adapter (what the worker does).

    Parameters
    ----------
    eng : Engine
        The engine.
    system : System
        The closed loop read from the SSP.
    coupling : {"gauss-seidel", "jacobi"} or None
        None: for ``her`` the SSP's her-cosim annotation, else the engine's own.
    t_end : float or None
        Stop time (s); None: the SSP's stop time.

    Returns
    -------
    RunResult
        The run; ``meta["Vd"]`` is the desired speed (m/s).

    Raises
    ------
    EngineError
        A coupling the engine lacks, her-cosim master options (delay, controller period) for an
        engine other than ``her``, a bad ``t_end`` or a failing engine.
    """
    default = system.master.get("coupling") if eng.name == "her" else None
    coupling = eng.check_coupling(coupling or default)
    if eng.name != "her":
        extra = {
            k: v for k, v in system.master.items() if k in ("delay", "controller_period") and v
        }
        if extra:
            raise EngineError(
                f"{system.ssp}: engine {eng.name!r} cannot apply the SSP's her-cosim master "
                "options "
                ""
                f"{', '.join(f'{k}={v!r}' for k, v in extra.items())} (only engine 'her' can)"
            )
    res = eng.adapter().simulate(system, coupling, system.n_steps(t_end))
    res.meta["Vd"] = system.Vd
    return res


def run_system(
    ssp: str | Path,
    engine: str = "her",
    *,
    coupling: str | None = None,
    t_end: float | None = None,
    out: str | Path | None = None,
) -> RunResult:
    """Run the closed loop of ``ssp`` in ``engine`` from t = 0 to ``t_end``.

    Parameters
    ----------
    ssp : path
        A zipped SSP with components ``plant`` and ``controller`` (``her-cosim export-ssp``).
    engine : str
        A name in :data:`ENGINES`.
    coupling : {"gauss-seidel", "jacobi"}, optional
        Default: for ``her`` the SSP's her-cosim annotation, else the engine's own (the first it
        declares); refused if the engine does not implement it.
    t_end : float, optional
        Stop time (s); default the SSP's DefaultExperiment stopTime.
    out : path, optional
        Also write the result as CSV (:meth:`RunResult.to_csv`).

    Returns
    -------
    RunResult
        Rows at ``t_k = k h``, columns as ``her-cosim run --out``; ``meta`` has the engine, its
        version, the coupling, the SSP and ``Vd`` (m/s, for :func:`her_cosim.metrics.metrics`).

    Raises
    ------
    EngineError
        Unknown engine or coupling, an SSP the engine cannot run, a failing or crashed engine.
    """
    eng = get_engine(engine)
    if coupling is not None:
        eng.check_coupling(coupling)
    ssp = Path(ssp)
    if not ssp.is_file():
        raise EngineError(f"no such SSP file: {str(ssp)!r}")
    if eng.isolated:
        from .worker import run_isolated

        res = run_isolated(eng, ssp, coupling, t_end)
    else:
        with tempfile.TemporaryDirectory(prefix="her-ssp-") as tmp:
            res = simulate_system(eng, load_system(ssp, tmp), coupling, t_end)
    res.meta.update(engine=eng.name, version=eng.version(), ssp=str(ssp))
    if out is not None:
        res.to_csv(out)
    return res
