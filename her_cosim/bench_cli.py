"""``make bench``, section *Command line*: how long ``her-cosim --help``, ``--version`` and an
argument error take to answer, with today's packages and with those of :data:`CLI_BASELINE_REV`
(before the CLI imported its heavy packages lazily), interleaved in one run."""

from __future__ import annotations

import datetime
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["CLI_BASELINE_REV", "TARGET_S", "CASES", "cli_section", "targets", "render"]

#: main before issue 23: every invocation imported numpy, fmpy, python-control and matplotlib.
CLI_BASELINE_REV = "acd69e0"
#: What a command line that "answers at once" takes at most (s), issue 23.
TARGET_S = 0.3
#: (label, arguments): what is timed.
CASES = (("--help", ("--help",)), ("--version", ("--version",)),
         ("argument error", ("run", "flat", "--delay", "x")))
_MAIN = "import sys; from her_cosim.cli import main; sys.exit(main())"


def _wall(packages: Path, args: tuple[str, ...], cwd: Path) -> float:
    """Wall time (s) of one ``her-cosim ARGS`` in a fresh interpreter on ``packages``."""
    env = {**os.environ, "PYTHONPATH": str(packages)}
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", _MAIN, *args], cwd=cwd, env=env,
                   capture_output=True, check=False)
    return time.perf_counter() - t0


def cli_section(work: Path, repeat: int, root: Path, rev: str = CLI_BASELINE_REV) -> dict[str, Any]:
    """Time each of :data:`CASES` ``max(repeat, 7)`` times, before and after, interleaved.

    Parameters
    ----------
    work : Path
        A scratch folder (the baseline's packages are extracted there; the runs' cwd).
    repeat : int
        Repeats of the bench (at least 7 are made: one start-up costs ~0.1-2 s).
    root : Path
        The checkout whose packages are today's.
    rev : str
        The baseline revision.

    Returns
    -------
    dict
        ``baseline_rev``, ``target_s`` and per case: ``before_s``/``after_s`` (medians),
        ``before_max_s``/``after_max_s``.
    """
    from .bench import revision_packages

    before_pkgs = revision_packages(rev, work)
    n = max(repeat, 7)
    cases: dict[str, Any] = {}
    for label, args in CASES:
        times: dict[str, list[float]] = {"before": [], "after": []}
        for _ in range(n):
            times["before"].append(_wall(before_pkgs, args, work))
            times["after"].append(_wall(root, args, work))
        cases[label] = {f"{k}_s": statistics.median(v) for k, v in times.items()}
        cases[label].update({f"{k}_max_s": max(v) for k, v in times.items()})
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return {"baseline_rev": rev, "target_s": TARGET_S, "runs": n, "date": date, "cases": cases}


def targets(r: dict[str, Any] | None) -> list[dict[str, Any]]:
    """The target row: every case's median under :data:`TARGET_S` (none without the section)."""
    if not r:
        return []
    worst = max(c["after_s"] for c in r["cases"].values())
    return [{"target": f"her-cosim --help, --version, an argument error < {r['target_s']:g} s",
             "measured": ", ".join(f"{k} {c['after_s']:.3f} s" for k, c in r["cases"].items()),
             "met": worst < r["target_s"]}]


def render(r: dict[str, Any] | None) -> list[str]:
    """The report's *Command line* section (Markdown lines; none without the section)."""
    if not r:
        return []
    lines = ["## Command line", "",
             f"Wall time of one `her-cosim ARGS` in a fresh interpreter (what a user waits for), "
             f"median (max) of {r['runs']} runs, interleaved, measured {r.get('date', '')} "
             "(`her-cosim bench --only cli` reruns this section alone): before is revision "
             f"`{r['baseline_rev']}`, where building the parser imported numpy, fmpy, "
             "python-control and matplotlib; after, the parser imports only the standard "
             "library and `her_cosim.names` (the packages a subcommand needs are imported when "
             "it runs). Before, `--version` did not exist: its row is the time to that "
             "argument error.", "",
             "| command | before (s) | after (s) | before / after |", "|---|---|---|---|"]
    for label, c in r["cases"].items():
        lines.append(f"| `{label}` | {c['before_s']:.3f} ({c['before_max_s']:.3f}) | "
                     f"{c['after_s']:.3f} ({c['after_max_s']:.3f}) | "
                     f"{c['before_s'] / c['after_s']:.1f} |")
    return [*lines, ""]
