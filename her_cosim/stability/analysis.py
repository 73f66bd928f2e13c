"""Stability analysis of a scenario: operating points, linearized loops, largest stable Kp.

:func:`analyze` linearizes the FMU (Model Exchange) at a scenario's operating points, closes each
controller's sampled loop for every master step and delay and collects margins, spectral radii and
the largest stable Kp; :func:`kp_limit` says what sets that limit (a pole leaving the unit circle or
a controller switch).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import control
import numpy as np

from ..linearize import (
    OperatingPoint,
    along_terrain,
    frozen_points,
    linearize,
    trim_slope,
)
from ..scenarios import CONTROLLERS, Scenario
from .loops import (
    DEFAULT_H,
    KP_NOMINAL,
    ControllerGains,
    SampledLoop,
    StabilityError,
    controller_gains,
    loop_margins,
    max_stable_kp,
    sampled_loop,
)


@dataclass
class PointModel:
    """A linearized operating point for one controller."""

    point: OperatingPoint
    plant: control.StateSpace  # continuous, along the terrain (x removed)
    controller: str
    overrides: Mapping[str, Any]
    _zoh: dict[float, control.StateSpace] = field(default_factory=dict)

    def loop(self, Kp: float, h: float, delay: int) -> SampledLoop:
        """The sampled loop of this point's controller.

        Parameters
        ----------
        Kp : float
            Speed gain (1/s).
        h : float
            Master step (s).
        delay : int
            Extra samples of delay.

        Returns
        -------
        SampledLoop
            The closed loop (the plant's ZOH discretisation is cached per h).
        """
        g = controller_gains(self.controller, Kp, self.point.meas, self.point.Vd, self.overrides)
        if h not in self._zoh:
            self._zoh[h] = control.c2d(self.plant, h, "zoh")
        return sampled_loop(self._zoh[h], g, h, delay)


_CASES = {0.0: "segment of S in D", 1.0: "vertex of D (S misses D)", 2.0: "front contact lost",
          3.0: "rear contact lost", 4.0: "both contacts lost"}


@dataclass
class KpLimit:
    """What sets the largest stable Kp of one point: the closed loop just below and just above the
    limit.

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
        max_i |dT_i/dV_L| of the controller's linearization at ``kp`` and at ``kp_above`` (N.m s/m):
        0 means the speed loop is open (the torques do not depend on the speed).
    case_below, case_above : str
        DRTC's case at the two gains (module ``controllers.drtc``; "" for a controller without one).
    kp_vertex : float
        DRTC above the limit on a vertex of D: the Kp at which ``Kp (Vd - V_L)`` equals the vertex's
        predicted a_L (the demanded acceleration leaves the admissible range), else nan.
    jump : bool
        The controller's linearization switches between the two gains (its chosen case changes or
        its Jacobian ``Ky`` changes by more than 5 %, for a 0.2 % change of Kp): the loop changes
        structure, the limit is not a sampled-loop pole moving out continuously.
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
        """The limit as JSON-friendly values (complex as [re, im], nan as None).

        Returns
        -------
        dict
            Field name -> value.
        """
        d = asdict(self)
        for k in ("z", "s", "plant_mode"):
            d[k] = [d[k].real, d[k].imag]
        return {k: (None if isinstance(v, float) and math.isnan(v) else
                    ("inf" if isinstance(v, float) and math.isinf(v) else v)) for k, v in d.items()}

    def sentence(self, h: float) -> str:
        """One generated sentence on what sets the limit.

        Parameters
        ----------
        h : float
            The master step of the limit (s).

        Returns
        -------
        str
            The sentence, without a final period.
        """
        if math.isnan(self.kp):
            return f"{self.label} is unstable at every Kp of the grid"
        if not math.isfinite(self.kp):
            txt = (f"no limit up to 50/h = {self.kp_above:.4g} 1/s at {self.label} (spectral "
                   "radius "
                   f"{abs(self.z):.6g} there")
            if self.case_above:
                txt += f"; DRTC on a {self.case_above}"
            if self.dTdV_above == 0.0:
                txt += (", dT/dV_L = 0: the speed loop is open, and the plant's least stable mode "
                        "with the torques "
                        f"frozen, s = {self.plant_mode.real:.3g} 1/s, is stable")
            return txt + ")"
        f = f"{self.freq:.3g} Hz" if self.freq > 0 else "real"
        txt = (f"Kp = {self.kp:.4g} 1/s set by {self.label}: above it the eigenvalue z = "
               f"{self.z.real:.7g}"
               f"{self.z.imag:+.3g}j (s = {self.s.real:.4g}{self.s.imag:+.4g}j 1/s, {f}, damping "
               f"{self.damping:.3g}, dominant state {self.state}) leaves the unit circle")
        if self.jump:
            txt += (f" (spectral radius {self.radius_below:.4g} at the limit): the controller's "
                    "linearization "
                    f"switches (max |dT/dV_L| {self.dTdV_below:.4g} -> {self.dTdV_above:.4g} N.m "
                    "s/m")
            if self.case_below != self.case_above:
                txt += f"; DRTC's chosen point: {self.case_below} -> {self.case_above}"
            txt += ")"
            if self.dTdV_above == 0.0:
                txt += (", the speed loop opens and the plant's own drift mode (torques frozen: s "
                        "= "
                        f"{self.plant_mode.real:.3g} 1/s) is left")
            if math.isfinite(self.kp_vertex):
                txt += ("; Kp (Vd - V_L) reaches the vertex's predicted a_L at Kp = "
                        f"{self.kp_vertex:.4g} 1/s, "
                        "independent of h and of the delay")
        else:
            txt += (f" continuously (a sampled-loop pole; radius {self.radius_below:.6g} at the "
                    "limit)")
        return txt


