"""The closed loop as SSP 1.0: schema-valid files, export/load round trip, our master on the SSP
equal to
``her-cosim run`` bit for bit, and one-line errors for bad or untrusted archives."""

from __future__ import annotations

import re
import stat
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from her_cosim.cli import main
from her_cosim.scenarios import get_scenario, load_toml
from her_cosim.simulate import simulate
from her_cosim.ssp import SspError, export_ssp, extract, load_ssp, run_ssp
from her_cosim.ssp.schema import NS, SCHEMA_DIR
from her_cosim.terrain import rough_profile, write_table


def _array(res):
    return res.data.view((float, len(res.names)))


@pytest.fixture(scope="module")
def rough_ssp(tmp_path_factory, her_fmu):
    """rough, 1 s, DRTC, as an SSP."""
    scenario = get_scenario("rough").with_overrides(t_end=1.0)
    return scenario, export_ssp(
        scenario, tmp_path_factory.mktemp("ssp") / "rough.ssp", controller="drtc"
    )


def test_files_validate_against_the_ssp_schemas(rough_ssp):
    scenario, path = rough_ssp
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        assert {
            "SystemStructure.ssd",
            "resources/plant.ssv",
            "resources/controller.ssv",
            "resources/HER.fmu",
            "resources/DRTC.fmu",
        } <= names
        docs = {
            n: etree.fromstring(z.read(n))
            for n in ("SystemStructure.ssd", "resources/plant.ssv", "resources/controller.ssv")
        }
    ssd = etree.XMLSchema(etree.parse(str(SCHEMA_DIR / "SystemStructureDescription.xsd")))
    ssv = etree.XMLSchema(etree.parse(str(SCHEMA_DIR / "SystemStructureParameterValues.xsd")))
    ssd.assertValid(docs["SystemStructure.ssd"])
    ssv.assertValid(docs["resources/plant.ssv"])
    ssv.assertValid(docs["resources/controller.ssv"])
    root = docs["SystemStructure.ssd"]
    comps = {c.get("name"): c.get("source") for c in root.iterfind(".//ssd:Component", NS)}
    assert comps == {"plant": "resources/HER.fmu", "controller": "resources/DRTC.fmu"}
    conns = [
        (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
        for c in root.iterfind(".//ssd:Connection", NS)
    ]
    from controllers import DRTC

    assert conns == [("plant", n, "controller", n) for n in DRTC.inputs] + [
        ("controller", "T1", "plant", "T1"),
        ("controller", "T2", "plant", "T2"),
    ]
    step = root.find(".//osp:FixedStepAlgorithm", NS)
    assert float(step.get("baseStepSize")) == scenario.h
    assert float(root.find("ssd:DefaultExperiment", NS).get("stopTime")) == 1.0
    # fmpy reads it too (it validates against the same schema)
    from fmpy.ssp.ssd import read_ssd

    assert {e.name for e in read_ssd(str(path)).system.elements} == {"plant", "controller"}


@pytest.mark.parametrize(
    "sid, law, sets",
    [
        ("flat", "tvc", {}),
        (
            "sine",
            "drtc",
            {
                "plant": {"mu": 0.4, "motor_reaction_torque": False},
                "control": {"mu": 0.35, "sf": 1.2},
            },
        ),
        ("steep", "drtc", {"control": {"tie_break": "paper"}, "Vd": 3.0, "h": 0.002}),
        ("rough", "tvc", {"coupling": "jacobi", "delay": 2, "x0": 0.5}),
    ],
)
def test_export_then_load_gives_the_scenario_back(tmp_path, sid, law, sets):
    scenario = get_scenario(sid).with_overrides(controller=law, **sets)
    with load_ssp(export_ssp(scenario, tmp_path / "s.ssp")) as system:
        assert system.scenario() == scenario
        assert system.law == law


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_our_master_on_the_ssp_equals_her_cosim_run(rough_ssp, coupling):
    """The controller FMU's outputs are direct feedthrough: Gauss-Seidel is today's run, Jacobi the
    master's
    one-sample-delay loop, both bit for bit."""
    scenario, path = rough_ssp
    ref = simulate(scenario.with_overrides(coupling=coupling), "drtc")
    res = run_ssp(path, coupling=None if coupling == "gauss-seidel" else coupling)
    assert res.names == ref.names and res.end_reason == ref.end_reason
    np.testing.assert_array_equal(_array(res), _array(ref))


def test_run_command_on_an_ssp_writes_the_same_csv(tmp_path):
    assert (
        main(
            [
                "export-ssp",
                "flat",
                "--controller",
                "tvc",
                "--set",
                "t_end=1",
                "--out",
                str(tmp_path / "flat.ssp"),
            ]
        )
        == 0
    )
    assert main(["run", str(tmp_path / "flat.ssp"), "--out", str(tmp_path / "a.csv")]) == 0
    assert (
        main(
            [
                "run",
                "flat",
                "--controller",
                "tvc",
                "--set",
                "t_end=1",
                "--out",
                str(tmp_path / "b.csv"),
            ]
        )
        == 0
    )
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_user_table_terrain_goes_into_the_archive(tmp_path):
    x, y = rough_profile(seed=3, amplitude=0.1, x_min=-5.0, x_max=20.0)
    write_table(tmp_path / "bumps.csv", x, y)
    (tmp_path / "s.toml").write_text(
        'base = "rough"\nt_end = 0.5\n[terrain]\nkind = "table"\nfile = "bumps.csv"\n'
    )
    scenario = load_toml(tmp_path / "s.toml")
    path = export_ssp(scenario, tmp_path / "s.ssp")
    with zipfile.ZipFile(path) as z, zipfile.ZipFile(z.open("resources/HER.fmu")) as fmu:
        assert fmu.read("resources/terrain/bumps.csv") == (tmp_path / "bumps.csv").read_bytes()
    (tmp_path / "bumps.csv").unlink()  # the archive is self-contained
    with load_ssp(path) as system:
        assert system.scenario().terrain.file == "terrain/bumps.csv"
        res = run_ssp(system)
    write_table(tmp_path / "bumps.csv", x, y)
    np.testing.assert_array_equal(_array(res), _array(simulate(scenario)))


# ---- bad input ---------------------------------------------------------------------------------


def _rewrite(
    src: Path, dst: Path, member: str | None = None, edit=None, drop: str | None = None
) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            if info.filename == drop:
                continue
            data = zin.read(info)
            if info.filename == member:
                data = edit(data.decode()).encode()
            zout.writestr(info.filename, data)
    return dst


def _one_line_error(path: Path, *needles: str) -> str:
    with pytest.raises(SspError) as exc:
        load_ssp(path)
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg, msg
    for n in needles:
        assert n in msg, msg
    return msg


SSD = "SystemStructure.ssd"


@pytest.mark.parametrize(
    "case, member, edit, drop, needles",
    [
        (
            "missing component file",
            None,
            None,
            "resources/DRTC.fmu",
            ["Component 'controller'", "'resources/DRTC.fmu' is not in the archive"],
        ),
        (
            "unknown connector",
            SSD,
            lambda s: s.replace('endConnector="wheel2.gamma"', 'endConnector="wheel9.gamma"'),
            None,
            [
                "Connection plant.wheel2.gamma -> controller.wheel9.gamma",
                "unknown connector 'wheel9.gamma'",
            ],
        ),
        (
            "unit mismatch",
            SSD,
            lambda s: re.sub(
                r'(name="V_L" kind="output">\s*<ssc:Real unit=")m/s', r"\1rad", s, count=1
            ),
            None,
            [
                "Component 'plant': Connector 'V_L'",
                "unit mismatch: 'rad' in the SSD, 'm/s' in the FMU",
            ],
        ),
        (
            "type mismatch",
            SSD,
            lambda s: re.sub(
                r'(name="wheel1.contact" kind="input">\s*<ssc:)Boolean', r"\1Real", s, count=1
            ),
            None,
            [
                "Component 'controller': Connector 'wheel1.contact'",
                "type mismatch: Real in the SSD, Boolean",
            ],
        ),
        (
            "parameter of the wrong type",
            "resources/plant.ssv",
            lambda s: s.replace('<ssv:Integer value="3"/>', '<ssv:Real value="3.0"/>'),
            None,
            [
                "resources/plant.ssv: parameter 'terrain.kind'",
                "wrong type: Real in the parameter set, Integer",
            ],
        ),
        (
            "parameter value not a number",
            "resources/controller.ssv",
            lambda s: s.replace(
                '<ssv:Real value="0.5" unit="m/s"/>', '<ssv:Real value="fast" unit="m/s"/>'
            ),
            None,
            ["resources/controller.ssv"],
        ),
        (
            "connection into an output",
            SSD,
            lambda s: s.replace(
                'endElement="plant" endConnector="T2"', 'endElement="plant" endConnector="x"'
            ),
            None,
            ["Connection controller.T2 -> plant.x", "end connector 'x' is an output, not an input"],
        ),
        (
            "type mismatch across a connection",
            SSD,
            lambda s: s.replace(
                'startConnector="V_L" endElement="controller" endConnector="V_L"',
                'startConnector="wheel1.contact" endElement="controller" endConnector="V_L"',
            ),
            None,
            ["Connection plant.wheel1.contact -> controller.V_L", "type mismatch: Boolean -> Real"],
        ),
        (
            "not well-formed",
            SSD,
            lambda s: s.replace("</ssd:System>", "</ssd:Sys>"),
            None,
            ["SystemStructure.ssd: not well-formed XML"],
        ),
        (
            "not SSP 1.0",
            SSD,
            lambda s: s.replace(' endConnector="T1"', ""),
            None,
            ["SystemStructure.ssd: line", "not SSP 1.0", "endConnector"],
        ),
        (
            "no system structure",
            None,
            None,
            SSD,
            ["no SystemStructure.ssd in the archive"],
        ),
        (
            "no step size",
            SSD,
            lambda s: s.replace("FixedStepAlgorithm", "VariableStepAlgorithm"),
            None,
            ["DefaultExperiment: no step size"],
        ),
    ],
)
def test_bad_ssp_is_one_line_naming_file_element_problem(
    rough_ssp, tmp_path, capsys, case, member, edit, drop, needles
):
    bad = _rewrite(rough_ssp[1], tmp_path / "bad.ssp", member, edit, drop)
    if member is not None:  # the edit must have changed something
        with zipfile.ZipFile(bad) as a, zipfile.ZipFile(rough_ssp[1]) as b:
            assert a.read(member) != b.read(member)
    _one_line_error(bad, *needles)
    # and on the command line: one line on stderr, exit status 2
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needles[-1] in err, err


def test_not_a_zip_is_one_line(tmp_path):
    bad = tmp_path / "text.ssp"
    bad.write_text("not a zip")
    _one_line_error(bad, "not a zip archive")
    _one_line_error(tmp_path / "missing.ssp", "no such file")


@pytest.mark.parametrize("argv", [["run"], ["cosim", "--engine", "ecos"]])
def test_a_component_fmu_that_is_not_a_zip_is_one_line(rough_ssp, tmp_path, capsys, argv):
    """``resources/HER.fmu`` replaced by text: one line naming the archive and the component (it
    was an UnboundLocalError traceback, and ``cosim`` printed that internal error as its
    message)."""
    bad = tmp_path / "bad.ssp"
    with zipfile.ZipFile(rough_ssp[1]) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            data = b"not a zip" if info.filename == "resources/HER.fmu" else zin.read(info)
            zout.writestr(info.filename, data)
    _one_line_error(bad, "resources/HER.fmu", "not a readable FMU")
    assert main([argv[0], str(bad), *argv[1:]]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a readable FMU" in err and "Error" not in err, err


def _zip(path: Path, members) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for info, data in members:
            z.writestr(info, data)
    return path


def _link(name: str, target: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name)
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info


@pytest.mark.parametrize(
    "case, members, needle",
    [
        (
            "zip slip",
            [("SystemStructure.ssd", b"<x/>"), ("../evil.txt", b"owned")],
            "path leaves the extraction folder",
        ),
        ("absolute path", [("/tmp/evil-abs.txt", b"owned")], "path leaves the extraction folder"),
        (
            "symlink",
            [
                ("SystemStructure.ssd", b"<x/>"),
                (_link("resources/HER.fmu", "/etc/passwd"), "/etc/passwd"),
            ],
            "is a symbolic link",
        ),
        (
            "zip bomb",
            [("SystemStructure.ssd", b"<x/>"), ("resources/big.bin", b"\0" * (80 << 20))],
            "refused as a zip bomb",
        ),
    ],
)
def test_untrusted_archive_is_refused_before_anything_is_written(tmp_path, case, members, needle):
    archive = _zip(tmp_path / "evil.ssp", members)
    dest = tmp_path / "out" / "x"
    dest.mkdir(parents=True)
    with pytest.raises(SspError, match=needle) as exc:
        extract(archive, dest)
    assert "\n" not in str(exc.value) and str(archive) in str(exc.value)
    assert not any(dest.iterdir()) and not (tmp_path / "out" / "evil.txt").exists()
    assert not Path("/tmp/evil-abs.txt").exists()
    _one_line_error(archive, needle)


@pytest.mark.parametrize("law", ["drtc-native", "tvc-native"])
def test_native_controller_as_hercontrol_fmu(tmp_path, law):
    """HERControl.fmu (the C++ laws) as the controller component, its ``law`` in controller.ssv."""
    scenario = get_scenario("rough").with_overrides(t_end=0.5, controller=law, control={"sf": 1.1})
    path = export_ssp(scenario, tmp_path / "n.ssp")
    with zipfile.ZipFile(path) as z:
        assert "resources/HERControl.fmu" in z.namelist()
        assert b'name="law"' in z.read("resources/controller.ssv")
    with load_ssp(path) as system:
        assert system.law == law and system.scenario() == scenario
        res = run_ssp(system)
    ref = simulate(scenario)
    assert res.names == ref.names
    np.testing.assert_array_equal(_array(res), _array(ref))
