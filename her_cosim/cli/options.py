"""Where the command line's inputs enter: argparse types that check a value's type and range, and
rules between options, so that a bad option is one line naming it and exit status 2 before any
work starts.

Each type knows the values it refuses (:meth:`ArgType.bad_values`), and each parser its rules
(:func:`rules`): ``tests/test_cli_options.py`` gives every option of every subcommand those values,
read from the parsers themselves. Only the standard library is imported here (the CLI answers
``--help`` and argument errors without numpy, fmpy or python-control).
"""

from __future__ import annotations

import argparse
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from ..names import SCENARIO_IDS, STUDIES
from ..overrides import SCENARIO_FIELDS, parse_set

__all__ = ["ArgType", "Number", "InFile", "InDir", "OutFile", "OutDir", "ScenarioRef", "StudyRef",
           "NameValue",
           "Address", "GitRev", "Rule", "needs", "excludes", "check", "rules", "apply_rules"]

_NUMERIC_FIELDS = ("x0", "Vd", "t_end", "h")


class ArgType:
    """An argparse ``type=``: ``__call__(text)`` returns the value or raises
    ``ArgumentTypeError`` with what was expected.

    ``bad_values(folder)`` lists ``(text, what is wrong)`` pairs this type refuses: the table test's
    out-of-range and wrong-type cases (``folder`` is a scratch folder for path types).
    """

    def __call__(self, text: str) -> Any:
        raise NotImplementedError

    def bad_values(self, folder: Path) -> list[tuple[str, str]]:
        raise NotImplementedError

    def example(self, folder: Path) -> str:
        """A value this type accepts (files it names are made in ``folder``)."""
        raise NotImplementedError


@dataclass(frozen=True)
class Number(ArgType):
    """A finite number within bounds.

    Attributes
    ----------
    kind : type
        ``int`` or ``float``.
    lo, hi : float, optional
        Bounds; ``lo_open``/``hi_open`` exclude them.
    """

    kind: type = float
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False

    @property
    def __name__(self) -> str:  # argparse names the type in some messages
        return self.kind.__name__

    def describe(self) -> str:
        """The requirement in words, e.g. ``an integer >= 0``."""
        bounds = []
        if self.lo is not None:
            bounds.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            bounds.append(f"{'<' if self.hi_open else '<='} {self.hi:g}")
        base = "an integer" if self.kind is int else "a finite number"
        return base + (" " + " and ".join(bounds) if bounds else "")

    def example(self, folder: Path) -> str:
        """A value this type accepts."""
        lo = 0.0 if self.lo is None else self.lo
        v = lo + 1 if self.hi is None else (lo + self.hi) / 2
        return str(int(v)) if self.kind is int else f"{v:g}"

    def __call__(self, text: str) -> Any:
        try:
            value = self.kind(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"expected {self.describe()}, not {text!r}") from None
        ok = math.isfinite(value)
        if ok and self.lo is not None:
            ok = value > self.lo if self.lo_open else value >= self.lo
        if ok and self.hi is not None:
            ok = value < self.hi if self.hi_open else value <= self.hi
        if not ok:
            raise argparse.ArgumentTypeError(f"must be {self.describe()}, not {text!r}")
        return value

    def bad_values(self, folder: Path) -> list[tuple[str, str]]:
        out = [("abc", "wrong type")]
        if self.kind is int:
            out.append(("1.5", "wrong type"))
        else:
            out.append(("nan", "out of range"))
        if self.lo is not None:
            out.append((f"{self.lo:g}" if self.lo_open else f"{self.lo - 1:g}", "out of range"))
        if self.hi is not None:
            out.append((f"{self.hi:g}" if self.hi_open else f"{self.hi + 1:g}", "out of range"))
        return out


def _path_error(text: str, problem: str) -> argparse.ArgumentTypeError:
    return argparse.ArgumentTypeError(f"{text!r}: {problem}")


@dataclass(frozen=True)
class InFile(ArgType):
    """An existing file (``suffixes``: the names it may end with; empty: any)."""

    suffixes: tuple[str, ...] = ()

    def __call__(self, text: str) -> Path:
        p = Path(text)
        if p.is_dir():
            raise _path_error(text, "is a folder, not a file")
        if not p.is_file():
            raise _path_error(text, "no such file")
        if self.suffixes and p.suffix not in self.suffixes:
            raise _path_error(text, f"expected a {' or '.join(self.suffixes)} file")
        return p

    def bad_values(self, folder: Path) -> list[tuple[str, str]]:
        return [(str(folder / "missing.file"), "out of range"), (str(folder), "wrong type")]

    def example(self, folder: Path) -> str:
        f = folder / f"in{self.suffixes[0] if self.suffixes else '.txt'}"
        f.touch()
        return str(f)


