"""The bench <-> ECU bus: the CAN FD signal database (``her.dbc``), its codec (cantools), the
worst-case bus load, and two-process runs over the loopback interface (``her-cosim hil --bus
can``)."""

from .bench import DEFAULT_TIMEOUT, BusRun, BusStats, run_bus
from .codec import DBC_FILE, SENSOR_SIGNALS, BusError, CanCodec, FloatCodec, make_codec
from .load import bus_load, frame_time

__all__ = ["DBC_FILE", "DEFAULT_TIMEOUT", "SENSOR_SIGNALS", "BusError", "BusRun", "BusStats",
           "CanCodec",
           "FloatCodec", "bus_load", "frame_time", "make_codec", "run_bus"]
