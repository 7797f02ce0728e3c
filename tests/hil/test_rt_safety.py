"""Loop pacing, histogram and the command conditioning chain against hand-derived values."""
import math
import random

import numpy as np
import pytest

from cfmmr.hil.rt import Histogram, LoopMetrics, ManualClock, Pacer
from cfmmr.hil.safety import Conditioner


def test_histogram_percentiles_bracket_numpy():
    rng = random.Random(1)
    xs = [rng.lognormvariate(math.log(1e-4), 1.0) for _ in range(20000)]
    h = Histogram()
    for x in xs:
        h.add(x)
    width = 10 ** (1 / Histogram.PER_DECADE)      # bucket ratio, ~6 %
    for p in (50, 90, 99, 99.9):
        exact = float(np.percentile(xs, p))
        assert exact / width <= h.percentile(p) <= exact * width, p
    assert h.max == max(xs) and h.count == len(xs)
    assert h.summary()["mean"] == pytest.approx(sum(xs) / len(xs))


def test_histogram_edges():
    h = Histogram()
    assert math.isnan(h.percentile(50))
    h.add(0.0)
    h.add(1e3)                           # above the top bucket: clamped, max exact
    assert h.percentile(100) == 1e3 and h.percentile(50) <= 1e-7


def test_pacer_absolute_deadlines_never_accumulate():
    clock = ManualClock(5.0)
    m = LoopMetrics()
    p = Pacer(0.01, clock, m, max_catch_up=1)
    p.start()
    for k in range(1000):
        wake = p.wait()
        assert wake == pytest.approx(5.0 + k * 0.01, abs=1e-12)
        p.end_cycle(wake)
    assert m.overruns == 0 and m.cycles == 1000


def test_pacer_single_overrun_catches_up_once(  ):
    """F2: one 25 ms cycle is counted; the next cycle runs at once; t_k stays k h."""
    clock = ManualClock()
    m = LoopMetrics()
    p = Pacer(0.01, clock, m, max_catch_up=1)
    p.start()
    wake = p.wait()
    clock.advance(0.025)
    assert p.end_cycle(wake)                      # its own compute exceeded h
    wake = p.wait()                               # runs immediately, 15 ms late
    assert wake == pytest.approx(0.025) and p.lag == pytest.approx(0.015)
    assert not p.end_cycle(wake)                  # ended after 0.02: a deadline miss, not a compute overrun
    assert (m.overruns, m.compute_overruns, m.max_overrun_streak, m.rebases) == (2, 1, 1, 1)
    wake = p.wait()                               # re-based: the next cycle is due now, not in a burst
    assert wake == pytest.approx(0.025)
    clock.advance(0.001)
    assert not p.end_cycle(wake)
    assert p.wait() == pytest.approx(0.035)


def test_pacer_sustained_overload_builds_a_streak():
    clock = ManualClock()
    m = LoopMetrics()
    p = Pacer(0.01, clock, m, max_catch_up=1)
    p.start()
    for _ in range(3):
        wake = p.wait()
        clock.advance(0.012)
        p.end_cycle(wake)
    assert m.overrun_streak == 3 and m.compute_overruns == 3


def test_conditioner_clamp_slew_and_nonfinite():
    c = Conditioner(limit=1.0, slew=20.0, h=0.01)      # 0.2 N.m per cycle
    assert [c.condition(5.0, True) for _ in range(6)] == pytest.approx([0.2, 0.4, 0.6, 0.8, 1.0, 1.0])
    assert c.saturated and c.applied == pytest.approx(1.0)
    assert c.condition(0.9, True) == pytest.approx(0.9) and not c.saturated
    assert c.condition(-5.0, True) == pytest.approx(0.7)
    assert c.condition(math.nan, True) == 0.0 and c.nonfinite
    assert c.condition(1.0, False) == 0.0 and c.applied == 0.0   # enable gate: immediate zero
    c.scale = 0.5                                                # ramp-in after a re-arm
    assert [c.condition(1.0, True) for _ in range(4)] == pytest.approx([0.2, 0.4, 0.5, 0.5])
    with pytest.raises(ValueError, match="positive"):
        Conditioner(0.0, 1.0, 0.01)


def test_restore_rt_puts_the_thread_back():
    """After a run the thread's policy and CPUs are what they were (applied or refused),
    so processes started afterwards (a second run, a benchmark's load) do not inherit
    SCHED_FIFO."""
    import os
    from cfmmr.hil.rt import apply_rt_settings, restore_rt
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, os.sched_getaffinity(0))
    s = apply_rt_settings(10, (0,), "freeze_and_disable")
    restore_rt(s)
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, os.sched_getaffinity(0)) == before


def test_effective_rt_reports_what_the_kernel_applied():
    """effective_rt reads back the policy, the CPUs and the locked memory: as asked
    when the settings were granted, unchanged when refused (EPERM without rtprio)."""
    import os
    from cfmmr.hil.rt import apply_rt_settings, effective_rt, restore_rt
    before = effective_rt()
    assert before["policy"] in ("SCHED_OTHER", "SCHED_BATCH", "SCHED_IDLE", "SCHED_FIFO", "SCHED_RR")
    assert before["cpus"] == sorted(os.sched_getaffinity(0))
    cpu = before["cpus"][-1]
    s = apply_rt_settings(10, (cpu,), "default")
    try:
        now = effective_rt()
        if s.sched_fifo == "SCHED_FIFO 10":
            assert (now["policy"], now["priority"]) == ("SCHED_FIFO", 10)
        else:
            assert (now["policy"], now["priority"]) == (before["policy"], before["priority"])
        assert now["cpus"] == ([cpu] if s.affinity.startswith("cpus") else before["cpus"])
        if s.mlockall == "ok":
            assert now["locked_kb"] > 0       # the interpreter's own pages at least
    finally:
        restore_rt(s)
    assert effective_rt()["cpus"] == before["cpus"]
