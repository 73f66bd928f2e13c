"""FMU and SSP archives: reproducible (the same inputs give the same bytes) and self-documenting
(every FMU's documentation/index.html lists every variable of its modelDescription.xml, with its
unit and start value; an icon; FMI 3.0's sources/buildDescription.xml compiles the shipped sources).

``make repro`` checks the other half of reproducibility: a second CMake build in another folder
gives FMUs byte-identical to build/fmu's."""

from __future__ import annotations

import os
import struct
import subprocess
import zipfile
from html.parser import HTMLParser
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from her_cosim.cli import main
from her_cosim.controller_fmu import build_controller_fmu, controller_fmu_path
from her_cosim.fmu import fmu_path
from her_cosim.fmu_archive import EPOCH, pack, variables
from her_cosim.native.controller import control_fmu_path
from her_cosim.scenarios import get_scenario
from her_cosim.simulate import simulate
from her_cosim.terrain import rough_profile, write_table

FMUS = ["HER", "HER3", "HERControl", "drtc", "tvc"]


@pytest.fixture(scope="module")
def fmu_files() -> dict[str, Path]:
    """Every FMU the project builds."""
    return {
        "HER": fmu_path(),
        "HER3": fmu_path(fmi=3),
        "HERControl": control_fmu_path(),
        "drtc": controller_fmu_path("drtc"),
        "tvc": controller_fmu_path("tvc"),
    }


