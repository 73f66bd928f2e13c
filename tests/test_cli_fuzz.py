"""Whole argument lists generated from the parsers (hypothesis): every one ends with exit status 0
or 2, at most one line on stderr, never a traceback or a warning.

The lists run through the real entry point, :func:`her_cosim.cli.main`, in this process. A list
that passes every check reaches the command's work (a simulation, a report, a build): that call,
one of :data:`WORK`, stops the run with :class:`WouldRun` (counted as exit 0), so the fuzz stays
within seconds; the work itself has its own tests. Examples: ``HER_CLI_FUZZ_EXAMPLES`` (default
300).
"""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import pkgutil
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_cli_options import bad_values, example, options, subcommands

import her_cosim
from her_cosim.cli import build_parser, main

EXAMPLES = int(os.environ.get("HER_CLI_FUZZ_EXAMPLES", "300"))

#: Where each command's work starts (module, attribute); inputs are all checked before.
WORK = [("her_cosim.simulate", "simulate"), ("her_cosim.native", "run_hil"),
        ("her_cosim.native", "write_bundle"), ("her_cosim.native.equality", "print_tables"),
        ("her_cosim.bus", "run_bus"), ("her_cosim.bus.report", "collect"),
        ("her_cosim.sweep", "run_sweep"), ("her_cosim.sweep", "write_studies_report"),
        ("her_cosim.report", "build_report"), ("her_cosim.stability", "analyze"),
        ("her_cosim.bench", "run_all"), ("her_cosim.fmu", "fmu_path"),
        ("her_cosim.controller_fmu", "build_controller_fmu"), ("her_cosim.ssp", "export_ssp"),
        ("her_cosim.ssp", "load_ssp"), ("her_cosim.engines", "run_system"),
        ("her_cosim.engines.report", "write_report"), ("her_cosim.cli.runs", "compare"),
        ("her_cosim.cli.plant", "drive"), ("her_cosim.terrain", "write_table"),
        ("her_cosim.algorithms.report", "campaign")]


class WouldRun(BaseException):
    """The command reached its work: the inputs were accepted."""


@pytest.fixture(scope="module")
def stop_at_work():
    # every module first: one imported while a stub is in place would keep it (``from .. import``)
    for m in pkgutil.walk_packages(her_cosim.__path__, "her_cosim."):
        if not m.name.endswith("__main__"):
            importlib.import_module(m.name)
    mp = pytest.MonkeyPatch()

    def stop(*args, **kwargs):
        raise WouldRun

    for module, name in WORK:
        mod = importlib.import_module(module)
        assert callable(getattr(mod, name)), (module, name)
        mp.setattr(mod, name, stop)
    yield
    mp.undo()


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    f = tmp_path_factory.mktemp("fuzz")
    (f / "x.ssp").touch()
    (f / "s.toml").write_text('base = "flat"\nt_end = 0.5\n')
    return f


@st.composite
def argument_lists(draw, folder: Path) -> list[str]:
    """A subcommand, then each of its arguments left out or given a valid, a bad or a random
    value, in a random order."""
    parsers = subcommands(build_parser())
    name = draw(st.sampled_from(sorted(n for n in parsers if n)))
    positional, optional = [], []
    for a in options(parsers[name]):
        choice = draw(st.sampled_from(("omit", "valid", "bad", "text")))
        if not a.option_strings and a.nargs not in ("*", "?") and choice == "omit":
            choice = "valid"  # a required positional is given (its absence is one case, not many)
        if choice == "omit":
            continue
        if a.nargs == 0:
            given = [a.option_strings[-1]] if choice != "bad" else [a.option_strings[0] + "=1"]
        else:
            bad = bad_values(name, a, folder) or [("", "")]
            value = {"valid": example(a, folder),
                     "bad": draw(st.sampled_from(bad))[0],
                     "text": draw(st.text(st.characters(codec="utf-8", exclude_characters="\x00"),
                                          max_size=8))}[choice]
            given = [value] if not a.option_strings else [a.option_strings[0], value]
        (optional if a.option_strings else positional).append(given)
    order = draw(st.permutations(optional))
    return [name, *(v for g in positional for v in g), *(v for g in order for v in g)]


@settings(max_examples=EXAMPLES, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_any_argument_list_exits_0_or_2_with_at_most_one_line(data, stop_at_work, folder,
                                                              monkeypatch):
    argv = data.draw(argument_lists(folder))
    monkeypatch.chdir(folder)
    err, out = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stderr(err), \
            contextlib.redirect_stdout(out):
        warnings.simplefilter("error")  # a warning is a failure
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 0
        except WouldRun:
            code = 0
    text = err.getvalue()
    assert code in (0, 2), (argv, code, text)
    assert text.count("\n") <= 1 and "Traceback" not in text, (argv, text)
    assert "arning" not in text, (argv, text)


def test_the_stubs_are_where_the_commands_start_their_work(stop_at_work):
    """Each stubbed call is reached by the command it stands for (a moved call would make the
    fuzz run real work, or skip a check)."""
    for argv in (["run", "flat"], ["hil", "flat"], ["report"], ["stability", "flat"],
                 ["sweep", "mu_mismatch"], ["export-ssp", "flat", "--out", "x.ssp"],
                 ["drive"], ["demo"], ["bench"]):
        with pytest.raises(WouldRun):
            main(argv)
