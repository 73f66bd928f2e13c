"""Master options: coupling (Gauss-Seidel / Jacobi), controller period (multirate), actuation delay.

The applied torques follow ``u_k = z_max(k - d, 0)``, ``z_k`` the last controller command (the
controller is called every n-th step), ``d = delay + (1 if jacobi)`` (her_cosim.master's docstring).
The checks replay the recorded measurements through a fresh controller: the controller's inputs do
not depend on the torques, so the row of step k holds exactly the values it read at t_k (the
Gauss-Seidel replay reproduces the run's torques bit for bit).
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from controllers.drtc import DRTC
from her_cosim.cli import main
from her_cosim.errors import HerError, ScenarioError
from her_cosim.master import run
from her_cosim.plant import Plant
from her_cosim.scenarios import get_scenario, load_toml
from her_cosim.simulate import make_controller, simulate

from reference_runs import paper_data

#: sha256 of ``RunResult.data.tobytes()`` of today's default runs (recorded before the master
#: options and the speed work). A change here means a run's results changed: this must never happen
#: silently.
PINNED = {
    ("rough", "drtc", 1): "8437da853fc3d96f0261602ccca33e3ab64ed0c9405338bc309d12a3dd22f9a0",
    ("rough", "tvc", 1): "912103578fbc7505ad432749aee78a78bb5b804ca99ecac6794f07fa800d8f2a",
    ("steep", "drtc", 7): "f91856401811ce8d4adcc906cd8bcc3d7603331106fe37f506ec0d6b169df840",
}

SHORT = get_scenario("rough").with_overrides(t_end=1.5)


def _digest(res) -> str:
    # The columns the hashes were pinned with: the extended plant's outputs came later.
    return hashlib.sha256(paper_data(res).tobytes()).hexdigest()


def _replayed(res, name: str, Vd: float) -> np.ndarray:
    """The torque T1 a fresh controller commands from each recorded row's measurements (the last
    row, the final state without a command, is left out)."""
    ctrl = make_controller(name, Vd)
    data = res.data[:-1]
    return np.array(
        [ctrl(float(row["time"]), {n: float(row[n]) for n in ctrl.inputs}).T1 for row in data]
    )


@pytest.mark.parametrize("key", sorted(PINNED))
def test_default_run_is_bit_identical_to_the_pinned_hash(her_fmu, key):
    scenario, controller, every = key
    res = simulate(get_scenario(scenario), controller, output_every=every)
    assert res.end_reason == "t_end"
    assert _digest(res) == PINNED[key]


def test_explicit_gauss_seidel_options_are_the_default(her_fmu):
    a = simulate(SHORT, "drtc")
    b = simulate(
        SHORT.with_overrides(coupling="gauss-seidel", controller_period=SHORT.h, delay=0), "drtc"
    )
    assert _digest(a) == _digest(b)


def test_gauss_seidel_applies_the_command_of_the_same_step(her_fmu):
    res = simulate(SHORT, "drtc")
    assert np.array_equal(res["T1"][:-1], _replayed(res, "drtc", SHORT.Vd))


@pytest.mark.parametrize("controller", ["drtc", "tvc"])
def test_jacobi_is_gauss_seidel_with_one_step_of_delay(her_fmu, controller):
    jac = simulate(SHORT.with_overrides(coupling="jacobi"), controller)
    gs1 = simulate(SHORT.with_overrides(delay=1), controller)
    assert jac.data.tobytes() == gs1.data.tobytes()  # every column, bit for bit
    # and the relation itself: u_k = C(y_k-1), u_0 = C(y_0)
    cmds = _replayed(jac, controller, SHORT.Vd)
    T1 = jac["T1"][:-1]
    assert T1[0] == cmds[0] and np.array_equal(T1[1:], cmds[:-1])
    # the delay is felt: the loop differs from Gauss-Seidel (one sample of delay is felt)
    gs = simulate(SHORT, controller)
    assert np.max(np.abs(jac["V_L"] - gs["V_L"])) > 1e-6


def test_jacobi_plus_delay_and_period_compose(her_fmu):
    s = SHORT.with_overrides(controller_period=0.004)
    a = simulate(s.with_overrides(coupling="jacobi", delay=2), "drtc")
    b = simulate(s.with_overrides(delay=3), "drtc")
    assert a.data.tobytes() == b.data.tobytes()


def test_delay_shifts_the_commands_and_the_first_one_fills_the_line(her_fmu):
    d = 3
    res = simulate(SHORT.with_overrides(delay=d), "drtc")
    cmds = _replayed(res, "drtc", SHORT.Vd)
    T1 = res["T1"][:-1]
    assert np.all(T1[:d] == cmds[0])
    assert np.array_equal(T1[d:], cmds[:-d])
    # each row's diagnostics belong to the command applied in it: T1 = r F1 row by row
    assert np.array_equal(
        res["T1"][:-1], make_controller("drtc", 0.5).model.r * res["ctrl.F1"][:-1]
    )


def test_controller_period_holds_the_command(her_fmu):
    """TVC on the 0.2 slope, controller every 5 ms: the torque changes only at t = 5j ms, to TVC's
    command from the measurement at that instant, and is held for the 5 steps in between."""
    n = 5
    s = get_scenario("flat").with_overrides(t_end=0.5, controller_period=n * 1e-3)
    res = simulate(s, "tvc")
    T1 = res["T1"][:-1]
    cmds = _replayed(res, "tvc", s.Vd)
    k = np.arange(len(T1))
    assert np.array_equal(T1, cmds[(k // n) * n])
    changes = np.nonzero(np.diff(T1))[0] + 1
    assert len(changes) > 50 and np.all(changes % n == 0)
    # at rest on the slope (alpha about atan 0.2) TVC commands r m/2 (Kp Vd + g sin alpha): the
    # first block holds it
    m = make_controller("tvc", s.Vd).model
    alpha = float(res["alpha"][0])
    assert alpha == pytest.approx(math.atan(0.2), abs=0.01)
    assert T1[0] == pytest.approx(
        m.r * 0.5 * m.m * (m.Kp * s.Vd + m.g * math.sin(alpha)), rel=1e-12
    )
    assert np.all(T1[:n] == T1[0])


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"coupling": "seidel"}, "coupling must be one of gauss-seidel, jacobi"),
        ({"delay": -1}, "delay must be a whole number"),
        ({"delay": 1.5}, "delay must be a whole number"),
        ({"delay": True}, "delay must be a whole number"),
        ({"controller_period": 0.0025}, "not a multiple of the master step"),
        ({"controller_period": 0.0}, "controller_period must be a positive"),
        ({"controller_period": math.nan}, "controller_period must be a positive"),
        ({"controller_period": "5ms"}, "controller_period must be a positive"),
    ],
)
def test_bad_master_options_are_one_clear_error(her_fmu, kw, match):
    with Plant(SHORT.fmu_parameters(), fmu=her_fmu) as plant:
        with pytest.raises(HerError, match=match):
            run(plant, make_controller("drtc", 0.5), 0.01, 1e-3, **kw)
    with pytest.raises(ScenarioError, match=match):
        SHORT.with_overrides(**kw)


def test_toml_options_equal_the_api(her_fmu, tmp_path):
    path = tmp_path / "opts.toml"
    path.write_text(
        'base = "rough"\nt_end = 0.3\ncoupling = "jacobi"\ncontroller_period = 0.003\ndelay = 2\n'
    )
    s = load_toml(path)
    assert (s.coupling, s.controller_period, s.delay) == ("jacobi", 0.003, 2)
    ref = simulate(
        get_scenario("rough").with_overrides(
            t_end=0.3, coupling="jacobi", controller_period=0.003, delay=2
        ),
        "drtc",
    )
    assert _digest(simulate(s, "drtc")) == _digest(ref)
    path.write_text('base = "rough"\ncontroller_period = 0.0015\n')
    with pytest.raises(ScenarioError, match="opts.*not a multiple"):
        load_toml(path)


def test_cli_options(her_fmu, tmp_path, capsys):
    out = tmp_path / "j.csv"
    assert (
        main(
            [
                "run",
                "rough",
                "--set",
                "t_end=0.3",
                "--coupling",
                "jacobi",
                "--delay",
                "1",
                "--controller-period",
                "0.002",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    ref = simulate(
        get_scenario("rough").with_overrides(t_end=0.3, delay=2, controller_period=0.002), "drtc"
    )
    ref.to_csv(tmp_path / "ref.csv")
    assert out.read_bytes() == (tmp_path / "ref.csv").read_bytes()
    capsys.readouterr()
    assert main(["run", "rough", "--controller-period", "0.0025"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a multiple of the master step" in err


class _Proxy:
    """Any object: forwards attributes, so the master takes its generic path (dicts, Command)."""

    def __init__(self, inner):
        self.inner = inner

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def __call__(self, t, meas):
        return self.inner(t, meas)


@pytest.mark.parametrize(
    "opts", [{}, {"coupling": "jacobi", "controller_period": 0.003, "delay": 1}]
)
def test_generic_path_equals_the_hot_path(her_fmu, opts):
    """A plain plant object and a plain controller (outputs() dictionaries, Command objects) give
    the bytes of the hot path (Plant.values_reader/stepper, ControllerBase.solve)."""
    s = SHORT.with_overrides(**opts)
    ref = simulate(s, "drtc")
    with Plant(s.fmu_parameters(), fmu=her_fmu) as plant:
        res = run(
            _Proxy(plant), _Proxy(make_controller("drtc", s.Vd)), s.t_end, s.h, **s.master_options
        )
    assert res.data.tobytes() == ref.data.tobytes()


class _FailingDRTC(DRTC):
    """DRTC whose law raises, or commands a non-finite torque, from a given time on."""

    def __init__(self, vd, how, at):
        super().__init__(vd)
        self.how, self.at = how, at

    def solve(self, t, values):
        T1, T2, diag = super().solve(t, values)
        if t >= self.at:
            if self.how == "raise":
                raise ZeroDivisionError("model inverse failed")
            T1 = math.nan if self.how == "nan" else T1
            T2 = -math.inf if self.how == "inf" else T2
        return T1, T2, diag


@pytest.mark.parametrize(
    "case", ["t_end", "end_of_terrain", "raise", "nan", "inf", "no_diag", "no_keep"]
)
def test_common_case_loop_equals_the_general_loop(her_fmu, case):
    """The loop of the common case (controller and row every step, no delay, no pacer or progress)
    and the general loop (taken here because of the progress callback) give the same rows, end
    reason and step count, also when the plant or the controller ends the run."""
    s = get_scenario("flat")
    params = s.fmu_parameters()
    kw = {"diagnostics": case != "no_diag", "keep": case != "no_keep", "chunk_rows": 97}
    if case == "end_of_terrain":
        params["terrain.x_max"] = 1.5
    results = []
    for progress in (None, lambda t: None):
        ctrl = (
            _FailingDRTC(s.Vd, case, 0.3) if case in ("raise", "nan", "inf") else DRTC(s.Vd)
        )
        with Plant(params, fmu=her_fmu) as plant:
            results.append(run(plant, ctrl, 1.0, s.h, progress=progress, **kw))
    hot, general = results
    assert (hot.end_reason, hot.steps) == (general.end_reason, general.steps)
    assert hot.data.dtype == general.data.dtype and hot.data.tobytes() == general.data.tobytes()
    expected = {"end_of_terrain": ("end_of_terrain", 781), "raise": ("controller_error", 300),
                "nan": ("controller_error", 300), "inf": ("controller_error", 300)}
    reason, steps = expected.get(case, ("t_end", 1000))
    assert hot.end_reason.startswith(reason) and hot.steps == steps
    assert len(hot.data) == (1 if case == "no_keep" else steps + 1)


@pytest.mark.parametrize("fmi", [2, 3])
def test_stepper_with_names_reads_what_values_reader_reads(her_fmu, fmi):
    """Plant.stepper(names): after each step taken, the values values_reader(names) would read (the
    same FMI calls); None once the step is not taken (end of the terrain)."""
    from her_cosim.fmu import fmu_path

    s = get_scenario("flat")
    params = {**s.fmu_parameters(), "terrain.x_max": 1.5}
    with Plant(params, fmu=her_fmu if fmi == 2 else fmu_path(fmi=3)) as plant:
        names = DRTC.inputs
        read, step_read = plant.values_reader(names), plant.stepper(names)
        steps = 0
        while (values := step_read(60.0, 60.0, s.h)) is not None:
            steps += 1
            assert values == read() and values[-1] in (0, 1) and values[0] > 0.0
        assert plant.end_reason == "end_of_terrain" and 100 < steps < 2000
