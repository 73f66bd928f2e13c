"""The documentation site of ``make docs`` (build/docs/html): it renders in headless Chromium, its
internal links resolve (offline), and its FMU reference lists every variable of the built FMUs.

Run by ``make docs`` (which sets HER_DOCS_HTML); the link checker's own test always runs."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest

from her_cosim.fmu import fmu_path
from her_cosim.fmu_archive import variables

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
from docs_generate import check_links  # noqa: E402

HTML = os.environ.get("HER_DOCS_HTML")
built = pytest.mark.skipif(not HTML, reason="make docs runs this (HER_DOCS_HTML)")
CHROMIUM = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run"]


def _chromium(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.fail("make docs needs chromium (make docs-deps installs it)")
    return subprocess.run([exe, *CHROMIUM, f"--user-data-dir={tmp_path / 'profile'}", *args],
                          capture_output=True, text=True, timeout=120)


@built
def test_index_renders_in_headless_chromium(tmp_path):
    from matplotlib.image import imread

    index = Path(HTML) / "index.html"
    shot = tmp_path / "index.png"
    _chromium(tmp_path, "--window-size=1200,900", f"--screenshot={shot}", index.as_uri())
    pixels = imread(shot)
    assert pixels.shape[:2] == (900, 1200)
    ink = (pixels[..., :3].mean(axis=2) < 0.5).mean()  # dark pixels: text and rules
    assert 0.01 < ink < 0.5, ink
    dom = _chromium(tmp_path, "--dump-dom", index.as_uri()).stdout
    for text in ("<h1>her-cosim", "FMU reference", "API reference", "Reports"):
        assert text in dom


@built
def test_internal_links_resolve():
    assert check_links(Path(HTML)) == []


@built
def test_fmu_reference_lists_every_variable():
    page = (Path(HTML) / "_generated" / "fmu-reference.html").read_text()
    for fmi in (2, 3):
        with zipfile.ZipFile(fmu_path(rebuild=False, fmi=fmi)) as z:
            rows = variables(ElementTree.fromstring(z.read("modelDescription.xml")))
        assert len(rows) > 100
        missing = [r["name"] for r in rows if f"<td><p>{r['name']}</p></td>" not in page]
        assert missing == []


def test_link_check_finds_a_broken_link(tmp_path):
    (tmp_path / "a.html").write_text('<a href="b.html#x">b</a> <img src="img/c.png"> '
                                     '<a href="https://example.org/">out</a>')
    (tmp_path / "b.html").write_text("<p>b</p>")
    assert check_links(tmp_path) == ["a.html: img/c.png"]
