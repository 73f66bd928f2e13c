"""``her-cosim bus-report --out reports/bus``: what the CAN FD bus does to the loop.

Writes ``README.md``, ``results.json`` and figures: the signal scaling of ``her.dbc``, the
worst-case bus load at 1 kHz, flat and rough with float signals against CAN-quantised ones, latency
0..3 periods
against ``her-cosim stability --delay N``'s prediction, and frame loss (hold, then zero torque).
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..metrics import metrics
from ..scenarios import get_scenario
from .bench import DEFAULT_TIMEOUT, run_bus
from .codec import SENSOR_SIGNALS, CanCodec
from .load import bus_load, frame_time

__all__ = ["collect", "write_report"]

METRICS = ("t95", "V_end", "V_rms_err", "P_ss", "E", "ratio_max", "N2_min", "slip_fraction",
           "x_end")
SCENARIOS = ("flat", "rough")
LATENCIES = (0, 1, 2, 3)
LOSSES = (0.0, 0.01, 0.05, 0.2, 0.5)
KP = 2.45  # RobotModel's default speed gain (1/s)
SF_MARGIN = 1.002  # a friction safety factor just above the quantisation error of the predicted N
LOSS_TIMEOUTS = ((0.5, 3),)  # (P, timeout): a short drive/ECU timeout that fires


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_fmt(v) for v in r) + " |" for r in rows]
    return out


def load_rows() -> list[dict[str, Any]]:
    """Worst-case (and unstuffed) load of the bench <-> ECU traffic at 1 kHz for each bus option.

    Returns
    -------
    list of dict
        One row per option: frames, load with and without stuffing, frame durations (µs).
    """
    options = [
        ("classic CAN 500 kbit/s", "3 x 8 B sensors + 8 B torque", [8, 8, 8, 8], 500e3, None,
         False),
        ("classic CAN 1 Mbit/s", "3 x 8 B sensors + 8 B torque", [8, 8, 8, 8], 1e6, None, False),
        ("CAN FD 500 kbit/s, no bit-rate switch", "20 B sensors + 8 B torque", [20, 8], 500e3, None,
         True),
        ("CAN FD 500 kbit/s / 2 Mbit/s", "20 B sensors + 8 B torque", [20, 8], 500e3, 2e6, True),
    ]
    rows = []
    for name, frames_text, frames, nom, data, fd in options:
        worst = bus_load(frames, 1e-3, nom, data, fd)
        plain = bus_load(frames, 1e-3, nom, data, fd, stuffing=False)
        us = [frame_time(n, nom, data, fd).seconds * 1e6 for n in frames]
        rows.append({"bus": name, "frames": frames_text, "frame_us_worst": us, "load_worst": worst,
                     "load_unstuffed": plain, "fits": worst < 1.0})
    return rows


def _row(m: dict[str, Any]) -> list[Any]:
    return [m.get(k) for k in METRICS]


def _stability(scenario: str, delays: Sequence[int]) -> dict[int, dict[str, Any]]:
    """DRTC's predicted speed-loop margins at Kp = 2.45, h = 1 ms, and its largest stable Kp, per
    delay."""
    from ..stability import analyse

    an = analyse(get_scenario(scenario), ("drtc",), hs=(1e-3,), kps=(KP,), delays=tuple(delays))
    out: dict[int, dict[str, Any]] = {}
    for d in delays:
        rows = [r for r in an.rows if r["controller"] == "drtc" and r["delay"] == d and r["kp"]
                == KP]
        out[d] = {"stable": all(r["stable"] for r in rows),
                  "pm_deg": min(float(r["V_L.pm"]) for r in rows),
                  "dm_s": min(float(r["V_L.dm"]) for r in rows),
                  "max_stable_kp": float(an.max_kp["drtc"][1e-3][d])}
    return out


def _kp_limit_runs(pred: dict[int, dict[str, Any]], log=print) -> list[dict[str, Any]]:
    """flat, 3 s, float signals, Kp at 0.8 and 1.25 times the predicted largest stable Kp for each
    latency.

    Float signals: the prediction is about the linear loop, and at a Kp of hundreds one step of the
    CAN
    V_L (0.5 mm/s) already moves the torque by several N.m.
    """
    rows = []
    for n in LATENCIES:
        for factor in (0.8, 1.25):
            kp = factor * pred[n]["max_stable_kp"]
            log(f"flat: float signals, latency {n}, Kp {kp:.4g}")
            sc = get_scenario("flat").with_overrides(control={"Kp": kp}, t_end=3.0)
            br = run_bus(sc, latency=n, signals="float")
            t, v, T1 = br.result["time"], br.result["V_L"], br.result["T1"]
            late = t > t[-1] - 1.0
            rows.append({"latency": n, "factor": factor, "kp": kp, "predicted_stable": factor < 1.0,
                         "V_L_p2p_late": float(np.ptp(v[late])),
                         "T1_p2p_late": float(np.nanmax(T1[late]) - np.nanmin(T1[late])),
                         "end_reason": br.result.end_reason})
    return rows


def collect(t_end: float | None = None, log=print) -> dict[str, Any]:
    """Every run of the report (two-process bus runs; about a minute on two cores).

    Parameters
    ----------
    t_end : float, optional
        Stop time of every run (s); default each scenario's.
    log : callable
        Progress messages go here (default ``print``).

    Returns
    -------
    dict
        Signal table, bus load, quantisation, latency and frame-loss results (what
        :func:`write_report` renders).
    """
    codec = CanCodec()
    res: dict[str, Any] = {"machine": {"python": sys.version.split()[0],
                                       "platform": platform.platform()},
                           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                           "signals": [], "load": load_rows(), "quantisation": {}, "latency": {},
                           "loss": []}
    for name in (*SENSOR_SIGNALS, "T1", "T2"):
        s = codec.signal(name)
        res["signals"].append({"signal": name, "dbc": s.name, "unit": s.unit, "bits": s.length,
                               "scale": s.scale,
                               "min": s.minimum, "max": s.maximum})
    traces: dict[str, Any] = {}
    for sc_name in SCENARIOS:
        sc = get_scenario(sc_name)
        if t_end is not None:
            sc = sc.with_overrides(t_end=t_end)
        q = {}
        for signals in ("float", "can"):
            log(f"{sc_name}: {signals} signals, latency 0")
            br = run_bus(sc, signals=signals)
            q[signals] = metrics(br.result, sc.Vd)
            traces[f"{sc_name}/{signals}"] = (br.result["time"], br.result["V_L"], br.result["T1"])
        log(f"{sc_name}: can signals, latency 0, sf {SF_MARGIN}")
        sc_sf = sc.with_overrides(control={**dict(sc.control or {}), "sf": SF_MARGIN})
        q[f"can, sf = {SF_MARGIN}"] = metrics(run_bus(sc_sf, signals="can").result, sc.Vd)
        res["quantisation"][sc_name] = q
        pred = _stability(sc_name, LATENCIES)  # the full scenario: its linearisation points
        lat = []
        for n in LATENCIES:
            log(f"{sc_name}: can signals, latency {n}")
            br = run_bus(sc, latency=n, signals="can")
            m = metrics(br.result, sc.Vd)
            v = br.result["V_L"]
            t = br.result["time"]
            over = float(np.nanmax(v) - sc.Vd)
            lat.append({"latency": n, "measured": br.stats.summary()["latency_samples"], **pred[n],
                        "overshoot": over, **{k: m.get(k) for k in METRICS},
                        "V_L_p2p_late": float(np.ptp(v[t > t[-1] - 1.0]))})
            traces[f"{sc_name}/latency{n}"] = (t, v, br.result["T1"])
        res["latency"][sc_name] = lat
        if sc_name == "flat":
            res["kp_limit"] = _kp_limit_runs(pred, log)
    sc = (get_scenario("rough") if t_end is None
          else get_scenario("rough").with_overrides(t_end=t_end))
    for p, timeout in [(p, DEFAULT_TIMEOUT) for p in LOSSES] + list(LOSS_TIMEOUTS):
        log(f"rough: can signals, latency 1, loss {p}, timeout {timeout}")
        br = run_bus(sc, latency=1, loss=p, signals="can", seed=1, timeout=timeout)
        s = br.stats.summary()
        m = metrics(br.result, sc.Vd)
        res["loss"].append({"loss": p, "timeout": timeout, "frames": s["frames"],
                            "latency": s["latency_samples"],
                            "ecu_status": s["ecu_status"], "drive": s["drive"],
                            **{k: m.get(k) for k in METRICS}})
        if timeout == DEFAULT_TIMEOUT:
            traces[f"rough/loss{p:g}"] = (br.result["time"], br.result["V_L"], br.result["T1"])
    res["_traces"] = traces
    return res


def _figures(res: dict[str, Any], out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = res["_traces"]
    names = []
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex="col")
    for j, sc in enumerate(SCENARIOS):
        for sig, style in (("float", "-"), ("can", "--")):
            t, v, T1 = tr[f"{sc}/{sig}"]
            axes[0, j].plot(t, v, style, label=f"{sig} signals")
            axes[1, j].plot(t, T1, style, lw=0.8, label=f"{sig} signals")
        axes[0, j].set_title(f"{sc}: DRTC, latency 0")
        axes[0, j].set_ylabel("V_L (m/s)")
        axes[1, j].set_ylabel("T1 (N.m)")
        axes[1, j].set_xlabel("t (s)")
        axes[0, j].legend()
    fig.tight_layout()
    fig.savefig(out / "quantisation.png", dpi=90)
    plt.close(fig)
    names.append("quantisation.png")
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for j, sc in enumerate(SCENARIOS):
        for n in LATENCIES:
            t, v, _ = tr[f"{sc}/latency{n}"]
            axes[j].plot(t, v, lw=1, label=f"latency {n}")
        axes[j].set_title(f"{sc}: DRTC over CAN FD")
        axes[j].set_xlabel("t (s)")
        axes[j].set_ylabel("V_L (m/s)")
        axes[j].legend()
    fig.tight_layout()
    fig.savefig(out / "latency.png", dpi=90)
    plt.close(fig)
    names.append("latency.png")
    fig, axes = plt.subplots(3, 1, figsize=(10, 8.5))
    for p in LOSSES:
        t, v, T1 = tr[f"rough/loss{p:g}"]
        axes[0].plot(t, v, lw=1, label=f"loss {p:g}")
        axes[1].plot(t, T1, lw=0.6, label=f"loss {p:g}")
        if p in (0.0, LOSSES[-1]):
            win = (t >= 1.05) & (t <= 1.2)
            axes[2].step(t[win], T1[win], where="post", lw=1, label=f"loss {p:g}")
    axes[0].set_title("rough: DRTC over CAN FD, latency 1, frame loss each way")
    axes[0].set_ylabel("V_L (m/s)")
    axes[1].set_ylabel("T1 applied (N.m)")
    axes[2].set_ylabel("T1 applied (N.m)")
    axes[2].set_title("zoom: the torque held over lost frames (steps of 1 ms)")
    axes[2].set_xlabel("t (s)")
    axes[0].legend(ncol=len(LOSSES), loc="lower right")
    axes[2].legend()
    fig.tight_layout()
    fig.savefig(out / "loss.png", dpi=90)
    plt.close(fig)
    names.append("loss.png")
    return names


def write_report(res: dict[str, Any], out: Path) -> Path:
    """README.md, results.json and the figures in ``out``.

    Parameters
    ----------
    res : dict
        :func:`collect`'s results.
    out : Path
        The report folder (created).

    Returns
    -------
    Path
        The README written.
    """
    out.mkdir(parents=True, exist_ok=True)
    figs = _figures(res, out)
    data = {k: v for k, v in res.items() if not k.startswith("_")}
    (out / "results.json").write_text(json.dumps(data, indent=1))
    L: list[str] = ["# The bench <-> ECU bus (CAN FD, her_cosim/bus/her.dbc)", "",
                    "Generated by `make bus-report` (`her-cosim bus-report --out "
                    f"{out}`) on {res['date']}, "
                    f"Python {res['machine']['python']}, {res['machine']['platform']}. Every run "
                    "is two OS processes "
                    "(bench: plant FMU + our master; ECU: the Python DRTC) exchanging the DBC's "
                    "frames over UDP on "
                    "127.0.0.1, 1 ms period, unpaced lock step.", "",
                    "## Signal scaling", "",
                    "Signed 16-bit signals, rounded to the nearest step (error at most half the "
                    "step); a value "
                    "outside [min, max] is refused. Contacts are 1 bit; BenchCounter, EchoCounter "
                    "and EcuCounter "
                    "8 bits; EcuStatus 2 bits.", ""]
    L += _table(["signal", "DBC name", "unit", "bits", "resolution", "min", "max"],
                [[s["signal"], s["dbc"], s["unit"], s["bits"], s["scale"], s["min"], s["max"]]
                 for s in res["signals"]])
    L += ["",
          "## Bus load at 1 kHz (worst-case bit stuffing; `her_cosim/bus/load.py` states the frame "
          "formulas)", ""]
    L += _table(["bus", "frames per 1 ms", "frame times, worst (µs)", "load, worst case",
                 "load, no stuffing", "fits"],
                [[r["bus"], r["frames"], ", ".join(f"{u:.1f}" for u in r["frame_us_worst"]),
                  f"{100 * r['load_worst']:.1f} %", f"{100 * r['load_unstuffed']:.1f} %", r["fits"]]
                 for r in res["load"]])
    L += ["",
          "Classic CAN at 500 kbit/s cannot carry the 1 kHz loop (the 146 signal bits need three "
          "8-byte frames "
          "per period, over 100 % with worst-case stuffing); CAN FD at 500 kbit/s arbitration and "
          "2 Mbit/s data "
          "carries it in one 20-byte frame and one 8-byte frame at about a third of the bus: the "
          "DBC's choice.", "",
          "## Float signals against CAN-quantised ones (latency 0)", "",
          "`float`: the same two processes and frames carrying IEEE doubles (equal to `her-cosim "
          "run` bit for bit, "
          f"tests/test_bus.py); `can`: the DBC's scaling; `can, sf = {SF_MARGIN}`: the same with "
          "the controller's "
          "friction safety factor raised by 0.2 %. DRTC commands the friction limit mu N_pred "
          "exactly; with "
          "quantised deflections (2 µm: K 1e-6 m + c 1e-4 m/s, about 0.6 N of a 500 N normal "
          "force) the command "
          "grazes the true limit by up to 0.12 % (ratio_max 0.5006) and the plant flags slip for "
          "that step, so "
          "slip_fraction jumps while the transmitted force changes by at most 0.12 %. A 0.2 % "
          "margin removes it.", ""]
    rows = []
    for sc, q in res["quantisation"].items():
        for sig, m in q.items():
            rows.append([sc, sig, *_row(m)])
    L += _table(["scenario", "signals", *METRICS], rows)
    L += ["", f"![quantisation]({figs[0]})", "", "## Latency against the stability prediction", "",
          "CAN signals, latency N periods (the command from period k's sensors acts from k + N). "
          "Prediction: "
          f"`her-cosim stability SCENARIO --delay N` (DRTC, h = 1 ms, Kp = {KP}): the smallest "
          "phase margin (PM) and "
          "delay margin (DM) of the speed loop at V_L over the linearisation points, and the "
          "largest stable Kp. "
          "`V_L p2p, last 1 s`: the speed's peak-to-peak in the last second (a sustained "
          "oscillation would show there).", ""]
    rows = []
    for sc, lat in res["latency"].items():
        for r in lat:
            rows.append([sc, r["latency"], f"{r['measured']['min']}..{r['measured']['max']}",
                         r["stable"], r["pm_deg"],
                         r["dm_s"], r["max_stable_kp"], r["t95"], r["overshoot"], r["V_rms_err"],
                         r["V_L_p2p_late"],
                         r["slip_fraction"]])
    L += _table(["scenario", "N", "measured (periods)", "predicted stable", "PM (deg)", "DM (s)",
                 "largest stable Kp",
                 "t95", "overshoot (m/s)", "V_rms_err", "V_L p2p, last 1 s", "slip_fraction"], rows)
    L += ["",
          "At the predicted limit (flat, 3 s, float signals, last second): below it the loop "
          "settles, above it "
          "the speed loop oscillates and DRTC's torque swings between its bounds (a limit cycle "
          "the traction "
          "rectangle keeps bounded). Analytically, the sampled speed loop V_k+1 = V_k + h Kp (Vd - "
          "V_k-N) is "
          "stable up to h Kp = 2 sin(pi / (2 (2N + 1))): Kp = 2000, 1000, 618, 445 for N = 0..3 at "
          "h = 1 ms.", ""]
    L += _table(["N", "Kp / predicted limit", "Kp", "predicted", "V_L p2p (m/s)", "T1 p2p (N.m)",
                 "end"],
                [[r["latency"], r["factor"], r["kp"], "stable" if r["predicted_stable"]
                  else "unstable",
                  r["V_L_p2p_late"], r["T1_p2p_late"], r["end_reason"]]
                 for r in res.get("kp_limit", [])])
    L += ["", f"![latency]({figs[1]})", "", "## Frame loss", "",
          "rough, CAN signals, latency 1, each frame lost with probability P in each direction "
          "(seeded). On a lost "
          f"`Bench_Sensors` the ECU sends its last command again (hold); after {DEFAULT_TIMEOUT} "
          "periods without one "
          "it sends zero torque. On a lost `ECU_Torque` the drive holds the last torque, zero "
          f"after {DEFAULT_TIMEOUT} "
          "periods. `ECU zero` also counts the periods before the ECU's first sensor frame "
          "(start-up). The last row "
          "uses a 3-period timeout, so that zero torque actually occurs.", ""]
    rows = []
    for r in res["loss"]:
        f = r["frames"]
        rows.append([r["loss"], r["timeout"],
                     f"{f['Bench_Sensors']['lost']} / {f['Bench_Sensors']['sent']}",
                     f"{f['ECU_Torque']['lost']} / {f['ECU_Torque']['sent']}", r["latency"]["max"],
                     r["ecu_status"]["hold"], r["ecu_status"]["timeout"], r["drive"]["hold"],
                     r["drive"]["timeout"],
                     r["t95"], r["V_rms_err"], r["x_end"], r["slip_fraction"]])
    L += _table(["P", "timeout", "sensors lost", "torque lost", "latency max", "ECU hold",
                 "ECU zero", "drive hold", "drive zero",
                 "t95", "V_rms_err", "x_end", "slip_fraction"], rows)
    L += ["", f"![loss]({figs[2]})", ""]
    path = out / "README.md"
    path.write_text("\n".join(L))
    return path
