"""The bench <-> ECU link: UDP datagrams on the loopback interface only, one per 1 ms bus period.

A datagram is what one node put on the bus during period ``k``: a header (magic ``HERB``, ``k``,
the number of frames, flags) and the frames, each its id (u32), length (u8) and payload. A CAN FD
payload has at most 64 bytes; the float reference (``codec.FloatCodec``) sends 89. A lost frame is
simply absent from its datagram: the datagram itself still arrives, standing in for the receiver's
own 1 ms task clock in this unpaced lock-step run. Loss is drawn per frame by the sender
(``LossModel``, seeded).
"""

from __future__ import annotations

import random
import socket
import struct
from dataclasses import dataclass

from .codec import BusError

__all__ = ["LOOPBACK", "Frame", "Link", "LossModel", "HELLO", "STOP"]

LOOPBACK = "127.0.0.1"
"""The only address the link binds or sends to."""
HELLO, STOP = 1, 2
"""Datagram flags: the ECU announces itself; the bench ends the run (the ECU answers with its
counts)."""

_HEADER = struct.Struct("<4sIBB")
_FRAME = struct.Struct("<IB")
_MAGIC = b"HERB"


@dataclass(frozen=True)
class Frame:
    """One frame: 11-bit id and payload (at most 255 bytes here; CAN FD: 64)."""

    can_id: int
    data: bytes


class LossModel:
    """Bernoulli frame loss with probability ``p``, seeded (reproducible)."""

    def __init__(self, p: float, seed: int) -> None:
        if not 0.0 <= p < 1.0:
            raise BusError(f"frame loss probability must be in [0, 1), not {p!r}")
        self.p = float(p)
        self._rng = random.Random(seed)

    def lost(self) -> bool:
        """Draw: is the next frame lost?

        Returns
        -------
        bool
        """
        return self.p > 0.0 and self._rng.random() < self.p


class Link:
    """A UDP socket bound to 127.0.0.1 (ephemeral port), connected to one peer port on 127.0.0.1.

    Parameters
    ----------
    timeout : float
        Receive timeout (s) of one :meth:`recv` call.
    """

    def __init__(self, timeout: float) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOPBACK, 0))
        self.sock.settimeout(timeout)
        self.port: int = self.sock.getsockname()[1]

    def connect(self, port: int) -> None:
        """Send to and receive only from ``127.0.0.1:port``.

        Parameters
        ----------
        port : int
            The peer's UDP port.

        Raises
        ------
        BusError
            A port outside 1..65535.
        """
        if not 0 < int(port) < 65536:
            raise BusError(f"bad peer port {port!r}")
        self.sock.connect((LOOPBACK, int(port)))

    def send(self, k: int, frames: list[Frame], flags: int = 0) -> None:
        """Send period ``k``'s frames in one datagram.

        Parameters
        ----------
        k : int
            The period (mod 2**32).
        frames : list of Frame
            The CAN frames of the period (may be empty).
        flags : int
            ``HELLO``, ``STOP`` or 0.
        """
        parts = [_HEADER.pack(_MAGIC, k & 0xFFFFFFFF, len(frames), flags)]
        for f in frames:
            parts += [_FRAME.pack(f.can_id, len(f.data)), f.data]
        self.sock.send(b"".join(parts))

    def recv(self) -> tuple[int, int, list[Frame], tuple[str, int]]:
        """The next datagram.

        Returns
        -------
        tuple of (int, int, list of Frame, tuple of (str, int))
            ``(k, flags, frames, sender)``.

        Raises
        ------
        socket.timeout
            Nothing arrived within the link's timeout.
        BusError
            A short, truncated or malformed datagram.
        """
        data, sender = self.sock.recvfrom(65536)
        if len(data) < _HEADER.size:
            raise BusError(f"short datagram ({len(data)} bytes) from {sender}")
        magic, k, n, flags = _HEADER.unpack_from(data)
        if magic != _MAGIC:
            raise BusError(f"malformed datagram ({len(data)} bytes) from {sender}")
        frames, pos = [], _HEADER.size
        for _ in range(n):
            if pos + _FRAME.size > len(data):
                raise BusError(f"truncated datagram ({len(data)} bytes) from {sender}")
            can_id, length = _FRAME.unpack_from(data, pos)
            pos += _FRAME.size
            frames.append(Frame(can_id, data[pos:pos + length]))
            pos += length
        if pos != len(data):
            raise BusError(f"malformed datagram ({len(data)} bytes) from {sender}")
        return k, flags, frames, sender

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()
