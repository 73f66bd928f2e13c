"""The exported scenario as the start values of the SSP's FMU copies, so that an importer that
ignores ParameterBindings (fmpy's ``simulate_ssp``) runs the scenario, not the FMUs' defaults.

The FMI contract holds: a start value a model description declares is what its binary uses. In the
HER.fmu copy, ``resources/start_values.txt`` (``name = value``) sets the parameters as the binary
instantiates (``fmu/src/start_values.cpp``) and the description's start attributes are rewritten to
the same values; in DRTC.fmu / TVC.fmu, the slave reads its starts from
``resources/her_controller.json``, which is rewritten with the description. HERControl.fmu has no
such file: :data:`NO_STARTS` says which importers then run its defaults.
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Mapping
from pathlib import Path

from lxml import etree

from ..fmu_archive import fixed_info
from .errors import SspError

__all__ = ["plant_with_starts", "controller_with_starts", "NO_STARTS", "START_VALUES"]

#: The plant's start-value resource (fmu/src/start_values.hpp, kStartValuesFile).
START_VALUES = "resources/start_values.txt"
#: What ``export-ssp`` says for a native controller (HERControl.fmu keeps its own defaults).
NO_STARTS = ("importers that ignore the SSP's ParameterBindings (fmpy's simulate_ssp, the FMU "
             "container toolbox's SSP import) run HERControl.fmu with its own defaults, not this "
             "scenario's controller parameters; her-cosim cosim and libcosim apply them")


def _description(data: bytes, values: Mapping[str, str], where: str) -> bytes:
    """``modelDescription.xml`` with the start attribute of each variable in ``values`` set."""
    root = etree.fromstring(data)
    found = set()
    for sv in root.iterfind("ModelVariables/ScalarVariable"):
        name = sv.get("name")
        if name in values:
            sv[0].set("start", values[name])
            found.add(name)
    missing = sorted(set(values) - found)
    if missing:
        raise SspError(f"{where}: no variable {missing[0]!r} in its model description")
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8")


def _rewrite(fmu: bytes | Path, replace: Mapping[str, bytes]) -> bytes:
    """The FMU's bytes with the members in ``replace`` replaced or added (fixed timestamps)."""
    src_bytes = fmu if isinstance(fmu, bytes) else Path(fmu).read_bytes()
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(src_bytes)) as src, \
            zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        names = src.namelist()
        for info in src.infolist():
            if info.filename in replace:
                dst.writestr(fixed_info(info.filename), replace[info.filename])
            else:
                dst.writestr(info, src.read(info))
        for name in sorted(set(replace) - set(names)):
            dst.writestr(fixed_info(name), replace[name])
    return out.getvalue()


def plant_with_starts(fmu: bytes | Path, values: Mapping[str, str], where: str) -> bytes:
    """HER.fmu with ``values`` (name -> the ssv's value text) as its parameters' start values.

    Raises
    ------
    SspError
        A name the FMU does not have, or a value that cannot be written on one line.
    """
    src = fmu if isinstance(fmu, bytes) else Path(fmu).read_bytes()
    with zipfile.ZipFile(io.BytesIO(src)) as z:
        md = z.read("modelDescription.xml")
    bad = next((n for n, v in values.items() if "\n" in v or "\r" in v), None)
    if bad is not None:
        raise SspError(f"{where}: plant parameter {bad!r}: a start value cannot hold a newline")
    text = "".join(f"{n} = {v}\n" for n, v in values.items())
    header = "# the scenario's parameters (her-cosim export-ssp), as the model description says\n"
    return _rewrite(src, {"modelDescription.xml": _description(md, values, where),
                          START_VALUES: (header + text).encode("utf-8")})


def controller_with_starts(fmu: bytes | Path, values: Mapping[str, str], where: str) -> bytes:
    """DRTC.fmu / TVC.fmu with ``values`` (parameters and ``Vd``, name -> value text) as starts."""
    src = fmu if isinstance(fmu, bytes) else Path(fmu).read_bytes()
    with zipfile.ZipFile(io.BytesIO(src)) as z:
        md = z.read("modelDescription.xml")
        cfg_name = "resources/her_controller.json"
        cfg = json.loads(z.read(cfg_name))
    kinds = {"Real": float, "Integer": int, "Boolean": lambda t: t == "true", "String": str}
    for group in ("inputs", "parameters"):
        for v in cfg[group]:
            if v["name"] in values:
                v["start"] = kinds[v["type"]](values[v["name"]])
    return _rewrite(src, {"modelDescription.xml": _description(md, values, where),
                          cfg_name: (json.dumps(cfg, indent=1) + "\n").encode("utf-8")})
