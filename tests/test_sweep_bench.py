"""The bench's sweep section: rows compared point by point, and a report that gives the native
sweep's ratio against both Python references (the baseline revision and today's)."""

from __future__ import annotations

import pytest

from her_cosim.sweep.bench import compare_rows, render, targets


def _row(controller: str, x_end: float, success: bool = True, **kw) -> dict:
    return {"run_id": "00000", "key": "k", "controller": controller, "wall_s": 0.1,
            "x_end": x_end, "success": success, "end_reason": "t_end", **kw}


def test_compare_rows_by_point():
    a = [_row("drtc", 4.0), _row("tvc", 2.0)]
    assert compare_rows(a, [_row("drtc-native", 4.0), _row("tvc-native", 2.0)]) == {
        "points": 2, "equal_flags": True, "max_rel_diff": 0.0, "other_differences": []}
    c = compare_rows(a, [_row("drtc", 4.0, N_min=1.0), _row("tvc", 2.5, success=False)],
                     suffix="")
    assert c["max_rel_diff"] == pytest.approx(0.2) and c["equal_flags"] is False
    assert c["other_differences"] == ["N_min"]  # a column one side lacks
    with pytest.raises(ValueError, match="drtc beside drtc-native"):
        compare_rows(a[:1], [_row("drtc-native", 4.0)], suffix="")


def _side(runs: int, wall: float, cpu: float) -> dict:
    return {"runs": runs, "errors": 0, "wall_s": wall, "runs_per_s": runs / wall, "cpu_s": cpu,
            "runs_per_cpu_s": runs / cpu}


def test_report_gives_both_ratios_and_both_targets():
    s = {"terrains": 20, "spec": "studies/rough_terrains.toml", "when": "now", "repeat": 3,
         "load_avg_start": (1.0, 1.0, 1.0), "load_avg_end": (1.5, 1.0, 1.0),
         "baseline_rev": "6c8b0a4", "baseline": _side(120, 60.0, 55.0),
         "python": _side(120, 12.0, 11.0), "native": _side(120, 4.0, 2.75),
         "ratio_wall_baseline": 15.0, "ratio_cpu_baseline": 20.0, "ratio_wall": 3.0,
         "ratio_cpu": 4.0, "points": 120, "equal_flags": True, "max_rel_diff": 0.0,
         "other_differences": [],
         "baseline_vs_python": {"points": 120, "equal_flags": True, "max_rel_diff": 0.0,
                                "other_differences": []}}
    text = "\n".join(render(s))
    assert "| drtc, tvc (Python, baseline `6c8b0a4`) | 120 | 60.0 | 2.00 | 55.0 | 2.18 |" in text
    assert "| drtc-native, tvc-native (her-hil) | 120 | 4.0 | 30.00 | 2.8 | 43.64 |" in text
    assert "baseline's Python controllers: **15.0× runs per second (wall), 20.0×" in text
    assert "today's Python controllers: **3.0× wall, 4.0× per CPU second**" in text
    rows = targets(s)
    assert [r["met"] for r in rows] == [True, False]
    assert "`6c8b0a4`" in rows[0]["target"] and "today's" in rows[1]["target"]
    # The loop's share: 760,000 steps at 2.5 µs of CPU each are 1.9 s of the native side's 2.75 s.
    s["native"]["steps"] = 760_000
    loop = {"rough/drtc": {"rec_cpu_per_step_us": 2.4}, "rough/tvc": {"rec_cpu_per_step_us": 2.6}}
    text = "\n".join(render(s, loop))
    assert "her-hil's loop is about 1.9 s (760000 steps at 2.50 µs" in text
    assert "would reach 5.8× today's Python and 28.9× the baseline per CPU second" in text
    # An older results.json (no baseline side) still renders, with today's ratio only.
    old = {k: v for k, v in s.items() if "baseline" not in k}
    assert "today's Python controllers" in "\n".join(render(old))
    assert len(targets(old)) == 1
