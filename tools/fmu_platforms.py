"""Add binaries of other platforms to an FMU: one archive for several platforms.

usage: python tools/fmu_platforms.py IN.fmu OUT.fmu PLATFORM=LIBRARY [PLATFORM=LIBRARY ...]

e.g. ``python tools/fmu_platforms.py build/fmu/fmi3/HER.fmu build/fmu/fmi3-multi/HER.fmu
aarch64-linux=build/cross/aarch64/fmi3/HER.so`` (``make fmu3-multi``) or ``... build/fmu/HER.fmu
build/fmu/win64/HER.fmu win64=build/win64/HER.dll`` (``make win64``). PLATFORM is an FMI 3.0
platform tuple (``<arch>-linux``, ``<arch>-windows``) or an FMI 2.0 folder (``linux64``, ``win64``),
as the FMU's version says. Every entry of IN is copied; each LIBRARY becomes
``binaries/PLATFORM/<model identifier>.so`` (``.dll`` on Windows) after a check that it is an ELF
shared object or a PE DLL for that platform's architecture. OUT is written next to itself and
renamed, so it is never half-written, and reproducibly (:func:`her_cosim.fmu_archive.fixed_info`
members).
"""

from __future__ import annotations

import argparse
import os
import struct
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

from her_cosim.fmu_archive import fixed_info

#: ELF e_machine of the FMI 3.0 architectures we build for.
ELF_MACHINE = {"x86_64": 62, "aarch64": 183, "x86": 3, "aarch32": 40}


def elf_machine(data: bytes) -> int:
    """The e_machine field of an ELF shared object; ValueError when ``data`` is not one."""
    if len(data) < 20 or data[:4] != b"\x7fELF":
        raise ValueError("not an ELF file")
    order = "<" if data[5] == 1 else ">"
    e_type, machine = struct.unpack_from(order + "HH", data, 16)
    if e_type != 3:  # ET_DYN
        raise ValueError("not a shared object")
    return machine


#: PE machine field of the Windows architectures.
PE_MACHINE = {"x86_64": 0x8664, "aarch64": 0xAA64, "x86": 0x14C}
#: FMI 2.0 platform folders: (architecture, operating system).
FMI2_PLATFORMS = {"linux64": ("x86_64", "linux"), "linux32": ("x86", "linux"),
                  "win64": ("x86_64", "windows"), "win32": ("x86", "windows")}


def pe_machine(data: bytes) -> int:
    """The Machine field of a PE DLL; ValueError when ``data`` is not one."""
    if len(data) < 64 or data[:2] != b"MZ":
        raise ValueError("not a PE file")
    (offset,) = struct.unpack_from("<I", data, 0x3C)
    if data[offset:offset + 4] != b"PE\0\0":
        raise ValueError("not a PE file")
    machine, = struct.unpack_from("<H", data, offset + 4)
    (characteristics,) = struct.unpack_from("<H", data, offset + 22)
    if not characteristics & 0x2000:  # IMAGE_FILE_DLL
        raise ValueError("not a DLL")
    return machine


def _binary(platform: str, fmi3: bool, library: Path) -> tuple[str, bytes]:
    """The library's suffix and bytes, after checking that it is one for ``platform``."""
    if fmi3:
        arch, _, system = platform.partition("-")
    else:
        arch, system = FMI2_PLATFORMS.get(platform, ("", ""))
    data = Path(library).read_bytes()
    if system == "linux" and arch in ELF_MACHINE:
        if elf_machine(data) != ELF_MACHINE[arch]:
            raise ValueError(f"{library} is not an {arch} shared object")
        return ".so", data
    if system == "windows" and arch in PE_MACHINE:
        if pe_machine(data) != PE_MACHINE[arch]:
            raise ValueError(f"{library} is not an {arch} DLL")
        return ".dll", data
    known = "<arch>-linux or <arch>-windows" if fmi3 else ", ".join(FMI2_PLATFORMS)
    raise ValueError(f"{platform}: not a supported platform of FMI {3 if fmi3 else 2}.0 ({known})")


def add_platforms(src: Path, dst: Path, binaries: dict[str, Path]) -> list[str]:
    """Write ``dst``: ``src`` plus ``binaries``; returns the platforms of ``dst``'s binaries."""
    with zipfile.ZipFile(src) as zin:
        root = ElementTree.fromstring(zin.read("modelDescription.xml"))
        fmi3 = root.get("fmiVersion", "").split(".")[0] == "3"
        ids = {e.get("modelIdentifier") for e in root if e.tag in ("CoSimulation", "ModelExchange")}
        if len(ids) != 1:
            raise ValueError(f"{src}: expected one model identifier, found {sorted(ids)}")
        ident = ids.pop()
        new = {}
        for platform, library in binaries.items():
            suffix, data = _binary(platform, fmi3, library)
            new[f"binaries/{platform}/{ident}{suffix}"] = data
        dst.parent.mkdir(parents=True, exist_ok=True)
        tmp = dst.with_name(dst.name + ".tmp")
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
            for info in zin.infolist():
                if info.filename not in new:
                    zout.writestr(info, zin.read(info.filename))
            for name, data in new.items():
                zout.writestr(fixed_info(name, 0o755), data)
        os.replace(tmp, dst)
    with zipfile.ZipFile(dst) as z:
        return sorted(
            {
                n.split("/")[1]
                for n in z.namelist()
                if n.startswith("binaries/") and n.count("/") >= 2 and not n.endswith("/")
            }
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("src", type=Path)
    parser.add_argument("dst", type=Path)
    parser.add_argument("binaries", nargs="+", metavar="PLATFORM=LIBRARY")
    args = parser.parse_args(argv)
    try:
        pairs = dict(b.split("=", 1) for b in args.binaries)
        platforms = add_platforms(args.src, args.dst, {k: Path(v) for k, v in pairs.items()})
    except (ValueError, OSError, KeyError, zipfile.BadZipFile) as exc:
        print(f"fmu_platforms: error: {exc}", file=sys.stderr)
        return 2
    print(f"{args.dst}: binaries for {', '.join(platforms)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
