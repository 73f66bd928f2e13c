"""The FMI 3.0 plant FMU (build/fmu/fmi3/HER.fmu) against the FMI 2.0 one: validation, the closed
loop on every scenario bit for bit, fmpy's CS and ME (CVODE) runs, FMU-state round trips across
instances, and the directional/adjoint derivatives against central differences of
fmi3GetContinuousStateDerivatives.

Both FMUs are built from the same plant sources, variables table and standard-neutral glue: only the
C API
differs, so every result is expected to be identical to the bit (compared with array_equal)."""

from __future__ import annotations

import ctypes
import zipfile
from xml.etree import ElementTree

import fmpy
import numpy as np
import pytest
from fmpy.fmi3 import FMU3Model, fmi3LogMessageCallback
from fmpy.validation import validate_fmu

from her_cosim.errors import FMUError
from her_cosim.fmu import fmu_path, unpack
from her_cosim.linearize import INPUTS, STATES, simulate_me
from her_cosim.plant import Plant
from her_cosim.scenarios import BUILTIN, get_scenario
from her_cosim.simulate import simulate


@pytest.fixture(scope="session")
def her_fmu3():
    """``build/fmu/fmi3/HER.fmu`` (or ``$HER_FMU3``)."""
    return fmu_path(fmi=3)


def test_fmi3_fmu_validates_and_declares_both_interfaces(her_fmu3):
    assert validate_fmu(str(her_fmu3)) == []
    md = fmpy.read_model_description(str(her_fmu3))
    assert md.fmiVersion == "3.0"
    assert md.coSimulation.modelIdentifier == md.modelExchange.modelIdentifier == "HER"
    # fmpy 0.3 reads FMI 2.0's providesDirectionalDerivative for both standards: read the XML itself
    with zipfile.ZipFile(her_fmu3) as z:
        root = ElementTree.fromstring(z.read("modelDescription.xml"))
    me, cs = root.find("ModelExchange"), root.find("CoSimulation")
    assert (
        me.get("providesDirectionalDerivatives") == me.get("providesAdjointDerivatives") == "true"
    )
    assert cs.get("canGetAndSetFMUState") == cs.get("canSerializeFMUState") == "true"
    types = {v.name: v.type for v in md.modelVariables}
    assert types["terrain.kind"] == "Int32" and types["flipped"] == "Boolean"
    assert types["terrain.file"] == "String" and types["m"] == "Float64"
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["m"] == "kg" and units["T1"] == "N.m" and units["time"] == "s"
    assert [v.causality for v in md.modelVariables].count("independent") == 1
    assert [d.variable.name for d in md.derivatives] == [f"der({s})" for s in STATES]
    assert [d.variable.derivative.name for d in md.derivatives] == list(STATES)


def test_the_two_fmus_have_the_same_variables(her_fmu, her_fmu3):
    v2 = [
        (v.name, v.valueReference, v.causality, v.unit)
        for v in fmpy.read_model_description(str(her_fmu)).modelVariables
    ]
    v3 = [
        (v.name, v.valueReference, v.causality, v.unit)
        for v in fmpy.read_model_description(str(her_fmu3)).modelVariables
        if v.causality != "independent"
    ]
    assert v2 == v3


CASES = [(s, "drtc") for s in BUILTIN] + [("rough", "tvc"), ("steep", "tvc")]


@pytest.mark.parametrize("scenario, controller", CASES, ids=[f"{s}-{c}" for s, c in CASES])
def test_closed_loop_is_bit_identical_on_fmi2_and_fmi3(her_fmu, her_fmu3, scenario, controller):
    sc = get_scenario(scenario)
    a = simulate(sc, controller, fmu=her_fmu)
    b = simulate(sc, controller, fmu=her_fmu3)
    assert a.end_reason == b.end_reason
    assert a.names == b.names
    for name in a.names:
        assert np.array_equal(a[name], b[name], equal_nan=True), (
            f"{scenario}/{controller}: {name} differs"
        )


# the end of the terrain at x = 4 m; a wheelie (ideal grip, 1500 N.m rear torque) flips in 0.3 s
STOPS = {
    "end_of_terrain": ({"terrain.x_max": 4.0}, (60.0, 60.0), (1.0, 0.0)),
    "flipped": ({"terrain.slope": 0.8, "ideal_grip": True, "Fsat1": 5000.0, "Fsat2": 5000.0},
                (1500.0, 0.0), (0.0, 1.0)),
}


@pytest.mark.parametrize("reason", list(STOPS))
def test_discard_ends_the_run_with_the_same_latched_flags(her_fmu, her_fmu3, reason):
    params, torques, flags = STOPS[reason]
    ends = []
    for fmu in (her_fmu, her_fmu3):
        with Plant(params, fmu=fmu) as p:
            p.set_torques(*torques)
            assert not p.run(10.0)
            o = p.outputs()
            ends.append((p.time, p.end_reason, p.terminated, o["end_of_terrain"], o["flipped"],
                         o["x"], o["alpha"]))
    assert ends[0] == ends[1]
    assert ends[1][1:5] == (reason, True, *flags)


