"""Add binaries of other platforms to an FMI 3.0 FMU: one archive for several platform tuples.

usage: python tools/fmu_platforms.py IN.fmu OUT.fmu PLATFORM=LIBRARY [PLATFORM=LIBRARY ...]

e.g. ``python tools/fmu_platforms.py build/fmu/fmi3/HER.fmu build/fmu/fmi3-multi/HER.fmu
aarch64-linux=build/cross/aarch64/fmi3/HER.so`` (``make fmu3-multi``). Every entry of IN is copied;
each LIBRARY becomes ``binaries/PLATFORM/<model identifier>.so`` after a check that it is an ELF
shared object for that platform's architecture. OUT is written next to itself and renamed, so it is
never half-written, and reproducibly (:func:`her_cosim.fmu_archive.fixed_info` members).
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


def add_platforms(src: Path, dst: Path, binaries: dict[str, Path]) -> list[str]:
    """Write ``dst``: ``src`` plus ``binaries``; returns the platforms of ``dst``'s binaries."""
    with zipfile.ZipFile(src) as zin:
        root = ElementTree.fromstring(zin.read("modelDescription.xml"))
        if root.get("fmiVersion", "").split(".")[0] != "3":
            raise ValueError(f"{src} is not an FMI 3.0 FMU (platform tuples are FMI 3.0)")
        ids = {e.get("modelIdentifier") for e in root if e.tag in ("CoSimulation", "ModelExchange")}
        if len(ids) != 1:
            raise ValueError(f"{src}: expected one model identifier, found {sorted(ids)}")
        ident = ids.pop()
        new = {}
        for platform, library in binaries.items():
            arch, _, system = platform.partition("-")
            if arch not in ELF_MACHINE or system != "linux":
                raise ValueError(
                    f"{platform}: only <arch>-linux with arch in {sorted(ELF_MACHINE)} is supported"
                )
            data = Path(library).read_bytes()
            if elf_machine(data) != ELF_MACHINE[arch]:
                raise ValueError(f"{library} is not an {arch} shared object")
            new[f"binaries/{platform}/{ident}.so"] = data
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
