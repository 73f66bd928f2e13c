"""Reproducible FMU archives that document themselves (standard library only).

:func:`document` writes, into an FMU's staging folder, ``documentation/index.html`` generated from
its ``modelDescription.xml`` (every variable: parameters, inputs, outputs and the others, with units
and start values; the units; the model's assumptions; the shipped sources) and the icon
(FMI 2.0: ``model.png``, with ``documentation/_main.html``, 2.0's entry point; FMI 3.0:
``terminalsAndIcons/icon.png``). :func:`pack` zips a folder so that the same files give the same
bytes: members sorted (``modelDescription.xml`` first), no folder entries, every timestamp
1980-01-01 00:00, mode 0644 (0755 under ``binaries/``), no extra fields (owner, access time).

fmu/cmake/pack_fmu.cmake runs this file as a script (the build needs no installed package)::

    python3 her_cosim/fmu_archive.py OUT.fmu STAGE_DIR [--assumptions FILE]
"""

from __future__ import annotations

import argparse
import html
import os
import stat
import struct
import zipfile
import zlib
from collections.abc import Iterable
from pathlib import Path
from xml.etree import ElementTree

__all__ = ["EPOCH", "fixed_info", "pack", "document", "documentation_files", "icon_png",
           "read_assumptions", "source_files", "variables"]

#: The zip format's earliest date: the timestamp of every member written here.
EPOCH = (1980, 1, 1, 0, 0, 0)
_MD = "modelDescription.xml"
#: The variable groups of the documentation, by causality, in the page's order.
_GROUPS = (
    ("Parameters", ("parameter", "structuralParameter", "calculatedParameter")),
    ("Inputs", ("input",)),
    ("Outputs", ("output",)),
    ("Other variables", ("local", "independent")),
)
_FMI2_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")


def fixed_info(name: str, mode: int = 0o644) -> zipfile.ZipInfo:
    """A deflated member ``name`` without timestamp or owner: 1980-01-01 00:00, Unix ``mode``.

    Parameters
    ----------
    name : str
        The member's name in the archive.
    mode : int
        Its Unix permission bits.

    Returns
    -------
    zipfile.ZipInfo
        For :meth:`zipfile.ZipFile.writestr`.
    """
    info = zipfile.ZipInfo(name, date_time=EPOCH)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.create_system = 3  # Unix, so that the mode is read
    info.external_attr = (stat.S_IFREG | mode) << 16
    return info


def pack(out: Path, stage: Path) -> Path:
    """Zip the files under ``stage`` into ``out`` reproducibly (atomically: no partial file).

    Parameters
    ----------
    out : Path
        The archive to write.
    stage : Path
        The folder whose files become the members.

    Returns
    -------
    Path
        ``out``.
    """
    names = sorted(p.relative_to(stage).as_posix() for p in stage.rglob("*") if p.is_file())
    names.sort(key=lambda n: n != _MD)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    with zipfile.ZipFile(tmp, "w") as zf:
        for name in names:
            mode = 0o755 if name.startswith("binaries/") else 0o644
            zf.writestr(fixed_info(name, mode), (stage / name).read_bytes())
    os.replace(tmp, out)
    return out


# ---- the model description --------------------------------------------------------------------

def variables(root: ElementTree.Element) -> list[dict[str, str]]:
    """The variables of a parsed ``modelDescription.xml`` (FMI 2.0 or 3.0), in document order.

    Parameters
    ----------
    root : xml.etree.ElementTree.Element
        The ``fmiModelDescription`` element.

    Returns
    -------
    list of dict
        Keys name, valueReference, causality, variability, type, unit (the declared type's when
        the variable has none), start and description; absent attributes are ``""``.
    """
    types = {}
    for t in root.iterfind("TypeDefinitions/*"):
        inner = t[0] if len(t) and t[0].tag in _FMI2_TYPES else t
        types[t.get("name")] = inner.get("unit", "")
    rows = []
    for node in root.find("ModelVariables"):
        typed = node
        if node.tag == "ScalarVariable":  # FMI 2.0: the type is a child element
            typed = next(c for c in node if c.tag in _FMI2_TYPES)
        rows.append({
            "name": node.get("name", ""),
            "valueReference": node.get("valueReference", ""),
            "causality": node.get("causality", "local"),
            "variability": node.get("variability", ""),
            "type": typed.tag,
            "unit": typed.get("unit") or types.get(typed.get("declaredType"), ""),
            "start": typed.get("start", ""),
            "description": node.get("description", ""),
        })
    return rows


def _fmi3(root: ElementTree.Element) -> bool:
    return root.get("fmiVersion", "").startswith("3")


def _token(root: ElementTree.Element) -> str:
    return root.get("instantiationToken") or root.get("guid", "")