def test_fmu_state_round_trip_across_instances(her_fmu3):
    params = {"terrain.kind": 3, "terrain.file": "rough_seed6.csv"}
    with (
        Plant(params, fmu=her_fmu3, instance_name="A") as a,
        Plant(params, fmu=her_fmu3, instance_name="B") as b,
    ):
        a.set_torques(35.0, 30.0)
        assert a.run(1.0)
        data = a.serialize()
        saved = a.get_state()
        assert a.run(1.5)
        ref = a.outputs()
        b.deserialize(data)  # B replays A's state
        b.set_torques(35.0, 30.0)
        assert b.run(1.5)
        assert b.outputs() == ref
        a.set_state(saved)  # A goes back in time
        assert a.run(1.5)
        assert a.outputs() == ref
        a.free_state(saved)


def test_fmi2_state_is_refused_by_the_fmi3_fmu(her_fmu, her_fmu3):
    with Plant({}, fmu=her_fmu) as p2, Plant({}, fmu=her_fmu3) as p3:
        p2.set_torques(10.0, 10.0)
        assert p2.run(0.1)
        with pytest.raises(FMUError, match="another HER FMU"):
            p3.deserialize(p2.serialize())


def test_fmpy_cosimulation_is_identical_and_me_cvode_matches(her_fmu, her_fmu3):
    kw = dict(
        stop_time=2.0,
        output_interval=0.01,
        start_values={"T1": 25.0, "T2": 20.0, "terrain.slope": 0.1},
        output=["x", "vx", "alpha", "wheel1.N"],
    )
    cs2 = fmpy.simulate_fmu(str(her_fmu), fmi_type="CoSimulation", **kw)
    cs3 = fmpy.simulate_fmu(str(her_fmu3), fmi_type="CoSimulation", **kw)
    assert np.array_equal(cs2, cs3)
    me2 = fmpy.simulate_fmu(str(her_fmu), fmi_type="ModelExchange", solver="CVode", **kw)
    me3 = fmpy.simulate_fmu(str(her_fmu3), fmi_type="ModelExchange", solver="CVode", **kw)
    # fmpy drives the two ME faces with the same CVODE settings and the same event logic: equal to
    # the bit
    assert np.array_equal(me2, me3)
    # ME (CVODE, fmpy's default rtol 1e-4 here) against CS (RK4, 1 ms): measured 2e-6 m in x on this
    # slope
    assert np.max(np.abs(me3["x"] - cs3["x"])) < 2e-4


def test_me_cvode_run_of_the_closed_loop_torques_matches_cosimulation(her_fmu3):
    # as test_model_exchange for FMI 2.0: the torques of a CS run replayed in an ME run (CVODE, rtol
    # 1e-8)
    sc = get_scenario("flat").with_overrides(t_end=3.0, h=0.01)
    res = simulate(sc, "drtc", fmu=her_fmu3)
    ok = np.isfinite(res["T1"])  # the last row has no command yet
    me = simulate_me(
        sc.fmu_parameters(),
        res["time"][ok],
        res["T1"][ok],
        res["T2"][ok],
        ["V_L", "x", "alpha"],
        3.0,
        fmu=her_fmu3,
    )
    rows = [np.flatnonzero(np.isclose(me["time"], t, rtol=0, atol=1e-9))[-1] for t in res["time"]]
    for name, tol in {"V_L": 5e-3, "x": 1e-3, "alpha": 1e-3}.items():  # test_model_exchange.TOL
        assert np.max(np.abs(me[name][rows] - res[name])) <= tol
    assert res["x"][-1] > 0.3


