"""The bench side of a two-process bus run: the plant FMU here, the controller in an ECU process.

:func:`run_bus` runs a scenario with our master (:func:`her_cosim.master.run`, Gauss-Seidel, no
master delay) whose controller is :class:`BusController`: at each period ``k`` it encodes the
measurements into ``Bench_Sensors`` (lost with probability ``loss``), sends the period's datagram to
the ECU process, receives the ECU's datagram of the same period and puts it on the bus's delay line;
the plant gets the ``ECU_Torque`` frame the ECU sent ``latency`` periods earlier. Before the first
frame comes out of the delay line (``k < latency``) the plant gets the ECU's first command, sent at
rest before t = 0: the convention of ``her-cosim run --delay N``, so that with float signals
(:class:`~her_cosim.bus.codec.FloatCodec`) and no loss the run equals ``run --delay N`` bit for bit.
A lost ``ECU_Torque`` frame: the motor drive holds the last torque, and zero after ``timeout``
periods without one.
"""

from __future__ import annotations

import collections
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..master import RunResult, run
from ..names import BUS_TIMEOUT
from ..plant import Plant
from ..scenarios import Scenario
from .codec import SENSOR_ID, SENSOR_SIGNALS, STATUS_TIMEOUT, TORQUE_ID, BusError, make_codec
from .link import HELLO, STOP, Frame, Link, LossModel

__all__ = ["BusController", "BusRun", "BusStats", "run_bus", "DEFAULT_TIMEOUT", "ECU_ANSWER_S"]

DEFAULT_TIMEOUT = BUS_TIMEOUT
"""Periods without a frame after which the ECU (no sensors) and the drive (no torque) command
zero."""
ECU_ANSWER_S = 5.0
"""The bench gives up on an ECU that does not answer a period within this long (s)."""
_START_S = 60.0  # a cold Python start-up of the ECU process, imports included


@dataclass
class BusStats:
    """Frame counts, latency and round-trip times of one bus run (bench's view, ECU's counts)."""

    sensor_sent: int = 0
    sensor_lost: int = 0
    torque_received: int = 0
    torque_lost: int = 0
    drive_hold: int = 0
    drive_timeout: int = 0
    latency: list[int] = field(default_factory=list)
    rtt_s: list[float] = field(default_factory=list)
    ecu_status: list[int] = field(default_factory=list)
    ecu: dict[str, int] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """JSON-ready counts and figures of the run.

        Returns
        -------
        dict
            Frames sent/lost/received per frame, latency (periods: min, mean, max), round trip
            (µs: p50, p99, max), the ECU's status counts and the drive's hold/timeout counts.
        """
        lat = np.asarray(self.latency, dtype=float)
        rtt = np.asarray(self.rtt_s, dtype=float) * 1e6
        status = np.asarray(self.ecu_status, dtype=int)

        def pct(a: np.ndarray, q: float) -> float | None:
            return float(np.percentile(a, q)) if a.size else None

        return {
            "frames": {
                "Bench_Sensors": {"sent": self.sensor_sent, "lost": self.sensor_lost,
                                  "received": self.ecu.get("sensor_received")},
                "ECU_Torque": {"sent": self.ecu.get("torque_sent"), "lost": self.torque_lost,
                               "received": self.torque_received},
            },
            "latency_samples": {"min": int(lat.min()) if lat.size else None,
                                "mean": float(lat.mean()) if lat.size else None,
                                "max": int(lat.max()) if lat.size else None},
            "rtt_us": {"p50": pct(rtt, 50), "p99": pct(rtt, 99), "max": float(rtt.max()) if rtt.size
                       else None},
            "ecu_status": {"fresh": int((status == 0).sum()), "hold": int((status == 1).sum()),
                           "timeout": int((status == STATUS_TIMEOUT).sum())},
            "drive": {"hold": self.drive_hold, "timeout": self.drive_timeout},
        }


