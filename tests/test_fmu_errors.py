"""Bad inputs and parameters give a her_cosim exception with the FMU's message; the process
survives."""

from __future__ import annotations

import math

import pytest

from her_cosim import terrain
from her_cosim.errors import FMUError, HerError, ParameterError
from her_cosim.fmu import fmu_path

from conftest import H, drive


def _survives(make_plant):
    """A fresh instance still works after the failure."""
    p = make_plant(instance_name="after")
    assert p.step(H)


@pytest.mark.parametrize("T1, T2", [(math.nan, 0.0), (0.0, math.inf), (-math.inf, 0.0)])
def test_non_finite_torque_is_an_error(make_plant, T1, T2):
    p = make_plant()
    with pytest.raises(FMUError) as exc:
        p.set_torques(T1, T2)
        p.step(H)
    assert exc.value.log, "the FMU should log why"
    assert "T1" in str(exc.value) or "T2" in str(exc.value)
    _survives(make_plant)


@pytest.mark.parametrize("h", [0.0, -1e-3, math.nan])
def test_non_positive_step_is_an_error(make_plant, h):
    p = make_plant()
    with pytest.raises(FMUError) as exc:
        p.step(h)
    assert exc.value.log
    _survives(make_plant)


@pytest.mark.parametrize("name, value",
                         [("m", -1.0), ("r", 0.0), ("I", 0.0), ("K", -5.0), ("mu", math.nan),
                                         ("solver.max_step", 0.0), ("terrain.dx", 0.0)])
def test_invalid_parameter_is_an_error_naming_it(make_plant, name, value):
    with pytest.raises(FMUError) as exc:
        make_plant({name: value})
    assert name in str(exc.value)
    _survives(make_plant)


def test_unknown_parameter_or_bad_type_is_a_value_error(make_plant):
    with pytest.raises(ParameterError, match="nonsense"):
        make_plant({"nonsense": 1.0})
    with pytest.raises(ValueError, match="'m'"):
        make_plant({"m": "heavy"})
    with pytest.raises(ValueError, match="terrain.kind"):
        make_plant({"terrain.kind": 1.5})
    with pytest.raises(ValueError, match="ideal_grip"):
        make_plant({"ideal_grip": 2})
    with pytest.raises(ValueError, match="'x'"):
        make_plant({"x": 1.0})  # an output is not a parameter


def test_string_values_are_converted(make_plant):
    p = make_plant({"m": "130", "ideal_grip": "true", "terrain.kind": "1"})
    assert p.get("m") == 130.0 and p.get("ideal_grip") is True and p.get("terrain.kind") == 1


def test_missing_terrain_file_is_an_error_naming_it(make_plant, tmp_path):
    missing = tmp_path / "nowhere.csv"
    with pytest.raises(FMUError) as exc:
        make_plant({"terrain.kind": 3, "terrain.file": str(missing)})
    assert "nowhere.csv" in str(exc.value)
    _survives(make_plant)


def _table(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("case", ["non_uniform", "nan", "too_short", "not_numbers", "decreasing"])
def test_malformed_terrain_table_is_an_error(make_plant, tmp_path, case):
    x, y = terrain.rough_profile(x_min=-5.0, x_max=5.0, dx=0.01)
    rows = [f"{a!r},{b!r}" for a, b in zip(x.tolist(), y.tolist())]
    if case == "non_uniform":
        rows[500] = f"{x[500] + 0.003!r},{y[500]!r}"
    elif case == "nan":
        rows[300] = f"{x[300]!r},nan"
    elif case == "too_short":
        rows = rows[:2]
    elif case == "not_numbers":
        rows[10] = "abc,def"
    elif case == "decreasing":
        rows = rows[::-1]
    path = _table(tmp_path, f"{case}.csv", "x,y\n" + "\n".join(rows) + "\n")
    with pytest.raises(FMUError) as exc:
        make_plant({"terrain.kind": 3, "terrain.file": path})
    msg = str(exc.value)
    assert f"{case}.csv" in msg or (case == "too_short" and "too short" in msg), msg
    _survives(make_plant)


def test_valid_table_in_tmp_path_loads(make_plant, tmp_path):
    x, y = terrain.rough_profile(x_min=-5.0, x_max=5.0, dx=0.01)
    path = terrain.write_table(tmp_path / "ok.csv", x, y)
    p = make_plant({"terrain.kind": 3, "terrain.file": str(path)})
    assert len(drive(p, 0.05)) == 50


def test_her_fmu_env_var_naming_no_file_is_an_error(monkeypatch, tmp_path):
    monkeypatch.setenv("HER_FMU", str(tmp_path / "none.fmu"))
    with pytest.raises(HerError, match="none.fmu"):
        fmu_path()
