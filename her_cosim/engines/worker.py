"""One engine run in a child process: ``python -m her_cosim.engines.worker ENGINE SSP OUT.npz``.

The parent (:func:`run_isolated`) reads the result from ``OUT.npz``; an error in the child is its
last stderr line, a crash (signal, abort) is reported with the signal's name. Either way our
process goes on.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..errors import HerError
from ..master import RunResult
from .base import Engine
from .system import EngineError, load_system

__all__ = ["check_child", "run_isolated"]

#: Longest an engine may run (s) before it is killed: a hung native engine must not hang us.
TIMEOUT_S = 1800.0


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def check_child(engine: str, ssp: Path, proc: subprocess.CompletedProcess) -> None:
    """Check a worker child's exit.

    Parameters
    ----------
    engine : str
        The engine's name (for the message).
    ssp : Path
        The SSP it ran.
    proc : subprocess.CompletedProcess
        The finished child, with its captured output.

    Raises
    ------
    EngineError
        A non-zero exit: the child's own error line, or the signal that killed it (SIGSEGV,
        SIGABRT...) with its last output line.
    """
    if proc.returncode == 0:
        return
    detail = _last_line(proc.stderr or "") or _last_line(proc.stdout or "")
    if proc.returncode < 0:
        name = signal.Signals(-proc.returncode).name
        raise EngineError(
            f"engine {engine} crashed ({name}) running {ssp}" + (f": {detail}" if detail else "")
        )
    raise EngineError(
        detail.removeprefix("her-cosim: error: ")
        or f"engine {engine} failed on {ssp} (exit status {proc.returncode})"
    )


def run_isolated(engine: Engine, ssp: Path, coupling: str | None, t_end: float | None) -> RunResult:
    """Run ``engine`` on ``ssp`` in a child Python process and return its result.

    Parameters
    ----------
    engine : Engine
        The engine.
    ssp : Path
        The SSP.
    coupling : {"gauss-seidel", "jacobi"} or None
        None: the engine's default (see :func:`her_cosim.engines.simulate_system`).
    t_end : float or None
        Stop time (s); None: the SSP's.

    Returns
    -------
    RunResult

    Raises
    ------
    EngineError
        The child failed, crashed or did not finish within :data:`TIMEOUT_S`.
    """
    with tempfile.TemporaryDirectory(prefix=f"her-{engine.name}-") as tmp:
        out = Path(tmp) / "result.npz"
        cmd = [sys.executable, "-m", __name__, engine.name, str(ssp.resolve()), str(out)]
        if coupling is not None:
            cmd += ["--coupling", coupling]
        if t_end is not None:
            cmd += ["--t-end", repr(float(t_end))]
        try:
            proc = subprocess.run(
                cmd, capture_output=True, text=True, timeout=TIMEOUT_S, cwd=tmp, check=False
            )
        except subprocess.TimeoutExpired:
            raise EngineError(
                f"engine {engine.name} did not finish {ssp} within {TIMEOUT_S:g} s"
            ) from None
        check_child(engine.name, ssp, proc)
        with np.load(out, allow_pickle=False) as z:
            names = [str(n) for n in z["names"]]
            info = json.loads(str(z["info"]))
            data = z["data"]
    rec = (
        np.rec.fromarrays(data.T, names=names)
        if len(data)
        else np.zeros(0, [(n, "f8") for n in names])
    )
    return RunResult(
        data=np.asarray(rec),
        end_reason=info["end_reason"],
        steps=info["steps"],
        wall_s=info["wall_s"],
        meta=info["meta"],
    )


def main(argv: list[str] | None = None) -> int:
    """The child process: run one engine on one SSP and write the result to an ``.npz``.

    Parameters
    ----------
    argv : list of str, optional
        ``ENGINE SSP OUT [--coupling C] [--t-end T]`` (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 2 after printing ``her-cosim: error: ...`` on stderr.
    """
    from . import get_engine, simulate_system

    ap = argparse.ArgumentParser(prog="python -m her_cosim.engines.worker")
    ap.add_argument("engine")
    ap.add_argument("ssp", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--coupling", default=None)
    ap.add_argument("--t-end", type=float, default=None)
    args = ap.parse_args(argv)
    try:
        eng = get_engine(args.engine)
        with tempfile.TemporaryDirectory(prefix="her-ssp-") as tmp:
            system = load_system(args.ssp, tmp)
            res = simulate_system(eng, system, args.coupling, args.t_end)
            data = (
                np.column_stack([res.data[n] for n in res.names])
                if len(res.data)
                else np.zeros((0, 0))
            )
            info = {
                "end_reason": res.end_reason,
                "steps": res.steps,
                "wall_s": res.wall_s,
                "meta": res.meta,
            }
            np.savez(
                args.out, data=data, names=np.array(res.names), info=np.array(json.dumps(info))
            )
    except (HerError, OSError, ValueError) as exc:
        text = str(exc).strip()
        print(
            f"her-cosim: error: {text.splitlines()[0] if text else type(exc).__name__}",
            file=sys.stderr,
        )
        return 2
    sys.stdout.flush()
    sys.stderr.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
