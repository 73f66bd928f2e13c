"""The bench <-> ECU frames of ``her.dbc`` (CAN FD), encoded and decoded with cantools.

``Bench_Sensors`` (0x100, 20 bytes, every 1 ms, Bench -> ECU) carries the plant outputs the
controllers read (DRTC's and TVC's ``inputs``) and ``BenchCounter``; ``ECU_Torque`` (0x080, 8 bytes,
every 1 ms, ECU -> Bench) carries ``T1``, ``T2``, ``EchoCounter`` (the ``BenchCounter`` the command
was computed from), the alive counter ``EcuCounter`` and ``EcuStatus``. A DBC signal name is the FMU
output name with ``.`` replaced by ``_`` (``wheel1.xi`` -> ``wheel1_xi``). Values are rounded to the
nearest step of the signal's scale; a value outside the signal's [min, max] is refused
(:class:`BusError`).

:class:`FloatCodec` is the ideal-bus reference: the same frames carrying IEEE doubles, no scaling.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any, Mapping

from ..errors import HerError

__all__ = ["BusError", "CanCodec", "FloatCodec", "SignalSpec", "Torque", "DBC_FILE",
           "SENSOR_SIGNALS",
           "SENSOR_ID", "TORQUE_ID", "STATUS_FRESH", "STATUS_HOLD", "STATUS_TIMEOUT",
           "load_database",
           "make_codec"]

SENSOR_ID = 0x100
"""Frame id of ``Bench_Sensors``."""
TORQUE_ID = 0x080
"""Frame id of ``ECU_Torque`` (higher priority than the sensors)."""
STATUS_FRESH, STATUS_HOLD, STATUS_TIMEOUT = 0, 1, 2
"""``EcuStatus``: computed from a new sensor frame / last command held / zero torque after the
timeout."""

SENSOR_SIGNALS: tuple[str, ...] = (
    "V_L", "alpha", "omega",
    "wheel1.xi", "wheel1.xi_dot", "wheel1.gamma", "wheel1.contact",
    "wheel2.xi", "wheel2.xi_dot", "wheel2.gamma", "wheel2.contact",
)  # fmt: skip
"""FMU outputs in ``Bench_Sensors`` (the union of DRTC's and TVC's ``inputs``)."""


class BusError(HerError):
    """A frame could not be encoded or decoded, or the bench <-> ECU link failed."""


def _dbc_name(fmu_name: str) -> str:
    return fmu_name.replace(".", "_")


@lru_cache(maxsize=None)
def _dbc_path() -> str:
    return str(resources.files(__package__).joinpath("her.dbc"))


DBC_FILE = _dbc_path()
"""Path of the signal database shipped with the package."""


@lru_cache(maxsize=4)
def load_database(path: str | None = None) -> Any:
    """The signal database.

    Parameters
    ----------
    path : str, optional
        A DBC file (default :data:`DBC_FILE`).

    Returns
    -------
    cantools.database.Database

    Raises
    ------
    BusError
        cantools is not installed or the file cannot be read.
    """
    try:
        import cantools
    except ImportError:
        raise BusError("the CAN bus needs cantools: pip install -e '.[bus]'") from None
    try:
        return cantools.database.load_file(path or DBC_FILE)
    except Exception as exc:  # cantools raises its own parse errors
        raise BusError(f"cannot read the DBC file {path or DBC_FILE}: {exc}") from None


@dataclass(frozen=True)
class SignalSpec:
    """One DBC signal: name, scale (resolution), offset, physical range, bit length and unit."""

    name: str
    scale: float
    offset: float
    minimum: float
    maximum: float
    length: int
    unit: str


@dataclass(frozen=True)
class Torque:
    """Decoded ``ECU_Torque``: torques (N.m), echoed bench counter, alive counter, status."""

    T1: float
    T2: float
    echo: int
    alive: int
    status: int


class CanCodec:
    """Encode/decode the two frames with the DBC's scaling and ranges (cantools, strict ranges).

    Parameters
    ----------
    path : str, optional
        DBC file (default: the package's ``her.dbc``).
    """

    kind = "can"

    def __init__(self, path: str | None = None) -> None:
        db = load_database(path)
        self.sensors = db.get_message_by_frame_id(SENSOR_ID)
        self.torque = db.get_message_by_frame_id(TORQUE_ID)
        self._names = [(n, _dbc_name(n)) for n in SENSOR_SIGNALS]

    def signal(self, name: str) -> SignalSpec:
        """One signal's DBC definition.

        Parameters
        ----------
        name : str
            A DBC signal name or FMU output name, in either frame.

        Returns
        -------
        SignalSpec

        Raises
        ------
        BusError
            No such signal.
        """
        dbc = _dbc_name(name)
        for msg in (self.sensors, self.torque):
            for s in msg.signals:
                if s.name == dbc:
                    return SignalSpec(s.name, float(s.scale), float(s.offset), float(s.minimum),
                                      float(s.maximum), int(s.length), s.unit or "")
        raise BusError(f"no signal {name!r} in the DBC")

    def _encode(self, msg: Any, values: Mapping[str, float]) -> bytes:
        try:
            return bytes(msg.encode(values, scaling=True, strict=True))
        # cantools.EncodeError: out of range, missing or non-numeric signal
        except Exception as exc:
            raise BusError(f"cannot encode {msg.name}: {exc}") from None

    def encode_sensors(self, meas: Mapping[str, float], counter: int) -> bytes:
        """``Bench_Sensors`` payload.

        Parameters
        ----------
        meas : mapping
            Plant outputs by FMU name, SI units (m/s, rad, rad/s, m).
        counter : int
            The bench's rolling counter (taken mod 256).

        Returns
        -------
        bytes
            20 bytes, each value scaled and range-checked by the DBC.

        Raises
        ------
        BusError
            A non-finite value, or one outside its DBC range.
        """
        values: dict[str, float] = {}
        for fmu, dbc in self._names:
            v = float(meas[fmu])
            if not math.isfinite(v):
                raise BusError(f"cannot encode {self.sensors.name}: {fmu} is {v}")
            values[dbc] = v
        values["BenchCounter"] = counter & 0xFF
        return self._encode(self.sensors, values)

    def decode_sensors(self, data: bytes) -> tuple[dict[str, float], int]:
        """The measurements in a ``Bench_Sensors`` payload.

        Parameters
        ----------
        data : bytes
            20 bytes received from the bench.

        Returns
        -------
        tuple of (dict, int)
            Values by FMU name (SI units, quantised by the DBC's resolution) and ``BenchCounter``.

        Raises
        ------
        BusError
            The payload cannot be decoded.
        """
        try:
            d = self.sensors.decode(data, decode_choices=False)
        except Exception as exc:
            raise BusError(f"cannot decode {self.sensors.name}: {exc}") from None
        return {fmu: float(d[dbc]) for fmu, dbc in self._names}, int(d["BenchCounter"])

    def encode_torque(self, T1: float, T2: float, echo: int, alive: int, status: int) -> bytes:
        """``ECU_Torque`` payload.

        Parameters
        ----------
        T1, T2 : float
            Rear and front wheel torques (N.m; resolution 0.01 N.m).
        echo : int
            The bench counter of the sensor frame the command answers (mod 256).
        alive : int
            The ECU's alive counter (mod 256).
        status : int
            ``EcuStatus``: fresh, hold or timeout.

        Returns
        -------
        bytes
            8 bytes.

        Raises
        ------
        BusError
            A torque outside its DBC range.
        """
        return self._encode(self.torque, {"T1": T1, "T2": T2, "EchoCounter": echo & 0xFF,
                                          "EcuCounter": alive & 0xFF, "EcuStatus": status})

    def decode_torque(self, data: bytes) -> Torque:
        """The command in an ``ECU_Torque`` payload.

        Parameters
        ----------
        data : bytes
            8 bytes received from the ECU.

        Returns
        -------
        Torque

        Raises
        ------
        BusError
            The payload cannot be decoded.
        """
        try:
            d = self.torque.decode(data, decode_choices=False)
        except Exception as exc:
            raise BusError(f"cannot decode {self.torque.name}: {exc}") from None
        return Torque(float(d["T1"]), float(d["T2"]), int(d["EchoCounter"]), int(d["EcuCounter"]),
                      int(d["EcuStatus"]))


class FloatCodec:
    """The ideal-bus reference: the same two frames carrying IEEE doubles (no scaling, no range)."""

    kind = "float"
    _sensor = struct.Struct(f"<{len(SENSOR_SIGNALS)}dB")
    _torque = struct.Struct("<ddBBB")

    def encode_sensors(self, meas: Mapping[str, float], counter: int) -> bytes:
        """As :meth:`CanCodec.encode_sensors`, with IEEE doubles (no scaling or range check)."""
        return self._sensor.pack(*(float(meas[n]) for n in SENSOR_SIGNALS), counter & 0xFF)

    def decode_sensors(self, data: bytes) -> tuple[dict[str, float], int]:
        """As :meth:`CanCodec.decode_sensors`: the values exactly as sent."""
        *values, counter = self._sensor.unpack(data)
        return dict(zip(SENSOR_SIGNALS, values)), counter

    def encode_torque(self, T1: float, T2: float, echo: int, alive: int, status: int) -> bytes:
        """As :meth:`CanCodec.encode_torque`, with IEEE doubles."""
        return self._torque.pack(T1, T2, echo & 0xFF, alive & 0xFF, status)

    def decode_torque(self, data: bytes) -> Torque:
        """As :meth:`CanCodec.decode_torque`: the torques exactly as sent."""
        return Torque(*self._torque.unpack(data))


def make_codec(kind: str) -> CanCodec | FloatCodec:
    """The codec of one signal encoding.

    Parameters
    ----------
    kind : {"can", "float"}
        ``can``: the DBC's scaled signals (:class:`CanCodec`); ``float``: doubles, the ideal bus
        (:class:`FloatCodec`).

    Returns
    -------
    CanCodec or FloatCodec

    Raises
    ------
    BusError
        Another ``kind``.
    """
    if kind == "can":
        return CanCodec()
    if kind == "float":
        return FloatCodec()
    raise BusError(f"unknown signal encoding {kind!r}: use can or float")