class _Tables(HTMLParser):
    """The rows of every <table> of a page: lists of cell texts."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[list[str]] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.rows[-1].append("".join(self._cell))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _documented(z: zipfile.ZipFile) -> dict[str, dict[str, str]]:
    parser = _Tables()
    parser.feed(z.read("documentation/index.html").decode())
    head = ["name", "valueReference", "type", "unit", "start", "causality", "variability",
            "description"]
    return {r[0]: dict(zip(head, r)) for r in parser.rows if len(r) == len(head) and r != head}


@pytest.mark.parametrize("name", FMUS)
def test_documentation_lists_every_variable_of_the_model_description(name, fmu_files):
    with zipfile.ZipFile(fmu_files[name]) as z:
        root = ElementTree.fromstring(z.read("modelDescription.xml"))
        rows = _documented(z)
        names = set(z.namelist())
    declared = variables(root)
    assert len(declared) > 10
    assert sorted(rows) == sorted(v["name"] for v in declared)
    for v in declared:  # each row says what the model description says
        assert rows[v["name"]] == v
    fmi3 = root.get("fmiVersion") == "3.0"
    assert ("terminalsAndIcons/icon.png" if fmi3 else "model.png") in names
    if not fmi3:
        assert "documentation/_main.html" in names  # FMI 2.0's entry point


@pytest.mark.parametrize("name", FMUS)
def test_icon_is_a_png_and_the_fmu_validates(name, fmu_files):
    with zipfile.ZipFile(fmu_files[name]) as z:
        icon = [n for n in z.namelist() if n in ("model.png", "terminalsAndIcons/icon.png")]
        data = z.read(icon[0])
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    assert struct.unpack(">II", data[16:24]) == (128, 128)
    assert validate_fmu(str(fmu_files[name])) == []


def test_documentation_names_assumptions_and_sources(fmu_files):
    with zipfile.ZipFile(fmu_files["HER"]) as z:
        page = z.read("documentation/index.html").decode()
        sources = [n for n in z.namelist() if n.startswith("sources/") and n.endswith(".cpp")]
    assert "<h2>Assumptions</h2>" in page and "zero-order hold" in page
    assert sources and all(f'href="../{s}"' in page for s in sources)


def test_build_description_compiles_the_shipped_sources(fmu_files, tmp_path):
    """An importer's build from sources/buildDescription.xml alone (g++, Eigen) gives a binary that
    runs the closed loop bit for bit like the shipped one: the same compiler and -O3 as the CMake
    Release build, and x86-64 has no fused multiply-add by default."""
    fmu = fmu_files["HER3"]
    root_dir = tmp_path / "fmu"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(root_dir)
    desc = ElementTree.parse(root_dir / "sources" / "buildDescription.xml").getroot()
    listed = [f.get("name") for f in desc.iter("SourceFile")]
    shipped = sorted(p.relative_to(root_dir / "sources").as_posix()
                     for p in (root_dir / "sources").rglob("*.cpp"))
    assert sorted(listed) == shipped
    includes = [f"-I{root_dir / 'sources' / d.get('name')}" for d in desc.iter("IncludeDirectory")]
    lib = root_dir / "binaries" / "x86_64-linux" / "HER.so"
    lib.unlink()
    cxx = ["g++", "-std=c++17", "-O3", "-DNDEBUG", "-fPIC", "-fvisibility=hidden"]
    objects = [tmp_path / f"{i}.o" for i in range(len(listed))]
    jobs = [subprocess.Popen([*cxx, *includes, "-I/usr/include/eigen3", "-c",
                              str(root_dir / "sources" / s), "-o", str(o)])
            for s, o in zip(listed, objects)]
    assert [j.wait() for j in jobs] == [0] * len(jobs)
    subprocess.run([*cxx, "-shared", *map(str, objects), "-o", str(lib)], check=True)
    rebuilt = pack(tmp_path / "HER.fmu", root_dir)
    sc = get_scenario("rough").with_overrides(t_end=1.0)
    a, b = simulate(sc, "drtc", fmu=fmu), simulate(sc, "drtc", fmu=rebuilt)
    n = len(a.names)
    assert a.names == b.names and len(a.data) == 1001
    assert np.array_equal(a.data.view((float, n)), b.data.view((float, n)), equal_nan=True)


# ---- reproducibility ----------------------------------------------------------------------------

def test_packing_a_built_fmu_again_gives_its_bytes(fmu_files, tmp_path):
    """build/fmu's archives are tools/fmu_archive.pack's: unpacked, with new timestamps and modes,
    and packed again, they are the same bytes."""
    for name in ("HER", "HER3", "HERControl"):
        stage = tmp_path / name
        with zipfile.ZipFile(fmu_files[name]) as z:
            assert {i.date_time for i in z.infolist()} == {EPOCH}
            z.extractall(stage)
        for p in stage.rglob("*"):
            os.utime(p, (1.7e9, 1.7e9))
            p.chmod(0o700 if p.is_dir() else 0o600)
        assert pack(tmp_path / f"{name}.fmu", stage).read_bytes() == fmu_files[name].read_bytes()


def test_controller_fmu_builds_are_byte_identical(tmp_path):
    """pythonfmu writes a clock-based GUID (uuid1) and a build time: the repacked FMU has
    neither."""
    a = build_controller_fmu("drtc", tmp_path / "a").read_bytes()
    b = build_controller_fmu("drtc", tmp_path / "b").read_bytes()
    assert a == b
    other = build_controller_fmu("drtc", tmp_path / "c", control={"mu": 0.4})
    guids = []
    for data in (tmp_path / "a" / "DRTC.fmu", other):
        with zipfile.ZipFile(data) as z:
            root = ElementTree.fromstring(z.read("modelDescription.xml"))
        assert root.get("generationDateAndTime") is None
        guids.append(root.get("guid"))
    assert guids[0] != guids[1]  # derived from the content: another parameter, another GUID


def test_export_ssp_twice_gives_the_same_archive(tmp_path, capsys):
    """Also with a table terrain the archive adds to HER.fmu's resources (touched in between), and
    with the default DRTC.fmu rebuilt in between (its build time and uuid1 GUID used to differ)."""
    x, y = rough_profile(seed=3, amplitude=0.1, x_min=-5.0, x_max=20.0)
    table = write_table(tmp_path / "bumps.csv", x, y)
    (tmp_path / "bumps.toml").write_text(
        'base = "rough"\nt_end = 0.5\n[terrain]\nkind = "table"\nfile = "bumps.csv"\n'
    )
    out = []
    for i in range(2):
        for scenario, controller in (("flat", "drtc"), (tmp_path / "bumps.toml", "tvc-native")):
            path = tmp_path / f"{i}-{controller}.ssp"
            assert main(["export-ssp", str(scenario), "--controller", controller,
                         "--out", str(path)]) == 0
            out.append(path.read_bytes())
        os.utime(table, (1.7e9, 1.7e9))
        build_controller_fmu("drtc")
    capsys.readouterr()
    assert out[0] == out[2] and out[1] == out[3]
