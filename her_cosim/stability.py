"""Stability and gain analysis of the sampled speed loops (TVC, DRTC) with python-control.

The plant is the FMU's own linearisation (:mod:`her_cosim.linearize`); each controller is linearised
numerically by calling the controller code itself at the operating point (central differences of
``ctrl(t, meas)`` in every continuous measurement and in Vd), so the analysis cannot drift from the code.

The sampled loop is the master's (``her_cosim.master``): at ``t_k`` the controller reads the outputs
``y(x_k)``, its torques are held over ``[t_k, t_k + h)`` (zero-order hold), optionally after ``n`` extra
samples of delay. The plant is discretised with ``control.c2d(..., 'zoh')``. For each loop:

* closed-loop poles (z-plane) and stability (spectral radius < 1; the position along the terrain is removed,
  see :func:`her_cosim.linearize.along_terrain`);
* gain, phase and delay margins and the disk margin (balanced, skew 0) at the speed measurement ``V_L`` and
  at each torque input (loop at a time: the other channels stay closed), and the sensitivity peak
  ``Ms = max |1 / (1 + L)|`` up to the Nyquist frequency;
* the largest stable Kp for each h and delay (bisection on the spectral radius).

Discrete-time margin pitfalls handled by :func:`loop_margins` (and pinned by a textbook-loop test):
python-control's ``stability_margins`` misses a phase crossover exactly at the Nyquist frequency (the
sampled integrator ``K h / (z - 1)`` has its -180 deg point at z = -1) and reports a spurious one at
omega = 0 for loops with integrators; frequencies are rad/s (not rad/sample), so the delay margin is
``PM / omega_c`` seconds; every candidate crossover is checked on the unit circle, and the frequency grid of
the disk margin and of Ms ends exactly at pi / h.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import control
import numpy as np
from scipy.optimize import brentq

from .errors import HerError
from .linearize import (OperatingPoint, along_terrain, frozen_points, label, linearize, trim_slope)
from .scenarios import CONTROLLERS, Scenario

__all__ = ["ControllerGains", "SampledLoop", "Margins", "controller_gains", "sampled_loop", "loop_margins",
           "max_stable_kp", "kp_limit", "KpLimit", "analyse", "write_report", "summary_text", "DEFAULT_H", "StabilityError"]

#: Master steps of the default sweep (s).
DEFAULT_H = (0.001, 0.005, 0.01, 0.02, 0.05)
_KP_NOMINAL = 2.45


class StabilityError(HerError):
    """A stability analysis that cannot be done as asked (bad option, no operating point)."""


# --------------------------------------------------------------------------------------------------
# Controller linearisation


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
                     overrides: Mapping[str, Any] | None = None, rel_step: float = 1e-7) -> ControllerGains:
    """Linearise controller ``name`` (``"drtc"``/``"tvc"``) with gain ``Kp`` by central differences of its
    own ``__call__`` at the measurements ``meas`` and desired speed ``Vd``.

    The step is ``rel_step * max(1, |value|)``: small enough that DRTC's tie band (relative power 1e-6)
    does not switch its candidate inside a difference. Boolean inputs (contact flags) are not perturbed.
    """
    from .simulate import make_controller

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


# --------------------------------------------------------------------------------------------------
# Sampled loop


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
        ``"V_L"``, ``"T1"``, ``"T2"`` -> discrete ``control.StateSpace`` return ratio L (negative-feedback
        convention: the loop is ``1 + L``) with the loop broken there.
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
            # Broken at the V_L measurement: the controller sees w instead of V_L, the loop returns V_L.
            if "V_L" in inputs:
                j = inputs.index("V_L")
                Ce_j = Ce.copy()
                Ce_j[j, :] = 0.0
                self._loops["V_L"] = control.ss(Ae + Be @ Ky @ Ce_j, Be @ Ky[:, [j]], -Cv.reshape(1, -1), 0.0, h)
            # Broken at torque input i: the plant gets w on channel i, the loop returns the command u_i.
            KC = Ky @ Ce
            for i, name in enumerate(("T1", "T2")):
                other = 1 - i
                self._loops[name] = control.ss(Ae + Be[:, [other]] @ KC[[other], :], Be[:, [i]], -KC[[i], :], 0.0, h)
        return self._loops

    @property
    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A) if self.A.size else np.zeros(0)

    @property
    def spectral_radius(self) -> float:
        p = self.poles
        return float(np.max(np.abs(p))) if p.size else 0.0

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0 - 1e-12

    def dominant_speed_pole(self) -> complex:
        """The closed-loop pole that carries most of the V_L response to a Vd step (largest residue weight)."""
        w, V = np.linalg.eig(self.A)
        try:
            left = np.linalg.solve(V, self.B)       # modal inputs
        except np.linalg.LinAlgError:  # a defective A (rough, delay 3: repeated poles): least-squares modal inputs
            left = np.linalg.lstsq(V, self.B, rcond=None)[0]
        right = self.C["V_L"] @ V                    # modal outputs
        weight = np.abs(right * left.ravel()) / np.maximum(1e-300, np.abs(1 - w))
        return complex(w[int(np.argmax(weight))])

    def step(self, n: int, dv: float = 1.0) -> dict[str, np.ndarray]:
        """Response to a Vd step of ``dv`` applied from sample 0 (state 0 there): ``V_L``, ``T1``, ``T2``."""
        X = np.zeros(self.A.shape[0])
        out = {k: np.empty(n) for k in self.C}
        for k in range(n):
            for key, c in self.C.items():
                out[key][k] = float(c @ X) + self.D[key] * dv
            X = self.A @ X + self.B.ravel() * dv
        return out


def sampled_loop(plant: control.StateSpace, gains: ControllerGains, h: float, delay: int = 0) -> SampledLoop:
    """Close the loop of a continuous plant model with a memoryless controller, sampled at ``h``.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous model with inputs T1, T2 and outputs that include every controller input (labels via
        :func:`her_cosim.linearize.label`) and ``V_L``; or its ZOH discretisation with ``dt == h``.
    gains : ControllerGains
        The controller's linearisation.
    h : float
        Master step (s); zero-order hold of the torques.
    delay : int
        Extra samples of delay between the controller and the plant.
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
    with_prev = bool(np.any(Dm != 0.0) or Dd[v_row].any())  # outputs read before the new torques are set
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