def _state_names(model: "PointModel", lp: SampledLoop) -> list[str]:
    names = list(model.plant.state_labels)
    names += [f"T{i + 1} delayed {k + 1}" for k in range(lp.delay) for i in range(2)]
    names += [f"T{i + 1} applied" for i in range(lp.A.shape[0] - len(names))]
    return names


def kp_limit(model: "PointModel", index: int, kp: float, h: float, delay: int,
             rtol: float = 2e-3) -> KpLimit:
    """Examine the closed loop of a point at its largest stable Kp and just above it.

    Parameters
    ----------
    model : PointModel
        The point and controller.
    index : int
        The point's index (for the label).
    kp : float
        Its largest stable Kp (1/s; inf or nan when there is none).
    h : float
        Master step (s).
    delay : int
        Extra samples of delay.
    rtol : float
        How far above ``kp`` the loop is examined (relative).

    Returns
    -------
    KpLimit
        The eigenvalue leaving the unit circle, its dominant state, and whether the controller's
        own linearization jumps there (a switch) or a pole moves out continuously.
    """
    from ..simulate import make_controller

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
        return (float(np.max(np.abs(g.Ky[:, g.inputs.index("V_L")]))) if "V_L" in g.inputs
                else math.nan)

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
    return KpLimit(index, p.label, float(kp), float(k_hi), below.spectral_radius, z, s, abs(s.imag)
                   / (2 * math.pi),
                   -s.real / abs(s) if abs(s) > 0 else 0.0, state, dtdv(g_lo), dtdv(g_hi), case_lo,
                   case_hi, kv,
                   bool(switched and math.isfinite(kp)), pm)


def operating_points(scenario: Scenario, controller: str, times: Sequence[float] | None = None,
                     fmu: Path | None = None) -> list[PointModel]:
    """The points a scenario is analysed at, linearized for one controller.

    Parameters
    ----------
    scenario : Scenario
        The scenario: a trim for a constant slope, frozen points of a co-simulated run otherwise.
    controller : str
        ``"drtc"`` or ``"tvc"``.
    times : sequence of float, optional
        Times of the frozen points (s; default 7 points from 1 s to t_end - 1 s).
    fmu : Path, optional
        The FMU file (default :func:`her_cosim.fmu.fmu_path`).

    Returns
    -------
    list of PointModel
        One per point.

    Raises
    ------
    StabilityError
        The run gave no operating point.
    """
    from ..simulate import make_controller, simulate

    overrides = dict(scenario.control)
    t = scenario.terrain
    if t.kind == "slope" or (t.kind == "sine" and t.amplitude == 0.0):
        ctrl = make_controller(controller, scenario.Vd, overrides)
        params = {k: v for k, v in scenario.fmu_parameters().items()
                  if not k.startswith("terrain.")}
        pts = [trim_slope(t.slope, scenario.Vd, ctrl, params, fmu)]
    else:
        res = simulate(scenario, controller, fmu=fmu)
        if times is None:
            t_last = float(res["time"][-1])
            times = np.linspace(min(1.0, 0.2 * t_last), max(t_last - 1.0, 0.8 * t_last), 7)
        pts = frozen_points(res, times, scenario.fmu_parameters(), scenario.Vd, fmu)
        if not pts:
            raise StabilityError(f"scenario {scenario.id!r}: the run with {controller} gave no "
                                 "operating point")
    models = []
    for p in pts:
        lin = along_terrain(linearize(p, fmu=fmu), p.slope)
        models.append(PointModel(p, lin, controller, overrides))
    return models


