"""Build ``DRTC.fmu`` / ``TVC.fmu`` with pythonfmu from the classes in ``controllers/``.

The archive holds the slave (``slave.py`` as ``resources/her_controller_slave.py``), the interface
(``resources/her_controller.json``,
:func:`~her_cosim.controller_fmu.interface.controller_interface`),
the ``controllers`` package itself and pythonfmu's own Python files and loader library. It is
repacked reproducibly (:func:`reproducible_members`): the same sources give the same bytes.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
import tempfile
import uuid
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

from ..errors import FMUBuildError
from ..fmu import default_fmu_file, fmu_path, work_dir
from ..fmu_archive import documentation_files, read_assumptions, source_files
from ..ssp.archive import write_archive
from .interface import CONTROLLERS_DIR, LAWS, MODEL_IDENTIFIERS, controller_interface
from .slave import CONFIG_FILE

__all__ = [
    "build_controller_fmu",
    "controller_fmu_path",
    "default_controller_fmu",
    "is_default_build",
    "is_stale",
]

_SLAVE = Path(__file__).resolve().parent / "slave.py"
_MODULE = "her_controller_slave"
_MD = "modelDescription.xml"
_ASSUMPTIONS = Path(__file__).resolve().parent / "assumptions.txt"


def default_controller_fmu(law: str) -> Path:
    """Where the build puts a controller FMU: ``<repo>/build/fmu/DRTC.fmu`` or ``TVC.fmu`` (an
    installed wheel: under :func:`her_cosim.fmu.work_dir`).

    Parameters
    ----------
    law : {"drtc", "tvc"}
        The controller class.

    Returns
    -------
    Path
        The FMU's path (it may not exist yet).
    """
    return work_dir() / "fmu" / f"{MODEL_IDENTIFIERS[law]}.fmu"


def _sources() -> list[Path]:
    here = Path(__file__).resolve().parent
    return [*CONTROLLERS_DIR.glob("*.py"), *here.glob("*.py")]


def is_stale(fmu_file: Path) -> bool:
    """True when ``fmu_file`` is missing or older than the controllers, the builder or HER.fmu.

    Parameters
    ----------
    fmu_file : Path
        A controller FMU.

    Returns
    -------
    bool
        Whether it needs a rebuild.
    """
    if not fmu_file.is_file():
        return True
    newest = max(p.stat().st_mtime for p in _sources())
    plant = default_fmu_file()
    if plant.is_file():
        newest = max(newest, plant.stat().st_mtime)
    return newest > fmu_file.stat().st_mtime


def is_default_build(fmu_file: Path, law: str) -> bool:
    """True when ``fmu_file`` holds the interface a default build writes now (default parameter
    starts, ``Vd`` = 1 m/s, the current HER.fmu's variables and the current ``controllers``): an
    ``export-fmu --set ...`` into ``build/fmu`` is not the default FMU the tests and SSPs use.

    Parameters
    ----------
    fmu_file : Path
        A controller FMU.
    law : {"drtc", "tvc"}
        Its controller class.

    Returns
    -------
    bool
        Whether its recorded interface equals a default build's.
    """
    try:
        with zipfile.ZipFile(fmu_file) as z:
            built = json.loads(z.read(f"resources/{CONFIG_FILE}"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return False
    return built == json.loads(json.dumps(controller_interface(law, fmu_path())))


def build_controller_fmu(
    law: str,
    out_dir: str | Path | None = None,
    control: Mapping[str, Any] | None = None,
    vd: float = 1.0,
    plant_fmu: Path | None = None,
) -> Path:
    """Build the ``law`` controller FMU.

    Parameters
    ----------
    law : {"drtc", "tvc"}
        The controller class of ``controllers/``.
    out_dir : path, optional
        Output folder (default ``<repo>/build/fmu``); the file is ``DRTC.fmu`` or ``TVC.fmu``.
    control : mapping, optional
        Parameter start values (``RobotModel`` fields, DRTC's ``tie_break``), as ``--set
        control.NAME``.
    vd : float
        Start value of the ``Vd`` input (m/s).
    plant_fmu : Path, optional
        HER.fmu whose output variables the inputs copy (default: :func:`her_cosim.fmu.fmu_path`).

    Returns
    -------
    Path
        The FMU written (atomically: a concurrent reader never sees a partial file).

    Raises
    ------
    FMUBuildError
        pythonfmu is not installed or failed.
    ScenarioError
        An unknown law or parameter, or a value the controller refuses.
    """
    cfg = controller_interface(law, plant_fmu or fmu_path(), control, vd)
    try:
        from pythonfmu import FmuBuilder
    except ImportError:
        raise FMUBuildError("pythonfmu is not installed (pip install -e '.[cosim]')") from None
    out_dir = Path(out_dir) if out_dir is not None else default_controller_fmu(law).parent
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{cfg['model_identifier']}.fmu"
    saved_path, saved_module = list(sys.path), sys.modules.get(_MODULE)
    with tempfile.TemporaryDirectory(prefix="her-ctrl-fmu-") as tmp:
        src = Path(tmp) / "src"
        src.mkdir()
        script = src / f"{_MODULE}.py"
        shutil.copyfile(_SLAVE, script)
        config = src / CONFIG_FILE
        config.write_text(json.dumps(cfg, indent=1), encoding="utf-8")
        package = src / "controllers"
        shutil.copytree(
            CONTROLLERS_DIR, package, ignore=shutil.ignore_patterns("__pycache__", "*.pyc")
        )
        partial = Path(tmp) / target.name
        try:
            FmuBuilder.build_FMU(
                script,
                dest=partial,
                project_files=[config, package],
                needsExecutionTool=False,
                canGetAndSetFMUstate=True,
                canSerializeFMUstate=True,
                canHandleVariableCommunicationStepSize=True,
            )
        except Exception as exc:  # pythonfmu raises plain exceptions
            raise FMUBuildError(
                f"pythonfmu could not build {target.name}: {type(exc).__name__}: {exc}"
            ) from None
        finally:  # pythonfmu leaves its script folder on sys.path and the slave module imported
            sys.path[:] = saved_path
            if saved_module is None:
                sys.modules.pop(_MODULE, None)
        write_archive(target, reproducible_members(partial))
    return target


def reproducible_members(fmu_file: Path) -> dict[str, bytes]:
    """pythonfmu's FMU as members that do not depend on when it was built: sorted by name, without
    ``generationDateAndTime``, with a GUID derived from the content (pythonfmu's is ``uuid1()``,
    from the clock; its loader does not check it) and documented
    (:func:`her_cosim.fmu_archive.documentation_files`, assumptions from ``assumptions.txt``).

    Parameters
    ----------
    fmu_file : Path
        The FMU pythonfmu wrote.

    Returns
    -------
    dict of str to bytes
        Member name -> content, ``modelDescription.xml`` first.
    """
    with zipfile.ZipFile(fmu_file) as z:
        members = {n: z.read(n) for n in sorted(z.namelist()) if not n.endswith("/")}
    root = ElementTree.fromstring(members.pop(_MD))
    root.attrib.pop("generationDateAndTime", None)
    root.set("guid", "")
    digest = hashlib.sha256(ElementTree.tostring(root))
    for name, data in members.items():
        digest.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    root.set("guid", "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, digest.hexdigest())) + "}")
    ElementTree.indent(root)
    md = ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True)
    docs = documentation_files(root, source_files(members), read_assumptions(_ASSUMPTIONS))
    return {_MD: md, **dict(sorted({**members, **docs}.items()))}


def controller_fmu_path(law: str, rebuild: bool | None = None) -> Path:
    """Path of ``build/fmu/DRTC.fmu`` / ``TVC.fmu`` with the default parameters, built when needed.

    Parameters
    ----------
    law : {"drtc", "tvc"}
    rebuild : bool | None
        ``None``: build when missing, stale (:func:`is_stale`) or not a default build
        (:func:`is_default_build`); ``True``: always; ``False``: never.

    Returns
    -------
    Path
        The FMU.

    Raises
    ------
    FMUBuildError
        An unknown law, or the build failed.
    """
    if law not in LAWS:
        raise FMUBuildError(f"unknown controller {law!r}: use one of {', '.join(LAWS)}")
    target = default_controller_fmu(law)
    if rebuild or (rebuild is None and (is_stale(target) or not is_default_build(target, law))):
        return build_controller_fmu(law)
    if not target.is_file():
        raise FMUBuildError(
            f"{target} does not exist (run 'her-cosim export-fmu {law}' or 'make controller-fmus')"
        )
    return target