# ---- documentation/index.html ----------------------------------------------------------------

_CSS = """body{font-family:sans-serif;max-width:70em;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0 1.5em}th,td{border:1px solid #ccc;padding:.2em .5em;
text-align:left;vertical-align:top}th{background:#eee}code{font-size:95%}
img.icon{float:right;width:128px;height:128px}"""


def _table(head: Iterable[str], rows: Iterable[Iterable[str]]) -> str:
    e = html.escape
    out = ["<table>", "<tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>"]
    out += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in rows]
    return "\n".join(out + ["</table>"])


def _interfaces(root: ElementTree.Element) -> list[str]:
    return [f"{n.tag} (modelIdentifier <code>{html.escape(n.get('modelIdentifier', ''))}</code>)"
            for n in root if n.tag in ("ModelExchange", "CoSimulation", "ScheduledExecution")]


def index_html(root: ElementTree.Element, sources: list[str], assumptions: list[str],
               icon: str) -> str:
    """The documentation page of an FMU.

    Parameters
    ----------
    root : xml.etree.ElementTree.Element
        Its parsed ``modelDescription.xml``.
    sources : list of str
        The FMU's source files, relative to the archive's root (linked from the page).
    assumptions : list of str
        The model's assumptions, one sentence each.
    icon : str
        The icon's path relative to the archive's root.

    Returns
    -------
    str
        The HTML page.
    """
    e = html.escape
    name = root.get("modelName", "")
    rows = variables(root)
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{e(name)} FMU</title><style>{_CSS}</style></head><body>",
        f'<img class="icon" src="../{e(icon)}" alt="{e(name)} icon">',
        f"<h1>{e(name)}</h1>", f"<p>{e(root.get('description', ''))}</p>",
        "<ul>",
        f"<li>FMI {e(root.get('fmiVersion', ''))}: {', '.join(_interfaces(root))}</li>",
        f"<li>{'instantiationToken' if _fmi3(root) else 'GUID'}: "
        f"<code>{e(_token(root))}</code></li>",
        f"<li>Generated by {e(root.get('generationTool', ''))}; this page from "
        f"modelDescription.xml by her_cosim/fmu_archive.py</li>",
    ]
    exp = root.find("DefaultExperiment")
    if exp is not None:
        attrs = ", ".join(f"{k} = {v}" for k, v in exp.attrib.items())
        parts.append(f"<li>Default experiment: {e(attrs)}</li>")
    parts.append("</ul>")
    if assumptions:
        parts += ["<h2>Assumptions</h2>", "<ul>"]
        parts += [f"<li>{e(a)}</li>" for a in assumptions]
        parts.append("</ul>")
    keys = ("name", "valueReference", "type", "unit", "start", "causality", "variability",
            "description")
    for title, causalities in _GROUPS:
        group = [r for r in rows if r["causality"] in causalities]
        if group:
            parts.append(f'<h2 id="{title.lower().replace(" ", "-")}">{title} ({len(group)})</h2>')
            parts.append(_table(keys, [[r[k] for k in keys] for r in group]))
    units = root.find("UnitDefinitions")
    if units is not None:
        parts.append("<h2>Units</h2>")
        base = [(u.get("name", ""), u.find("BaseUnit")) for u in units]
        parts.append(_table(("unit", "SI base units"), [
            (n, " ".join(f"{k}^{v}" for k, v in (b.attrib if b is not None else {}).items()))
            for n, b in base]))
    if sources:
        parts += ["<h2>Source</h2>", "<p>The sources shipped in this FMU:</p>", "<ul>"]
        parts += [f'<li><a href="../{e(s)}"><code>{e(s)}</code></a></li>' for s in sources]
        parts.append("</ul>")
    parts.append("</body></html>\n")
    return "\n".join(parts)


# ---- the icon ----------------------------------------------------------------------------------

def _png(width: int, height: int, rgb: bytes) -> bytes:
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    rows = b"".join(b"\0" + rgb[y * width * 3:(y + 1) * width * 3] for y in range(height))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0,
                                                                0, 0))
            + chunk(b"IDAT", zlib.compress(rows, 9)) + chunk(b"IEND", b""))


