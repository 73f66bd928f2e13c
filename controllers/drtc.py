"""Dynamic Rough Terrain Control (DRTC), the paper's Fig. 8 as MODEL.md states it.

Each step: build the admissible rectangle D = [lo1, hi1] x [lo2, hi2] and the line S
(eta1 F1 + eta2 F2 + a0 = a_des) from the measured state (``controllers.traction_model``), then

1. contact loss (the ``wheelI.contact`` flags): front lost -> (lo1, 0), rear lost -> (0, hi2),
   both lost -> (0, 0);
2. S misses D -> the vertex of D whose predicted a_L is closest to a_des. Since eta_i >= 0 the
   predicted a_L grows with each F_i, so that vertex is (lo1, lo2) when a_des is below every
   admissible a_L and (hi1, hi2) when above;
3. otherwise the least-power point of the segment Gamma = S cap D among its ends P1 (least F1,
   largest F2), P2 (largest F1) and its crossings with F1 = 0 and F2 = 0, with power
   P = lambda1 |F1| + lambda2 |F2|, lambda_i = |Vd + omega d_i| / cos delta_i. Candidates whose
   P is within 1e-6 (relative) of the least are tied; ``tie_break="paper"`` takes the first
   tied one in the order P1, P2, F1 = 0, F2 = 0; ``tie_break="utilisation"`` (default) takes
   the tied point of least friction utilisation max_i |F_i| / bound_i, considering also the
   balanced point F_i = b B_i / (eta1 B1 + eta2 B2) (b = a_des - a0, B_i the D bound on the
   side of b's sign) when it lies between tied candidates. Along Gamma the utilisation is
   convex and least at that balanced point, so this is the largest slip margin among the
   (near-)least-power points: on level ground it splits the force in proportion to the bounds
   instead of loading one wheel to its friction limit;
4. T_i = r F_i.

A wheel in contact but with Fs_i = 0 is not "lost": its interval is [0, 0]. A contact with
cos(delta_i) <= ``traction_model.COS_MIN`` gets D_i = [0, 0] and eta_i = 0 (the paper's F_i = 0
as cos delta_i -> 0); with one eta zero, Gamma is a single point; with both zero, D = {(0, 0)}.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from math import cos, sin
from typing import Any, ClassVar, Literal

from controllers.base import Command, ControllerBase, DesiredSpeed
from controllers.params import RobotModel
from controllers.traction_model import COS_MIN, utilisation

__all__ = ["CASE_BOTH_LOST", "CASE_FRONT_LOST", "CASE_REAR_LOST", "CASE_SEGMENT", "CASE_VERTEX",
           "DRTC", "TIE_RTOL"]

CASE_SEGMENT = 0.0
"""diag ``case``: S meets D, least-power point of Gamma."""
CASE_VERTEX = 1.0
"""diag ``case``: S misses D, vertex fallback."""
CASE_FRONT_LOST = 2.0
"""diag ``case``: front contact lost, (lo1, 0)."""
CASE_REAR_LOST = 3.0
"""diag ``case``: rear contact lost, (0, hi2)."""
CASE_BOTH_LOST = 4.0
"""diag ``case``: both contacts lost, (0, 0)."""

TIE_RTOL = 1e-6
"""Relative power difference below which two candidates are tied."""


class DRTC(ControllerBase):
    """Dynamic Rough Terrain Control, ``ctrl(t, meas) -> Command``.

    Parameters
    ----------
    vd : float or callable
        Desired longitudinal speed Vd, m/s, or ``vd(t)``.
    model : RobotModel, optional
        The controller's robot model; DRTC uses m, r, h1, h2, K, c, g, Kp and mu/sf, Fsat_i/sf.
    tie_break : {"utilisation", "paper"}
        How tied least-power candidates are resolved (module docstring, step 3).

    Raises
    ------
    ValueError
        For an unknown ``tie_break`` or a non-finite constant ``vd``.

    Notes
    -----
    Diagnostics (``diag_names``): ``a_des`` = Kp (Vd - V_L) and ``a_pred`` = (26) at the chosen
    forces (m/s^2); ``case`` (``CASE_*`` codes); ``F1``, ``F2`` chosen traction (N); ``lo1``,
    ``hi1``, ``lo2``, ``hi2`` the rectangle D (N); ``N1_pred``, ``N2_pred`` normal forces (7) at
    the chosen forces (N; 0 without contact, nan for a singular contact); ``ratio1``,
    ``ratio2`` = |F_i| / N_i_pred (0 when F_i = 0, nan if N_i_pred <= 0 with F_i != 0, which
    cannot happen for forces in D); ``Fs1``, ``Fs2`` suspension forces (N); ``P_pred`` =
    lambda1 |F1| + lambda2 |F2| (W); ``P_min`` the least power over Gamma (W; P_pred - P_min
    <= TIE_RTOL P_pred is what the tie-break paid), equal to ``P_pred`` in the other cases;
    ``sensor_fault``.
    """

    inputs: ClassVar[tuple[str, ...]] = (
        "V_L", "alpha", "omega",
        "wheel1.xi", "wheel1.xi_dot", "wheel1.gamma", "wheel1.contact",
        "wheel2.xi", "wheel2.xi_dot", "wheel2.gamma", "wheel2.contact",
    )  # fmt: skip
    diag_names: ClassVar[tuple[str, ...]] = (
        "a_des", "a_pred", "case", "F1", "F2", "lo1", "hi1", "lo2", "hi2",
        "N1_pred", "N2_pred", "ratio1", "ratio2", "Fs1", "Fs2", "P_pred", "P_min", "sensor_fault",
    )  # fmt: skip

    def __init__(
        self,
        vd: DesiredSpeed,
        model: RobotModel | None = None,
        *,
        tie_break: Literal["utilisation", "paper"] = "utilisation",
    ) -> None:
        if tie_break not in ("utilisation", "paper"):
            raise ValueError(f"tie_break must be 'utilisation' or 'paper', got {tie_break!r}")
        super().__init__(vd, model)
        p = self.model
        self.tie_break = tie_break
        self._by_utilisation = tie_break == "utilisation"
        self._m, self._g, self._Kp, self._r = p.m, p.g, p.Kp, p.r
        self._h1, self._h2, self._K, self._c = p.h1, p.h2, p.K, p.c
        self._mu, self._Fsat1, self._Fsat2 = p.mu_eff, p.Fsat1_eff, p.Fsat2_eff

    def _command(self, vd: float, values: tuple[Any, ...]) -> Command:
        T1, T2, diag = self._solve(vd, values)
        return Command(T1, T2, dict(zip(self.diag_names, diag)))

    def _solve(self, vd: float, values: Sequence[Any]) -> tuple[float, float, tuple[float, ...]]:
        # Hot path, one Python frame: per wheel the operations of suspension_force,
        # traction_interval (one cos/sin of delta), eta, power_weight and the a0 term of
        # drift_acceleration (controllers.traction_model), in the same order, so the results are
        # bit-identical (tests check it against them). "if bound < hi: hi = bound" is
        # min(hi, bound) (max for lo) without the call. A singular contact (cos <= COS_MIN) has
        # D_i = [0, 0], eta_i = lambda_i = 0 and no a0 term.
        V_L, alpha, omega, xi1, xid1, gam1, c1, xi2, xid2, gam2, c2 = values
        K, c, mu = self._K, self._c, self._mu
        total = 0.0  # drift_acceleration (30)
        delta1 = gam1 - alpha
        delta2 = gam2 - alpha
        Fs1 = -K * xi1 - c * xid1 if c1 else 0.0
        if not Fs1 > 0.0:  # max(0.0, Fs), as suspension_force
            Fs1 = 0.0
        cos1 = cos(delta1)
        if cos1 <= COS_MIN:
            lo1 = hi1 = eta1 = lam1 = sin1 = 0.0
        else:
            sin1 = sin(delta1)
            if Fs1 > 0.0:
                lo1 = -self._Fsat1  # a
                hi1 = self._Fsat1  # b
                if sin1 > 0.0:  # c: N > 0
                    bound = Fs1 / sin1
                    if bound < hi1:
                        hi1 = bound
                elif sin1 < 0.0:  # d: N > 0
                    bound = Fs1 / sin1
                    if bound > lo1:
                        lo1 = bound
                den = cos1 + mu * sin1  # e: F <= mu N
                if den > 0.0:
                    bound = mu * Fs1 / den
                    if bound < hi1:
                        hi1 = bound
                den = cos1 - mu * sin1  # f: -F <= mu N
                if den > 0.0:
                    bound = -mu * Fs1 / den
                    if bound > lo1:
                        lo1 = bound
            else:
                lo1 = hi1 = 0.0
            eta1 = 1.0 / (self._m * cos1)
            lam1 = abs(vd + omega * (self._h1 + xi1)) / cos1
            total += Fs1 * sin1 / cos1
        Fs2 = -K * xi2 - c * xid2 if c2 else 0.0
        if not Fs2 > 0.0:
            Fs2 = 0.0
        cos2 = cos(delta2)
        if cos2 <= COS_MIN:
            lo2 = hi2 = eta2 = lam2 = sin2 = 0.0
        else:
            sin2 = sin(delta2)
            if Fs2 > 0.0:
                lo2 = -self._Fsat2
                hi2 = self._Fsat2
                if sin2 > 0.0:
                    bound = Fs2 / sin2
                    if bound < hi2:
                        hi2 = bound
                elif sin2 < 0.0:
                    bound = Fs2 / sin2
                    if bound > lo2:
                        lo2 = bound
                den = cos2 + mu * sin2
                if den > 0.0:
                    bound = mu * Fs2 / den
                    if bound < hi2:
                        hi2 = bound
                den = cos2 - mu * sin2
                if den > 0.0:
                    bound = -mu * Fs2 / den
                    if bound > lo2:
                        lo2 = bound
            else:
                lo2 = hi2 = 0.0
            eta2 = 1.0 / (self._m * cos2)
            lam2 = abs(vd + omega * (self._h2 + xi2)) / cos2
            total += Fs2 * sin2 / cos2
        a0 = -total / self._m - self._g * math.sin(alpha)
        a_des = self._Kp * (vd - V_L)

        if not (c1 and c2):
            if c1:
                F1, F2, case = lo1, 0.0, CASE_FRONT_LOST
            elif c2:
                F1, F2, case = 0.0, hi2, CASE_REAR_LOST
            else:
                F1, F2, case = 0.0, 0.0, CASE_BOTH_LOST
        else:
            b = a_des - a0
            if b < eta1 * lo1 + eta2 * lo2:
                F1, F2, case = lo1, lo2, CASE_VERTEX
            elif b > eta1 * hi1 + eta2 * hi2:
                F1, F2, case = hi1, hi2, CASE_VERTEX
            else:
                F1, F2, p_min = self._on_segment(b, eta1, eta2, lo1, hi1, lo2, hi2, lam1, lam2)
                case = CASE_SEGMENT

        power = lam1 * abs(F1) + lam2 * abs(F2)
        if case != CASE_SEGMENT:
            p_min = power
        # normal_force (7): nan for a singular contact, 0 without contact; friction_ratio inlined
        if c1:
            N1 = (Fs1 - F1 * sin1) / cos1 if cos1 > COS_MIN else math.nan
            ratio1 = 0.0 if F1 == 0.0 else (abs(F1) / N1 if N1 > 0.0 else math.nan)
        else:
            N1 = 0.0
            ratio1 = 0.0 if F1 == 0.0 else math.nan
        if c2:
            N2 = (Fs2 - F2 * sin2) / cos2 if cos2 > COS_MIN else math.nan
            ratio2 = 0.0 if F2 == 0.0 else (abs(F2) / N2 if N2 > 0.0 else math.nan)
        else:
            N2 = 0.0
            ratio2 = 0.0 if F2 == 0.0 else math.nan
        r = self._r
        return r * F1, r * F2, (a_des, eta1 * F1 + eta2 * F2 + a0, case, F1, F2, lo1, hi1, lo2, hi2,
                                N1, N2,
                                ratio1, ratio2, Fs1, Fs2, power, p_min, 0.0)

    def _on_segment(
        self, b: float, eta1: float, eta2: float,
        lo1: float, hi1: float, lo2: float, hi2: float, lam1: float, lam2: float,
    ) -> tuple[float, float, float]:  # fmt: skip
        """Chosen point of Gamma (eta1 F1 + eta2 F2 = b within D, known to be non-empty).

        Returns ``(F1, F2, least power over Gamma)``.
        """
        # "hi if hi < x else x" is min(x, hi) and "lo if lo > x else x" max(x, lo), without the call
        if eta1 == 0.0:  # D1 = {0}: Gamma is one point (or D = {(0, 0)})
            if eta2 > 0.0:
                f2 = b / eta2
                f2 = lo2 if lo2 > f2 else f2
                f2 = hi2 if hi2 < f2 else f2
            else:
                f2 = 0.0
            return 0.0, f2, lam2 * abs(f2)
        if eta2 == 0.0:  # D2 = {0}
            f1 = b / eta1
            f1 = lo1 if lo1 > f1 else f1
            f1 = hi1 if hi1 < f1 else f1
            return f1, 0.0, lam1 * abs(f1)
        # Ends of Gamma, each placed exactly on the side of D it lies on: P1 (least F1), P2 (largest
        # F1).
        x = (b - eta2 * hi2) / eta1
        if x > lo1:
            a1, a2 = hi1 if hi1 < x else x, hi2
        else:
            a1 = lo1
            a2 = (b - eta1 * lo1) / eta2
            a2 = lo2 if lo2 > a2 else a2
            a2 = hi2 if hi2 < a2 else a2
        x = (b - eta2 * lo2) / eta1
        if x < hi1:
            b1, b2 = lo1 if lo1 > x else x, lo2
        else:
            b1 = hi1
            b2 = (b - eta1 * hi1) / eta2
            b2 = lo2 if lo2 > b2 else b2
            b2 = hi2 if hi2 < b2 else b2
        # candidates (F1, F2, power) in the order P1, P2, F1 = 0, F2 = 0; p_min their least power
        pa = lam1 * abs(a1) + lam2 * abs(a2)
        pb = lam1 * abs(b1) + lam2 * abs(b2)
        candidates = [(a1, a2, pa), (b1, b2, pb)]
        p_min = pb if pb < pa else pa
        if a1 <= 0.0 <= b1:
            f2 = b / eta2
            f2 = lo2 if lo2 > f2 else f2
            f2 = hi2 if hi2 < f2 else f2
            p = lam1 * 0.0 + lam2 * abs(f2)
            candidates.append((0.0, f2, p))
            if p < p_min:
                p_min = p
        if b2 <= 0.0 <= a2:
            f1 = b / eta1
            f1 = lo1 if lo1 > f1 else f1
            f1 = hi1 if hi1 < f1 else f1
            p = lam1 * abs(f1) + lam2 * 0.0
            candidates.append((f1, 0.0, p))
            if p < p_min:
                p_min = p
        best1, best2 = a1, a2
        best_u = math.inf
        tied_lo = math.inf  # F1 range spanned by the tied candidates
        tied_hi = -math.inf
        by_utilisation = self._by_utilisation
        for f1, f2, p in candidates:
            if p - p_min > TIE_RTOL * p:
                continue
            if not by_utilisation:
                return f1, f2, p_min
            # utilisation(f1, f2, lo1, hi1, lo2, hi2), max(u1, u2) as "u2 if u2 > u1 else u1"
            u1 = f1 / hi1 if f1 > 0.0 else (f1 / lo1 if f1 < 0.0 else 0.0)
            u2 = f2 / hi2 if f2 > 0.0 else (f2 / lo2 if f2 < 0.0 else 0.0)
            u = u2 if u2 > u1 else u1
            if u < best_u:
                best1, best2, best_u = f1, f2, u
            if f1 < tied_lo:
                tied_lo = f1
            if f1 > tied_hi:
                tied_hi = f1
        if b != 0.0:
            bound1, bound2 = (hi1, hi2) if b > 0.0 else (-lo1, -lo2)
            scale = b / (eta1 * bound1 + eta2 * bound2)
            f1 = scale * bound1
            if (tied_lo < f1 < tied_hi
                    and utilisation(f1, scale * bound2, lo1, hi1, lo2, hi2) < best_u):
                best1, best2 = f1, scale * bound2
        return best1, best2, p_min
