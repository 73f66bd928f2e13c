"""SSP archives (zip): checked extraction of untrusted files and atomic, reproducible writing.

Every member is checked before anything is written: a member whose path leaves the extraction folder
(absolute, ``..``: "zip slip"), a symbolic link, or a member whose declared size is far larger than
the archive (a "zip bomb") is refused. Members are then read through :mod:`zipfile`, which never
returns more than the declared size and checks each CRC.

Archives are written reproducibly: the same members give the same bytes (every member dated
1980-01-01 00:00, mode 0644, no extra fields: :func:`her_cosim.fmu_archive.fixed_info`).
"""

from __future__ import annotations

import os
import stat
import zipfile
from collections.abc import Mapping
from pathlib import Path, PurePosixPath

from ..fmu_archive import fixed_info
from .errors import SspError

__all__ = ["MAX_RATIO", "MAX_SLACK", "check_members", "extract", "write_archive"]

#: A member may expand to at most MAX_RATIO times the archive's size plus MAX_SLACK bytes.
MAX_RATIO = 64
MAX_SLACK = 1 << 20
def check_members(archive: Path, zf: zipfile.ZipFile) -> list[zipfile.ZipInfo]:
    """The archive's members, after refusing unsafe ones (see the module docstring).

    Raises
    ------
    SspError
        Naming the archive, the member and the problem.

    Parameters
    ----------
    archive : Path
        The archive's path (for messages and its size).
    zf : zipfile.ZipFile
        The open archive.

    Returns
    -------
    list of zipfile.ZipInfo
        Its members, all safe to extract.
    """
    size = archive.stat().st_size
    limit = MAX_RATIO * size + MAX_SLACK
    total = 0
    members = []
    for info in zf.infolist():
        name = info.filename
        path = PurePosixPath(name.replace("\\", "/"))
        if path.is_absolute() or ".." in path.parts or (path.parts and ":" in path.parts[0]):
            raise SspError(
                f"{archive}: member {name!r}: path leaves the extraction folder (refused)"
            )
        mode = info.external_attr >> 16
        if stat.S_ISLNK(mode):
            raise SspError(f"{archive}: member {name!r}: is a symbolic link (refused)")
        if info.file_size > limit:
            raise SspError(
                f"{archive}: member {name!r}: expands to {info.file_size} bytes from an archive of "
                f"{size} bytes (refused as a zip bomb)"
            )
        total += info.file_size
        if total > limit:
            raise SspError(
                f"{archive}: members expand to more than {limit} bytes from an archive of {size} "
                f"bytes (refused as a zip bomb)"
            )
        members.append(info)
    return members


def extract(archive: str | Path, dest: str | Path) -> Path:
    """Extract ``archive`` into the folder ``dest`` after :func:`check_members`.

    Parameters
    ----------
    archive : str or Path
        The zip archive (an .ssp or .fmu).
    dest : str or Path
        The folder to extract into.

    Returns
    -------
    Path
        ``dest`` (resolved).

    Raises
    ------
    SspError
        An unreadable or unsafe archive; nothing is written then.
    """
    archive, dest = Path(archive), Path(dest).resolve()
    try:
        zf = zipfile.ZipFile(archive)
    except FileNotFoundError:
        raise SspError(f"{archive}: no such file") from None
    except (OSError, zipfile.BadZipFile) as exc:
        raise SspError(f"{archive}: not a zip archive: {exc}") from None
    with zf:
        members = check_members(archive, zf)
        for info in members:
            target = (dest / info.filename).resolve()
            if dest not in target.parents and target != dest:  # belt and braces after check_members
                raise SspError(
                    f"{archive}: member {info.filename!r}: path leaves the extraction folder"
                )
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            try:
                with zf.open(info) as src, open(target, "wb") as out:
                    while chunk := src.read(1 << 20):
                        out.write(chunk)
            except (zipfile.BadZipFile, OSError) as exc:
                raise SspError(
                    f"{archive}: member {info.filename!r}: cannot be extracted: {exc}"
                ) from None
    return dest


def write_archive(path: str | Path, members: Mapping[str, bytes | Path]) -> Path:
    """Write a zip archive (deflated, :func:`fixed_info` members in the mapping's order) from
    ``{member name: bytes or file}``, atomically.

    Parameters
    ----------
    path : str or Path
        The archive to write.
    members : Mapping[str, bytes or Path]
        Member name -> content, or a file to copy.

    Returns
    -------
    Path
        The archive written.

    Raises
    ------
    SspError
        The folder does not exist or the file cannot be written.
    """
    path = Path(path)
    if not path.resolve().parent.is_dir():
        raise SspError(f"cannot write {path}: folder {path.resolve().parent} does not exist")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for name, content in members.items():
                data = content.read_bytes() if isinstance(content, Path) else content
                zf.writestr(fixed_info(name), data)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise SspError(f"cannot write {path}: {exc.strerror or exc}") from None
    return path
