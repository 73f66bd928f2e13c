"""The plant FMU file: locate ``build/fmu/HER.fmu``, (re)build it with CMake when its sources are
newer, extract it once per process and describe its variables. An installed wheel carries the built
FMUs and her-hil in ``her_cosim/data/`` (:func:`build_dir`) and is never rebuilt.

The environment variable ``HER_FMU`` points to another FMU file to use instead (never rebuilt).
"""

from __future__ import annotations

import atexit
import fcntl
import os
import shutil
import subprocess
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import FMUBuildError, FMUError

__all__ = ["repo_root", "fmu_path", "build_fmu", "is_stale", "describe_variables", "unpack",
           "Unpacked", "variable_unit", "temp_dir", "FMU_SOURCE_DIR", "PACKAGED_DIR", "installed",
           "build_dir", "work_dir"]

#: Repository root: the folder that holds this package (an editable install or a checkout).
_ROOT = Path(__file__).resolve().parent.parent
FMU_SOURCE_DIR = _ROOT / "fmu"
#: Where a wheel puts the FMUs and her-hil (fmu/CMakeLists.txt's install rules), in build/'s layout.
PACKAGED_DIR = Path(__file__).resolve().parent / "data"
_TAIL_LINES = 40


def installed() -> bool:
    """Whether this package is an installed wheel (its FMUs in :data:`PACKAGED_DIR`) rather than a
    checkout (or an editable install of one) that builds them into ``build/``.

    Returns
    -------
    bool
        True without ``fmu/CMakeLists.txt`` beside the package and with :data:`PACKAGED_DIR`.
    """
    return not (FMU_SOURCE_DIR / "CMakeLists.txt").is_file() and PACKAGED_DIR.is_dir()


def build_dir() -> Path:
    """The folder holding the built ``fmu/`` and ``hil/``.

    Returns
    -------
    Path
        ``<repo>/build`` in a checkout, :data:`PACKAGED_DIR` in an installed wheel.
    """
    return PACKAGED_DIR if installed() else _ROOT / "build"


def work_dir() -> Path:
    """Where the package writes what it builds at run time (DRTC.fmu, TVC.fmu).

    Returns
    -------
    Path
        ``<repo>/build`` in a checkout; in an installed wheel ``$XDG_CACHE_HOME/her-cosim``
        (default ``~/.cache/her-cosim``), never the installed package.
    """
    if not installed():
        return _ROOT / "build"
    cache = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(cache) / "her-cosim"


def repo_root() -> Path:
    """The repository root.

    Returns
    -------
    Path
        The folder holding ``her_cosim/`` and ``fmu/``.
    """
    return _ROOT


def default_fmu_file(fmi: int = 2) -> Path:
    """Where the build puts the FMU.

    Parameters
    ----------
    fmi : int
        FMI version: 2 or 3.

    Returns
    -------
    Path
        ``<repo>/build/fmu/HER.fmu`` (FMI 3.0: ``fmu/fmi3/HER.fmu``) under :func:`build_dir`.
    """
    if fmi == 3:
        return build_dir() / "fmu" / "fmi3" / "HER.fmu"
    return build_dir() / "fmu" / "HER.fmu"


def _newest_source_mtime() -> float:
    newest = 0.0
    for path in FMU_SOURCE_DIR.rglob("*"):
        if path.is_file():
            newest = max(newest, path.stat().st_mtime)
    return newest


def is_stale(fmu_file: Path | None = None) -> bool:
    """Whether the FMU needs a build.

    Parameters
    ----------
    fmu_file : Path, optional
        The FMU (default :func:`default_fmu_file`).

    Returns
    -------
    bool
        True when the FMU is missing or a file under ``fmu/`` is newer than it.
    """
    fmu_file = fmu_file or default_fmu_file()
    if not fmu_file.is_file():
        return True
    if not FMU_SOURCE_DIR.is_dir():
        return False
    return _newest_source_mtime() > fmu_file.stat().st_mtime


def _run(cmd: list[str], log: list[str]) -> None:
    log.append("$ " + " ".join(cmd))
    try:
        proc = subprocess.run(cmd, cwd=_ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True)
    except OSError as exc:
        raise FMUBuildError(f"cannot run {cmd[0]}: {exc}") from None
    log.extend(proc.stdout.splitlines())
    if proc.returncode != 0:
        tail = "\n".join(log[-_TAIL_LINES:])
        raise FMUBuildError(f"building the FMU failed: '{' '.join(cmd)}' exited with "
                            f"{proc.returncode}", tail)