# --------------------------------------------------------------------------------------------------
# Margins


@dataclass
class Margins:
    """Classical and disk margins of one SISO discrete loop ``L`` (negative feedback, ``1 + L``).

    Attributes
    ----------
    gm : float
        Gain margin (ratio): the smallest factor > 1 that destabilises (inf when no phase crossover).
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
        return 20 * math.log10(self.gm) if 0 < self.gm < math.inf else math.inf


def _freq(L: control.StateSpace, w: np.ndarray) -> np.ndarray:
    """L(exp(j w h)) for a discrete SISO state-space model (inf where zI - A is singular)."""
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
    """Margins of a discrete SISO loop ``L`` with python-control, guarded against its discrete-time
    pitfalls (module docstring): python-control's crossovers are checked on the unit circle, crossings it
    missed are found on a grid (ending exactly at pi/h) and refined, the Nyquist point is always examined."""
    h = float(L.dt)
    wN = math.pi / h
    grid = np.unique(np.concatenate([np.geomspace(wN * 1e-6, wN, n_grid), [wN]]))
    grid = grid[grid <= wN]
    Lw = _freq(L, grid)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        try:
            _, _, _, wpcs, wgcs, _ = control.stability_margins(L, returnall=True)
        except Exception:  # a failure of the polynomial method leaves the grid search alone
            wpcs, wgcs = [], []

    def im(w: float) -> float:
        return float(_freq(L, np.array([w]))[0].imag)

    def mag1(w: float) -> float:
        return float(abs(_freq(L, np.array([w]))[0]) - 1.0)

    # Phase crossovers: L(e^{jwh}) real and negative.
    pc: list[float] = []
    for w in np.atleast_1d(wpcs):
        w = float(w)
        if 0 < w <= wN * (1 + 1e-9):
            v = _freq(L, np.array([min(w, wN)]))[0]
            if np.isfinite(v) and v.real < 0 and abs(v.imag) <= 1e-6 * max(1.0, abs(v)):
                pc.append(min(w, wN))
    s = np.sign(Lw.imag)
    for k in np.flatnonzero((s[:-1] * s[1:] < 0) & np.isfinite(Lw[:-1]) & np.isfinite(Lw[1:])):
        try:
            w = brentq(im, grid[k], grid[k + 1], xtol=1e-12 * grid[k + 1])
        except ValueError:
            continue
        if _freq(L, np.array([w]))[0].real < 0:
            pc.append(w)
    vN = _freq(L, np.array([wN]))[0]
    if np.isfinite(vN) and vN.real < 0:   # real at z = -1 for a real system: -180 deg there
        pc.append(wN)
    # Gain crossovers: |L| = 1.
    gc: list[float] = []
    for w in np.atleast_1d(wgcs):
        w = float(w)
        if 0 < w <= wN and abs(mag1(w)) < 1e-6:
            gc.append(w)
    g = np.abs(Lw) - 1.0
    for k in np.flatnonzero((np.sign(g[:-1]) * np.sign(g[1:]) < 0) & np.isfinite(g[:-1]) & np.isfinite(g[1:])):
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
        f = 1.0 / abs(_freq(L, np.array([w]))[0])
        if f > 1 and f < gm:
            gm, wpc = f, w
        elif f < 1 and f > gm_lower:
            gm_lower = f
    pm, wgc, dm = math.inf, math.nan, math.inf
    for w in gc:
        ph = float(np.angle(_freq(L, np.array([w]))[0]))       # (-pi, pi]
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
    # Balanced disk margin (skew 0), as control.disk_margins computes it for a SISO loop (the same formula on
    # the same grid, vectorised: alpha = 1 / max |S - 1/2|; the test compares both).
    peak = float(np.max(np.abs(S[np.isfinite(S)] - 0.5))) if np.any(np.isfinite(S)) else math.inf
    disk = 1.0 / peak if peak > 0 else math.inf
    disk_gm = (1 + disk / 2) / (1 - disk / 2) if disk < 2 else math.inf
    disk_pm = math.degrees(2 * math.atan(disk / 2))
    return Margins(float(gm), float(gm_lower), float(wpc), float(pm), float(wgc), float(dm), ms, float(disk),
                   float(disk_gm), float(disk_pm))


# --------------------------------------------------------------------------------------------------
# Sweeps


def max_stable_kp(stable: Callable[[float], bool], h: float, kp_min: float = 0.05, rtol: float = 1e-3) -> float:
    """The smallest Kp above which ``stable(Kp)`` first fails (log grid up to 50/h, then bisection).

    Returns inf when every Kp of the grid is stable and nan when none is.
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