class BusController:
    """Stands in for the controller in :func:`her_cosim.master.run`: the ECU process behind the bus.

    Diagnostics: ``latency`` (periods from the sensor frame to the applied command, nan until a
    command is applied), ``ecu_status`` (``EcuStatus`` of the applied frame, nan if none), ``rx``
    (1 when a torque frame was applied this period, 0 when the drive held or zeroed).
    """

    inputs = SENSOR_SIGNALS
    diag_names = ("latency", "ecu_status", "rx")

    def __init__(self, link: Link, proc: subprocess.Popen, stderr_path: str, codec: Any,
                 latency: int,
                 loss: LossModel, timeout: int) -> None:
        self._link, self._proc, self._stderr = link, proc, stderr_path
        self._codec, self._latency, self._loss, self._timeout = codec, latency, loss, timeout
        self._line: collections.deque = collections.deque()
        self._k = 0
        self._T = (0.0, 0.0)
        self._missed = timeout  # no command yet: zero torque
        self.stats = BusStats()
        self.error: BusError | None = None

    def ecu_gone(self, t: float, k: int) -> BusError:
        """The one-line error for an ECU that exited or stopped answering.

        Parameters
        ----------
        t : float
            Simulation time (s) of the period.
        k : int
            The period.

        Returns
        -------
        BusError
            Says whether the ECU exited (status or signal, with its last stderr line) or did not
            answer within :data:`ECU_ANSWER_S`.
        """
        rc = self._proc.poll()
        last = ""
        try:
            with open(self._stderr, encoding="utf-8", errors="replace") as f:
                lines = [ln.strip() for ln in f if ln.strip()]
            last = lines[-1] if lines else ""
        except OSError:
            pass
        if rc is None:
            return BusError(f"ECU process (pid {self._proc.pid}) did not answer within "
                            f"{ECU_ANSWER_S:g} s "
                            f"at t={t:.3f} s (period {k})")
        how = f"was killed by signal {-rc}" if rc < 0 else f"exited with status {rc}"
        return BusError(f"ECU process (pid {self._proc.pid}) {how} at t={t:.3f} s (period {k})"
                        + (f": {last}" if last else ""))

    def receive(self, t: float, k: int) -> tuple[int, int, list[Frame]]:
        """The ECU's datagram of period ``k`` (checks that the ECU is alive while waiting).

        Parameters
        ----------
        t : float
            Simulation time (s) of the period.
        k : int
            The period; older datagrams are skipped.

        Returns
        -------
        tuple of (int, int, list of Frame)
            The period, flags and frames of the datagram (or of the ECU's STOP).

        Raises
        ------
        BusError
            The ECU exited or did not answer within :data:`ECU_ANSWER_S`.
        """
        deadline = time.monotonic() + ECU_ANSWER_S
        while True:
            try:
                kk, flags, frames, _ = self._link.recv()
            except (socket.timeout, ConnectionRefusedError):
                if self._proc.poll() is not None or time.monotonic() > deadline:
                    raise self.ecu_gone(t, k) from None
                continue
            if kk == k or flags & STOP:
                return kk, flags, frames

    def __call__(self, t: float, meas: dict[str, float]) -> Any:
        """One controller call: send the sensor frame of period k, receive the ECU's answer, apply
        the torque frame sent ``latency`` periods ago (hold, then zero after ``timeout`` missing
        ones).

        Parameters
        ----------
        t : float
            Simulation time (s).
        meas : dict
            Plant outputs by FMU name (SI units).

        Returns
        -------
        Command
            T1, T2 (N.m) and the diagnostics ``latency``, ``ecu_status``, ``rx``.

        Raises
        ------
        BusError
            The ECU is gone, or a frame cannot be encoded or decoded (kept in :attr:`error`).
        """
        from controllers.base import Command

        k = self._k
        st = self.stats
        try:
            frames = []
            st.sensor_sent += 1
            if self._loss.lost():
                st.sensor_lost += 1
            else:
                frames.append(Frame(SENSOR_ID, self._codec.encode_sensors(meas, k)))
            t0 = time.perf_counter()
            self._link.send(k, frames)
            _, _, reply = self.receive(t, k)
            st.rtt_s.append(time.perf_counter() - t0)
        except OSError:  # the ECU's port is gone
            self.error = self.ecu_gone(t, k)
            raise self.error from None
        except BusError as exc:
            self.error = BusError(f"{exc} (t={t:.3f} s)") if "t=" not in str(exc) else exc
            raise
        self._line.append(reply)
        # The delay line: the frame sent `latency` periods ago; at start-up the ECU's first command.
        out = self._line.popleft() if len(self._line) > self._latency else self._line[0]
        torque = next((f for f in out if f.can_id == TORQUE_ID), None)
        latency = status = math.nan
        if torque is not None:
            cmd = self._codec.decode_torque(torque.data)
            self._T, self._missed = (cmd.T1, cmd.T2), 0
            latency, status = float((k - cmd.echo) & 0xFF), float(cmd.status)
            st.torque_received += 1
            if k >= self._latency:  # start-up periods replay the first command
                st.latency.append(int(latency))
            st.ecu_status.append(cmd.status)
        else:
            st.torque_lost += 1
            self._missed += 1
            if self._missed >= self._timeout:
                self._T = (0.0, 0.0)
                st.drive_timeout += 1
            else:
                st.drive_hold += 1
        self._k += 1
        return Command(self._T[0], self._T[1], {"latency": latency, "ecu_status": status,
                                                "rx": 0.0 if torque is None else 1.0})


