"""Real-time pacing of the fixed-step master (``her-cosim run SCENARIO --realtime``).

:class:`Pacer` holds step k to wall time ``start + k h`` (sleep, then spin) and records each
step's start lateness (jitter) and overruns; the schedule is kept after an overrun, so the
communication points stay on ``t_k = k h``. Soft real time on a PC: see docs/hil.md.
"""

from __future__ import annotations

import math
import time
from array import array
from dataclasses import asdict, dataclass
from typing import Any, Callable

from .names import SPIN_US

__all__ = ["Pacer", "PacingReport"]


@dataclass(frozen=True)
class PacingReport:
    """What a paced run achieved.

    Attributes
    ----------
    steps : int
        Master steps paced (her-hil's ``steps``: 8000 for 8 s at 1 ms); the jitter is over
        their starts and the final communication point's, ``steps + 1`` in all, as her-hil's.
    h_s : float
        Communication step (s).
    spin_us : float
        Spin before each due time (us).
    jitter_p50_us, jitter_p99_us, jitter_max_us : float
        Step-start lateness (actual start - due time), median, 99th percentile and maximum (us).
    overruns : int
        Steps that arrived after their due time (the previous step did not fit in h).
    work_max_us : float
        Longest time from a step's start to the next wait (the master's per-step work), us.
    work_p99_us : float
        Its 99th percentile (us).
    wall_s : float
        Wall time from the first due time to the end of the run (s).
    sim_s : float
        Simulated time covered (s).
    real_time_factor : float
        ``sim_s / wall_s``: 1.0 when the run kept pace.
    """

    steps: int
    h_s: float
    spin_us: float
    jitter_p50_us: float
    jitter_p99_us: float
    jitter_max_us: float
    overruns: int
    work_max_us: float
    work_p99_us: float
    wall_s: float
    sim_s: float
    real_time_factor: float

    def as_dict(self) -> dict[str, Any]:
        """The report as a JSON-friendly dict.

        Returns
        -------
        dict
            Field name -> value (times in the units of the field names).
        """
        return asdict(self)

    def summary(self) -> str:
        """One line for the CLI.

        Returns
        -------
        str
            Step, jitter percentiles, overruns and real-time factor.
        """
        return (f"realtime: h = {self.h_s * 1e3:g} ms, {self.steps} steps, spin "
                f"{self.spin_us:g} us, step-start jitter p50 "
                f"{self.jitter_p50_us:.1f} us, p99 {self.jitter_p99_us:.1f} us, max "
                f"{self.jitter_max_us:.1f} us; "
                f"overruns {self.overruns}; work per step p99 {self.work_p99_us:.1f} us, max "
                f"{self.work_max_us:.1f} us; achieved real-time factor {self.real_time_factor:.4f}")


def _quantile(sorted_values: list[int], q: float) -> float:
    if not sorted_values:
        return math.nan
    return float(sorted_values[min(len(sorted_values) - 1,
                                   int(round(q * (len(sorted_values) - 1))))])


class Pacer:
    """Paces :func:`her_cosim.master.run` to the wall clock (pass it as ``run(...,
    pacer=Pacer())``).

    Parameters
    ----------
    spin_s : float
        Busy-wait the last ``spin_s`` seconds before each due time instead of sleeping (the OS wakes
        a sleeping thread up to a few hundred microseconds late). 0 sleeps only. Default
        :data:`her_cosim.names.SPIN_US`, her-hil's default too.
    clock : callable
        Monotonic clock in integer nanoseconds (tests pass a fake one).
    sleep : callable
        Sleep for a time in seconds.
    """

    def __init__(self, spin_s: float = SPIN_US * 1e-6,
                 clock: Callable[[], int] = time.perf_counter_ns,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if not (spin_s >= 0.0 and math.isfinite(spin_s)):
            raise ValueError(f"spin_s must be >= 0 and finite, not {spin_s!r}")
        self._spin_ns = round(spin_s * 1e9)
        self._clock = clock
        self._sleep = sleep
        self._h_ns = 0
        self._h_s = 0.0
        self._t0 = 0
        self._last_start = 0
        self._end = 0
        self._late = array("q")
        self._work = array("q")
        self._overruns = 0

    def start(self, h: float) -> None:
        """Start the schedule: step 0 is due now.

        Parameters
        ----------
        h : float
            Step (s) between due times.
        """
        self._h_s = float(h)
        self._h_ns = int(round(h * 1e9))
        self._late = array("q")
        self._work = array("q")
        self._overruns = 0
        self._t0 = self._clock()
        self._last_start = self._end = 0

    def wait(self, k: int) -> None:
        """Block until step ``k`` is due, then record its start lateness.

        Parameters
        ----------
        k : int
            Step index (due at start + k h).
        """
        clock = self._clock
        due = self._t0 + k * self._h_ns
        now = clock()
        if k:
            self._work.append(now - self._last_start)
        if now > due:
            self._overruns += 1 if k else 0
        else:
            remaining = due - now
            if remaining > self._spin_ns:
                self._sleep((remaining - self._spin_ns) * 1e-9)
            now = clock()
            while now < due:
                now = clock()
        self._late.append(now - due)
        self._last_start = now

    def stop(self) -> None:
        """End of the run (the time of the last step's end)."""
        self._end = self._clock()
        if len(self._late) > 0:
            self._work.append(self._end - self._last_start)

    def report(self) -> PacingReport:
        """Jitter, overruns and the achieved real-time factor of the last paced run.

        Returns
        -------
        PacingReport
            The statistics (us, counts, ratio).
        """
        late = sorted(self._late)
        work = sorted(self._work)
        steps = max(len(late) - 1, 0)
        wall = max(self._end - self._t0, 1) * 1e-9
        sim = steps * self._h_s
        return PacingReport(
            steps=steps, h_s=self._h_s, spin_us=self._spin_ns / 1e3,
            jitter_p50_us=_quantile(late, 0.5) / 1e3, jitter_p99_us=_quantile(late, 0.99) / 1e3,
            jitter_max_us=(late[-1] / 1e3 if late else math.nan), overruns=self._overruns,
            work_max_us=(work[-1] / 1e3 if work else math.nan), work_p99_us=_quantile(work, 0.99)
            / 1e3,
            wall_s=wall, sim_s=sim, real_time_factor=sim / wall if steps > 0 else math.nan,
        )  # fmt: skip
