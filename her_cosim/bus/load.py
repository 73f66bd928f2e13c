"""Worst-case frame times and bus load of the bench <-> ECU traffic (classic CAN and CAN FD, 11-bit
ids).

Classic CAN (ISO 11898-1), ``n`` data bytes: 47 + 8n bits (SOF, id, RTR, IDE, r0, DLC, data, CRC 15,
delimiters, ACK, EOF 7, intermission 3), of which the 34 + 8n bits from SOF to the CRC are stuffed:
at worst one stuff bit per 4 bits after the first, floor((34 + 8n - 1) / 4) (Davis et al.,
"Controller Area Network (CAN) schedulability analysis: refuted, revisited and revised", 2007).

CAN FD (ISO 11898-1:2015), ``n`` data bytes (a valid FD length):

* arbitration phase, nominal bit rate: SOF, id 11, RRS, IDE, FDF, res, BRS = 17 bits; then ACK, ACK
  delimiter, EOF 7, intermission 3 = 12 bits;
* data phase, data bit rate (the nominal one without bit-rate switch): ESI, DLC 4, data 8n, stuff
  count 4, CRC 17 (n <= 16) or 21, CRC delimiter, and the fixed stuff bits of the stuff-count + CRC
  field, one every 4 bits from its start: ceil((4 + CRC) / 4) = 6 or 7;
* dynamic stuff bits from SOF to the end of the data field (17 + 5 + 8n bits): at worst
  floor((22 + 8n - 1) / 4), of which the floor(16 / 4) = 4 that fit in the arbitration field are
  counted at the nominal rate and the rest at the data rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["FD_LENGTHS", "FrameTime", "classic_bits", "fd_bits", "frame_time", "bus_load"]

FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
"""Data lengths (bytes) a CAN FD frame can have."""


@dataclass(frozen=True)
class FrameTime:
    """Bits of one frame at each bit rate and its duration.

    Attributes
    ----------
    nominal_bits, data_bits : int
        Bits sent at the nominal (arbitration) rate and at the data rate (0 for classic CAN).
    seconds : float
        Duration on the bus (s).
    """

    nominal_bits: int
    data_bits: int
    seconds: float


def classic_bits(n: int, stuffing: bool = True) -> int:
    """Bits of a classic CAN data frame (11-bit identifier).

    Parameters
    ----------
    n : int
        Data bytes, 0..8.
    stuffing : bool
        Add the worst-case stuff bits.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        ``n`` outside 0..8.
    """
    if not 0 <= n <= 8:
        raise ValueError(f"a classic CAN frame has 0..8 data bytes, not {n}")
    bits = 47 + 8 * n
    return bits + ((34 + 8 * n - 1) // 4 if stuffing else 0)


def fd_bits(n: int, stuffing: bool = True) -> tuple[int, int]:
    """Bits of a CAN FD frame (11-bit identifier), by bit-rate phase.

    Parameters
    ----------
    n : int
        Data bytes, one of :data:`FD_LENGTHS`.
    stuffing : bool
        With the worst-case dynamic stuff bits (the fixed ones of the CRC field are always counted).

    Returns
    -------
    tuple of (int, int)
        ``(nominal-phase bits, data-phase bits)``.

    Raises
    ------
    ValueError
        ``n`` is not a CAN FD length.
    """
    if n not in FD_LENGTHS:
        raise ValueError(f"a CAN FD frame has one of {FD_LENGTHS} data bytes, not {n}")
    crc = 17 if n <= 16 else 21
    fixed = math.ceil((4 + crc) / 4)
    dynamic = (22 + 8 * n - 1) // 4 if stuffing else 0
    dyn_nominal = min(dynamic, 16 // 4)
    nominal = 17 + 12 + dyn_nominal
    data = 1 + 4 + 8 * n + 4 + crc + 1 + fixed + (dynamic - dyn_nominal)
    return nominal, data


def frame_time(n: int, nominal_rate: float, data_rate: float | None = None, fd: bool = False,
               stuffing: bool = True) -> FrameTime:
    """Duration of one frame on the bus.

    Parameters
    ----------
    n : int
        Data bytes.
    nominal_rate : float
        Nominal (arbitration) bit rate (bit/s).
    data_rate : float, optional
        CAN FD data-phase bit rate after BRS (bit/s); default ``nominal_rate`` (no switch).
    fd : bool
        A CAN FD frame (else classic CAN).
    stuffing : bool
        Worst-case bit stuffing.

    Returns
    -------
    FrameTime
        Bits per phase and the duration (s).
    """
    if not fd:
        bits = classic_bits(n, stuffing)
        return FrameTime(bits, 0, bits / nominal_rate)
    nominal, data = fd_bits(n, stuffing)
    return FrameTime(nominal, data, nominal / nominal_rate + data / (data_rate or nominal_rate))


def bus_load(frames: list[int], period: float, nominal_rate: float, data_rate: float | None = None,
             fd: bool = False, stuffing: bool = True) -> float:
    """Fraction of the bus time taken by ``frames`` sent once every ``period`` s.

    Parameters
    ----------
    frames : list of int
        Data lengths (bytes) of the frames of one period.
    period : float
        The period (s).
    nominal_rate, data_rate, fd, stuffing
        As :func:`frame_time`.

    Returns
    -------
    float
        Bus load (1.0 = the bus is busy the whole period).
    """
    return sum(frame_time(n, nominal_rate, data_rate, fd, stuffing).seconds
               for n in frames) / period