@dataclass
class Analysis:
    """Result of :func:`analyze`: per controller, the points, the margins rows and the largest
    stable Kp."""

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
        """The analysis as one JSON-friendly dict (what ``--json`` prints).

        Returns
        -------
        dict
            Per controller: points, margins rows, largest stable Kp and what sets it.
        """
        def num(v: Any) -> Any:
            if isinstance(v, float) and not math.isfinite(v):
                return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
            return v

        out: dict[str, Any] = {"scenario": self.scenario.id, "h": list(self.hs),
                               "kp": list(self.kps),
                               "delay": list(self.delays), "controllers": {}}
        for c, models in self.models.items():
            out["controllers"][c] = {
                "points": [{"label": m.point.label, "time": m.point.time, "q": list(m.point.q),
                            "u": list(m.point.u), "slope": m.point.slope,
                            "residual": m.point.residual}
                           for m in models],
                "margins": [{k: num(v) for k, v in r.items() if k not in ("controller",)}
                            for r in self.rows if r["controller"] == c],
                "max_stable_kp": {f"{h:g}": {str(d): num(v) for d, v in by_d.items()}
                                  for h, by_d in self.max_kp[c].items()},
                "max_stable_kp_points": {f"{h:g}": {str(d): [num(v) for v in vs] for d,
                                                    vs in by_d.items()}
                                         for h, by_d in self.max_kp_points[c].items()},
                "kp_limit": {f"{h:g}": {str(d): lim.to_json() for d, lim in by_d.items()}
                             for h, by_d in self.limits.get(c, {}).items()},
                "kp_limit_points": {str(d): [lim.to_json() for lim in lims]
                                    for d, lims in self.point_limits.get(c, {}).items()},
            }
        return out


def analyze(scenario: Scenario, controllers: Sequence[str] = CONTROLLERS,
            hs: Sequence[float] = DEFAULT_H, kps: Sequence[float] | None = None,
            delays: Sequence[int] = (0, 1), times: Sequence[float] | None = None,
            fmu: Path | None = None) -> Analysis:
    """Margins and largest stable Kp of each controller's sampled speed loop in a scenario.

    Every combination controller x operating point x h x Kp x delay gets its margins; the largest
    stable Kp per controller, h and delay is the smallest over the points (the frozen points of an
    uneven terrain must all be stable).

    Parameters
    ----------
    scenario : Scenario
        The scenario (its terrain gives the operating points: a trim on a constant slope, frozen
        points of a co-simulated run otherwise).
    controllers : sequence of str
        Controller names (``"drtc"``, ``"tvc"``).
    hs : sequence of float
        Master steps (s); the first one is the margins table's.
    kps : sequence of float, optional
        Speed gains (1/s) of the margins rows (default: the scenario's Kp).
    delays : sequence of int
        Extra samples of delay analysed.
    times : sequence of float, optional
        Times (s) of the frozen points on an uneven terrain (default: spread over the run).
    fmu : Path, optional
        The FMU file (default :func:`her_cosim.fmu.fmu_path`).

    Returns
    -------
    Analysis
        Points, margins rows, largest stable Kp and what sets it.

    Raises
    ------
    StabilityError
        An unknown controller, a step or gain that is not a positive finite number, or a scenario
        with no operating point.
    """
    for c in controllers:
        if c not in CONTROLLERS:
            raise StabilityError(f"unknown controller {c!r}: use {', '.join(CONTROLLERS)}")
    for h in hs:
        if not (h > 0 and math.isfinite(h)):
            raise StabilityError(f"h values must be positive, not {h!r}")
    if kps is None:
        kps = (float(scenario.control.get("Kp", KP_NOMINAL)),)
    for kp in kps:
        if not (kp > 0 and math.isfinite(kp)):
            raise StabilityError(f"Kp values must be positive, not {kp!r}")
    an = Analysis(scenario, tuple(hs), tuple(kps), tuple(sorted(set(int(d) for d in delays))),
                  {c: operating_points(scenario, c, times, fmu) for c in controllers})
    for c, models in an.models.items():
        an.max_kp[c] = {}
        an.max_kp_points[c] = {}
        for h in an.hs:
            an.max_kp[c][h] = {}
            an.max_kp_points[c][h] = {}
            for d in an.delays:
                per_point = [max_stable_kp(lambda kp, m=m: m.loop(kp, h, d).stable, h)
                             for m in models]
                an.max_kp_points[c][h][d] = per_point
                an.max_kp[c][h][d] = float(np.nanmin(per_point)) if per_point else math.nan
                # the point that sets the limit (as nanmin: a point with no stable Kp is left out)
                if per_point:
                    kk = [math.inf if math.isnan(k) else k for k in per_point]
                    i = int(np.argmin(kk))
                    lim = kp_limit(models[i], i, per_point[i], h, d)
                    an.limits.setdefault(c, {}).setdefault(h, {})[d] = lim
                    if h == an.hs[0]:
                        an.point_limits.setdefault(c, {})[d] = [
                            kp_limit(m, j, k, h, d)
                            for j, (m, k) in enumerate(zip(models, per_point))]
            for kp in an.kps:
                for d in an.delays:
                    for i, m in enumerate(models):
                        lp = m.loop(kp, h, d)
                        row: dict[str, Any] = {"controller": c, "point": i, "label": m.point.label,
                                               "h": h,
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
