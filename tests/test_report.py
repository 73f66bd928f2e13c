"""The paper report (``her-cosim report``): it builds, its figures are real PNGs, the claims table
has a row per claim with the expected verdicts, and two builds give the same tables.

The full paper report is built once per session (module fixture, ~15-30 s on 2 cores); the user-TOML
path uses a 1 s scenario.
"""

from __future__ import annotations

import copy
import json
import math
import re
from html import escape as html_escape
from pathlib import Path

import pytest
from PIL import Image

from her_cosim import claims as C
from her_cosim.cli import main
from her_cosim.report import Case, build_report, plant_params, run_case
from her_cosim.scenarios import BUILTIN

from reference_runs import CLAIM_ROWS
from test_claims import EXPECTED

PNG_MIN_BYTES = 10_000
PNG_MAX_BYTES = 3_000_000


def _check_png(path: Path) -> None:
    assert path.is_file(), path
    size = path.stat().st_size
    assert PNG_MIN_BYTES <= size <= PNG_MAX_BYTES, (path.name, size)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", path.name
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        w, h = im.size
        assert im.format == "PNG"
        assert 500 <= w <= 2500 and 250 <= h <= 2500, (path.name, w, h)
        # Not a blank canvas: several distinct colours.
        assert len(im.convert("RGB").getcolors(maxcolors=1_000_000) or ()) > 20, path.name


def _referenced(text: str) -> set[str]:
    return set(re.findall(r"([\w.-]+\.png)", text))


@pytest.fixture(scope="module")
def paper(tmp_path_factory, her_fmu):
    out = tmp_path_factory.mktemp("paper")
    return build_report(out, jobs=2, progress=False, fmu=her_fmu)


