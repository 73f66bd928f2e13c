"""The closed loop as SSP 1.0: write (:func:`export_ssp`), read and check (:func:`load_ssp`), run
with our master (:func:`run_ssp`); archives are extracted with checks against zip slip, links and
zip bombs."""

from .archive import extract, write_archive
from .errors import SspError
from .model import CONTROLLER, PLANT, Component, Connector, SspSystem
from .read import load_ssp
from .run import run_ssp
from .write import export_ssp

__all__ = [
    "CONTROLLER",
    "PLANT",
    "Component",
    "Connector",
    "SspError",
    "SspSystem",
    "export_ssp",
    "extract",
    "load_ssp",
    "run_ssp",
    "write_archive",
]
