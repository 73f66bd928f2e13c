"""The CAN bus: her.dbc round trip, ranges, bus load, and two-process bench <-> ECU runs on
127.0.0.1."""

from __future__ import annotations

import math
import os
import signal
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("cantools")

from her_cosim.bus import BusError, CanCodec, run_bus  # noqa: E402
from her_cosim.bus.codec import SENSOR_SIGNALS  # noqa: E402
from her_cosim.bus.load import bus_load, classic_bits, fd_bits  # noqa: E402
from her_cosim.master import run  # noqa: E402
from her_cosim.plant import Plant  # noqa: E402
from her_cosim.scenarios import get_scenario  # noqa: E402
from her_cosim.simulate import make_controller  # noqa: E402

CODEC = CanCodec()
REAL = [n for n in SENSOR_SIGNALS if not n.endswith(".contact")]


def _in_range(name: str):
    s = CODEC.signal(name)
    return st.floats(s.minimum, s.maximum, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(values=st.fixed_dictionaries({n: _in_range(n) for n in REAL}), c1=st.booleans(),
       c2=st.booleans(),
       counter=st.integers(0, 10_000))
def test_sensor_round_trip_within_half_a_step(values, c1, c2, counter):
    meas = dict(values, **{"wheel1.contact": float(c1), "wheel2.contact": float(c2)})
    data = CODEC.encode_sensors(meas, counter)
    assert len(data) == 20
    back, k = CODEC.decode_sensors(data)
    assert k == counter % 256
    for n in REAL:
        scale = CODEC.signal(n).scale
        # Rounded to the nearest step: half a step, plus the double rounding of value / scale.
        assert abs(back[n] - meas[n]) <= scale / 2 * (1 + 1e-9), n
    assert back["wheel1.contact"] == float(c1) and back["wheel2.contact"] == float(c2)


@settings(max_examples=200, deadline=None)
@given(T1=_in_range("T1"), T2=_in_range("T2"), echo=st.integers(0, 255), alive=st.integers(0, 999),
       status=st.integers(0, 2))
def test_torque_round_trip(T1, T2, echo, alive, status):
    cmd = CODEC.decode_torque(CODEC.encode_torque(T1, T2, echo, alive, status))
    assert abs(cmd.T1 - T1) <= 0.005 * (1 + 1e-9) and abs(cmd.T2 - T2) <= 0.005 * (1 + 1e-9)
    assert (cmd.echo, cmd.alive, cmd.status) == (echo, alive % 256, status)


def test_ranges_cover_the_builtin_scenarios():
    # Largest magnitudes seen over every built-in scenario with DRTC and TVC (rough_fast, steep):
    # the DBC ranges hold them with room to spare (docs/hil.md, "Signal scaling").
    seen = {"V_L": 5.67, "alpha": 0.673, "omega": 2.24, "wheel1.xi": 0.0194, "wheel1.xi_dot": 1.81,
            "wheel1.gamma": 0.684, "T1": 193.7}
    for name, peak in seen.items():
        s = CODEC.signal(name)
        assert -s.minimum > 1.5 * peak and s.maximum > 1.5 * peak, name


def test_out_of_range_signal_is_one_clear_line():
    meas = {n: 0.0 for n in SENSOR_SIGNALS}
    meas["V_L"] = 20.0
    with pytest.raises(BusError) as exc:
        CODEC.encode_sensors(meas, 0)
    msg = str(exc.value)
    assert "\n" not in msg and "V_L" in msg and "16.3835" in msg
    with pytest.raises(BusError, match="T2"):
        CODEC.encode_torque(0.0, -400.0, 0, 0, 0)
    meas["V_L"] = math.nan
    with pytest.raises(BusError, match="V_L is nan"):
        CODEC.encode_sensors(meas, 0)


def test_bus_load_pinned_to_the_frame_formulas():
    # Classic CAN, 8 bytes: 47 + 64 = 111 bits, worst-case stuffing floor(97 / 4) = 24 more.
    assert classic_bits(8, stuffing=False) == 111 and classic_bits(8) == 135
    # CAN FD, 20 bytes: nominal 17 + 12 + 4 stuff; data 1 + 4 + 160 + 4 + 21 + 1 + 7 fixed + 41
    # stuff.
    assert fd_bits(20) == (33, 239) and fd_bits(8) == (33, 114)
    assert bus_load([8, 8, 8, 8], 1e-3, 500e3) == pytest.approx(4 * 135 / 500)
    assert bus_load([20, 8], 1e-3, 500e3, 2e6, fd=True) == pytest.approx(
        (66 + 239 / 2 + 66 + 114 / 2) / 1000)
    with pytest.raises(ValueError):
        fd_bits(10)


def _master(scenario, t_end, delay=0):
    ctrl = make_controller(scenario.controller, scenario.Vd, scenario.control)
    with Plant(scenario.fmu_parameters()) as plant:
        return run(plant, ctrl, t_end, scenario.h, delay=delay)


def _same(a, b, names=("x", "V_L", "alpha", "wheel1.N", "wheel2.N", "T1", "T2")):
    for n in names:
        np.testing.assert_array_equal(a[n], b[n], err_msg=n)


@pytest.mark.parametrize("latency, ecu", [(0, "drtc"), (2, "drtc"), (1, "drtc-native")])
def test_float_bus_equals_master_delay_bit_for_bit(latency, ecu):
    """Two processes exchanging unquantised frames reproduce `run --delay N` (Python DRTC) exactly;
    so does
    the native DRTC (HERControl.fmu) in the ECU process, whose torques equal the Python class's bit
    for bit."""
    sc = get_scenario("flat")
    t0 = time.monotonic()
    br = run_bus(sc, ecu, latency=latency, signals="float", t_end=2.0)
    assert time.monotonic() - t0 < 60
    assert br.result.end_reason == "t_end" and br.result.steps == 2000
    _same(br.result, _master(sc, 2.0, delay=latency))
    s = br.stats.summary()
    assert s["latency_samples"] == {"min": latency, "mean": float(latency), "max": latency}
    assert s["frames"]["Bench_Sensors"] == {"sent": 2000, "lost": 0, "received": 2000}


def test_can_bus_with_frame_loss_holds_then_zeroes():
    """2 s on rough over the CAN bus, 1 period of latency, 20 % frame loss, zero after 3 silent
    periods."""
    sc = get_scenario("rough")
    t0 = time.monotonic()
    br = run_bus(sc, latency=1, loss=0.2, signals="can", seed=3, timeout=3, t_end=2.0)
    assert time.monotonic() - t0 < 60
    res, s = br.result, br.stats.summary()
    assert res.end_reason == "t_end" and res.steps == 2000
    fs, ft = s["frames"]["Bench_Sensors"], s["frames"]["ECU_Torque"]
    # The two processes' counts agree; about 20 % lost each way (400 +- 4 sigma = 72).
    assert fs["sent"] == 2000 and fs["received"] == fs["sent"] - fs["lost"]
    assert ft["sent"] == 2000 and ft["received"] == ft["sent"] - ft["lost"]
    assert abs(fs["lost"] - 400) < 72 and abs(ft["lost"] - 400) < 72
    # Fresh frames arrive after exactly 1 period; held ones are older.
    assert s["latency_samples"]["min"] == 1 and s["latency_samples"]["max"] > 1
    assert s["ecu_status"]["hold"] > 0 and s["ecu_status"]["timeout"] > 0
    # The drive: a period without a frame holds the last torque; 3 in a row give zero torque.
    rx = res["ctrl.rx"][:-1]
    T1 = res["T1"][:-1]
    silent = 0
    for k in range(1, len(rx)):
        silent = 0 if rx[k] else silent + 1
        if 0 < silent < 3:
            assert T1[k] == T1[k - 1]
        elif silent >= 3:
            assert T1[k] == 0.0
    # DRTC still drives the robot forward despite the losses.
    assert res["x"][-1] > 0.3


def test_dead_ecu_process_is_one_clear_line():
    def kill_soon(proc):
        os.kill(proc.pid, signal.SIGKILL)

    with pytest.raises(BusError) as exc:
        run_bus(get_scenario("flat"), t_end=2.0, on_start=kill_soon)
    msg = str(exc.value)
    assert "\n" not in msg and "ECU process" in msg and "killed by signal 9" in msg


def test_ecu_that_fails_reports_its_error():
    sc = get_scenario("flat").with_overrides(control={"bogus": 1.0})
    with pytest.raises(BusError,
                       match=r"ECU process .* exited with status 2 .*ECU: error: bad controller "
                             r"option"):
        run_bus(sc, t_end=0.5)


def test_bad_bus_options():
    with pytest.raises(BusError, match="latency"):
        run_bus(get_scenario("flat"), latency=-1)
    with pytest.raises(BusError, match="frame loss"):
        run_bus(get_scenario("flat"), loss=1.0)
    with pytest.raises(BusError, match="encoding"):
        run_bus(get_scenario("flat"), signals="lin")


def test_cli_hil_bus_json(capsys):
    import json

    from her_cosim.cli import main

    # The default ECU controller is the native DRTC (HERControl.fmu in the ECU process).
    assert main(["hil", "flat", "--bus", "can", "--latency", "1", "--loss", "0.05", "--set",
                 "t_end=0.5",
                 "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["end_reason"] == "t_end" and m["steps"] == 500
    bus = m["bus"]
    assert bus["controller"] == "drtc-native"
    assert bus["latency"] == 1 and bus["loss"] == 0.05 and bus["signals"] == "can"
    assert bus["frames"]["Bench_Sensors"]["sent"] == 500 and bus["latency_samples"]["min"] == 1


def test_cli_hil_bus_bad_arguments(capsys):
    from her_cosim.cli import main

    for argv in (["hil", "flat", "--bus", "can", "--latency", "-1"],
                 ["hil", "flat", "--bus", "can", "--loss", "1"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "error" in err
    assert main(["hil", "flat", "--bus", "can", "--realtime"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--realtime" in err
