"""The ECU process: a controller (DRTC or TVC) behind the bus, ``python -m her_cosim.bus.ecu``.

Every 1 ms period ``k`` it receives the bench's datagram. With a ``Bench_Sensors`` frame it decodes
the measurements, calls the controller at ``t = k h`` and sends ``ECU_Torque`` (``EcuStatus`` Fresh,
``EchoCounter`` = that frame's ``BenchCounter``). Without one (the frame was lost) it sends its last
command again (Hold), and once ``timeout`` periods in a row passed without a sensor frame it
commands zero torque (Timeout); before the first frame it commands zero. Its own frames are lost
with the given probability. It only talks to 127.0.0.1. On an error it prints one line on stderr and
exits 2; if the bench falls silent for ``IDLE_S`` it exits 3.
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
from typing import Sequence

from ..errors import HerError
from .codec import SENSOR_ID, STATUS_FRESH, STATUS_HOLD, STATUS_TIMEOUT, TORQUE_ID, make_codec
from .link import HELLO, STOP, Frame, Link, LossModel

__all__ = ["main", "IDLE_S"]

IDLE_S = 10.0
"""The ECU gives up after this long (s) without a datagram from the bench."""


def serve(bench_port: int, spec: dict, signals: str, timeout: int, loss: float, seed: int) -> dict:
    """Run the ECU until the bench's STOP.

    Each period: decode the sensor frame (or count it missing: hold the last command, zero after
    ``timeout`` missing periods), call the controller, send the torque frame (unless lost).

    Parameters
    ----------
    bench_port : int
        The bench's UDP port on 127.0.0.1.
    spec : dict
        ``controller``, ``Vd`` (m/s), ``control`` (controller options), ``h`` (s).
    signals : {"can", "float"}
        The signal encoding (:func:`make_codec`).
    timeout : int
        Periods without a sensor frame before the ECU commands zero torque.
    loss : float
        Probability that a torque frame is lost, in [0, 1).
    seed : int
        Seed of the loss draws.

    Returns
    -------
    dict
        The ECU's counts (sensor frames received and missed, torque frames sent and lost, hold,
        timeout periods).

    Raises
    ------
    SystemExit
        Status 3 when the bench sent nothing for :data:`IDLE_S`.
    BusError
        A frame that cannot be decoded or encoded.
    """
    from ..simulate import make_controller

    ctrl = make_controller(spec["controller"], float(spec["Vd"]), spec.get("control") or {})
    h = float(spec["h"])
    codec = make_codec(signals)
    losses = LossModel(loss, seed)
    link = Link(IDLE_S)
    link.connect(bench_port)
    counts = {"sensor_received": 0, "sensor_missed": 0, "torque_sent": 0, "torque_lost": 0,
              "hold": 0, "timeout": 0}
    T1 = T2 = 0.0
    echo, missed, alive = 0, timeout, 0  # before the first sensor frame: zero torque (Timeout)
    link.send(0, [], HELLO)
    while True:
        try:
            k, flags, frames, _ = link.recv()
        except socket.timeout:
            raise SystemExit(3) from None
        if flags & STOP:
            link.send(k, [Frame(0, json.dumps(counts).encode())], STOP)
            return counts
        sensor = next((f for f in frames if f.can_id == SENSOR_ID), None)
        if sensor is not None:
            meas, echo = codec.decode_sensors(sensor.data)
            cmd = ctrl(k * h, meas)
            T1, T2, status, missed = float(cmd.T1), float(cmd.T2), STATUS_FRESH, 0
            counts["sensor_received"] += 1
        else:
            counts["sensor_missed"] += 1
            missed += 1
            if missed >= timeout:
                T1 = T2 = 0.0
                status = STATUS_TIMEOUT
                counts["timeout"] += 1
            else:
                status = STATUS_HOLD
                counts["hold"] += 1
        out: list[Frame] = []
        counts["torque_sent"] += 1
        if losses.lost():
            counts["torque_lost"] += 1
        else:
            out.append(Frame(TORQUE_ID, codec.encode_torque(T1, T2, echo, alive, status)))
        link.send(k, out)
        alive = (alive + 1) & 0xFF


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ECU child process (arguments set by :func:`her_cosim.bus.bench.run_bus`).

    Parameters
    ----------
    argv : sequence of str, optional
        ``--bench-port P --spec JSON --timeout N [--signals can|float] [--loss P] [--seed S]``
        (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 2 after printing ``ECU: error: ...`` on stderr.
    """
    ap = argparse.ArgumentParser(prog="her-cosim-ecu")
    ap.add_argument("--bench-port", type=int, required=True)
    ap.add_argument("--spec", required=True, help="JSON: controller, Vd, control, h")
    ap.add_argument("--signals", default="can")
    ap.add_argument("--timeout", type=int, required=True,
                    help="periods without a sensor frame before zero")
    ap.add_argument("--loss", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    try:
        serve(args.bench_port, json.loads(args.spec), args.signals, args.timeout, args.loss,
              args.seed)
    except (HerError, ValueError, KeyError, OSError) as exc:
        print("ECU: error: "
              f"{str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__}",
              file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