# --------------------------------------------------------------------------------------------------
# Analysis of a scenario


@dataclass
class PointModel:
    """A linearised operating point for one controller."""

    point: OperatingPoint
    plant: control.StateSpace  # continuous, along the terrain (x removed)
    controller: str
    overrides: Mapping[str, Any]
    _zoh: dict[float, control.StateSpace] = field(default_factory=dict)

    def loop(self, Kp: float, h: float, delay: int) -> SampledLoop:
        g = controller_gains(self.controller, Kp, self.point.meas, self.point.Vd, self.overrides)
        if h not in self._zoh:
            self._zoh[h] = control.c2d(self.plant, h, "zoh")
        return sampled_loop(self._zoh[h], g, h, delay)


_CASES = {0.0: "segment of S in D", 1.0: "vertex of D (S misses D)", 2.0: "front contact lost",
          3.0: "rear contact lost", 4.0: "both contacts lost"}


@dataclass
class KpLimit:
    """What sets the largest stable Kp of one point: the closed loop just below and just above the limit.

    Attributes
    ----------
    point : int
        Index of the point; ``label`` its label.
    kp : float
        The largest stable Kp there (inf when none was found up to 50/h).
    kp_above : float
        The Kp the unstable loop is examined at (``kp (1 + rtol)``; 50/h when ``kp`` is inf).
    radius_below : float
        Spectral radius at ``kp``.
    z : complex
        The closed-loop eigenvalue of largest modulus at ``kp_above``; ``s = ln(z) / h`` (1/s),
        ``freq`` = |Im s| / (2 pi) (Hz), ``damping`` = -Re s / |s|.
    state : str
        The state with the largest eigenvector component of ``z`` (SI units).
    dTdV_below, dTdV_above : float
        max_i |dT_i/dV_L| of the controller's linearisation at ``kp`` and at ``kp_above`` (N.m s/m): 0 means
        the speed loop is open (the torques do not depend on the speed).
    case_below, case_above : str
        DRTC's case at the two gains (module ``controllers.drtc``; "" for a controller without one).
    kp_vertex : float
        DRTC above the limit on a vertex of D: the Kp at which ``Kp (Vd - V_L)`` equals the vertex's predicted
        a_L (the demanded acceleration leaves the admissible range), else nan.
    jump : bool
        The controller's linearisation switches between the two gains (its chosen case changes or its
        Jacobian ``Ky`` changes by more than 5 %, for a 0.2 % change of Kp): the loop changes structure, the
        limit is not a sampled-loop pole moving out continuously.
    plant_mode : complex
        The least stable eigenvalue of the continuous plant alone (torques frozen), 1/s.
    """

    point: int
    label: str
    kp: float
    kp_above: float
    radius_below: float
    z: complex
    s: complex
    freq: float
    damping: float
    state: str
    dTdV_below: float
    dTdV_above: float
    case_below: str
    case_above: str
    kp_vertex: float
    jump: bool
    plant_mode: complex = 0j

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        for k in ("z", "s", "plant_mode"):
            d[k] = [d[k].real, d[k].imag]
        return {k: (None if isinstance(v, float) and math.isnan(v) else
                    ("inf" if isinstance(v, float) and math.isinf(v) else v)) for k, v in d.items()}

    def sentence(self, h: float) -> str:
        """One generated sentence on the mechanism."""
        if math.isnan(self.kp):
            return f"{self.label} is unstable at every Kp of the grid"
        if not math.isfinite(self.kp):
            txt = (f"no limit up to 50/h = {self.kp_above:.4g} 1/s at {self.label} (spectral radius "
                   f"{abs(self.z):.6g} there")
            if self.case_above:
                txt += f"; DRTC on a {self.case_above}"
            if self.dTdV_above == 0.0:
                txt += (", dT/dV_L = 0: the speed loop is open, and the plant's least stable mode with the torques "
                        f"frozen, s = {self.plant_mode.real:.3g} 1/s, is stable")
            return txt + ")"
        f = f"{self.freq:.3g} Hz" if self.freq > 0 else "real"
        txt = (f"Kp = {self.kp:.4g} 1/s set by {self.label}: above it the eigenvalue z = {self.z.real:.7g}"
               f"{self.z.imag:+.3g}j (s = {self.s.real:.4g}{self.s.imag:+.4g}j 1/s, {f}, damping "
               f"{self.damping:.3g}, dominant state {self.state}) leaves the unit circle")
        if self.jump:
            txt += (f" (spectral radius {self.radius_below:.4g} at the limit): the controller's linearisation "
                    f"switches (max |dT/dV_L| {self.dTdV_below:.4g} -> {self.dTdV_above:.4g} N.m s/m")
            if self.case_below != self.case_above:
                txt += f"; DRTC's chosen point: {self.case_below} -> {self.case_above}"
            txt += ")"
            if self.dTdV_above == 0.0:
                txt += (", the speed loop opens and the plant's own drift mode (torques frozen: s = "
                        f"{self.plant_mode.real:.3g} 1/s) is left")
            if math.isfinite(self.kp_vertex):
                txt += (f"; Kp (Vd - V_L) reaches the vertex's predicted a_L at Kp = {self.kp_vertex:.4g} 1/s, "
                        "independent of h and of the delay")
        else:
            txt += f" continuously (a sampled-loop pole; radius {self.radius_below:.6g} at the limit)"
        return txt