@dataclass(frozen=True)
class OutFile(ArgType):
    """A file to write: not a folder, and its folder exists (``make_folder``: or can be made; it is
    made by the command). ``suffixes`` as :class:`InFile`. Nothing is created here; the command
    checks that it can write before it runs."""

    suffixes: tuple[str, ...] = ()
    make_folder: bool = False

    def __call__(self, text: str) -> Path:
        p = Path(text)
        if not text or p.is_dir():
            raise _path_error(text, "is a folder, not a file")
        if self.make_folder:
            OutDir()(str(p.parent))
        elif not p.resolve().parent.is_dir():
            raise _path_error(text, f"folder {str(p.resolve().parent)!r} does not exist")
        if self.suffixes and p.suffix not in self.suffixes:
            raise _path_error(text, f"expected a {' or '.join(self.suffixes)} name")
        return p

    def bad_values(self, folder: Path) -> list[tuple[str, str]]:
        f = folder / "a-file"
        f.write_text("")
        missing = f if self.make_folder else folder / "no" / "such"
        out = [(str(missing / f"x{self.suffixes[0] if self.suffixes else '.out'}"), "out of range"),
               (str(folder), "wrong type")]
        if self.suffixes:
            out.append((str(folder / "x.wrong"), "wrong type"))
        return out

    def example(self, folder: Path) -> str:
        return str(folder / f"out{self.suffixes[0] if self.suffixes else '.csv'}")


@dataclass(frozen=True)
class OutDir(ArgType):
    """A folder to write into (made when missing): not an existing file, nor under one."""

    def __call__(self, text: str) -> Path:
        p = Path(text)
        for q in (p, *p.parents):
            if q.exists() and not q.is_dir():
                raise _path_error(text, f"{str(q)!r} is a file, not a folder")
        return p

    def bad_values(self, folder: Path) -> list[tuple[str, str]]:
        f = folder / "a-file"
        f.write_text("")
        return [(str(f), "wrong type"), (str(f / "sub"), "out of range")]

    def example(self, folder: Path) -> str:
        return str(folder / "out")


@dataclass(frozen=True)
class InDir(ArgType):
    """An existing folder."""

    def __call__(self, text: str) -> Path:
        p = Path(text)
        if not p.is_dir():
            raise _path_error(text, "no such folder" if not p.exists() else "is not a folder")
        return p

    def bad_values(self, folder: Path) -> list[tuple[str, str]]:
        f = folder / "a-file"
        f.write_text("")
        return [(str(folder / "missing"), "out of range"), (str(f), "wrong type")]

    def example(self, folder: Path) -> str:
        return str(folder)


@dataclass(frozen=True)
class ScenarioRef(ArgType):
    """A built-in scenario id or an existing ``.toml`` (or, with ``ssp``, ``.ssp``) file; with
    ``files`` False, a built-in id only."""

    ssp: bool = False
    files: bool = True

    def __call__(self, text: str) -> str:
        if text in SCENARIO_IDS:
            return text
        if not self.files:
            raise argparse.ArgumentTypeError(f"unknown scenario {text!r}: use one of "
                                             f"{', '.join(SCENARIO_IDS)}")
        p = Path(text)
        kinds = (".toml", ".ssp") if self.ssp else (".toml",)
        if p.suffix not in kinds:
            raise argparse.ArgumentTypeError(
                f"unknown scenario {text!r}: use one of {', '.join(SCENARIO_IDS)} or a "
                f"{' or '.join(kinds)} file")
        if not p.is_file():
            raise _path_error(text, "no such file" if not p.is_dir() else "is a folder")
        return text

    def bad_values(self, folder: Path) -> list[tuple[str, str]]:
        return [("no_such_scenario", "out of range"),
                (str(folder / "missing.toml"), "out of range"), (str(folder), "wrong type")]

    def example(self, folder: Path) -> str:
        return "flat"


@dataclass(frozen=True)
class StudyRef(ArgType):
    """A sweep spec file, or the name of a built-in study (``studies/NAME.toml``)."""

    def __call__(self, text: str) -> Path:
        p = Path(text)
        if p.is_file():
            return p
        if p.name == text and not p.suffix and (STUDIES / f"{text}.toml").is_file():
            return p  # load_spec finds it by name
        names = ", ".join(sorted(q.stem for q in STUDIES.glob("*.toml")))
        raise _path_error(text, f"{'is a folder' if p.is_dir() else 'no such file'} (built-in "
                                f"studies by name: {names})")

    def bad_values(self, folder: Path) -> list[tuple[str, str]]:
        return [(str(folder / "missing.toml"), "out of range"), ("no_such_study", "out of range"),
                (str(folder), "wrong type")]

    def example(self, folder: Path) -> str:
        return "mu_mismatch"


