"""Pacer bookkeeping with a fake clock: jitter, overruns, real-time factor. No timing is
asserted."""

from __future__ import annotations

import pytest

from her_cosim.realtime import Pacer


class FakeClock:
    def __init__(self) -> None:
        self.now = 1_000_000

    def __call__(self) -> int:
        return self.now

    def sleep(self, s: float) -> None:
        self.now += int(s * 1e9)


def test_pacer_waits_for_each_due_time_and_counts_overruns():
    clock = FakeClock()
    pacer = Pacer(spin_s=0.0, clock=clock, sleep=clock.sleep)
    h = 1e-3
    pacer.start(h)
    work_ns = [200_000, 200_000, 1_500_000, 100_000, 100_000]  # step 2 overruns by 0.5 ms
    for k in range(len(work_ns) + 1):
        pacer.wait(k)
        if k < len(work_ns):
            clock.now += work_ns[k]
    pacer.stop()
    r = pacer.report()
    assert r.steps == 5  # master steps, as her-hil counts them; 6 step starts paced
    assert r.overruns == 1  # step 3 arrived at 3.5 ms, due at 3.0 ms
    assert r.jitter_max_us == pytest.approx(500.0)
    assert r.jitter_p50_us == 0.0
    assert r.work_max_us == pytest.approx(1500.0)
    assert r.sim_s == pytest.approx(5e-3)
    assert r.real_time_factor == pytest.approx(1.0)
    assert "overruns 1" in r.summary()


def test_pacer_rejects_a_negative_spin():
    with pytest.raises(ValueError):
        Pacer(spin_s=-1.0)