def build_fmu(build_type: str = "Release", jobs: int = 2) -> Path:
    """Configure and build the FMU with CMake.

    Parameters
    ----------
    build_type : str
        ``CMAKE_BUILD_TYPE``.
    jobs : int
        Parallel build jobs.

    Returns
    -------
    Path
        ``build/fmu/HER.fmu``.

    Raises
    ------
    FMUBuildError
        cmake is missing, the configure or build step failed (the message holds the output's tail),
        or the build did not produce the FMU.
    """
    cmake = shutil.which("cmake")
    if cmake is None:
        raise FMUBuildError("cmake not found on PATH (Debian: apt-get install -y cmake g++ "
                            "libeigen3-dev, "
                            "or run 'make fmu')")
    if not (FMU_SOURCE_DIR / "CMakeLists.txt").is_file():
        raise FMUBuildError(f"no FMU sources: {FMU_SOURCE_DIR / 'CMakeLists.txt'} is missing")
    target = default_fmu_file()
    build_dir = _ROOT / "build" / "cmake"
    build_dir.mkdir(parents=True, exist_ok=True)
    log: list[str] = []
    with open(_ROOT / "build" / ".fmu-build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one build at a time across processes
        _run([cmake, "-S", str(FMU_SOURCE_DIR), "-B", str(build_dir),
              f"-DCMAKE_BUILD_TYPE={build_type}",
              f"-DHER_FMU_DIR={target.parent}"], log)
        _run([cmake, "--build", str(build_dir), f"-j{jobs}"], log)
    if not target.is_file():
        raise FMUBuildError(f"the build finished but {target} does not exist",
                            "\n".join(log[-_TAIL_LINES:]))
    if is_stale(target):  # the build did not need to relink: mark the FMU as up to date
        os.utime(target)
    return target


def fmu_path(rebuild: bool | None = None, fmi: int = 2) -> Path:
    """Path of the plant FMU, building it when needed.

    Parameters
    ----------
    rebuild : bool | None
        ``None`` (default): build when the FMU is missing or a file under ``fmu/`` is newer.
        ``True``: always run the build. ``False``: never build (error when missing).
    fmi : int
        2 (default) or 3: the FMI 2.0 or the FMI 3.0 FMU (the same build writes both).

    Returns
    -------
    Path
        ``$HER_FMU`` (FMI 3.0: ``$HER_FMU3``) when set (used as is), otherwise
        :func:`default_fmu_file`.

    Raises
    ------
    FMUBuildError
        The FMU is missing and could not be built, or the environment variable names no file.
    ValueError
        ``fmi`` is neither 2 nor 3.
    """
    if fmi not in (2, 3):
        raise ValueError(f"fmi must be 2 or 3, not {fmi!r}")
    var = "HER_FMU3" if fmi == 3 else "HER_FMU"
    env = os.environ.get(var)
    if env:
        path = Path(env).expanduser().resolve()
        if not path.is_file():
            raise FMUBuildError(f"{var}={env!r} is not a file")
        return path
    target = default_fmu_file(fmi)
    if rebuild or (rebuild is None and is_stale(target)):
        build_fmu()
        if not target.is_file():
            raise FMUBuildError(f"the build finished but {target} does not exist")
        if is_stale(target):  # the build did not need to repack it: mark it as up to date
            os.utime(target)
        return target
    if not target.is_file():
        raise FMUBuildError(f"{target} does not exist (run 'her-cosim build-fmu' or 'make fmu')")
    return target


# --------------------------------------------------------------------------------------------------
# One extraction per FMU file and process

_temp_dirs: list[str] = []


@atexit.register
def _cleanup() -> None:
    for d in _temp_dirs:
        shutil.rmtree(d, ignore_errors=True)


def temp_dir(prefix: str) -> Path:
    """A new temporary folder, removed when the process exits.

    Parameters
    ----------
    prefix : str
        Start of the folder's name.

    Returns
    -------
    Path
        The folder (created).
    """
    tmp = tempfile.mkdtemp(prefix=prefix)
    _temp_dirs.append(tmp)
    return Path(tmp)


@dataclass(frozen=True)
class Unpacked:
    """An FMU extracted by :func:`unpack`.

    Attributes
    ----------
    directory : Path
        The folder holding ``modelDescription.xml``, ``binaries/`` and ``resources/``.
    model_description : fmpy.model_description.ModelDescription
        The parsed model description.
    """

    directory: Path
    model_description: Any


_cache: dict[tuple[str, int, int], Unpacked] = {}
_cache_lock = threading.Lock()


def unpack(fmu_file: Path | str) -> Unpacked:
    """Extract an FMU once per process (cached by path, modification time and size).

    Parameters
    ----------
    fmu_file : Path or str
        The ``.fmu`` archive.

    Returns
    -------
    Unpacked
        Its folder and model description.

    Raises
    ------
    FMUError
        The file cannot be read, or it is not a valid FMU (broken zip or XML).
    """
    import fmpy

    fmu_file = Path(fmu_file).resolve()
    try:
        st = fmu_file.stat()
    except OSError as exc:
        raise FMUError(f"cannot read the FMU {fmu_file}: {exc}") from None
    key = (str(fmu_file), st.st_mtime_ns, st.st_size)
    with _cache_lock:
        hit = _cache.get(key)
        if hit is None:
            tmp = temp_dir("her-fmu-")
            try:
                fmpy.extract(str(fmu_file), str(tmp))
                md = fmpy.read_model_description(str(tmp), validate=False)
            except Exception as exc:  # a broken zip or XML: say which file
                raise FMUError(f"cannot load the FMU {fmu_file}: {exc}") from None
            hit = _cache[key] = Unpacked(tmp, md)
    return hit


def variable_unit(v: Any) -> str:
    """The unit of a model variable: its own or its declared type's (``""`` when none).

    Parameters
    ----------
    v : fmpy.model_description.ScalarVariable
        A variable of a model description.

    Returns
    -------
    str
        The unit name.
    """
    if v.unit:
        return v.unit
    if v.declaredType is not None and getattr(v.declaredType, "unit", None):
        return v.declaredType.unit
    return ""


def describe_variables(fmu: Path | None = None) -> list[dict[str, str]]:
    """The FMU's variables as table rows.

    Parameters
    ----------
    fmu : Path, optional
        The FMU file (default :func:`fmu_path`).

    Returns
    -------
    list of dict
        One row per variable with the keys name, causality, variability, type, unit, start and
        description (all strings).

    Raises
    ------
    FMUError
        The file is not a readable FMU.
    """
    md = unpack(Path(fmu) if fmu else fmu_path()).model_description
    rows = []
    for v in md.modelVariables:
        rows.append({
            "name": v.name,
            "causality": v.causality or "",
            "variability": v.variability or "",
            "type": v.type or "",
            "unit": variable_unit(v),
            "start": "" if v.start is None else str(v.start),
            "description": v.description or "",
        })
    return rows