def _state_names(model: "PointModel", lp: SampledLoop) -> list[str]:
    names = list(model.plant.state_labels)
    names += [f"T{i + 1} delayed {k + 1}" for k in range(lp.delay) for i in range(2)]
    names += [f"T{i + 1} applied" for i in range(lp.A.shape[0] - len(names))]
    return names


def kp_limit(model: "PointModel", index: int, kp: float, h: float, delay: int, rtol: float = 2e-3) -> KpLimit:
    """Examine the closed loop of ``model`` at its largest stable Kp ``kp`` and just above it."""
    from .simulate import make_controller

    p = model.point
    top = 50.0 / h
    k_hi = kp * (1 + rtol) if math.isfinite(kp) else top
    k_lo = kp if math.isfinite(kp) else top
    below, above = model.loop(k_lo, h, delay), model.loop(k_hi, h, delay)
    w, V = np.linalg.eig(above.A)
    j = int(np.argmax(np.abs(w)))
    z = complex(w[j])
    s = complex(np.log(z + 0j)) / h
    v = np.abs(V[:, j])
    state = _state_names(model, above)[int(np.argmax(v))]

    g_lo = controller_gains(model.controller, k_lo, p.meas, p.Vd, model.overrides)
    g_hi = controller_gains(model.controller, k_hi, p.meas, p.Vd, model.overrides)

    def dtdv(g: ControllerGains) -> float:
        return float(np.max(np.abs(g.Ky[:, g.inputs.index("V_L")]))) if "V_L" in g.inputs else math.nan

    def diag(k: float) -> dict[str, float]:
        ctrl = make_controller(model.controller, p.Vd, {**dict(model.overrides), "Kp": float(k)})
        return dict(ctrl(0.0, p.meas).diag)

    d_lo, d_hi = diag(k_lo), diag(k_hi)
    case_lo = _CASES.get(d_lo.get("case"), "") if "case" in d_lo else ""
    case_hi = _CASES.get(d_hi.get("case"), "") if "case" in d_hi else ""
    e = p.Vd - float(p.meas["V_L"])
    kv = math.nan
    if d_hi.get("case") == 1.0 and e != 0.0 and "a_pred" in d_hi:
        kv = float(d_hi["a_pred"]) / e
        kv = kv if kv > 0 else math.nan
    switched = (d_lo.get("case") != d_hi.get("case")
                or np.linalg.norm(g_hi.Ky - g_lo.Ky) > 0.05 * max(np.linalg.norm(g_lo.Ky), 1e-300))
    wp = np.linalg.eigvals(np.asarray(model.plant.A, dtype=float))
    pm = complex(wp[int(np.argmax(wp.real))]) if wp.size else 0j
    return KpLimit(index, p.label, float(kp), float(k_hi), below.spectral_radius, z, s, abs(s.imag) / (2 * math.pi),
                   -s.real / abs(s) if abs(s) > 0 else 0.0, state, dtdv(g_lo), dtdv(g_hi), case_lo, case_hi, kv,
                   bool(switched and math.isfinite(kp)), pm)


def operating_points(scenario: Scenario, controller: str, times: Sequence[float] | None = None,
                     fmu: Path | None = None) -> list[PointModel]:
    """The points a scenario is analysed at: the trim for a constant slope, otherwise frozen points of a
    co-simulated run with ``controller`` (at ``times``, default 7 points from 1 s to t_end - 1 s)."""
    from .simulate import make_controller, simulate

    overrides = dict(scenario.control)
    t = scenario.terrain
    if t.kind == "slope" or (t.kind == "sine" and t.amplitude == 0.0):
        ctrl = make_controller(controller, scenario.Vd, overrides)
        params = {k: v for k, v in scenario.fmu_parameters().items() if not k.startswith("terrain.")}
        pts = [trim_slope(t.slope, scenario.Vd, ctrl, params, fmu)]
    else:
        res = simulate(scenario, controller, fmu=fmu)
        if times is None:
            t_last = float(res["time"][-1])
            times = np.linspace(min(1.0, 0.2 * t_last), max(t_last - 1.0, 0.8 * t_last), 7)
        pts = frozen_points(res, times, scenario.fmu_parameters(), scenario.Vd, fmu)
        if not pts:
            raise StabilityError(f"scenario {scenario.id!r}: the run with {controller} gave no operating point")
    models = []
    for p in pts:
        lin = along_terrain(linearize(p, fmu=fmu), p.slope)
        models.append(PointModel(p, lin, controller, overrides))
    return models


