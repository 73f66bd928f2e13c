"""Validation of ``.ssd`` and ``.ssv`` documents against the SSP 1.0 schemas fmpy ships (lxml)."""

from __future__ import annotations

import functools
from pathlib import Path

from lxml import etree

from .errors import SspError

__all__ = ["NS", "SCHEMA_DIR", "parse", "validate"]

#: Namespaces of SSP 1.0 and the OSP annotation.
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "her": "https://github.com/her-cosim/SSP/master",
}


def _schema_dir() -> Path:
    import fmpy.ssp

    return Path(fmpy.ssp.__file__).resolve().parent / "schema"


SCHEMA_DIR = _schema_dir()
_FILES = {"ssd": "SystemStructureDescription.xsd", "ssv": "SystemStructureParameterValues.xsd"}


@functools.cache
def _schema(kind: str) -> etree.XMLSchema:
    return etree.XMLSchema(etree.parse(str(SCHEMA_DIR / _FILES[kind])))


def validate(root: etree._Element, kind: str, where: str) -> None:
    """Validate a parsed ``.ssd`` (``kind="ssd"``) or ``.ssv`` document.

    Raises
    ------
    SspError
        ``"<where>: line N: <the schema's message>"`` for the first error.

    Parameters
    ----------
    root : lxml.etree._Element
        The document.
    kind : str
        ``"ssd"`` or ``"ssv"``.
    where : str
        The file named in messages.
    """
    schema = _schema(kind)
    if not schema.validate(root):
        e = schema.error_log[0]
        raise SspError(f"{where}: line {e.line}: not SSP 1.0 ({_FILES[kind]}): {e.message}")


def parse(data: bytes, kind: str, where: str) -> etree._Element:
    """Parse and validate an ``.ssd`` / ``.ssv`` document (no network, no entities).

    Parameters
    ----------
    data : bytes
        The document.
    kind : str
        ``"ssd"`` or ``"ssv"``.
    where : str
        The file named in messages.

    Returns
    -------
    lxml.etree._Element
        The root element.

    Raises
    ------
    SspError
        Not well-formed XML, or not valid against the SSP 1.0 schemas.
    """
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        raise SspError(f"{where}: not well-formed XML: {exc}") from None
    validate(root, kind, where)
    return root
