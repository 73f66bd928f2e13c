"""Compare two trajectories written by different builds (x86-64 and aarch64 under qemu), column by
column.

A value that is nan in both files counts as equal (the last row of a run has no command).

    python tools/cross_compare.py REF.csv OTHER.csv [--json OUT.json] [--markdown OUT.md --title T]
    [--max-rel R]

Prints one line per differing column and a summary: the largest difference relative to the column's
largest magnitude, where it is (column, time) and the first step at which any column differs. Exits
1 if that largest relative difference exceeds ``--max-rel`` or the two files differ in shape or
columns.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def compare(ref_path: str, other_path: str) -> dict:
    """Differences of ``other`` from ``ref`` (same header, same rows)."""
    with open(ref_path) as f:
        names = f.readline().strip().split(",")
    with open(other_path) as f:
        other_names = f.readline().strip().split(",")
    if names != other_names:
        raise SystemExit(f"cross_compare: {other_path} has other columns than {ref_path}")
    a = np.loadtxt(ref_path, delimiter=",", skiprows=1, ndmin=2)
    b = np.loadtxt(other_path, delimiter=",", skiprows=1, ndmin=2)
    if a.shape != b.shape:
        raise SystemExit(f"cross_compare: {ref_path} has {a.shape[0]} rows, {other_path} "
                         f"{b.shape[0]}")
    columns = {}
    worst = {"column": None, "time": None, "abs": 0.0, "rel": 0.0}
    first = None
    for j, name in enumerate(names[1:], start=1):
        x, y = a[:, j], b[:, j]
        both_nan = np.isnan(x) & np.isnan(y)  # the final row has no command: nan torques in both
        d = np.where(both_nan, 0.0, np.abs(x - y))
        d[np.isnan(d)] = np.inf  # nan on one side only
        if not d.any():
            continue
        i = int(np.argmax(d))
        scale = max(float(np.nanmax(np.abs(x))) if not np.isnan(x).all() else 0.0, 1e-300)
        rel = float(d[i]) / scale
        k0 = int(np.flatnonzero(d)[0])
        columns[name] = {"max_abs": float(d[i]), "max_rel": rel, "at_time": float(a[i, 0]),
                         "first_time": float(a[k0, 0]), "steps_differing": int(np.count_nonzero(d))}
        if rel > worst["rel"]:
            worst = {"column": name, "time": float(a[i, 0]), "abs": float(d[i]), "rel": rel}
        first = k0 if first is None else min(first, k0)
    return {"rows": int(a.shape[0]), "columns": len(names) - 1, "identical_columns": len(names) - 1
            - len(columns),
            "first_difference_time": None if first is None else float(a[first, 0]),
            "largest": worst,
            "differing": columns}


def append_markdown(r: dict, path: str, title: str, ref: str, other: str) -> None:
    """Append ``## title`` with the summary and the ten largest differing columns to ``path``."""
    w = r["largest"]
    lines = [f"## {title}", "",
             f"`{ref}` against `{other}`: {r['rows']} rows x {r['columns']} output columns, "
             f"{r['identical_columns']} bit-identical."]
    if w["column"] is None:
        lines += ["", "Every value is bit-identical."]
    else:
        lines += [f"Largest difference: {w['abs']:.3g} in `{w['column']}` ({w['rel']:.3g} of the "
                  "column's largest "
                  f"magnitude) at t = {w['time']:g} s; first difference at t = "
                  f"{r['first_difference_time']:g} s.", "",
                  "| column | max abs diff | relative to range | at t (s) | first at t (s) | steps "
                  "differing |",
                  "|---|---|---|---|---|---|"]
        for name, c in sorted(r["differing"].items(), key=lambda kv: -kv[1]["max_rel"])[:10]:
            lines.append(f"| {name} | {c['max_abs']:.3g} | {c['max_rel']:.3g} | {c['at_time']:g} | "
                         f"{c['first_time']:g} | "
                         f"{c['steps_differing']} |")
    with open(path, "a") as f:
        f.write("\n".join(lines) + "\n\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ref")
    ap.add_argument("other")
    ap.add_argument("--json", default=None, help="write the comparison to this JSON file")
    ap.add_argument("--label", default="", help="printed before the summary")
    ap.add_argument("--markdown", default=None,
                    help="append a section with the comparison to this Markdown file")
    ap.add_argument("--title", default="comparison", help="the Markdown section's title")
    ap.add_argument("--section", default="", help="prefix of the title (e.g. the build variant)")
    ap.add_argument("--max-rel", type=float, default=None,
                    help="fail above this relative difference")
    args = ap.parse_args(argv)
    r = compare(args.ref, args.other)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(r, f, indent=1)
    for name, c in sorted(r["differing"].items(), key=lambda kv: -kv[1]["max_rel"])[:10]:
        print(f"  {name}: max |diff| {c['max_abs']:.3g} ({c['max_rel']:.3g} of its range) at t = "
              f"{c['at_time']:g} s, "
              f"first at t = {c['first_time']:g} s, {c['steps_differing']} steps differ")
    w = r["largest"]
    if w["column"] is None:
        print(f"{args.label}{r['rows']} rows x {r['columns']} columns: bit-identical")
    else:
        print(f"{args.label}{r['rows']} rows x {r['columns']} columns: {r['identical_columns']} "
              "bit-identical; "
              f"largest difference {w['abs']:.3g} in {w['column']} ({w['rel']:.3g} of its range) "
              "at t = "
              f"{w['time']:g} s; first difference at t = {r['first_difference_time']:g} s")
    if args.markdown:
        title = f"{args.section}: {args.title}" if args.section else args.title
        append_markdown(r, args.markdown, title, args.ref, args.other)
    if args.max_rel is not None and w["rel"] > args.max_rel:
        print(f"cross_compare: largest relative difference {w['rel']:.3g} exceeds {args.max_rel:g}",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