def icon_png(kind: str, size: int = 128) -> bytes:
    """A ``size`` x ``size`` PNG icon: the robot on its terrain (``"plant"``) or a controller block
    with a step response (``"controller"``).

    Parameters
    ----------
    kind : {"plant", "controller"}
        Which picture.
    size : int
        Width and height in pixels.

    Returns
    -------
    bytes
        The PNG file.
    """
    s = size / 128.0
    px = bytearray()
    for j in range(size):
        for i in range(size):
            x, y = i / s, j / s
            c = (236, 242, 248)  # background
            if kind == "plant":
                ground = 100 + 6 * ((x // 16) % 2)
                if y > ground:
                    c = (140, 110, 80)
                for wx in (36, 92):  # wheels on the ground, hubs
                    d2 = (x - wx) ** 2 + (y - (ground - 14)) ** 2
                    if d2 < 14 ** 2:
                        c = (60, 60, 60) if d2 > 5 ** 2 else (200, 200, 200)
                if 22 < x < 106 and 46 < y < 70:  # chassis
                    c = (40, 100, 170)
                for wx in (36, 92):  # suspension struts
                    if abs(x - wx) < 2 and 70 <= y < ground - 14:
                        c = (90, 90, 90)
            else:
                if 16 < x < 112 and 24 < y < 104:
                    c = (255, 255, 255) if 19 < x < 109 and 27 < y < 101 else (40, 100, 170)
                    step = 84 - 40 * (1 - 0.6 ** max(0.0, (x - 40) / 6)) if x > 40 else 84
                    if 26 < x < 102 and abs(y - step) < 2:
                        c = (200, 60, 40)
                    if abs(y - 44) < 1 and 26 < x < 102 and int(x) % 6 < 3:
                        c = (120, 120, 120)
            px += bytes(c)
    return _png(size, size, bytes(px))


# ---- the documented staging folder --------------------------------------------------------------

def documentation_files(root: ElementTree.Element, sources: list[str],
                        assumptions: list[str] | None = None,
                        kind: str | None = None) -> dict[str, bytes]:
    """The documentation and the icon of an FMU, as archive members.

    Parameters
    ----------
    root : xml.etree.ElementTree.Element
        Its parsed ``modelDescription.xml``.
    sources : list of str
        Its source files, relative to the archive's root.
    assumptions : list of str, optional
        The model's assumptions, one sentence each.
    kind : {"plant", "controller"}, optional
        The icon (default: ``"plant"`` for the model HER, else ``"controller"``).

    Returns
    -------
    dict of str to bytes
        Member name -> content: ``documentation/index.html``, the icon and, for FMI 2.0,
        ``documentation/_main.html``.
    """
    kind = kind or ("plant" if root.get("modelName") == "HER" else "controller")
    icon = "terminalsAndIcons/icon.png" if _fmi3(root) else "model.png"
    files = {
        "documentation/index.html": index_html(root, sources, assumptions or [], icon).encode(),
        icon: icon_png(kind),
    }
    if not _fmi3(root):  # FMI 2.0's entry point of the documentation
        files["documentation/_main.html"] = (
            b'<!DOCTYPE html><html><head><meta charset="utf-8">'
            b'<meta http-equiv="refresh" content="0; url=index.html"></head>'
            b'<body><a href="index.html">index.html</a></body></html>\n')
    return files


def source_files(names: Iterable[str]) -> list[str]:
    """The members of ``names`` that the documentation lists as the FMU's source (sorted)."""
    return sorted(n for n in names if n.split("/")[0] in ("sources", "resources")
                  and Path(n).suffix in (".c", ".cpp", ".h", ".hpp", ".py", ".txt", ".xml", ".md"))


def document(stage: Path, assumptions: list[str] | None = None) -> list[str]:
    """Write the :func:`documentation_files` of the FMU staged in ``stage``.

    Parameters
    ----------
    stage : Path
        The folder holding ``modelDescription.xml`` (and ``sources/``, ``resources/``).
    assumptions : list of str, optional
        The model's assumptions, one sentence each.

    Returns
    -------
    list of str
        The files written, relative to ``stage``.
    """
    root = ElementTree.fromstring((stage / _MD).read_bytes())
    names = [p.relative_to(stage).as_posix() for p in stage.rglob("*") if p.is_file()]
    files = documentation_files(root, source_files(names), assumptions)
    for name, data in files.items():
        (stage / name).parent.mkdir(parents=True, exist_ok=True)
        (stage / name).write_bytes(data)
    return sorted(files)


def read_assumptions(path: Path) -> list[str]:
    """The assumptions of a text file: one per line starting with a dash, continued on indented
    lines."""
    items: list[str] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("- "):
            items.append(line[2:].strip())
        elif line.startswith("  ") and items:
            items[-1] += " " + line.strip()
    return items


def main(argv: list[str] | None = None) -> None:
    """``python3 fmu_archive.py OUT.fmu STAGE_DIR [--assumptions FILE]``: document, then pack."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("stage", type=Path)
    ap.add_argument("--assumptions", type=Path)
    args = ap.parse_args(argv)
    document(args.stage, read_assumptions(args.assumptions) if args.assumptions else None)
    pack(args.out, args.stage)


if __name__ == "__main__":
    main()
