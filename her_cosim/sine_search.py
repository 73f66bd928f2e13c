"""The sine terrain that best meets the paper's sine claims: ``her-cosim sine-search``.

The paper does not give its sine terrain (Fig. 10b). This module runs DRTC and TVC on a grid of
``y = A sin(2 pi x / l + phase)`` (the ``sine`` scenario otherwise: start at rest at x = 0, Vd = 1
m/s, 10 s), on each plant variant, and scores every terrain by the paper's six sine claims
(:data:`her_cosim.claims.CLAIMS`, scenario ``sine``): 1 per claim reproduced, 1/2 per claim partly
reproduced. It writes ``README.md``, ``results.json`` and one heat map per variant.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from .claims import CLAIMS
from .report import Case, _run_all, plant_params
from .scenarios import BUILTIN, Terrain

__all__ = ["SINE_CLAIMS", "GRID", "TerrainScore", "search", "write_report"]

#: The paper's claims on its sine terrain, in table order.
SINE_CLAIMS = tuple(c for c in CLAIMS if c.scenario == "sine")
#: The default grid: amplitudes (m), wavelengths (m), phases (rad).
GRID = ((0.1, 0.2, 0.3, 0.35, 0.4), (2.0, 3.0, 4.0, 6.0),
        (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi))


@dataclass(frozen=True)
class TerrainScore:
    """One terrain on one plant variant: its claims' verdicts and score."""

    variant: str
    amplitude: float
    wavelength: float
    phase: float
    verdicts: dict[str, str]
    score: float
    tvc_P_peak: float
    drtc_P_peak: float

    def as_dict(self) -> dict[str, Any]:
        return {"variant": self.variant, "amplitude": self.amplitude,
                "wavelength": self.wavelength, "phase": self.phase, "verdicts": self.verdicts,
                "score": self.score, "tvc_P_peak": self.tvc_P_peak,
                "drtc_P_peak": self.drtc_P_peak}


def _key(variant: str, a: float, lam: float, ph: float) -> str:
    return f"{variant}/A={a:g}/l={lam:g}/phi={ph:.4f}"


def search(variants: Sequence[str] = ("paper", "extended"),
           grid: tuple[Sequence[float], Sequence[float], Sequence[float]] = GRID,
           jobs: int = 2, progress: bool = True, fmu: Path | None = None) -> list[TerrainScore]:
    """Run and score every terrain of the grid on every variant.

    Parameters
    ----------
    variants : sequence of str
        Plant variants (:data:`her_cosim.scenarios.PLANT_VARIANTS`).
    grid : (amplitudes, wavelengths, phases)
        In m, m and rad.
    jobs : int
        Worker processes.
    progress : bool
        Show a progress bar on stderr.
    fmu : Path, optional
        The plant FMU (default :func:`her_cosim.fmu.fmu_path`).

    Returns
    -------
    list of TerrainScore
        In grid order, variant by variant.
    """
    from .fmu import fmu_path

    fmu = Path(fmu) if fmu is not None else fmu_path()
    base = BUILTIN["sine"]
    points = list(itertools.product(variants, *grid))
    cases = [Case(_key(v, a, lam, ph), base.with_overrides(
        id="sine", plant_variant=v,
        terrain=Terrain(kind="sine", amplitude=a, wavelength=lam, phase=ph)), figures=False)
        for v, a, lam, ph in points]
    done = _run_all(cases, Path("."), fmu, jobs, progress)
    params = plant_params()
    out = []
    for v, a, lam, ph in points:
        q = done[_key(v, a, lam, ph)].quantities
        verdicts = {c.id: c.check({"sine": q}, params)[1] for c in SINE_CLAIMS}
        score = sum(1.0 if x == "reproduced" else 0.5 if x == "partly" else 0.0
                    for x in verdicts.values())
        out.append(TerrainScore(v, a, lam, ph, verdicts, score, float(q["tvc"]["P_peak"]),
                                float(q["drtc"]["P_peak"])))
    return out


