"""Friction varying along the terrain: the optional ``mu`` column of a terrain table
(docs/signals.md)."""

from __future__ import annotations

import numpy as np
import pytest

from her_cosim import terrain
from her_cosim.errors import FMUError

from conftest import H, drive

#: Level ground from -3 m to 12 m; the robot starts at x0 = 0 (wheels at -0.7 m and +0.7 m).
X = -3.0 + np.arange(3001) * 0.005
PATCH = (1.0, 2.0)  # slippery stretch, m
F_EACH = 150.0  # N per wheel: |F|/N ~ 0.26, below mu = 0.5, above the patch's 0.1


def _table(tmp_path, name, mu=None):
    return str(terrain.write_table(tmp_path / name, X, np.zeros_like(X), mu))


def test_constant_mu_column_equals_the_scalar_parameter(tmp_path, make_plant):
    plain = make_plant({"terrain.kind": 3, "terrain.file": _table(tmp_path, "plain.csv"),
                        "mu": 0.2})
    col = make_plant({"terrain.kind": 3,
                      "terrain.file": _table(tmp_path, "mu.csv", np.full_like(X, 0.2)),
                      "mu": 0.9})  # the scalar is ignored where the table has the column
    a = drive(plain, 0.5, T1=0.3 * 200.0, T2=0.3 * 200.0)
    b = drive(col, 0.5, T1=0.3 * 200.0, T2=0.3 * 200.0)
    assert a.shape == b.shape and len(a) == int(round(0.5 / H))
    np.testing.assert_array_equal(a, b)
    # 200 N > 0.2 N: the comparison exercised the friction clip
    assert plain.outputs()["wheel1.slip"] == 1.0


def test_slippery_patch_slips_only_where_the_contact_is_on_it(tmp_path, make_plant):
    mu = terrain.friction_patches(X, 0.5, [(PATCH[0], PATCH[1], 0.1)])
    plant = make_plant({"terrain.kind": 3, "terrain.file": _table(tmp_path, "patch.csv", mu),
                        "mu": 0.5})
    names = plant.output_names
    rows = drive(plant, 2.5, T1=F_EACH * 0.3, T2=F_EACH * 0.3)
    col = {n: rows[:, k] for k, n in enumerate(names)}
    for i in (1, 2):
        x = col[f"wheel{i}.x"]  # on level ground the contact abscissa is the wheel centre's
        slip = col[f"wheel{i}.slip"] > 0.5
        off = (x < PATCH[0] - 0.01) | (x > PATCH[1] + 0.01)
        on = (x > PATCH[0] + 0.01) & (x < PATCH[1] - 0.01)
        assert on.sum() > 50, f"wheel {i} must drive onto the patch"
        assert not slip[off].any(), f"wheel {i} slips off the patch"
        assert slip[on].all(), f"wheel {i} grips on the patch"
        np.testing.assert_allclose(np.abs(col[f"wheel{i}.F"][on]), 0.1 * col[f"wheel{i}.N"][on],
                                   rtol=1e-9)


@pytest.mark.parametrize("bad, needle", [
    ("x,y,mu\n0,0,0.5\n0.005,0,0\n", "line 3: mu must be finite and > 0"),
    ("x,y,mu\n0,0,0.5\n0.005,0,-1\n", "line 3: mu must be finite and > 0"),
    ("x,y,mu\n0,0,0.5\n0.005,0,nan\n", "line 3: mu must be finite and > 0"),
    ("x,y,mu\n0,0,0.5\n0.005,0\n", "line 3: has 2 columns but line 2 has 3"),
], ids=["zero", "negative", "nan", "missing"])
def test_bad_mu_column_is_an_error_naming_the_line(tmp_path, make_plant, bad, needle):
    path = tmp_path / "bad.csv"
    path.write_text(bad)
    with pytest.raises(FMUError) as exc:
        make_plant({"terrain.kind": 3, "terrain.file": str(path)})
    assert needle in str(exc.value) and "bad.csv" in str(exc.value)


def test_write_table_with_mu_round_trips(tmp_path):
    mu = terrain.friction_patches(X, 0.6, [(0.0, 1.0, 0.2), (0.5, 0.7, 0.3)])
    assert mu[np.searchsorted(X, 0.6)] == 0.3 and mu[np.searchsorted(X, 0.2)] == 0.2
    assert mu[0] == 0.6
    path = terrain.write_table(tmp_path / "t.csv", X, np.zeros_like(X), mu)
    assert path.read_text().splitlines()[0] == "x,y,mu"
    np.testing.assert_array_equal(terrain.read_friction(path), mu)
    np.testing.assert_array_equal(terrain.read_table(path)[0], X)
    assert terrain.read_friction(terrain.write_table(tmp_path / "p.csv", X,
                                                     np.zeros_like(X))) is None
    with pytest.raises(ValueError, match="finite and > 0"):
        terrain.write_table(tmp_path / "z.csv", X, np.zeros_like(X), np.zeros_like(X))


def test_equilibrium_found_on_every_study_terrain(tmp_path, make_plant):
    """Regression: Newton from the old start diverged into the air (residual -g) on 82 of seeds
    0-199."""
    for seed in (3, 4, 8, 199):  # among the seeds that failed
        x, y = terrain.rough_profile(seed, x_min=-3.0, x_max=4.0)
        plant = make_plant({"terrain.kind": 3,
                            "terrain.file": str(
                                terrain.write_table(tmp_path / f"s{seed}.csv", x, y))})
        o = plant.outputs()
        assert o["wheel1.contact"] == 1.0 and o["wheel2.contact"] == 1.0
        assert abs(o["wheel1.Fs"] + o["wheel2.Fs"]) > 0.5 * 120 * 9.8
