"""The stability report: tables (Markdown, HTML), Bode/Nyquist/root-locus figures, index.html."""

from __future__ import annotations

import html
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..tables import fmt_sig, html_table, md_table
from .analysis import Analysis, PointModel
from .loops import frequency_response


def _g(v: Any, unit: str = "", digits: int = 3) -> str:
    return fmt_sig(v, digits, unit, missing="-", show_inf=True)


def summary_rows(an: Analysis, h: float, kp: float) -> list[list[str]]:
    """Margins table rows: one per controller x delay at (h, Kp), worst case over the points.

    Parameters
    ----------
    an : Analysis
        The analysis.
    h : float
        Master step (s).
    kp : float
        Speed gain (1/s).

    Returns
    -------
    list of list of str
        Cells in :data:`SUMMARY_HEADER` order.
    """
    lines = []
    for c in an.models:
        for d in an.delays:
            rows = [r for r in an.rows if r["controller"] == c and r["h"] == h and r["kp"] == kp
                    and r["delay"] == d]
            if not rows:
                continue
            def worst(key: str, fn=min) -> float:
                vals = [r[key] for r in rows if isinstance(r.get(key), float)
                        and not math.isnan(r[key])]
                return fn(vals) if vals else math.nan
            lines.append([c.upper(), str(d), "yes" if all(r["stable"] for r in rows) else "NO",
                          _g(worst("V_L.gm")), _g(worst("V_L.pm"), "°"),
                          _g(worst("V_L.dm") * 1e3, " ms"),
                          _g(worst("V_L.disk")), _g(worst("V_L.ms", max)),
                          _g(worst("T1.gm")), _g(worst("T1.pm"), "°"),
                          _g(worst("T2.gm")), _g(worst("T2.pm"), "°"),
                          _g(max(r["spectral_radius"] for r in rows), digits=6)])
    return lines


SUMMARY_HEADER = ["controller", "delay", "stable", "GM V_L", "PM V_L", "DM V_L", "disk α V_L",
                  "Ms V_L",
                  "GM T1", "PM T1", "GM T2", "PM T2", "max |z|"]


def kp_rows(an: Analysis) -> tuple[list[str], list[list[str]]]:
    """The largest stable Kp table.

    Parameters
    ----------
    an : Analysis
        The analysis.

    Returns
    -------
    header : list of str
        Controller, delay, one column per h.
    rows : list of list of str
        One row per controller x delay (1/s).
    """
    header = ["controller", "delay"] + [f"h = {h * 1e3:g} ms" for h in an.hs]
    lines = []
    for c in an.models:
        for d in an.delays:
            lines.append([c.upper(), str(d)] + [_g(an.max_kp[c][h][d], digits=4) for h in an.hs])
    return header, lines


LIMIT_HEADER = ["controller", "delay", "h", "largest stable Kp", "point", "z above", "s (1/s)",
                "dominant state",
                "mechanism"]


def limit_rows(an: Analysis) -> tuple[list[str], list[list[str]], list[str]]:
    """What sets each largest stable Kp, as a table and generated sentences.

    Parameters
    ----------
    an : Analysis
        The analysis.

    Returns
    -------
    header : list of str
        :data:`LIMIT_HEADER`.
    rows : list of list of str
        One row per controller x delay x h.
    notes : list of str
        Sentences at the first h: the limiting point of each controller and delay, then the points
        with no limit.
    """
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
                rows.append([c.upper(), str(d), f"{h * 1e3:g} ms", _g(lim.kp, digits=4), lim.label,
                             f"{lim.z.real:.7g}{lim.z.imag:+.3g}j",
                             f"{lim.s.real:.3g}{lim.s.imag:+.4g}j",
                             lim.state, mech])
            h0 = an.hs[0]
            lim = an.limits.get(c, {}).get(h0, {}).get(d)
            if lim is not None:
                notes.append(f"{c.upper()}, delay {d}: " + lim.sentence(h0) + ".")
            others = [x for x in an.point_limits.get(c, {}).get(d, []) if not math.isfinite(x.kp)]
            for x in others:
                notes.append(f"{c.upper()}, delay {d}: " + x.sentence(h0) + ".")
    return LIMIT_HEADER, rows, notes