@dataclass
class Analysis:
    """Result of :func:`analyse`: per controller, the points, the margins rows and the largest stable Kp."""

    scenario: Scenario
    hs: tuple[float, ...]
    kps: tuple[float, ...]
    delays: tuple[int, ...]
    models: dict[str, list[PointModel]]
    rows: list[dict[str, Any]] = field(default_factory=list)
    max_kp: dict[str, dict[float, dict[int, float]]] = field(default_factory=dict)
    max_kp_points: dict[str, dict[float, dict[int, list[float]]]] = field(default_factory=dict)
    limits: dict[str, dict[float, dict[int, KpLimit]]] = field(default_factory=dict)
    point_limits: dict[str, dict[int, list[KpLimit]]] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        def num(v: Any) -> Any:
            if isinstance(v, float) and not math.isfinite(v):
                return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
            return v

        out: dict[str, Any] = {"scenario": self.scenario.id, "h": list(self.hs), "kp": list(self.kps),
                               "delay": list(self.delays), "controllers": {}}
        for c, models in self.models.items():
            out["controllers"][c] = {
                "points": [{"label": m.point.label, "time": m.point.time, "q": list(m.point.q),
                            "u": list(m.point.u), "slope": m.point.slope, "residual": m.point.residual}
                           for m in models],
                "margins": [{k: num(v) for k, v in r.items() if k not in ("controller",)}
                            for r in self.rows if r["controller"] == c],
                "max_stable_kp": {f"{h:g}": {str(d): num(v) for d, v in by_d.items()}
                                  for h, by_d in self.max_kp[c].items()},
                "max_stable_kp_points": {f"{h:g}": {str(d): [num(v) for v in vs] for d, vs in by_d.items()}
                                         for h, by_d in self.max_kp_points[c].items()},
                "kp_limit": {f"{h:g}": {str(d): lim.to_json() for d, lim in by_d.items()}
                             for h, by_d in self.limits.get(c, {}).items()},
                "kp_limit_points": {str(d): [lim.to_json() for lim in lims]
                                    for d, lims in self.point_limits.get(c, {}).items()},
            }
        return out


def analyse(scenario: Scenario, controllers: Sequence[str] = CONTROLLERS, hs: Sequence[float] = DEFAULT_H,
            kps: Sequence[float] | None = None, delays: Sequence[int] = (0, 1), times: Sequence[float] | None = None,
            fmu: Path | None = None) -> Analysis:
    """Margins for every controller x point x h x Kp x delay, and the largest stable Kp per h and delay
    (the smallest over the points: the frozen points of an uneven terrain are all required to be stable)."""
    for c in controllers:
        if c not in CONTROLLERS:
            raise StabilityError(f"unknown controller {c!r}: use {', '.join(CONTROLLERS)}")
    for h in hs:
        if not (h > 0 and math.isfinite(h)):
            raise StabilityError(f"--h values must be positive, not {h!r}")
    if kps is None:
        kps = (float(scenario.control.get("Kp", _KP_NOMINAL)),)
    for kp in kps:
        if not (kp > 0 and math.isfinite(kp)):
            raise StabilityError(f"--kp values must be positive, not {kp!r}")
    an = Analysis(scenario, tuple(hs), tuple(kps), tuple(sorted(set(int(d) for d in delays))),
                  {c: operating_points(scenario, c, times, fmu) for c in controllers})
    for c, models in an.models.items():
        an.max_kp[c] = {}
        an.max_kp_points[c] = {}
        for h in an.hs:
            an.max_kp[c][h] = {}
            an.max_kp_points[c][h] = {}
            for d in an.delays:
                per_point = [max_stable_kp(lambda kp, m=m: m.loop(kp, h, d).stable, h) for m in models]
                an.max_kp_points[c][h][d] = per_point
                an.max_kp[c][h][d] = float(np.nanmin(per_point)) if per_point else math.nan
                if per_point:  # the point that sets the limit (as nanmin: a point with no stable Kp is left out)
                    kk = [math.inf if math.isnan(k) else k for k in per_point]
                    i = int(np.argmin(kk))
                    an.limits.setdefault(c, {}).setdefault(h, {})[d] = kp_limit(models[i], i, per_point[i], h, d)
                    if h == an.hs[0]:
                        an.point_limits.setdefault(c, {})[d] = [kp_limit(m, j, k, h, d)
                                                                for j, (m, k) in enumerate(zip(models, per_point))]
            for kp in an.kps:
                for d in an.delays:
                    for i, m in enumerate(models):
                        lp = m.loop(kp, h, d)
                        row: dict[str, Any] = {"controller": c, "point": i, "label": m.point.label, "h": h,
                                               "kp": kp, "delay": d, "stable": lp.stable,
                                               "spectral_radius": lp.spectral_radius}
                        zd = lp.dominant_speed_pole()
                        row["speed_pole"] = [zd.real, zd.imag]
                        for name, L in lp.open_loops.items():
                            mg = loop_margins(L)
                            for k, v in asdict(mg).items():
                                row[f"{name}.{k}"] = v
                        an.rows.append(row)
    return an


# --------------------------------------------------------------------------------------------------
# Report