def best(scores: Sequence[TerrainScore], variant: str) -> TerrainScore:
    """The highest-scoring terrain of a variant (ties: the first in grid order)."""
    mine = [s for s in scores if s.variant == variant]
    return max(mine, key=lambda s: s.score)


def _heatmap(scores: Sequence[TerrainScore], variant: str, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    mine = [s for s in scores if s.variant == variant]
    amps = sorted({s.amplitude for s in mine})
    lams = sorted({s.wavelength for s in mine})
    z = np.full((len(amps), len(lams)), np.nan)
    for s in mine:
        i, j = amps.index(s.amplitude), lams.index(s.wavelength)
        z[i, j] = max(z[i, j], s.score) if np.isfinite(z[i, j]) else s.score
    fig, ax = plt.subplots(figsize=(5.2, 3.8), constrained_layout=True)
    im = ax.imshow(z, origin="lower", cmap="viridis", vmin=0, vmax=len(SINE_CLAIMS),
                   aspect="auto")
    ax.set_xticks(range(len(lams)), [f"{v:g}" for v in lams])
    ax.set_yticks(range(len(amps)), [f"{v:g}" for v in amps])
    for i, j in itertools.product(range(len(amps)), range(len(lams))):
        ax.text(j, i, f"{z[i, j]:g}", ha="center", va="center", color="w", fontsize=9)
    ax.set_xlabel("wavelength [m]")
    ax.set_ylabel("amplitude [m]")
    ax.set_title(f"{variant} plant: sine claims met (best phase)", fontsize=10)
    fig.colorbar(im, ax=ax, label=f"score (of {len(SINE_CLAIMS)})")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(scores: Sequence[TerrainScore], out: str | Path) -> Path:
    """Write ``README.md``, ``results.json`` and ``score_<variant>.png`` into ``out``.

    Parameters
    ----------
    scores : sequence of TerrainScore
        :func:`search`'s result.
    out : str or Path
        The report folder (made if missing).

    Returns
    -------
    Path
        The README.
    """
    from .tables import md_table

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    variants = list(dict.fromkeys(s.variant for s in scores))
    n = len({(s.amplitude, s.wavelength, s.phase) for s in scores})
    lines = ["# The sine terrain that best meets the paper's sine claims", "",
             f"Generated by `her-cosim sine-search`: DRTC and TVC on {n} terrains "
             "y = A sin(2πx/l + φ) (start at rest at x = 0, Vd = 1 m/s, 10 s) on each plant "
             "variant (docs/model.md), "
             f"scored by the paper's {len(SINE_CLAIMS)} sine claims: 1 per claim reproduced, 1/2 "
             "per claim partly reproduced.", "",
             "Claims: " + "; ".join(f"`{c.id}` {c.text}" for c in SINE_CLAIMS) + ".", ""]
    head = ["variant", "A [m]", "l [m]", "φ [rad]", "score", "reproduced", "partly",
            *[c.id for c in SINE_CLAIMS], "TVC P_peak [W]", "DRTC P_peak [W]"]
    rows = []
    for v in variants:
        b = best(scores, v)
        rows.append([v, f"{b.amplitude:g}", f"{b.wavelength:g}", f"{b.phase:.3f}", f"{b.score:g}",
                     str(sum(x == "reproduced" for x in b.verdicts.values())),
                     str(sum(x == "partly" for x in b.verdicts.values())),
                     *[b.verdicts[c.id] for c in SINE_CLAIMS], f"{b.tvc_P_peak:.0f}",
                     f"{b.drtc_P_peak:.0f}"])
    lines += ["## Best terrain per variant", "", md_table(head, rows), ""]
    for v in variants:
        name = f"score_{v}.png"
        _heatmap(scores, v, out / name)
        lines += [f"![{v}]({name})", "", f"*{v} plant: the best score over the phases for each "
                  "amplitude and wavelength.*", ""]
    (out / "README.md").write_text("\n".join(lines), encoding="utf-8")
    (out / "results.json").write_text(
        json.dumps([s.as_dict() for s in scores], indent=1) + "\n", encoding="utf-8")
    return out / "README.md"
