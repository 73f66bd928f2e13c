"""Results streamed to disk in chunks while the run goes (``run(..., out=..., keep=...)``,
``run --out``): the same bytes as the in-memory result written at the end, and memory that does not
grow with the run."""

from __future__ import annotations

import hashlib
import json
import tracemalloc

import numpy as np
import pytest

from her_cosim.cli import main
from her_cosim.errors import HerError
from her_cosim.master import RunResult, run
from her_cosim.plant import Plant
from her_cosim.scenarios import get_scenario
from her_cosim.simulate import make_controller, simulate

ROUGH = get_scenario("rough").with_overrides(t_end=1.5)


def _sha(data: np.ndarray) -> str:
    return hashlib.sha256(data.tobytes()).hexdigest()


@pytest.mark.parametrize("chunk", [1, 97, 4096])
def test_streamed_csv_equals_the_in_memory_csv_byte_for_byte(her_fmu, tmp_path, chunk):
    ref = simulate(ROUGH, "drtc")
    ref.to_csv(tmp_path / "ref.csv")
    with Plant(ROUGH.fmu_parameters(), fmu=her_fmu) as plant:
        res = run(
            plant,
            make_controller("drtc", ROUGH.Vd),
            ROUGH.t_end,
            ROUGH.h,
            out=tmp_path / "s.csv",
            chunk_rows=chunk,
        )
    assert (tmp_path / "s.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
    assert _sha(res.data) == _sha(ref.data)  # streaming leaves the in-memory result as it was


def test_unkept_run_streams_the_same_rows_and_keeps_only_the_last(her_fmu, tmp_path):
    """keep=False, a run that ends early (end of a short terrain), every 7th point recorded."""
    s = get_scenario("flat").with_overrides(plant={"terrain.x_max": 1.5}, t_end=5.0)
    ref = simulate(s, "tvc", output_every=7)
    assert ref.end_reason == "end_of_terrain"
    ref.to_csv(tmp_path / "ref.csv")
    res = simulate(s, "tvc", output_every=7, out=tmp_path / "s.csv", keep=False)
    assert (tmp_path / "s.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
    assert res.end_reason == ref.end_reason and res.steps == ref.steps
    assert len(res.data) == 1 and res.data.tobytes() == ref.data[-1:].tobytes()


def test_controller_fault_while_streaming_keeps_the_rows_so_far(her_fmu, tmp_path):
    class Fails:
        inputs, diag_names = ("V_L",), ("a",)

        def __init__(self):
            self.k = 0

        def __call__(self, t, meas):
            self.k += 1
            if self.k > 300:
                raise RuntimeError("boom")
            return type("C", (), {"T1": 50.0, "T2": 50.0, "diag": {"a": meas["V_L"]}})()

    with Plant(ROUGH.fmu_parameters(), fmu=her_fmu) as plant:
        res = run(plant, Fails(), 1.0, 1e-3, out=tmp_path / "s.csv", chunk_rows=64)
    assert res.end_reason == "controller_error: RuntimeError: boom" and len(res.data) == 301
    res.to_csv(tmp_path / "ref.csv")
    assert (tmp_path / "s.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()


def test_parquet_holds_the_same_values(her_fmu, tmp_path):
    ref = simulate(ROUGH, "tvc")
    res = simulate(ROUGH, "tvc", out=tmp_path / "s.parquet", keep=False)
    back = RunResult.from_parquet(tmp_path / "s.parquet")
    assert back.names == ref.names and back.data.tobytes() == ref.data.tobytes()
    assert res.data.tobytes() == ref.data[-1:].tobytes()


def test_memory_is_flat_in_the_run_length_without_keep(her_fmu):
    """Peak Python allocations of a 0.5 s and a 2 s run: flat with keep=False (one chunk of rows),
    about 4x with the rows kept (so the measure sees rows)."""

    def peak(t_end: float, keep: bool) -> int:
        with Plant(ROUGH.fmu_parameters(), fmu=her_fmu) as plant:
            ctrl = make_controller("drtc", ROUGH.Vd)
            tracemalloc.start()
            run(plant, ctrl, t_end, 1e-3, keep=keep, chunk_rows=128)
            _, top = tracemalloc.get_traced_memory()
            tracemalloc.stop()
        return top

    peak(0.1, False)  # one-off allocations (imports, caches) out of the comparison
    short, long_ = peak(0.5, False), peak(2.0, False)
    kept_short, kept_long = peak(0.5, True), peak(2.0, True)
    assert kept_long > 3.0 * kept_short, (kept_short, kept_long)
    # Measured: streaming grows ~7 kB from 0.5 to 2 s (152 -> 159 kB), keeping the rows ~760 kB.
    # Allocations of other threads (tracemalloc sees them all) made a 1.2x ratio bound flaky under
    # load; bound the streaming growth by a tenth of the rows' growth instead (~10x the measured).
    assert long_ - short < 0.1 * (kept_long - kept_short), (short, long_, kept_short, kept_long)


def test_diagnostics_off_drops_only_the_ctrl_columns(her_fmu):
    full = simulate(ROUGH, "drtc")
    bare = simulate(ROUGH, "drtc", diagnostics=False)
    assert bare.names == tuple(n for n in full.names if not n.startswith("ctrl."))
    for n in bare.names:
        assert bare[n].tobytes() == full[n].tobytes(), n


def test_unwritable_out_is_one_error_before_the_run(her_fmu, tmp_path):
    with Plant(ROUGH.fmu_parameters(), fmu=her_fmu) as plant:
        with pytest.raises(HerError, match="cannot write results to"):
            run(plant, make_controller("drtc", 0.5), 0.1, 1e-3, out=tmp_path / "missing" / "s.csv")
        assert plant.time == 0.0
    with pytest.raises(HerError, match="chunk_rows must be a positive integer"):
        with Plant(ROUGH.fmu_parameters(), fmu=her_fmu) as plant:
            run(plant, make_controller("drtc", 0.5), 0.1, 1e-3, chunk_rows=0)


def test_cli_streams_and_no_keep_prints_the_end(her_fmu, tmp_path, capsys):
    ref = simulate(ROUGH, "drtc")
    ref.to_csv(tmp_path / "ref.csv")
    argv = ["run", "rough", "--set", "t_end=1.5", "--out", str(tmp_path / "s.csv")]
    assert main(argv) == 0
    assert (tmp_path / "s.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
    capsys.readouterr()
    assert main([*argv, "--no-keep", "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["end_reason"] == "t_end" and m["steps"] == 1500 and m["x_end"] == float(ref["x"][-1])
    assert (tmp_path / "s.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