@dataclass(frozen=True)
class NameValue(ArgType):
    """``--set NAME=VALUE``: a known name (one of ``names``, or starting with one of ``prefixes``)
    and, for the scenario's numeric fields, a finite number."""

    names: tuple[str, ...] = SCENARIO_FIELDS
    prefixes: tuple[str, ...] = ("plant.", "control.")

    def __call__(self, text: str) -> str:
        name, value = parse_set(text, error=argparse.ArgumentTypeError)
        known = name in self.names or any(name.startswith(p) and name != p for p in self.prefixes)
        if not known:
            raise argparse.ArgumentTypeError(
                f"{text!r}: unknown name {name!r} (use {', '.join(self.names)}"
                + "".join(f", {p}NAME" for p in self.prefixes) + ")")
        if name in _NUMERIC_FIELDS and (isinstance(value, bool)
                                        or not isinstance(value, (int, float))):
            raise argparse.ArgumentTypeError(f"{text!r}: {name} must be a number")
        return text

    def bad_values(self, folder: Path) -> list[tuple[str, str]]:
        name = next((n for n in self.names if n in _NUMERIC_FIELDS), None)
        out = [("no_equals_sign", "wrong type"), ("speed=1", "out of range")]
        if name is not None:
            out += [(f"{name}=fast", "wrong type"), (f"{name}=inf", "out of range")]
        return out

    def example(self, folder: Path) -> str:
        return "Vd=0.8" if "Vd" in self.names else f"{self.prefixes[0]}mu=0.4"


@dataclass(frozen=True)
class Address(ArgType):
    """A dask.distributed scheduler address: ``SCHEME://HOST[:PORT]`` or ``HOST:PORT``."""

    def __call__(self, text: str) -> str:
        m = re.fullmatch(r"(?:[a-z][a-z0-9+]*://)?(\[[0-9a-fA-F:]+\]|[^\s:/]+)(?::(\d+))?", text)
        if m is None or (m.group(2) is None and "://" not in text):
            raise argparse.ArgumentTypeError(f"expected a scheduler address such as "
                                             f"tcp://host:8786, not {text!r}")
        if m.group(2) is not None and not 0 < int(m.group(2)) < 65536:
            raise argparse.ArgumentTypeError(f"{text!r}: port must be in 1..65535")
        return text

    def bad_values(self, folder: Path) -> list[tuple[str, str]]:
        return [("not an address", "wrong type"), ("tcp://host:70000", "out of range")]

    def example(self, folder: Path) -> str:
        return "tcp://127.0.0.1:8786"


@dataclass(frozen=True)
class GitRev(ArgType):
    """A git revision name (``''``: none)."""

    def __call__(self, text: str) -> str:
        if not re.fullmatch(r"[\w./~^@{}-]*", text) or text.startswith("-"):
            raise argparse.ArgumentTypeError(f"{text!r} is not a git revision name")
        return text

    def bad_values(self, folder: Path) -> list[tuple[str, str]]:
        return [("two words", "wrong type"), ("-x", "out of range")]

    def example(self, folder: Path) -> str:
        return "HEAD"


@dataclass(frozen=True)
class Rule:
    """A rule between a subcommand's options, checked after parsing.

    Attributes
    ----------
    options : tuple of str
        The option strings it concerns (the table test names them).
    test : callable
        ``test(args) -> str | None``: the problem in words, or None.
    example : tuple of str
        Arguments that break the rule: after the subcommand's required positional ones when the
        first is an option, else the whole argument list after the subcommand.
    """

    options: tuple[str, ...]
    test: Callable[[argparse.Namespace], str | None]
    example: tuple[str, ...]


def _given(parser: argparse.ArgumentParser, args: argparse.Namespace, option: str) -> bool:
    for a in parser._actions:
        if option in a.option_strings:
            return getattr(args, a.dest) != a.default
    raise KeyError(option)


def rules(parser: argparse.ArgumentParser) -> list[Rule]:
    """The rules of ``parser`` (a subcommand's), in the order they are checked."""
    if not hasattr(parser, "her_rules"):
        parser.her_rules = []  # type: ignore[attr-defined]
    return parser.her_rules  # type: ignore[attr-defined]


def needs(parser: argparse.ArgumentParser, option: str, other: str,
          example: Sequence[str] = ()) -> None:
    """``option`` applies only with ``other`` (e.g. ``--spin-us`` with ``--realtime``)."""
    def test(args: argparse.Namespace) -> str | None:
        if _given(parser, args, option) and not _given(parser, args, other):
            return f"{option} applies only with {other}"
        return None
    rules(parser).append(Rule((option, other), test, tuple(example) or (option, "1")))


def excludes(parser: argparse.ArgumentParser, option: str, other: str, why: str,
             example: Sequence[str]) -> None:
    """``option`` and ``other`` cannot be combined (``why``: the reason, in a few words)."""
    def test(args: argparse.Namespace) -> str | None:
        if _given(parser, args, option) and _given(parser, args, other):
            return f"{option} and {other} cannot be combined: {why}"
        return None
    rules(parser).append(Rule((option, other), test, tuple(example)))


def check(parser: argparse.ArgumentParser, options: Sequence[str],
          test: Callable[[argparse.Namespace], str | None], example: Sequence[str]) -> None:
    """Any other rule: ``test(args)`` returns the problem (naming the options) or None."""
    rules(parser).append(Rule(tuple(options), test, tuple(example)))


def apply_rules(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Check ``parser``'s rules on ``args``; the first broken one is ``parser.error`` (exit 2)."""
    for rule in rules(parser):
        problem = rule.test(args)
        if problem:
            parser.error(problem)