@dataclass
class BusRun:
    """Result of :func:`run_bus`: the recorded run and the bus figures."""

    result: RunResult
    stats: BusStats
    options: dict[str, Any]


def _ecu_spec(scenario: Scenario, controller: str) -> dict[str, Any]:
    if callable(scenario.Vd):
        raise BusError("a bus run needs a constant Vd")
    return {"controller": controller, "Vd": float(scenario.Vd),
            "control": dict(scenario.control or {}),
            "h": float(scenario.h)}


def run_bus(scenario: Scenario, controller: str | None = None, latency: int = 0, loss: float = 0.0,
            signals: str = "can", seed: int = 0, timeout: int = DEFAULT_TIMEOUT,
            t_end: float | None = None, fmu: Any = None,
            progress: Callable[[float], None] | None = None,
            on_start: Callable[[subprocess.Popen], None] | None = None) -> BusRun:
    """Run ``scenario`` with its controller in a separate ECU process, over the loopback bus.

    Parameters
    ----------
    scenario : Scenario
        Plant, terrain, Vd, h (the bus period), t_end.
    controller : {"drtc", "tvc"}, optional
        The ECU's controller (default: the scenario's).
    latency : int
        Bus latency in periods (>= 0): the command computed from period k's sensors acts from k +
        latency.
    loss : float
        Probability in [0, 1) that a frame is lost, drawn independently per frame in each direction.
    signals : {"can", "float"}
        CAN-quantised frames (``her.dbc``) or the float reference.
    seed : int
        Seed of the loss draws (bench: ``seed``, ECU: ``seed + 1``).
    timeout : int
        Periods without a frame before the ECU / the drive command zero torque (>= 1).
    t_end : float, optional
        Stop time (s), default the scenario's.
    fmu : path, optional
        The plant FMU (default: the built one).
    progress : callable, optional
        ``progress(t)`` every 0.1 s of simulated time.
    on_start : callable, optional
        Called with the ECU's ``Popen`` once it is connected.

    Returns
    -------
    BusRun

    Raises
    ------
    BusError
        Bad options, an ECU process that exits or stops answering (one line, with its last stderr
        line), a signal outside its DBC range.
    """
    if isinstance(latency, bool) or not isinstance(latency, int) or latency < 0:
        raise BusError(f"latency must be a whole number of periods >= 0, not {latency!r}")
    if isinstance(timeout, bool) or not isinstance(timeout, int) or timeout < 1:
        raise BusError(f"timeout must be a whole number of periods >= 1, not {timeout!r}")
    name = controller or scenario.controller
    codec = make_codec(signals)
    bench_loss = LossModel(loss, seed)
    spec = _ecu_spec(scenario, name)
    t_stop = float(t_end if t_end is not None else scenario.t_end)
    link = Link(0.05)
    err = tempfile.NamedTemporaryFile(prefix="her-ecu-", suffix=".log", delete=False)
    err.close()
    cmd = [sys.executable, "-m", "her_cosim.bus.ecu", "--bench-port", str(link.port), "--spec",
           json.dumps(spec),
           "--signals", signals, "--timeout", str(timeout), "--loss", repr(float(loss)), "--seed",
           str(seed + 1)]
    with open(err.name, "w") as errf:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=errf)
    ctrl = BusController(link, proc, err.name, codec, latency, bench_loss, timeout)
    try:
        deadline = time.monotonic() + _START_S
        while True:  # the ECU's HELLO tells its port
            try:
                _, flags, _, sender = link.recv()
            except socket.timeout:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise ctrl.ecu_gone(0.0, 0) from None
                continue
            if flags & HELLO:
                link.connect(sender[1])
                break
        if on_start is not None:
            on_start(proc)
        meta = {"scenario": scenario.id, "controller": name, "Vd": scenario.Vd, "h": scenario.h,
                "t_end": t_stop,
                "bus": "can" if signals == "can" else "float", "latency": latency, "loss": loss}
        with Plant(scenario.fmu_parameters(), fmu=fmu,
                   instance_name=f"{scenario.id}-{name}-bus") as plant:
            res = run(plant, ctrl, t_stop, scenario.h, progress=progress, meta=meta)
        if ctrl.error is not None:
            raise ctrl.error
        link.send(ctrl._k, [], STOP)
        _, flags, frames = ctrl.receive(res.data["time"][-1] if len(res.data) else 0.0, ctrl._k)
        if flags & STOP and frames:
            ctrl.stats.ecu = json.loads(frames[0].data.decode())
        proc.wait(timeout=ECU_ANSWER_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        link.close()
        os.unlink(err.name)
    return BusRun(res, ctrl.stats,
                  {"latency": latency, "loss": loss, "signals": signals, "seed": seed,
                                    "timeout": timeout, "controller": name})
