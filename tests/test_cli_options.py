"""Every option of every subcommand gets its bad values, read from the parsers themselves: an
out-of-range value and a wrong type from the option's type (:mod:`her_cosim.cli.options`), a
value outside its choices, an explicit value to a flag, and each rule's impossible combination.
A new option is covered when it is added, or this test fails until it has a checked type.

Each case must end while parsing: exit status 2, one line on stderr naming the option.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from her_cosim.cli import build_parser, main
from her_cosim.cli.options import ArgType, rules

#: Options that take any text, and why no value of them is wrong.
FREE_TEXT = {("sweep-report", "--intro"): "a paragraph of free text put under the title"}


def subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The subcommand parsers by name, and ``""`` for the top-level parser."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {"": parser, **sub.choices}


def options(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """Every argument of ``parser`` but ``-h`` and the subcommand choice."""
    return [a for a in parser._actions
            if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))]


def example(action: argparse.Action, folder: Path) -> str:
    if isinstance(action.type, ArgType):
        return action.type.example(folder)
    if action.choices:
        return str(next(iter(action.choices)))
    return "text"


def base_argv(name: str, parser: argparse.ArgumentParser, folder: Path,
              positional: argparse.Action | None = None, value: str = "") -> list[str]:
    """The subcommand with its required arguments only, each with a valid value (``value`` for
    the ``positional`` one, which is then given even when optional)."""
    argv = [name] if name else []
    for a in options(parser):
        if a is positional:
            argv.append(value)
        elif not a.option_strings and a.nargs not in ("*", "?"):
            argv.append(example(a, folder))
        elif a.option_strings and a.required:
            argv += [a.option_strings[0], example(a, folder)]
    return argv


def bad_values(name: str, action: argparse.Action, folder: Path) -> list[tuple[str, str]]:
    """``(value, kind)`` pairs the action must refuse; kind: out of range, wrong type."""
    if action.nargs == 0:  # a flag: an explicit value is a wrong type
        return [("1", "wrong type")]
    values = action.type.bad_values(folder) if isinstance(action.type, ArgType) else []
    if action.choices:
        values.append(("no-such-choice", "out of range"))
    if not values:
        label = action.option_strings[0] if action.option_strings else action.dest
        assert (name, label) in FREE_TEXT, (
            f"{name} {label}: no checked type (use her_cosim.cli.options) or choices, and not "
            "listed in FREE_TEXT")
    return values


def cases(folder: Path) -> list[tuple[str, list[str], str, str]]:
    """``(id, argv, needle, kind)`` for every option's bad values and every rule's example."""
    (folder / "x.ssp").touch()
    out = []
    for name, parser in subcommands(build_parser()).items():
        base = base_argv(name, parser, folder)
        build_parser().parse_args(base or ["list"])  # the base is valid: a case fails for its value
        for a in options(parser):
            needle = argparse._get_action_name(a)
            for value, kind in bad_values(name, a, folder):
                if a.nargs == 0:
                    argv = [*base, f"{a.option_strings[0]}={value}"]
                elif a.option_strings:
                    argv = [*base, a.option_strings[0], value]
                else:  # a positional: its value replaced (or given, when optional)
                    argv = base_argv(name, parser, folder, a, value)
                out.append((f"{name or 'her-cosim'} {needle}={value!r}", argv, needle, kind))
        for rule in rules(parser):
            ex = [s.format(folder=folder) for s in rule.example]
            argv = [name, *ex] if not ex[0].startswith("-") else [*base, *ex]
            out.append((f"{name} rule {'+'.join(rule.options)}", argv, "|".join(rule.options),
                        "combination"))
    return out


def _exit(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def test_every_option_refuses_its_bad_values(tmp_path, capsys):
    """All cases in one test: they only parse (no work starts), and the count goes to the closing
    note (printed with ``-s``)."""
    found = cases(tmp_path)
    kinds: dict[str, int] = {}
    for case_id, argv, needle, kind in found:
        assert _exit(argv) == 2, case_id
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err, (case_id, err)
        assert any(n in err for n in needle.split("|")), (case_id, needle, err)
        kinds[kind] = kinds.get(kind, 0) + 1
    n_options = sum(len(options(p)) for p in subcommands(build_parser()).values())
    print(f"\ncli table: {len(found)} option x bad-value cases over {n_options} options "
          f"({', '.join(f'{v} {k}' for k, v in sorted(kinds.items()))})")
    # every kind is there, and at least one case per option (the flags' explicit value included)
    assert set(kinds) == {"out of range", "wrong type", "combination"}
    assert len(found) >= n_options - len(FREE_TEXT)


@pytest.mark.parametrize("argv", [["run", "flat", "--no-keep", "--out"], ["hil"], ["frobnicate"],
                                  ["run", "flat", "--unknown"]])
def test_argparse_errors_are_one_line(argv, capsys):
    assert _exit(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("her-cosim"), err