def _fmt(v: Any, unit: str = "", digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        return f"{v:.{digits}g}{unit}"
    return f"{v}{unit}"


def summary_rows(an: Analysis, h: float, kp: float) -> list[list[str]]:
    """One line per controller x delay at (h, kp): worst case over the points of each margin."""
    lines = []
    for c in an.models:
        for d in an.delays:
            rows = [r for r in an.rows if r["controller"] == c and r["h"] == h and r["kp"] == kp and r["delay"] == d]
            if not rows:
                continue
            def worst(key: str, fn=min) -> float:
                vals = [r[key] for r in rows if isinstance(r.get(key), float) and not math.isnan(r[key])]
                return fn(vals) if vals else math.nan
            lines.append([c.upper(), str(d), _fmt(all(r["stable"] for r in rows)),
                          _fmt(worst("V_L.gm")), _fmt(worst("V_L.pm"), "°"), _fmt(worst("V_L.dm") * 1e3, " ms"),
                          _fmt(worst("V_L.disk")), _fmt(worst("V_L.ms", max)),
                          _fmt(worst("T1.gm")), _fmt(worst("T1.pm"), "°"),
                          _fmt(worst("T2.gm")), _fmt(worst("T2.pm"), "°"),
                          _fmt(max(r["spectral_radius"] for r in rows), digits=6)])
    return lines


SUMMARY_HEADER = ["controller", "delay", "stable", "GM V_L", "PM V_L", "DM V_L", "disk α V_L", "Ms V_L",
                  "GM T1", "PM T1", "GM T2", "PM T2", "max |z|"]


def kp_rows(an: Analysis) -> tuple[list[str], list[list[str]]]:
    header = ["controller", "delay"] + [f"h = {h * 1e3:g} ms" for h in an.hs]
    lines = []
    for c in an.models:
        for d in an.delays:
            lines.append([c.upper(), str(d)] + [_fmt(an.max_kp[c][h][d], digits=4) for h in an.hs])
    header2 = header + []
    return header2, lines


def _html_escape(text: str) -> str:
    import html

    return html.escape(text)


LIMIT_HEADER = ["controller", "delay", "h", "largest stable Kp", "point", "z above", "s (1/s)", "dominant state",
                "mechanism"]


def limit_rows(an: Analysis) -> tuple[list[str], list[list[str]], list[str]]:
    """Table of what sets each largest stable Kp, and generated sentences at the first h (the limiting point of
    each controller and delay, then the points with no limit)."""
    rows, notes = [], []
    for c in an.models:
        for d in an.delays:
            for h in an.hs:
                lim = an.limits.get(c, {}).get(h, {}).get(d)
                if lim is None or not math.isfinite(lim.kp):
                    continue
                if lim.jump:
                    mech = "switch"
                    if lim.case_below != lim.case_above:
                        mech += f": {lim.case_below} -> {lim.case_above}"
                    if lim.dTdV_above == 0.0:
                        mech += ", speed loop open"
                else:
                    mech = "pole"
                rows.append([c.upper(), str(d), f"{h * 1e3:g} ms", _fmt(lim.kp, digits=4), lim.label,
                             f"{lim.z.real:.7g}{lim.z.imag:+.3g}j", f"{lim.s.real:.3g}{lim.s.imag:+.4g}j",
                             lim.state, mech])
            h0 = an.hs[0]
            lim = an.limits.get(c, {}).get(h0, {}).get(d)
            if lim is not None:
                notes.append(f"{c.upper()}, delay {d}: " + lim.sentence(h0) + ".")
            others = [x for x in an.point_limits.get(c, {}).get(d, []) if not math.isfinite(x.kp)]
            for x in others:
                notes.append(f"{c.upper()}, delay {d}: " + x.sentence(h0) + ".")
    return LIMIT_HEADER, rows, notes


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _html_table(header: list[str], rows: list[list[str]]) -> str:
    import html

    h = "".join(f"<th>{html.escape(c)}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def figures(an: Analysis, out: Path, h: float, kp: float, h_locus: float) -> list[tuple[str, str]]:
    """Bode and Nyquist of L at V_L (all controllers, first point, delay 0 and the largest delay) and the root
    locus in Kp at ``h_locus``; returns (file name, caption) pairs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sid = an.scenario.id
    made = []

    def critical(c: str) -> PointModel:
        """The point with the smallest largest-stable Kp at h_locus (the only one on a slope)."""
        models = an.models[c]
        kk = [k if math.isfinite(k) else math.inf for k in an.max_kp_points[c][h_locus][an.delays[0]]]
        return models[int(np.argmin(kk))] if kk else models[0]

    colors = {"drtc": "tab:blue", "tvc": "tab:red"}
    styles = {0: "-", 1: "--", 2: ":"}
    wN = math.pi / h
    w = np.geomspace(wN * 1e-5, wN, 1500)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for c, models in an.models.items():
        for d in an.delays:
            L = critical(c).loop(kp, h, d).open_loops["V_L"]
            Lw = _freq(L, w)
            Lw = np.where(np.abs(Lw) > 1e-300, Lw, 1e-300)
            ls = styles.get(d, "-.")
            lw = 3.5 if c == "drtc" else 1.4
            ax1.semilogx(w, 20 * np.log10(np.abs(Lw)), ls, color=colors.get(c), lw=lw, alpha=0.8,
                         label=f"{c.upper()}, delay {d}")
            ax2.semilogx(w, np.degrees(np.unwrap(np.angle(Lw))), ls, color=colors.get(c), lw=lw, alpha=0.8)
    for ax in (ax1, ax2):
        ax.axvline(wN, color="k", lw=0.8, ls=":")
        ax.grid(True, which="both", alpha=0.3)
    ax1.axhline(0, color="k", lw=0.8)
    ax2.axhline(-180, color="k", lw=0.8)
    ax1.set_ylabel("|L| (dB)")
    ax2.set_ylabel("phase L (deg)")
    ax2.set_xlabel("ω (rad/s); dotted: Nyquist π/h")
    ax1.legend(fontsize=8)
    ax1.set_title(f"{sid}: speed loop broken at V_L, Kp = {kp:g} 1/s, h = {h * 1e3:g} ms")
    fig.tight_layout()
    name = f"bode_{sid}.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    made.append((name, f"Bode plot of the speed-loop return ratio L at V_L ({sid}, h = {h * 1e3:g} ms, "
                       f"Kp = {kp:g} 1/s; points: " + ", ".join(f"{c.upper()} {critical(c).point.label}"
                                                               for c in an.models) + ")."))

    fig, ax = plt.subplots(figsize=(7, 6.5))
    wL = np.geomspace(math.pi / h_locus * 1e-5, math.pi / h_locus, 1500)
    for c, models in an.models.items():
        for d in an.delays:
            kmax = an.max_kp[c][h_locus][d]
            for kk, ls in ((kp, "-"), (0.8 * kmax, "--")):
                if not math.isfinite(kk):
                    continue
                L = critical(c).loop(kk, h_locus, d).open_loops["V_L"]
                Lw = _freq(L, wL)
                mk = "o" if d == 0 else "s"
                line, = ax.plot(Lw.real, Lw.imag, ls, color=colors.get(c), lw=2.5 if c == "drtc" else 1.2,
                                alpha=0.8, label=f"{c.upper()}, delay {d}, Kp = {kk:.3g}")
                ax.plot(Lw.real, -Lw.imag, ls, color=colors.get(c), alpha=0.25)
                ax.plot([Lw[-1].real], [Lw[-1].imag], mk, color=colors.get(c), ms=5)
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="0.6", lw=0.8)
    ax.plot([-1], [0], "k+", ms=14, mew=2)
    ax.set_xlim(-2.0, 1.0)
    ax.set_ylim(-1.8, 1.8)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("Re L")
    ax.set_ylabel("Im L")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title(f"{sid}: Nyquist of L at V_L, h = {h_locus * 1e3:g} ms\n"
                 f"solid: Kp = {kp:g} 1/s, dashed: 0.8 x largest stable Kp; marker: Nyquist point")
    fig.tight_layout()
    name = f"nyquist_{sid}.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    made.append((name, f"Nyquist plot of L at V_L ({sid}, h = {h_locus * 1e3:g} ms) at the nominal Kp and at 0.8 "
                       "times the largest stable Kp; light: negative frequencies, grey: unit circle."))

    fig, axes = plt.subplots(1, len(an.models), figsize=(6 * len(an.models), 5.5), squeeze=False)
    for ax, (c, models) in zip(axes[0], an.models.items()):
        m = critical(c)
        for d in an.delays:
            kmax = an.max_kp[c][h_locus][d]
            top = 1.5 * kmax if math.isfinite(kmax) else 100.0 / h_locus
            kgrid = np.geomspace(0.1, top, 120)
            pts = np.array([m.loop(float(k), h_locus, d).poles for k in kgrid])
            sc = None
            for j in range(pts.shape[1]):
                sc = ax.scatter(pts[:, j].real, pts[:, j].imag, c=np.log10(kgrid), s=5 if d == 0 else 14,
                                cmap="viridis", marker="o" if d == 0 else "x", linewidths=0.8)
            if sc is not None and d == an.delays[0]:
                cb = fig.colorbar(sc, ax=ax)
                cb.set_label("log10 Kp (1/s)")
        ax.plot(np.cos(th), np.sin(th), color="k", lw=0.8)
        ax.set_aspect("equal")
        ax.set_xlim(-1.6, 1.3)
        ax.set_ylim(-1.3, 1.3)
        ax.grid(True, alpha=0.3)
        ax.set_title(f"{c.upper()} ({m.point.label}): closed-loop poles vs Kp, h = {h_locus * 1e3:g} ms\n"
                     f"o: no extra delay, x: {max(an.delays)} sample(s) of delay")
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
    fig.tight_layout()
    name = f"rootlocus_{sid}.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    made.append((name, f"Root locus in Kp ({sid}, h = {h_locus * 1e3:g} ms, at the point of each controller with "
                       "the smallest largest-stable Kp): the closed-loop poles from the numerical linearisation at "
                       "each Kp; unit circle in black."))
    return made


def write_report(analyses: Sequence[Analysis], out: Path, command: str = "") -> Path:
    """Write ``out/index.html``, ``out/README.md``, ``out/stability.json`` and the figures."""
    out.mkdir(parents=True, exist_ok=True)
    md = ["# Stability of the sampled speed loops", "",
          f"Generated by `{command or 'her-cosim stability'}` from the FMU's linearisation (Model Exchange, "
          "directional derivatives) and each controller's numerical linearisation. Do not edit.", "",
          "Loop: outputs read at t_k, torques held over [t_k, t_k + h) (ZOH), plus the extra samples of delay "
          "given; margins of the return ratio L (1 + L) broken at V_L and at each torque input with the other "
          "loops closed; GM as a ratio, DM the delay margin, disk α the balanced disk margin, Ms the "
          "sensitivity peak, max |z| the closed-loop spectral radius. On uneven terrain the points are frozen "
          "instants of a co-simulated run and each entry is the worst case over them.", ""]
    body = []
    for an in analyses:
        sc = an.scenario
        h0 = an.hs[0]
        md += [f"## {sc.id}: {sc.description}", ""]
        body.append(f"<h2>{sc.id}: {sc.description}</h2>")
        pts = ["| controller | point | q (x, y, α, vx, vy, ω) | T1, T2 (N.m) | slope | accel. residual (m/s2) |",
               "|---|---|---|---|---|---|"]
        for c, models in an.models.items():
            for m in models:
                p = m.point
                pts.append(f"| {c.upper()} | {p.label} | {', '.join(f'{v:.4g}' for v in p.q)} | "
                           f"{p.u[0]:.4g}, {p.u[1]:.4g} | {p.slope:.4g} | {p.residual:.3g} |")
        md += ["Operating points:", "", *pts, ""]
        body.append("<p>Operating points:</p>" + _md_to_html_table(pts))
        for kp in an.kps:
            t = _md_table(SUMMARY_HEADER, summary_rows(an, h0, kp))
            md += [f"Margins at h = {h0 * 1e3:g} ms, Kp = {kp:g} 1/s:", "", t, ""]
            body.append(f"<p>Margins at h = {h0 * 1e3:g} ms, Kp = {kp:g} 1/s:</p>" +
                        _html_table(SUMMARY_HEADER, summary_rows(an, h0, kp)))
        hdr, rows = kp_rows(an)
        md += ["Largest stable Kp (1/s) by master step and extra delay (samples); theory for a pure sampled "
               "integrator: 2/h without delay, 1/h with one sample:", "", _md_table(hdr, rows), ""]
        body.append("<p>Largest stable Kp (1/s) by master step and extra delay:</p>" + _html_table(hdr, rows))
        lhdr, lrows, notes = limit_rows(an)
        if lrows:
            intro = ("What sets each largest stable Kp: the point with the smallest limit and the closed-loop eigenvalue "
                     "of largest modulus just above it (0.2 % higher Kp; s = ln(z)/h, dominant state = largest "
                     "eigenvector component, SI units); 'switch' when the controller's own linearisation changes "
                     "there (its chosen case, or its Jacobian by > 5 %), 'pole' when a sampled-loop pole moves out "
                     "continuously:")
            md += [intro, "", _md_table(lhdr, lrows), "", f"At h = {h0 * 1e3:g} ms:", ""]
            md += [f"- {n}" for n in notes] + [""]
            body.append(f"<p>{intro}</p>" + _html_table(lhdr, lrows) + f"<p>At h = {h0 * 1e3:g} ms:</p><ul>"
                        + "".join(f"<li>{_html_escape(n)}</li>" for n in notes) + "</ul>")
        h_locus = 0.02 if 0.02 in an.hs else an.hs[-1]
        for name, cap in figures(an, out, h0, an.kps[0], h_locus):
            md += [f"![{cap}]({name})", "", f"*{cap}*", ""]
            body.append(f'<figure><img src="{name}" alt="{cap}"><figcaption>{cap}</figcaption></figure>')
    (out / "README.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    html_doc = ("<!doctype html><html><head><meta charset='utf-8'><title>HER stability</title>"
                "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
                "td,th{border:1px solid #aaa;padding:2px 6px;font-size:90%}img{max-width:100%}</style></head><body>"
                "<h1>Stability of the sampled speed loops</h1>"
                f"<p>Generated by <code>{command or 'her-cosim stability'}</code>. Do not edit.</p>"
                + "".join(body) + "</body></html>\n")
    (out / "index.html").write_text(html_doc, encoding="utf-8")
    (out / "stability.json").write_text(json.dumps({a.scenario.id: a.to_json() for a in analyses}, indent=1) + "\n",
                                        encoding="utf-8")
    return out / "index.html"


def _md_to_html_table(lines: list[str]) -> str:
    cells = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines if not ln.startswith("|---")]
    return _html_table(cells[0], cells[1:])


def summary_text(an: Analysis) -> str:
    """The margins tables at the first h (one per Kp) and the largest stable Kp table, as text.

    Parameters
    ----------
    an : Analysis
        The result of :func:`analyse`.

    Returns
    -------
    str
        Markdown: a heading line, the margins tables and the largest stable Kp table.
    """
    out = [f"== {an.scenario.id}: margins at h = {an.hs[0] * 1e3:g} ms"]
    for kp in an.kps:
        out.append(f"Kp = {kp:g} 1/s")
        out.append(_md_table(SUMMARY_HEADER, summary_rows(an, an.hs[0], kp)))
    hdr, rows = kp_rows(an)
    out.append("largest stable Kp (1/s)")
    out.append(_md_table(hdr, rows))
    return "\n".join(out)
