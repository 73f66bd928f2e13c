"""The documented examples: the fenced code blocks of README.md and docs/*.md, with the directives
written just above a block as HTML comments (invisible when rendered)::

    <!-- example file: my.toml -->            the block is the file my.toml of the run folder
    <!-- example check: scenario -->          ... and is loaded as a scenario (or: sweep)
    <!-- example long: her-cosim report -->   lines holding this text are long (HER_LONG_EXAMPLES=1)
    <!-- example skip-line: make :: why -->   lines starting with this text are not run, and why
    <!-- example replace: 3600.0 => 60.0 -->  the bounded variant the tests run (the text says so)
    <!-- example skip: why -->                the block is not run, and why
    <!-- example in: HERControl.fmu -->       run in the extracted FMU build/fmu/NAME

A python block is one example; a sh block is one example per command line (a line not starting
with ``#``), run in order in the same folder.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Block", "blocks", "DOCS", "ROOT"]

ROOT = Path(__file__).resolve().parent.parent
#: The documents whose examples the tests run.
DOCS = ("README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md")))
_FENCE = re.compile(r"^```(\S*)\s*$")
_DIRECTIVE = re.compile(r"^<!--\s*example\s+([\w-]+)\s*:\s*(.*?)\s*-->\s*$")
_KINDS = ("file", "check", "long", "skip-line", "replace", "skip", "in")


@dataclass
class Block:
    """One fenced code block and its directives."""

    doc: str
    line: int
    lang: str
    text: str
    directives: list[tuple[str, str]] = field(default_factory=list)

    def get(self, kind: str) -> list[str]:
        return [v for k, v in self.directives if k == kind]

    @property
    def id(self) -> str:
        return f"{self.doc}:{self.line}"

    def runnable_text(self) -> str:
        """The text with the bounded variants applied."""
        text = self.text
        for rule in self.get("replace"):
            old, _, new = rule.partition(" => ")
            assert old in text, (self.id, old)
            text = text.replace(old, new)
        return text

    def commands(self) -> list[tuple[str, str | None, bool]]:
        """A sh block's command lines: ``(line, why it is not run or None, long)``."""
        out = []
        skips = [v.partition(" :: ") for v in self.get("skip-line")]
        for raw in self.runnable_text().replace("\\\n", " ").splitlines():
            line = raw.strip()
            if not line or line.startswith("#"):
                continue
            why = next((w for start, _, w in skips if line.startswith(start)), None)
            out.append((line, why, any(s in line for s in self.get("long"))))
        return out


def blocks(doc: str) -> list[Block]:
    """The fenced blocks of ``doc`` (a path relative to the checkout), in order."""
    lines = (ROOT / doc).read_text(encoding="utf-8").splitlines()
    out: list[Block] = []
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if m is None:
            i += 1
            continue
        directives = []
        j = i - 1
        while j >= 0 and (d := _DIRECTIVE.match(lines[j])):
            assert d.group(1) in _KINDS, f"{doc}:{j + 1}: unknown directive {d.group(1)!r}"
            directives.insert(0, (d.group(1), d.group(2)))
            j -= 1
        end = next(k for k in range(i + 1, len(lines)) if lines[k].startswith("```"))
        out.append(Block(doc, i + 1, m.group(1), "\n".join(lines[i + 1:end]) + "\n", directives))
        i = end + 1
    return out
