"""The sampled speed loop of one controller and its margins (python-control).

:func:`controller_gains` linearizes a controller numerically at an operating point (central
differences of ``ctrl(t, meas)``, so the analysis cannot drift from the code); :func:`sampled_loop`
closes the loop the master runs (ZOH at h, optional delay); :func:`loop_margins` gives gain, phase,
delay and disk margins and the sensitivity peak; :func:`max_stable_kp` bisects the largest stable
gain.

Discrete-time margin pitfalls handled by :func:`loop_margins` (and pinned by a textbook-loop test):
python-control's ``stability_margins`` misses a phase crossover exactly at the Nyquist frequency and
reports a spurious one at omega = 0 for loops with integrators; frequencies are rad/s, so the delay
margin is ``PM / omega_c`` seconds; the disk margin and Ms grids end exactly at pi / h.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np
from scipy.optimize import brentq

from ..errors import HerError
from ..linearize import (
    label,
)
from ..names import DEFAULT_H  # noqa: F401 (re-exported: her_cosim.stability.DEFAULT_H)

#: The controllers' speed gain when a scenario sets none (1/s).
KP_NOMINAL = 2.45


class StabilityError(HerError):
    """A stability analysis that cannot be done as asked (bad option, no operating point)."""


@dataclass(frozen=True)
class ControllerGains:
    """``u = u0 + Ky (y - y0) + Kr (Vd - Vd0)`` of a memoryless controller at an operating point.

    Attributes
    ----------
    inputs : tuple of str
        The continuous measurements the controller reads (FMU names), the columns of ``Ky``.
    Ky : numpy.ndarray
        2 x len(inputs), d(T1, T2)/d(measurement) (N.m per SI unit).
    Kr : numpy.ndarray
        2, d(T1, T2)/dVd (N.m s/m).
    u0 : numpy.ndarray
        2, the torques at the point (N.m).
    """

    inputs: tuple[str, ...]
    Ky: np.ndarray
    Kr: np.ndarray
    u0: np.ndarray


def controller_gains(name: str, Kp: float, meas: Mapping[str, float], Vd: float,
                     overrides: Mapping[str, Any] | None = None,
                     rel_step: float = 1e-7) -> ControllerGains:
    """Linearize a controller by central differences of its own ``__call__``.

    The step is ``rel_step * max(1, |value|)``: small enough that DRTC's tie band (relative power
    1e-6) does not switch its candidate inside a difference. Boolean inputs (contact flags) are not
    perturbed.

    Parameters
    ----------
    name : str
        ``"drtc"`` or ``"tvc"``.
    Kp : float
        Speed gain (1/s).
    meas : Mapping[str, float]
        The FMU outputs at the operating point (SI).
    Vd : float
        Desired speed there (m/s).
    overrides : Mapping, optional
        Controller model fields (``[control]`` of a scenario).
    rel_step : float
        Relative difference step.

    Returns
    -------
    ControllerGains
        dT/dmeas and dT/dVd at the point, and the torques there.

    Raises
    ------
    StabilityError
        The point lacks a measurement the controller reads.
    """
    from ..simulate import make_controller

    cell = [float(Vd)]
    ctrl = make_controller(name, lambda t: cell[0], {**dict(overrides or {}), "Kp": float(Kp)})
    inputs = tuple(n for n in ctrl.inputs if not n.endswith(".contact"))
    base = dict(meas)
    for n in ctrl.inputs:
        if n not in base:
            raise StabilityError(f"the operating point has no measurement {n!r} for {name}")

    def u(m: Mapping[str, float]) -> np.ndarray:
        c = ctrl(0.0, m)
        return np.array([c.T1, c.T2], dtype=float)

    u0 = u(base)
    Ky = np.empty((2, len(inputs)))
    for j, n in enumerate(inputs):
        v = float(base[n])
        step = rel_step * max(1.0, abs(v))
        up, um = dict(base), dict(base)
        up[n], um[n] = v + step, v - step
        Ky[:, j] = (u(up) - u(um)) / ((v + step) - (v - step))
    step = rel_step * max(1.0, abs(Vd))
    cell[0] = Vd + step
    a = u(base)
    cell[0] = Vd - step
    b = u(base)
    cell[0] = Vd
    Kr = (a - b) / ((Vd + step) - (Vd - step))
    return ControllerGains(inputs, Ky, Kr, u0)


@dataclass
class SampledLoop:
    """The sampled closed loop ``X+ = A X + B Vd``, with the loops broken one at a time.

    Attributes
    ----------
    A, B : numpy.ndarray
        Closed-loop matrices (deviations; B maps a Vd deviation in m/s).
    C : dict
        Output rows: ``"V_L"`` (m/s), ``"T1"``, ``"T2"`` (commanded torques, N.m).
    D : dict
        Direct terms of those outputs from Vd.
    open_loops : dict
        ``"V_L"``, ``"T1"``, ``"T2"`` -> discrete ``control.StateSpace`` return ratio L
        (negative-feedback convention: the loop is ``1 + L``) with the loop broken there.
    h : float
        Sample time (s).
    delay : int
        Extra samples of delay on the torques.
    """

    A: np.ndarray
    B: np.ndarray
    C: dict[str, np.ndarray]
    D: dict[str, float]
    h: float
    delay: int
    _parts: tuple = ()
    _loops: dict[str, control.StateSpace] = field(default_factory=dict)

    @property
    def open_loops(self) -> dict[str, control.StateSpace]:
        """Return ratios by break point (built on first use)."""
        if not self._loops:
            Ae, Be, Ce, Cv, Ky, inputs = self._parts
            h = self.h
            # Broken at the V_L measurement: the controller sees w instead of V_L, the loop returns
            # V_L.
            if "V_L" in inputs:
                j = inputs.index("V_L")
                Ce_j = Ce.copy()
                Ce_j[j, :] = 0.0
                self._loops["V_L"] = control.ss(Ae + Be @ Ky @ Ce_j, Be @ Ky[:, [j]],
                                                -Cv.reshape(1, -1), 0.0, h)
            # Broken at torque input i: the plant gets w on channel i, the loop returns the command
            # u_i.
            KC = Ky @ Ce
            for i, name in enumerate(("T1", "T2")):
                other = 1 - i
                self._loops[name] = control.ss(Ae + Be[:, [other]] @ KC[[other], :], Be[:, [i]],
                                               -KC[[i], :], 0.0, h)
        return self._loops

    @property
    def poles(self) -> np.ndarray:
        """Closed-loop eigenvalues (z-plane)."""
        return np.linalg.eigvals(self.A) if self.A.size else np.zeros(0)

    @property
    def spectral_radius(self) -> float:
        """Largest closed-loop eigenvalue modulus (0 for an empty loop)."""
        p = self.poles
        return float(np.max(np.abs(p))) if p.size else 0.0

    @property
    def stable(self) -> bool:
        """Spectral radius below 1 (with a 1e-12 margin)."""
        return self.spectral_radius < 1.0 - 1e-12

    def dominant_speed_pole(self) -> complex:
        """The closed-loop pole that carries most of the V_L response to a Vd step.

        Returns
        -------
        complex
            The pole (z-plane) of largest residue weight.
        """
        w, V = np.linalg.eig(self.A)
        try:
            left = np.linalg.solve(V, self.B)       # modal inputs
        # a defective A (rough, delay 3: repeated poles): least-squares modal inputs
        except np.linalg.LinAlgError:
            left = np.linalg.lstsq(V, self.B, rcond=None)[0]
        right = self.C["V_L"] @ V                    # modal outputs
        weight = np.abs(right * left.ravel()) / np.maximum(1e-300, np.abs(1 - w))
        return complex(w[int(np.argmax(weight))])

    def step(self, n: int, dv: float = 1.0) -> dict[str, np.ndarray]:
        """Response to a Vd step applied from sample 0 (state 0 there).

        Parameters
        ----------
        n : int
            Samples.
        dv : float
            Step size (m/s).

        Returns
        -------
        dict[str, numpy.ndarray]
            ``V_L`` (m/s), ``T1``, ``T2`` (N.m) deviations per sample.
        """
        X = np.zeros(self.A.shape[0])
        out = {k: np.empty(n) for k in self.C}
        for k in range(n):
            for key, c in self.C.items():
                out[key][k] = float(c @ X) + self.D[key] * dv
            X = self.A @ X + self.B.ravel() * dv
        return out


def sampled_loop(plant: control.StateSpace, gains: ControllerGains, h: float,
                 delay: int = 0) -> SampledLoop:
    """Close the loop of a continuous plant model with a memoryless controller, sampled at ``h``.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous model with inputs T1, T2 and outputs that include every controller input
        (labels via :func:`her_cosim.linearize.label`) and ``V_L``; or its ZOH discretisation with
        ``dt == h``.
    gains : ControllerGains
        The controller's linearization.
    h : float
        Master step (s); zero-order hold of the torques.
    delay : int
        Extra samples of delay between the controller and the plant.

    Returns
    -------
    SampledLoop
        The closed loop and the open loops at V_L, T1 and T2.

    Raises
    ------
    StabilityError
        A step that is not positive, a negative or fractional delay, or a plant model without an
        output the loop needs.
    """
    if not (h > 0 and math.isfinite(h)):
        raise StabilityError(f"the master step h must be positive, not {h!r}")
    if delay < 0 or int(delay) != delay:
        raise StabilityError(f"the delay must be a non-negative number of samples, not {delay!r}")
    out_labels = list(plant.output_labels)
    try:
        rows = [out_labels.index(label(n)) for n in gains.inputs]
        v_row = out_labels.index("V_L")
    except ValueError as exc:
        raise StabilityError(f"the plant model lacks an output the loop needs: {exc}") from None
    d = plant if plant.dt == h else control.c2d(plant, h, "zoh")
    Ad, Bd, Cd, Dd = (np.asarray(m, dtype=float) for m in (d.A, d.B, d.C, d.D))
    nx = Ad.shape[0]
    Cm, Dm = Cd[rows, :], Dd[rows, :]
    # outputs read before the new torques are set
    with_prev = bool(np.any(Dm != 0.0) or Dd[v_row].any())
    n = int(delay)
    # Extended plant: X = [x, z_1..z_n (delayed commands), p (applied torques of the last step)].
    nz = 2 * n
    npv = 2 if with_prev else 0
    N = nx + nz + npv
    Ae = np.zeros((N, N))
    Be = np.zeros((N, 2))
    Ae[:nx, :nx] = Ad
    if n == 0:
        applied_from = None
        Be[:nx, :] = Bd
    else:
        applied_from = nx + 2 * (n - 1)   # z_n drives the plant
        Ae[:nx, applied_from:applied_from + 2] = Bd
        Be[nx:nx + 2, :] = np.eye(2)
        for i in range(1, n):
            Ae[nx + 2 * i:nx + 2 * i + 2, nx + 2 * (i - 1):nx + 2 * i] = np.eye(2)
    Ce = np.zeros((len(rows), N))
    Ce[:, :nx] = Cm
    Cv = np.zeros(N)
    Cv[:nx] = Cd[v_row]
    if with_prev:
        p0 = nx + nz
        if n == 0:
            Be[p0:p0 + 2, :] = np.eye(2)
        else:
            Ae[p0:p0 + 2, applied_from:applied_from + 2] = np.eye(2)
        Ce[:, p0:p0 + 2] = Dm
        Cv[p0:p0 + 2] = Dd[v_row]
    Ky, Kr = gains.Ky, gains.Kr.reshape(2, 1)
    Acl = Ae + Be @ Ky @ Ce
    Bcl = Be @ Kr
    C = {"V_L": Cv, "T1": (Ky @ Ce)[0], "T2": (Ky @ Ce)[1]}
    D = {"V_L": 0.0, "T1": float(Kr[0, 0]), "T2": float(Kr[1, 0])}
    return SampledLoop(Acl, Bcl, C, D, float(h), n, (Ae, Be, Ce, Cv, Ky, gains.inputs))


@dataclass
class Margins:
    """Classical and disk margins of one SISO discrete loop ``L`` (negative feedback, ``1 + L``).

    Attributes
    ----------
    gm : float
        Gain margin (ratio): the smallest factor > 1 that destabilises (inf when no phase
        crossover).
    gm_lower : float
        The largest factor < 1 that destabilises (0 when none: not conditionally stable).
    wpc : float
        Phase-crossover frequency of ``gm`` (rad/s; pi/h when it sits at the Nyquist frequency).
    pm : float
        Phase margin (deg), smallest over the gain crossovers (inf when |L| never crosses 1).
    wgc : float
        Gain-crossover frequency of ``pm`` (rad/s).
    dm : float
        Delay margin (s): smallest PM_i / w_i over the gain crossovers.
    ms : float
        Sensitivity peak max |1/(1 + L)| up to pi/h.
    disk : float
        Balanced disk margin alpha (skew 0).
    disk_gm : float
        Disk-based gain margin (ratio).
    disk_pm : float
        Disk-based phase margin (deg).
    """

    gm: float
    gm_lower: float
    wpc: float
    pm: float
    wgc: float
    dm: float
    ms: float
    disk: float
    disk_gm: float
    disk_pm: float

    @property
    def gm_db(self) -> float:
        """Gain margin in dB (inf when there is no phase crossover)."""
        return 20 * math.log10(self.gm) if 0 < self.gm < math.inf else math.inf


def frequency_response(L: control.StateSpace, w: np.ndarray) -> np.ndarray:
    """L(exp(j w h)) of a discrete SISO state-space model.

    Parameters
    ----------
    L : control.StateSpace
        Discrete-time, sample time ``L.dt`` (s).
    w : numpy.ndarray
        Frequencies (rad/s).

    Returns
    -------
    numpy.ndarray
        Complex values (inf where zI - A is singular).
    """
    A, B, C, D = (np.asarray(m, dtype=complex) for m in (L.A, L.B, L.C, L.D))
    w = np.atleast_1d(np.asarray(w, dtype=float))
    z = np.exp(1j * w * L.dt)
    if A.shape[0] == 0:
        return np.full(z.shape, D[0, 0])
    M = z[:, None, None] * np.eye(A.shape[0])[None] - A[None]
    try:
        x = np.linalg.solve(M, np.broadcast_to(B, (len(z),) + B.shape))
        return (C[None] @ x)[:, 0, 0] + D[0, 0]
    except np.linalg.LinAlgError:
        out = np.empty(z.shape, dtype=complex)
        for k in range(len(z)):
            try:
                out[k] = (C @ np.linalg.solve(M[k], B))[0, 0] + D[0, 0]
            except np.linalg.LinAlgError:
                out[k] = complex(math.inf, 0.0)
        return out


def loop_margins(L: control.StateSpace, n_grid: int = 1500) -> Margins:
    """Margins of a discrete SISO loop, guarded against python-control's discrete-time pitfalls.

    python-control's crossovers are checked on the unit circle, crossings it missed are found on a
    grid (ending exactly at pi/h) and refined, and the Nyquist point is always examined.

    Parameters
    ----------
    L : control.StateSpace
        The open loop (discrete, negative feedback).
    n_grid : int
        Points of the frequency grid up to pi/h.

    Returns
    -------
    Margins
        Gain, phase, delay (s) and disk margins, crossover frequencies (rad/s) and Ms.
    """
    h = float(L.dt)
    wN = math.pi / h
    grid = np.unique(np.concatenate([np.geomspace(wN * 1e-6, wN, n_grid), [wN]]))
    grid = grid[grid <= wN]
    Lw = frequency_response(L, grid)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        try:
            _, _, _, wpcs, wgcs, _ = control.stability_margins(L, returnall=True)
        except Exception:  # a failure of the polynomial method leaves the grid search alone
            wpcs, wgcs = [], []

    def im(w: float) -> float:
        return float(frequency_response(L, np.array([w]))[0].imag)

    def mag1(w: float) -> float:
        return float(abs(frequency_response(L, np.array([w]))[0]) - 1.0)

    # Phase crossovers: L(e^{jwh}) real and negative.
    pc: list[float] = []
    for w in np.atleast_1d(wpcs):
        w = float(w)
        if 0 < w <= wN * (1 + 1e-9):
            v = frequency_response(L, np.array([min(w, wN)]))[0]
            if np.isfinite(v) and v.real < 0 and abs(v.imag) <= 1e-6 * max(1.0, abs(v)):
                pc.append(min(w, wN))
    s = np.sign(Lw.imag)
    for k in np.flatnonzero((s[:-1] * s[1:] < 0) & np.isfinite(Lw[:-1]) & np.isfinite(Lw[1:])):
        try:
            w = brentq(im, grid[k], grid[k + 1], xtol=1e-12 * grid[k + 1])
        except ValueError:
            continue
        if frequency_response(L, np.array([w]))[0].real < 0:
            pc.append(w)
    vN = frequency_response(L, np.array([wN]))[0]
    if np.isfinite(vN) and vN.real < 0:   # real at z = -1 for a real system: -180 deg there
        pc.append(wN)
    # Gain crossovers: |L| = 1.
    gc: list[float] = []
    for w in np.atleast_1d(wgcs):
        w = float(w)
        if 0 < w <= wN and abs(mag1(w)) < 1e-6:
            gc.append(w)
    g = np.abs(Lw) - 1.0
    for k in np.flatnonzero((np.sign(g[:-1]) * np.sign(g[1:]) < 0) & np.isfinite(g[:-1])
                            & np.isfinite(g[1:])):
        try:
            gc.append(brentq(mag1, grid[k], grid[k + 1], xtol=1e-12 * grid[k + 1]))
        except ValueError:
            continue

    def dedupe(ws: list[float]) -> list[float]:
        out: list[float] = []
        for w in sorted(ws):
            if not out or abs(w - out[-1]) > 1e-6 * max(w, 1.0):
                out.append(w)
        return out

    pc, gc = dedupe(pc), dedupe(gc)
    gm, gm_lower, wpc = math.inf, 0.0, math.nan
    for w in pc:
        f = 1.0 / abs(frequency_response(L, np.array([w]))[0])
        if f > 1 and f < gm:
            gm, wpc = f, w
        elif f < 1 and f > gm_lower:
            gm_lower = f
    pm, wgc, dm = math.inf, math.nan, math.inf
    for w in gc:
        ph = float(np.angle(frequency_response(L, np.array([w]))[0]))       # (-pi, pi]
        margin = math.pi + ph if ph <= 0 else ph - math.pi      # distance to -180 deg, signed
        margin = (margin + math.pi) % (2 * math.pi) - math.pi
        if abs(math.degrees(margin)) < abs(pm):
            pm, wgc = math.degrees(margin), w
        if margin > 0:
            dm = min(dm, margin / w)
        else:
            dm = 0.0
    S = 1.0 / (1.0 + Lw)
    ms = float(np.max(np.abs(S[np.isfinite(S)]))) if np.any(np.isfinite(S)) else math.inf
    # Balanced disk margin (skew 0), as control.disk_margins computes it for a SISO loop (the same
    # formula on the same grid, vectorised: alpha = 1 / max |S - 1/2|; the test compares both).
    peak = float(np.max(np.abs(S[np.isfinite(S)] - 0.5))) if np.any(np.isfinite(S)) else math.inf
    disk = 1.0 / peak if peak > 0 else math.inf
    disk_gm = (1 + disk / 2) / (1 - disk / 2) if disk < 2 else math.inf
    disk_pm = math.degrees(2 * math.atan(disk / 2))
    return Margins(float(gm), float(gm_lower), float(wpc), float(pm), float(wgc), float(dm), ms,
                   float(disk),
                   float(disk_gm), float(disk_pm))


def max_stable_kp(stable: Callable[[float], bool], h: float, kp_min: float = 0.05,
                  rtol: float = 1e-3) -> float:
    """The smallest Kp above which ``stable(Kp)`` first fails (log grid up to 50/h, then bisection).

    Parameters
    ----------
    stable : callable
        ``stable(Kp) -> bool``.
    h : float
        Master step (s); the grid ends at 50/h.
    kp_min : float
        First Kp of the grid (1/s).
    rtol : float
        Relative accuracy of the bisection.

    Returns
    -------
    float
        The largest stable Kp (1/s); inf when every Kp of the grid is stable, nan when none is.
    """
    grid = np.geomspace(kp_min, 50.0 / h, 40)
    last_ok = None
    for kp in grid:
        if stable(float(kp)):
            last_ok = float(kp)
        elif last_ok is not None:
            lo, hi = last_ok, float(kp)
            while hi / lo > 1 + rtol:
                mid = math.sqrt(lo * hi)
                if stable(mid):
                    lo = mid
                else:
                    hi = mid
            return lo
    return math.inf if last_ok is not None else math.nan
