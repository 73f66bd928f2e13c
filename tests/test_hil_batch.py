"""``her-hil --batch`` as sweeps use it: the plant instance kept across runs with the same plant
configuration, a recorded subset of the plant's outputs (``record``), no per-step timing, and bad
keys reported as one line while the batch goes on."""

from __future__ import annotations

import numpy as np
import pytest

from her_cosim.errors import HerError
from her_cosim.metrics import SIGNALS, metrics
from her_cosim.native import run_hil
from her_cosim.native.batch import HilBatch
from her_cosim.scenarios import BUILTIN, Terrain
from her_cosim.terrain import rough_profile, write_table

#: 0.8 s on the paper's rough terrain: every step has contact, traction and suspension motion.
ROUGH = BUILTIN["rough"].with_overrides(t_end=0.8)
#: A slope that ends at x = 1.5 m: the plant discards the step that reaches it.
SHORT = BUILTIN["flat"].with_overrides(t_end=3.0, Vd=1.0, plant={"terrain.x_max": 1.5})


@pytest.fixture
def hil_batch():
    b = HilBatch()
    yield b
    b.close()


def _table(res) -> np.ndarray:
    return res.result.data.view(np.float64).reshape(len(res.result.data), -1)


def test_restored_plant_gives_a_fresh_plants_results(hil_batch):
    """A run with the plant configuration of a recent run (the same terrain and plant
    parameters; law, speed and controller model may differ) makes her-hil restore that plant's
    FMU state taken after its initialization instead of instantiating it (the terrain and the
    static equilibrium are not rebuilt). Each table equals, bit for bit, the one of a her-hil
    process that instantiates everything afresh (``run_hil``); that includes restores after a run
    the plant ended with a discard (no successful last step), and a return to a configuration
    after another one ran."""
    runs = [(SHORT, "drtc-native"), (SHORT.with_overrides(Vd=0.8), "tvc-native"),
            (ROUGH, "drtc-native"), (SHORT, "drtc-native"), (ROUGH, "tvc-native"),
            (ROUGH.with_overrides(plant={"mu": 0.4}), "drtc-native")]
    got = [hil_batch.run(s, c, diag=True) for s, c in runs]
    assert [g.report["plant"] for g in got] == ["instantiated", "restored", "instantiated",
                                                "restored", "restored", "instantiated"]
    assert got[0].report["end_reason"] == "end_of_terrain"
    for (s, c), g in zip(runs, got):
        fresh = run_hil(s, c)
        assert fresh.report["plant"] == "instantiated"
        assert g.result.names == fresh.result.names
        assert np.array_equal(_table(g), _table(fresh), equal_nan=True)
        assert g.report["end_reason"] == fresh.report["end_reason"]


def test_a_terrain_table_rewritten_under_its_name_is_read_again(hil_batch, tmp_path):
    """The plant's configuration includes the version (inode, size, time) of a file it names: the
    same ``terrain.file`` with other contents gets a new instance, not the kept one."""
    table = tmp_path / "terrain.csv"
    scen = ROUGH.with_overrides(terrain=Terrain(kind="table", file=str(table)))
    write_table(table, *rough_profile(1, 0.2))
    a = hil_batch.run(scen, "drtc-native")
    write_table(table, *rough_profile(2, 0.2))  # atomic replace: a new file under the old name
    b = hil_batch.run(scen, "drtc-native")
    assert [a.report["plant"], b.report["plant"]] == ["instantiated", "instantiated"]
    fresh = run_hil(scen, "drtc-native")
    assert np.array_equal(b.result["x"], fresh.result["x"])
    assert not np.array_equal(a.result["wheel1.y"], b.result["wheel1.y"])
    assert hil_batch.run(scen, "tvc-native").report["plant"] == "restored"


def test_recorded_subset_gives_the_full_records_metrics(hil_batch):
    """``record=SIGNALS`` (what :func:`her_cosim.metrics.metrics` reads) keeps those columns
    bit-identical to a full record and gives the same metrics; ``timing=False`` leaves the loop
    untimed per step."""
    full = hil_batch.run(ROUGH, "drtc-native")
    part = hil_batch.run(ROUGH, "drtc-native", record=SIGNALS, timing=False)
    assert part.result.names == tuple(n for n in full.result.names if n in SIGNALS + ("T2",))
    for name in part.result.names:
        assert np.array_equal(part.result[name], full.result[name], equal_nan=True), name
    strip = ("wall_s",)  # the loop's own time
    assert {k: v for k, v in part.metrics.items() if k not in strip} == \
        {k: v for k, v in full.metrics.items() if k not in strip}
    assert metrics(part.result, ROUGH.Vd)["V_end"] == full.metrics["V_end"]
    assert part.report["timing"]["exec_p50_us"] is None
    assert full.report["timing"]["exec_p50_us"] > 0


def test_bad_record_name_is_one_line_and_the_batch_goes_on(hil_batch):
    first = hil_batch.run(ROUGH, "tvc-native", record=SIGNALS)
    with pytest.raises(HerError) as err:
        hil_batch.run(ROUGH, "tvc-native", record=["V_L", "wheel3.N"])
    msg = str(err.value)
    assert msg == ("her-hil: error: record: the plant has no output 'wheel3.N' (time, T1 and T2 "
                   "are always recorded)")
    # The failed run freed the plant it took from the cache; the next run instantiates one again.
    again = hil_batch.run(ROUGH, "tvc-native", record=SIGNALS)
    assert again.report["plant"] == "instantiated"
    assert np.array_equal(_table(first), _table(again), equal_nan=True)


def test_record_refuses_an_input(hil_batch):
    with pytest.raises(HerError, match=r"^her-hil: error: record: the plant has no output "
                                       r"'mu' "):
        hil_batch.run(ROUGH, "drtc-native", record=["mu"])
