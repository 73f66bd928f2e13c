"""Every documented example runs as printed (README.md and docs/*.md, :mod:`doc_examples`), from a
folder outside the checkout: Python snippets in this process, shell lines with ``bash`` and the
package's ``her-cosim`` first on PATH. ``build/hil/her-hil`` in an example is the checkout's (the
run folder links ``build/hil`` to it); every file an example writes goes to the run folder.

Long examples (a directive names them) run with ``HER_LONG_EXAMPLES=1`` (``make test-examples``);
``make test`` skips them with that reason.
"""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from doc_examples import DOCS, ROOT, Block, blocks

LONG = os.environ.get("HER_LONG_EXAMPLES") == "1"
#: Fenced blocks in these languages are examples; others (a folder layout) are not code.
CODE = ("python", "sh", "toml", "cpp")
ALL = [b for doc in DOCS for b in blocks(doc)]
EXAMPLES = [b for b in ALL if b.lang in CODE]


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    """One run folder per document, with the document's file blocks written in it."""
    out = {}
    for doc in DOCS:
        f = tmp_path_factory.mktemp(doc.replace("/", "_").replace(".", "_"))
        (f / "build").mkdir()
        (f / "build" / "hil").symlink_to(ROOT / "build" / "hil")
        for b in blocks(doc):
            for name in b.get("file"):
                (f / name).write_text(b.text, encoding="utf-8")
        out[doc] = f
    return out


def _folder(block: Block, folders: dict[str, Path]) -> Path:
    folder = folders[block.doc]
    for name in block.get("in"):  # an extracted FMU of the build
        target = folder / f"{name}.unpacked"
        if not target.is_dir():
            with zipfile.ZipFile(ROOT / "build" / "fmu" / name) as z:
                z.extractall(target)
        folder = target
    return folder


def _run_sh(line: str, cwd: Path) -> None:
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    proc = subprocess.run(["bash", "-c", line], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=1800)
    assert proc.returncode == 0, (line, proc.stderr[-2000:], proc.stdout[-1000:])
    assert "Traceback" not in proc.stderr, (line, proc.stderr[-2000:])


@pytest.mark.parametrize("block", EXAMPLES, ids=[b.id for b in EXAMPLES])
def test_documented_example(block, folders, monkeypatch):
    if block.get("skip"):
        pytest.skip(f"not run: {block.get('skip')[0]}")
    cwd = _folder(block, folders)
    if block.lang == "toml":
        from her_cosim.scenarios import load_toml
        from her_cosim.sweep import load_spec, plan

        assert block.get("check"), f"{block.id}: a toml block needs a check: directive"
        path = cwd / block.get("file")[0] if block.get("file") else cwd / "example.toml"
        path.write_text(block.runnable_text(), encoding="utf-8")
        kind = block.get("check")[0]
        if kind == "scenario":
            load_toml(path)
        else:
            assert kind == "sweep", block.id
            assert len(plan(load_spec(path), terrain_dir=cwd / "terrains")) > 0
    elif block.lang == "python":
        monkeypatch.chdir(cwd)
        exec(compile(block.runnable_text(), block.id, "exec"), {"__name__": "__main__"})
    elif block.lang == "sh":
        ran = 0
        for line, why, long in block.commands():
            if why is None and (LONG or not long):
                _run_sh(line, cwd)
                ran += 1
        if ran == 0:
            pytest.skip("every line is long (HER_LONG_EXAMPLES=1) or not run")
    else:
        pytest.fail(f"{block.id}: a {block.lang} block runs nowhere (add a skip: with the reason)")


def test_every_example_is_run_or_says_why(capsys):
    """The count of examples: run by ``make test``, long (``make test-examples``) and not run
    (each with its reason); printed with ``-s`` for the closing note."""
    counts = {"run": 0, "long": 0, "not run": 0}
    for b in EXAMPLES:
        if b.get("skip"):
            counts["not run"] += 1
            continue
        if b.lang != "sh":
            counts["run"] += 1
            continue
        for _, why, long in b.commands():
            counts["not run" if why else "long" if long else "run"] += 1
    with capsys.disabled():
        print(f"\ndocumented examples: {counts['run']} run by make test, {counts['long']} long "
              f"(HER_LONG_EXAMPLES=1), {counts['not run']} not run (reasons in the directives), "
              f"in {len(EXAMPLES)} code blocks of {len(DOCS)} documents")
    assert counts["run"] > counts["long"] + counts["not run"]