class _ME3:
    """A raw FMI 3.0 Model Exchange instance (fmpy's FMU3Model) at a chosen point."""

    def __init__(self, fmu, params):
        u = unpack(fmu)
        md = u.model_description
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.messages = []
        self.fmu = FMU3Model(
            guid=md.guid, unzipDirectory=str(u.directory), modelIdentifier="HER", instanceName="me3"
        )
        self._log = fmi3LogMessageCallback(
            lambda env, st, cat, msg: self.messages.append(msg.decode())
        )
        f = self.f = self.fmu._functions
        self.c = f["fmi3InstantiateModelExchange"](
            b"me3",
            md.guid.encode(),
            (str(u.directory / "resources") + "/").encode(),
            False,
            False,
            None,
            self._log,
        )
        assert self.c
        for name, value in params.items():
            vr = (ctypes.c_uint * 1)(self.vr[name])
            if isinstance(value, str):
                assert (
                    f["fmi3SetString"](self.c, vr, 1, (ctypes.c_char_p * 1)(value.encode()), 1) == 0
                )
            elif isinstance(value, int):
                assert f["fmi3SetInt32"](self.c, vr, 1, (ctypes.c_int32 * 1)(value), 1) == 0
            else:
                assert f["fmi3SetFloat64"](self.c, vr, 1, (ctypes.c_double * 1)(value), 1) == 0
        assert f["fmi3EnterInitializationMode"](self.c, False, 0.0, 0.0, False, 0.0) == 0
        assert f["fmi3ExitInitializationMode"](self.c) == 0
        assert f["fmi3EnterContinuousTimeMode"](self.c) == 0
        x = (ctypes.c_double * 6)()
        assert f["fmi3GetContinuousStates"](self.c, x, 6) == 0
        self.q0 = np.array(x[:])

    def set_point(self, p):
        assert self.f["fmi3SetContinuousStates"](self.c, (ctypes.c_double * 6)(*p[:6]), 6) == 0
        vr = (ctypes.c_uint * 2)(self.vr["T1"], self.vr["T2"])
        assert self.f["fmi3SetFloat64"](self.c, vr, 2, (ctypes.c_double * 2)(*p[6:]), 2) == 0

    def derivatives(self):
        dx = (ctypes.c_double * 6)()
        assert self.f["fmi3GetContinuousStateDerivatives"](self.c, dx, 6) == 0
        return np.array(dx[:])

    def product(self, fn, unknowns, knowns, seed):
        uvr = (ctypes.c_uint * len(unknowns))(*[self.vr[n] for n in unknowns])
        kvr = (ctypes.c_uint * len(knowns))(*[self.vr[n] for n in knowns])
        n_out = len(knowns) if fn == "fmi3GetAdjointDerivative" else len(unknowns)
        out = (ctypes.c_double * n_out)()
        assert (
            self.f[fn](
                self.c,
                uvr,
                len(unknowns),
                kvr,
                len(knowns),
                (ctypes.c_double * len(seed))(*seed),
                len(seed),
                out,
                n_out,
            )
            == 0
        ), self.messages
        return np.array(out[:])

    def close(self):
        self.f["fmi3FreeInstance"](self.c)
        self.fmu.freeLibrary()


@pytest.mark.parametrize(
    "params, q_shift, u",
    [
        ({"terrain.slope": 0.2}, (0.0, -0.004, 0.01, 0.9, 0.18, 0.05), (40.0, 30.0)),
        (
            {"terrain.kind": 3, "terrain.file": "rough_seed6.csv", "x0": 1.0},
            (0.3, 0.0, -0.02, 0.5, 0.1, -0.2),
            (20.0, 45.0),
        ),
    ],
    ids=["slope", "rough"],
)
def test_directional_and_adjoint_derivatives_match_central_differences(
    her_fmu3, params, q_shift, u
):
    me = _ME3(her_fmu3, params)
    try:
        p0 = np.concatenate([me.q0 + np.array(q_shift), u])
        me.set_point(p0)
        ders, knowns = [f"der({s})" for s in STATES], [*STATES, *INPUTS]
        J = np.column_stack(
            [
                me.product("fmi3GetDirectionalDerivative", ders, knowns, np.eye(8)[j])
                for j in range(8)
            ]
        )
        Ja = np.vstack(
            [me.product("fmi3GetAdjointDerivative", ders, knowns, np.eye(6)[i]) for i in range(6)]
        )
        # both are built from the same central-difference columns: the same numbers
        assert np.array_equal(J, Ja)
        seed = np.linspace(-1.0, 1.0, 8)
        np.testing.assert_allclose(
            me.product("fmi3GetDirectionalDerivative", ders, knowns, seed),
            J @ seed,
            rtol=1e-12,
            atol=1e-9 * np.max(np.abs(J)),
        )
        fd = np.empty_like(J)
        for j in range(8):
            step = 1e-5 * max(1.0, abs(p0[j]))
            plus, minus = p0.copy(), p0.copy()
            plus[j] += step
            minus[j] -= step
            me.set_point(plus)
            fp = me.derivatives()
            me.set_point(minus)
            fd[:, j] = (fp - me.derivatives()) / (2 * step)
    finally:
        me.close()
    # tolerances of test_model_exchange (FMI 2.0): the FMU's step is 1e-6 max(1, |p|), this one's
    # 1e-5
    scale = np.max(np.abs(fd), axis=0, keepdims=True)
    np.testing.assert_allclose(J, fd, rtol=1e-4, atol=1e-5 * float(np.max(scale)))
    assert np.array_equal(J[:3, 3:6], np.eye(3))  # der(x) = vx, der(y) = vy, der(alpha) = omega