def figures(an: Analysis, out: Path, h: float, kp: float, h_locus: float) -> list[tuple[str, str]]:
    """Bode and Nyquist of L at V_L and the root locus in Kp, as PNG files.

    Parameters
    ----------
    an : Analysis
        The analysis (all controllers, first point, delay 0 and the largest delay).
    out : Path
        The report folder.
    h : float
        Master step of the Bode and Nyquist plots (s).
    kp : float
        Speed gain of those plots (1/s).
    h_locus : float
        Master step of the root locus (s).

    Returns
    -------
    list of (str, str)
        File name and caption of each figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sid = an.scenario.id
    made = []

    def critical(c: str) -> PointModel:
        """The point with the smallest largest-stable Kp at h_locus (the only one on a slope)."""
        models = an.models[c]
        kk = [k if math.isfinite(k) else math.inf
              for k in an.max_kp_points[c][h_locus][an.delays[0]]]
        return models[int(np.argmin(kk))] if kk else models[0]

    colors = {"drtc": "tab:blue", "tvc": "tab:red"}
    styles = {0: "-", 1: "--", 2: ":"}
    wN = math.pi / h
    w = np.geomspace(wN * 1e-5, wN, 1500)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for c, models in an.models.items():
        for d in an.delays:
            L = critical(c).loop(kp, h, d).open_loops["V_L"]
            Lw = frequency_response(L, w)
            Lw = np.where(np.abs(Lw) > 1e-300, Lw, 1e-300)
            ls = styles.get(d, "-.")
            lw = 3.5 if c == "drtc" else 1.4
            ax1.semilogx(w, 20 * np.log10(np.abs(Lw)), ls, color=colors.get(c), lw=lw, alpha=0.8,
                         label=f"{c.upper()}, delay {d}")
            ax2.semilogx(w, np.degrees(np.unwrap(np.angle(Lw))), ls, color=colors.get(c), lw=lw,
                         alpha=0.8)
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
    made.append((name,
                 f"Bode plot of the speed-loop return ratio L at V_L ({sid}, h = {h * 1e3:g} ms, "
                       f"Kp = {kp:g} 1/s; points: "
                 + ", ".join(f"{c.upper()} {critical(c).point.label}"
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
                Lw = frequency_response(L, wL)
                mk = "o" if d == 0 else "s"
                line, = ax.plot(Lw.real, Lw.imag, ls, color=colors.get(c), lw=2.5 if c == "drtc"
                                else 1.2,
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
    made.append((name,
                 f"Nyquist plot of L at V_L ({sid}, h = {h_locus * 1e3:g} ms) at the nominal Kp "
                 "and at 0.8 "
                       "times the largest stable Kp; light: negative frequencies, grey: unit "
                       "circle."))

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
                sc = ax.scatter(pts[:, j].real, pts[:, j].imag, c=np.log10(kgrid), s=5 if d == 0
                                else 14,
                                cmap="viridis", marker="o" if d == 0 else "x", linewidths=0.8)
            if sc is not None and d == an.delays[0]:
                cb = fig.colorbar(sc, ax=ax)
                cb.set_label("log10 Kp (1/s)")
        ax.plot(np.cos(th), np.sin(th), color="k", lw=0.8)
        ax.set_aspect("equal")
        ax.set_xlim(-1.6, 1.3)
        ax.set_ylim(-1.3, 1.3)
        ax.grid(True, alpha=0.3)
        ax.set_title(f"{c.upper()} ({m.point.label}): closed-loop poles vs Kp, h = "
                     f"{h_locus * 1e3:g} ms\n"
                     f"o: no extra delay, x: {max(an.delays)} sample(s) of delay")
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
    fig.tight_layout()
    name = f"rootlocus_{sid}.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    made.append((name,
                 f"Root locus in Kp ({sid}, h = {h_locus * 1e3:g} ms, at the point of each "
                 "controller with "
                       "the smallest largest-stable Kp): the closed-loop poles from the numerical "
                       "linearization at "
                       "each Kp; unit circle in black."))
    return made


def write_report(analyses: Sequence[Analysis], out: Path, command: str = "") -> Path:
    """Write ``out/index.html``, ``out/README.md``, ``out/stability.json`` and the figures.

    Parameters
    ----------
    analyses : sequence of Analysis
        One per scenario.
    out : Path
        The report folder (created).
    command : str
        The command line quoted in the report.

    Returns
    -------
    Path
        ``out/index.html``.
    """
    out.mkdir(parents=True, exist_ok=True)
    md = ["# Stability of the sampled speed loops", "",
          f"Generated by `{command or 'her-cosim stability'}` from the FMU's linearization (Model "
          "Exchange, "
          "directional derivatives) and each controller's numerical linearization. Do not edit.",
          "",
          "Loop: outputs read at t_k, torques held over [t_k, t_k + h) (ZOH), plus the extra "
          "samples of delay "
          "given; margins of the return ratio L (1 + L) broken at V_L and at each torque input "
          "with the other "
          "loops closed; GM as a ratio, DM the delay margin, disk α the balanced disk margin, Ms "
          "the "
          "sensitivity peak, max |z| the closed-loop spectral radius. On uneven terrain the points "
          "are frozen "
          "instants of a co-simulated run and each entry is the worst case over them.", ""]
    body = []
    for an in analyses:
        sc = an.scenario
        h0 = an.hs[0]
        md += [f"## {sc.id}: {sc.description}", ""]
        body.append(f"<h2>{sc.id}: {sc.description}</h2>")
        pts_head = ["controller", "point", "q (x, y, α, vx, vy, ω)", "T1, T2 (N.m)", "slope",
                    "accel. residual (m/s2)"]
        pts_rows = [[c.upper(), m.point.label, ", ".join(f"{v:.4g}" for v in m.point.q),
                     f"{m.point.u[0]:.4g}, {m.point.u[1]:.4g}", f"{m.point.slope:.4g}",
                     f"{m.point.residual:.3g}"] for c, models in an.models.items() for m in models]
        md += ["Operating points:", "", md_table(pts_head, pts_rows), ""]
        body.append("<p>Operating points:</p>" + html_table(pts_head, pts_rows))
        for kp in an.kps:
            t = md_table(SUMMARY_HEADER, summary_rows(an, h0, kp))
            md += [f"Margins at h = {h0 * 1e3:g} ms, Kp = {kp:g} 1/s:", "", t, ""]
            body.append(f"<p>Margins at h = {h0 * 1e3:g} ms, Kp = {kp:g} 1/s:</p>" +
                        html_table(SUMMARY_HEADER, summary_rows(an, h0, kp)))
        hdr, rows = kp_rows(an)
        md += ["Largest stable Kp (1/s) by master step and extra delay (samples); theory for a "
               "pure sampled "
               "integrator: 2/h without delay, 1/h with one sample:", "", md_table(hdr, rows), ""]
        body.append("<p>Largest stable Kp (1/s) by master step and extra delay:</p>"
                    + html_table(hdr, rows))
        lhdr, lrows, notes = limit_rows(an)
        if lrows:
            intro = ("What sets each largest stable Kp: the point with the smallest limit and the "
                     "closed-loop eigenvalue "
                     "of largest modulus just above it (0.2 % higher Kp; s = ln(z)/h, dominant "
                     "state = largest "
                     "eigenvector component, SI units); 'switch' when the controller's own "
                     "linearization changes "
                     "there (its chosen case, or its Jacobian by > 5 %), 'pole' when a "
                     "sampled-loop pole moves out "
                     "continuously:")
            md += [intro, "", md_table(lhdr, lrows), "", f"At h = {h0 * 1e3:g} ms:", ""]
            md += [f"- {n}" for n in notes] + [""]
            body.append(f"<p>{intro}</p>" + html_table(lhdr, lrows)
                        + f"<p>At h = {h0 * 1e3:g} ms:</p><ul>"
                        + "".join(f"<li>{html.escape(n)}</li>" for n in notes) + "</ul>")
        h_locus = 0.02 if 0.02 in an.hs else an.hs[-1]
        for name, cap in figures(an, out, h0, an.kps[0], h_locus):
            md += [f"![{cap}]({name})", "", f"*{cap}*", ""]
            body.append(f'<figure><img src="{name}" '
                        f'alt="{cap}"><figcaption>{cap}</figcaption></figure>')
    (out / "README.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    html_doc = ("<!doctype html><html><head><meta charset='utf-8'><title>HER stability</title>"
                "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
                "table{border-collapse:collapse}"
                "td,th{border:1px solid #aaa;padding:2px 6px;font-size:90%}img{max-width:100%}"
                "</style></head><body>"
                "<h1>Stability of the sampled speed loops</h1>"
                f"<p>Generated by <code>{command or 'her-cosim stability'}</code>. Do not edit.</p>"
                + "".join(body) + "</body></html>\n")
    (out / "index.html").write_text(html_doc, encoding="utf-8")
    (out / "stability.json").write_text(json.dumps({a.scenario.id: a.to_json() for a in analyses},
                                                   indent=1) + "\n",
                                        encoding="utf-8")
    return out / "index.html"


def summary_text(an: Analysis) -> str:
    """The margins tables at the first h (one per Kp) and the largest stable Kp table, as text.

    Parameters
    ----------
    an : Analysis
        The result of :func:`analyze`.

    Returns
    -------
    str
        Markdown: a heading line, the margins tables and the largest stable Kp table.
    """
    out = [f"== {an.scenario.id}: margins at h = {an.hs[0] * 1e3:g} ms"]
    for kp in an.kps:
        out.append(f"Kp = {kp:g} 1/s")
        out.append(md_table(SUMMARY_HEADER, summary_rows(an, an.hs[0], kp)))
    hdr, rows = kp_rows(an)
    out.append("largest stable Kp (1/s)")
    out.append(md_table(hdr, rows))
    return "\n".join(out)