@pytest.fixture(scope="module")
def user_toml(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("toml")
    p = d / "short_sine.toml"
    p.write_text('base = "sine"\nid = "short_sine"\nt_end = 1.0\n[plant]\nmu = 0.6\n',
                 encoding="utf-8")
    return p


@pytest.mark.slow
def test_paper_report_builds(paper):
    out = paper.out
    for name in ("index.html", "README.md", "metrics.json", "claims.json", "timings.json"):
        assert (out / name).is_file(), name
    html = paper.index.read_text(encoding="utf-8")
    md = paper.readme.read_text(encoding="utf-8")
    assert html.startswith("<!DOCTYPE html>") and html.rstrip().endswith("</html>")
    files = {p.name for p in out.glob("*.png")}
    assert files == {p.name for p in paper.figures}
    # 5 paper scenarios + the steep run from rest + the sine on inertial wheels (the 2,200 W
    # section), 5 figures each, + the lever-arm figure.
    assert len(files) == 7 * 5 + 1
    for kind in ("robot", "speed_power", "ratios", "traction", "normal"):
        for sid in BUILTIN:
            assert f"{sid}_{kind}.png" in files
    assert "lever_arm.png" in files
    assert _referenced(html) <= files and _referenced(md) <= files
    assert {f for f in files if not f.startswith("steep_rest_")} <= _referenced(html)
    for name in sorted(files):
        _check_png(out / name)
    for section in ("Claims of the paper", "why nothing flips", "Lever arm"):
        assert section in html and section in md


@pytest.mark.slow
def test_claims_on_the_extended_plant_and_the_2200_W(paper):
    """The claims table's second column is the extended robot's (wheel spin, DC drives), and the
    2,200 W section answers from the runs: the massless bound holds, the inertial wheel on an
    ideal motor reaches the paper's peak by spinning (docs/model.md)."""
    ext = json.loads((paper.out / "claims_extended.json").read_text(encoding="utf-8"))
    assert [r["id"] for r in ext] == [c.id for c in C.CLAIMS]
    assert [r.as_dict() for r in paper.compared["extended"]] == ext
    md = paper.readme.read_text(encoding="utf-8")
    assert "| ours: extended | verdict |" in md
    q = {v: paper.results[k]["tvc"] if k in paper.results else None
         for v, k in (("paper", "sine"),)}
    tvc = q["paper"]
    # The massless bound (Fsat1 + Fsat2) max|V_i| is met by the run, and TVC's peak is below it.
    assert tvc["P_peak"] <= 640.0 * tvc["V_wheel_max"]
    assert "2200 W cannot happen" in md
    assert "within 25 % with the inertial plant" in md  # measured 2036 W
    assert tvc["rim_over_V_P_peak"] == 1.0  # massless wheels roll


@pytest.mark.slow
def test_claims_table_has_a_row_per_claim(paper):
    rows = json.loads((paper.out / "claims.json").read_text(encoding="utf-8"))
    assert [r["id"] for r in rows] == [c.id for c in C.CLAIMS]
    assert len({c.id for c in C.CLAIMS}) == len(C.CLAIMS)
    for r in rows:
        assert r["verdict"] in C.VERDICTS and r["ours"] and r["reason"]
    html = paper.index.read_text(encoding="utf-8")
    for c in C.CLAIMS:
        assert html_escape(c.text) in html


@pytest.mark.slow
def test_report_claims_are_the_expected_outcomes(paper):
    """The report's table is the committed one (tests/reference/paper_claims.json): the verdicts of
    test_claims.EXPECTED, with our values and reasons computed from today's runs."""
    rows = json.loads((paper.out / "claims.json").read_text(encoding="utf-8"))
    assert {r["id"]: r["verdict"] for r in rows} == EXPECTED
    assert rows == json.loads(CLAIM_ROWS.read_text(encoding="utf-8"))
    assert [r.as_dict() for r in paper.claims] == rows


@pytest.mark.slow
def test_verdicts_follow_changed_metrics(paper):
    """Change a metric, re-evaluate: the verdict moves with it (the table is computed, not
    typed)."""
    params = plant_params()
    R = copy.deepcopy(paper.results)
    R["rough_fast"]["drtc"]["t_first_contact_loss"] = None
    R["rough_fast"]["tvc"]["t_first_contact_loss"] = 1.0
    R["steep"]["tvc"].update(flipped=True, t_first_contact_loss=1.3)
    R["sine"]["drtc"]["P_peak"] = 900.0
    R["flat"]["drtc"]["ratio_max"] = 0.55
    v = {r.id: r.verdict for r in C.evaluate(R, params)}
    assert v["rough-fast-contact"] == "reproduced"
    assert v["steep-tvc-flip"] == "reproduced"
    assert v["sine-drtc-power"] == "reproduced"
    assert v["flat-drtc-ratio"] == "not"


@pytest.mark.slow
def test_runs_in_workers_match_a_run_here(paper, her_fmu, tmp_path):
    """The pool's results equal an in-process run: the report is deterministic across processes."""
    res = run_case(Case("flat", BUILTIN["flat"], figures=False), tmp_path, her_fmu)
    assert res.quantities == paper.results["flat"]


def test_steep_argument_from_parameters():
    a = C.steep_argument(plant_params())
    assert a["slope_max"] == pytest.approx(0.8)
    assert a["theta_max_deg"] == pytest.approx(math.degrees(math.atan(0.8)))
    assert a["mu_lift_h"] == pytest.approx(0.7 / 0.425)
    assert a["mu_lift_hr"] == pytest.approx(0.7 / 0.725)
    assert a["climb_force"] == pytest.approx(120 * 9.8 * math.sin(math.atan(0.8)))
    assert a["sat_force"] == 640.0 < a["climb_force"]
    assert a["mu"] < a["mu_lift_hr"] < a["mu_lift_h"]
    assert a["theta_friction_deg"] < a["theta_sat_deg"] < a["theta_max_deg"] < a["theta_tip_deg"]


def test_user_toml_report_is_deterministic(user_toml, tmp_path, her_fmu):
    a = build_report(tmp_path / "a", user_toml, jobs=1, progress=False, fmu=her_fmu)
    b = build_report(tmp_path / "b", user_toml, jobs=2, progress=False, fmu=her_fmu)
    assert not a.claims and not b.claims
    for name in ("metrics.json", "README.md", "index.html"):
        assert (a.out / name).read_bytes() == (b.out / name).read_bytes(), name
    assert sorted(p.name for p in a.figures) == [f"short_sine_{k}.png" for k in
                                                 sorted(("robot", "speed_power", "ratios",
                                                         "traction", "normal"))]
    for p in a.figures:
        _check_png(p)
    md = a.readme.read_text(encoding="utf-8")
    assert "short_sine" in md and "mu = 0.6" in md
    m = json.loads((a.out / "metrics.json").read_text(encoding="utf-8"))
    assert set(m) == {"short_sine"} and set(m["short_sine"]) == {"drtc", "tvc"}
    assert m["short_sine"]["drtc"]["t_end"] == pytest.approx(1.0)
    assert "wall_s" not in m["short_sine"]["drtc"]


def test_cli_report(user_toml, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["report", str(user_toml), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert (out / "index.html").is_file() and len(list(out.glob("*.png"))) == 5
    assert main(["report", str(tmp_path / "missing.toml"), "--out", str(out), "--quiet"]) == 2


def test_sine_search_scores_each_terrain_by_the_sine_claims(tmp_path, her_fmu):
    """A two-terrain search on the paper's robot: each terrain's score is its verdicts' (1 per
    reproduced, 1/2 per partly), the best is the highest, and the report names it."""
    from her_cosim.sine_search import SINE_CLAIMS, best, search, write_report

    scores = search(["paper"], ((0.2, 0.35), (3.0,), (0.0,)), jobs=1, progress=False, fmu=her_fmu)
    assert [s.amplitude for s in scores] == [0.2, 0.35] and len(SINE_CLAIMS) == 6
    for s in scores:
        assert set(s.verdicts) == {c.id for c in SINE_CLAIMS}
        assert s.score == sum({"reproduced": 1, "partly": 0.5, "not": 0}[v]
                              for v in s.verdicts.values())
    # The 0.35 m sine is the built-in one: its verdicts are the paper report's (tests/reference).
    rows = {r["id"]: r["verdict"] for r in json.loads(CLAIM_ROWS.read_text(encoding="utf-8"))}
    assert scores[1].verdicts == {c.id: rows[c.id] for c in SINE_CLAIMS}
    b = best(scores, "paper")
    assert b.score == max(s.score for s in scores)
    md = write_report(scores, tmp_path).read_text(encoding="utf-8")
    assert f"| paper | {b.amplitude:g} | 3 | 0.000 | {b.score:g} |" in md
    assert (tmp_path / "score_paper.png").is_file()
