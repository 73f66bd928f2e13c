"""Linear models of the HER plant, taken from the FMU's Model Exchange face.

Nothing here re-models the physics: :func:`linearize` turns an :class:`OperatingPoint` (at rest,
:func:`rest_point`; trimmed on a slope, :func:`trim_slope`; frozen instants of a run,
:func:`frozen_points`) into a ``control.StateSpace`` from the FMU's directional derivatives, and
:func:`along_terrain` removes the position along the terrain.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import FMUError, HerError
from .fmu import fmu_path
from .model_exchange import INPUTS, STATES, ModelExchangePlant

# python-control imports matplotlib: only the functions that build systems load it
if TYPE_CHECKING:
    import control

__all__ = ["STATES", "INPUTS", "DEFAULT_OUTPUTS", "ModelExchangePlant", "OperatingPoint",
           "rest_point",
           "trim_slope", "frozen_points", "linearize", "label", "along_terrain", "simulate_me",
           "LinearizeError"]

#: Outputs of :func:`linearize` unless others are asked for.
DEFAULT_OUTPUTS = ("V_L", "alpha", "omega", "wheel1.N", "wheel2.N", "wheel1.xi", "wheel2.xi",
                   "wheel1.xi_dot", "wheel2.xi_dot", "wheel1.gamma", "wheel2.gamma", "a_L")


class LinearizeError(HerError):
    """An operating point that cannot be found or linearized (trim did not converge, bad signal
    name)."""


# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class OperatingPoint:
    """Where the plant is linearized.

    Attributes
    ----------
    q : tuple of 6 floats
        States x, y (m), alpha (rad), vx, vy (m/s), omega (rad/s).
    u : tuple of 2 floats
        Torques T1, T2 (N.m) held there.
    params : Mapping[str, Any]
        FMU parameters of the plant (terrain, x0, overrides).
    label : str
        Short description for tables.
    slope : float
        Local terrain slope dy/dx used by :func:`along_terrain` (on a constant slope, the slope
        itself; at a frozen point the chord through the two wheel centres).
    Vd : float
        Desired speed of the loop there (m/s).
    time : float | None
        Time of a frozen point in its run (s).
    meas : Mapping[str, float]
        The FMU outputs there (what a controller reads).
    residual : float
        Norm of the accelerations (der(vx), der(vy), der(omega)) there: ~0 for a trim, not for a
        frozen point.
    """

    q: tuple[float, ...]
    u: tuple[float, float]
    params: Mapping[str, Any]
    label: str = ""
    slope: float = 0.0
    Vd: float = 0.0
    time: float | None = None
    meas: Mapping[str, float] = field(default_factory=dict)
    residual: float = 0.0


def rest_point(params: Mapping[str, Any] | None = None,
               fmu: Path | str | None = None) -> OperatingPoint:
    """At rest in static equilibrium at ``x0``, held by equal torques ``F_hold r``.

    Parameters
    ----------
    params : Mapping, optional
        FMU parameters (terrain, ``x0``, overrides).
    fmu : Path or str, optional
        The FMU file (default :func:`her_cosim.fmu.fmu_path`).

    Returns
    -------
    OperatingPoint
        The point, with the measurements there and the residual acceleration (~0).
    """
    params = dict(params or {})
    with ModelExchangePlant(params, fmu) as me:
        r = float(params.get("r", 0.3))
        u = (me.F_hold * r, me.F_hold * r)
        me.set_point(me.q0, u)
        meas = me.outputs()
        res = float(np.linalg.norm(me.derivatives()[3:]))
        slope = (float(params.get("terrain.slope", 0.0)) if int(params.get("terrain.kind", 1)) == 1
                 else _chord(meas))
        return OperatingPoint(tuple(me.q0), u, params, "at rest", slope, 0.0, 0.0, meas, res)


def _chord(meas: Mapping[str, float]) -> float:
    dx = meas["wheel2.x"] - meas["wheel1.x"]
    return (meas["wheel2.y"] - meas["wheel1.y"]) / dx if dx > 1e-9 else 0.0


def trim_slope(slope: float, Vd: float, controller: Callable[[float, Mapping[str, float]], Any],
               params: Mapping[str, Any] | None = None, fmu: Path | str | None = None,
               tol: float = 1e-10, max_iter: int = 50) -> OperatingPoint:
    """Steady motion at about ``Vd`` along a constant slope with ``controller`` in the loop.

    Unknowns: the height ``y``, the pitch ``alpha`` and the speed ``V`` along the slope, with
    ``vx = V cos(theta)``, ``vy = V sin(theta)``, ``omega = 0`` and the torques ``ctrl(0,
    outputs)``; the equations are der(vx) = der(vy) = der(omega) = 0 (Newton with finite differences
    of the FMU's derivatives). A proportional loop settles where its command balances the slope, so
    ``V`` may differ from ``Vd`` by the steady-state error (TVC); DRTC's model is exact on a slope,
    so there V = Vd.

    Parameters
    ----------
    slope : float
        dy/dx of the terrain.
    Vd : float
        Desired speed (m/s), the starting guess for V.
    controller : callable
        ``ctrl(t, meas) -> Command``; it must command a constant desired speed.
    params : Mapping, optional
        Further FMU parameters (``terrain.kind``/``terrain.slope`` are set here).

    Returns
    -------
    OperatingPoint
        The trim, with the measurements there and the residual acceleration (< 1e-7 m/s2).

    Raises
    ------
    LinearizeError
        Newton did not converge.
    """
    params = {**dict(params or {}), "terrain.kind": 1, "terrain.slope": float(slope)}
    th = math.atan(slope)
    with ModelExchangePlant(params, fmu, instance_name="her-trim") as me:
        x0 = me.q0[0]

        def point(z: np.ndarray) -> tuple[list[float], tuple[float, float], dict[str, float]]:
            q = [x0, z[0], z[1], z[2] * math.cos(th), z[2] * math.sin(th), 0.0]
            me.set_point(q, (0.0, 0.0))
            meas = me.outputs()
            cmd = controller(0.0, meas)
            u = (float(cmd.T1), float(cmd.T2))
            me.set_point(q, u)
            return q, u, meas

        def residual(z: np.ndarray) -> np.ndarray:
            point(z)
            return me.derivatives()[3:]

        z = np.array([me.q0[1], me.q0[2], float(Vd)])
        r = residual(z)
        steps = np.array([1e-7, 1e-7, 1e-7])
        for _ in range(max_iter):
            if np.linalg.norm(r) < tol:
                break
            J = np.empty((3, 3))
            for j in range(3):
                dz = np.zeros(3)
                dz[j] = steps[j]
                J[:, j] = (residual(z + dz) - residual(z - dz)) / (2 * steps[j])
            try:
                dz = np.linalg.solve(J, -r)
            except np.linalg.LinAlgError:
                raise LinearizeError("trim on the slope: singular Jacobian") from None
            scale = max(1.0, float(np.max(np.abs(dz[:2]))) / 0.02)
            z = z + dz / scale
            r = residual(z)
        if not np.linalg.norm(r) < 1e-7:
            raise LinearizeError(f"no steady motion found on slope {slope:g} at Vd = {Vd:g} m/s "
                                 f"(residual {np.linalg.norm(r):.3g} m/s2)")
        q, u, meas = point(z)
        meas = me.outputs()
        return OperatingPoint(tuple(q), u, params, f"trim, slope {slope:g}, V = {z[2]:.6g} m/s",
                              float(slope),
                              float(Vd), None, meas, float(np.linalg.norm(r)))


def frozen_points(result: Any, times: Sequence[float], params: Mapping[str, Any], Vd: float,
                  fmu: Path | str | None = None) -> list[OperatingPoint]:
    """Operating points at the recorded rows of a co-simulation run nearest to ``times``.

    The states are the recorded outputs x, y, alpha, vx, vy, omega; the torques those the controller
    commanded in that row. Rows without a command (the final one) are skipped.

    Parameters
    ----------
    result : RunResult
        A run of :func:`her_cosim.master.run` (indexable by signal name).
    times : sequence of float
        Times (s).
    params : Mapping
        The run's FMU parameters.
    Vd : float
        Desired speed of the loop (m/s).
    fmu : Path or str, optional
        The FMU file (default :func:`her_cosim.fmu.fmu_path`).

    Returns
    -------
    list of OperatingPoint
        One point per time (fewer when the run has no command rows).
    """
    t = np.asarray(result["time"])
    ok = np.isfinite(np.asarray(result["T1"]))
    points = []
    with ModelExchangePlant(params, fmu, instance_name="her-frozen") as me:
        for ti in times:
            idx = np.flatnonzero(ok)
            if idx.size == 0:
                break
            k = int(idx[np.argmin(np.abs(t[idx] - ti))])
            q = tuple(float(result[s][k]) for s in STATES)
            u = (float(result["T1"][k]), float(result["T2"][k]))
            me.set_point(q, u)
            meas = me.outputs()
            res = float(np.linalg.norm(me.derivatives()[3:]))
            points.append(OperatingPoint(q, u, dict(params), f"t = {t[k]:.3g} s", _chord(meas),
                                         float(Vd),
                                         float(t[k]), meas, res))
    return points


def linearize(point: OperatingPoint, outputs: Sequence[str] = DEFAULT_OUTPUTS,
              fmu: Path | str | None = None, me: ModelExchangePlant | None = None,
              name: str = "her") -> control.StateSpace:
    """Continuous-time linear model at ``point`` from the FMU's directional derivatives.

    Parameters
    ----------
    point : OperatingPoint
        Where to linearize.
    outputs : sequence of str
        FMU output names (default :data:`DEFAULT_OUTPUTS`).
    fmu : Path or str, optional
        The FMU file (default :func:`her_cosim.fmu.fmu_path`).
    me : ModelExchangePlant, optional
        An open instance to reuse (with ``point.params``); otherwise one is made and closed.
    name : str
        The system's name.

    Returns
    -------
    control.StateSpace
        States :data:`STATES`, inputs ``T1``, ``T2`` (N.m), outputs ``outputs`` (SI; labels through
        :func:`label`), deviations from the point.
    """
    own = me is None
    if own:
        me = ModelExchangePlant(point.params, fmu, instance_name="her-lin")
    try:
        me.set_point(point.q, point.u)
        ders = [f"der({s})" for s in STATES]
        A = me.jacobian(ders, STATES)
        B = me.jacobian(ders, INPUTS)
        C = me.jacobian(list(outputs), STATES)
        D = me.jacobian(list(outputs), INPUTS)
    finally:
        if own:
            me.close()
    import control

    return control.ss(A, B, C, D, states=list(STATES), inputs=list(INPUTS),
                      outputs=[label(n) for n in outputs], name=name)


def label(name: str) -> str:
    """python-control signal label of an FMU variable name ('.' is not allowed there).

    Parameters
    ----------
    name : str
        An FMU variable name (``wheel1.N``).

    Returns
    -------
    str
        The label (``wheel1_N``).
    """
    return name.replace(".", "_")


def along_terrain(sys: control.StateSpace, slope: float) -> control.StateSpace:
    """Drop the position x along the terrain: states (y - s x, alpha, vx, vy, omega).

    With ``e = y - s x`` the state map is ``q = T z``; the column of ``A`` along
    ``(1, s, 0, 0, 0, 0)`` (how the model depends on sliding along the local slope ``s``) is exactly
    zero on a constant slope and is dropped.

    Parameters
    ----------
    sys : control.StateSpace
        A model from :func:`linearize` (states :data:`STATES`).
    slope : float
        Local terrain slope dy/dx.

    Returns
    -------
    control.StateSpace
        Five states ``y_rel, alpha, vx, vy, omega``; inputs and outputs unchanged.
    """
    A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    Tinv = np.eye(6)          # q = Tinv z, z = (x, e, alpha, vx, vy, omega)
    Tinv[1, 0] = slope
    T = np.linalg.inv(Tinv)
    Az, Bz, Cz = T @ A @ Tinv, T @ B, C @ Tinv
    keep = [1, 2, 3, 4, 5]
    names = ["y_rel", *STATES[2:]]
    import control

    return control.ss(Az[np.ix_(keep, keep)], Bz[keep, :], Cz[:, keep], D, states=names,
                      inputs=list(sys.input_labels), outputs=list(sys.output_labels), name=sys.name
                      + "_rel")


def simulate_me(params: Mapping[str, Any], time: np.ndarray, T1: np.ndarray, T2: np.ndarray,
                outputs: Sequence[str], t_end: float, fmu: Path | str | None = None,
                rtol: float = 1e-8) -> np.ndarray:
    """Replay piecewise-constant torques through the FMU's Model Exchange face (fmpy's CVODE).

    Parameters
    ----------
    params : Mapping
        FMU parameters.
    time, T1, T2 : numpy.ndarray
        Command times (s) and the torques (N.m) held from each (zero-order hold).
    outputs : sequence of str
        Outputs to record.
    t_end : float
        End time (s).
    fmu : Path or str, optional
        The FMU file (default :func:`her_cosim.fmu.fmu_path`).
    rtol : float
        CVODE's relative tolerance.

    Returns
    -------
    numpy.ndarray
        fmpy's structured result array (``time`` and ``outputs``), sampled at the command times.

    Raises
    ------
    FMUError
        The Model Exchange run failed.
    """
    import fmpy

    fmu_file = Path(fmu) if fmu is not None else fmu_path()
    rows = []
    for k in range(len(time)):
        if k > 0:
            rows.append((time[k], T1[k - 1], T2[k - 1]))
        rows.append((time[k], T1[k], T2[k]))
    rows.append((t_end, T1[-1], T2[-1]))
    sig = np.array(rows, dtype=[("time", "f8"), ("T1", "f8"), ("T2", "f8")])
    h = float(np.min(np.diff(time))) if len(time) > 1 else t_end
    try:
        return fmpy.simulate_fmu(str(fmu_file), fmi_type="ModelExchange", solver="CVode",
                                 start_values=dict(params),
                                 input=sig, output=list(outputs), stop_time=t_end,
                                 output_interval=h,
                                 relative_tolerance=rtol)
    except Exception as exc:
        raise FMUError(f"Model Exchange run failed: {exc}", "simulate_fmu") from None


def with_params(point: OperatingPoint, **changes: Any) -> OperatingPoint:
    """A copy of ``point`` with some fields replaced.

    Parameters
    ----------
    point : OperatingPoint
        The point.
    **changes
        Fields of :class:`OperatingPoint` and their new values.

    Returns
    -------
    OperatingPoint
        The copy.
    """
    return replace(point, **changes)
