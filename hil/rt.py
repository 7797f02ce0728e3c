"""Real-time pacing on the monotonic clock, and allocation-free loop metrics.

docs/hil-can.md 5.5-5.6 and 8.2 step 9: deadlines are absolute, W_k = W_0 + k h
(never accumulated); the wait is a hybrid: ``sleep`` (``clock_nanosleep`` on
CLOCK_MONOTONIC since Python 3.11) until ``spin`` before the deadline, then a
busy wait. A late cycle runs immediately; after ``max_catch_up`` late cycles in
a row the schedule is re-based rather than bursting. Lateness, compute time and
feedback age go into fixed-bucket log histograms (no per-cycle allocation of
containers), reported as p50/p99/max in run.json.
"""
from __future__ import annotations

import gc
import math
import os
import time
from dataclasses import dataclass
from typing import Any


class MonotonicClock:
    """CLOCK_MONOTONIC via ``time.perf_counter`` (1 ns resolution on Linux)."""

    manual = False

    def __init__(self, spin_s: float = 200e-6):
        self.spin_s = spin_s

    def now(self) -> float:
        return time.perf_counter()

    def sleep_until(self, deadline: float) -> None:
        remaining = deadline - time.perf_counter() - self.spin_s
        if remaining > 0:
            time.sleep(remaining)
        while time.perf_counter() < deadline:
            pass


class ManualClock:
    """Lockstep time: only :meth:`advance` (or ``sleep_until``) moves it."""

    manual = True

    def __init__(self, start: float = 0.0):
        self._t = start

    def now(self) -> float:
        return self._t

    def advance(self, dt: float) -> None:
        self._t += dt

    def set(self, t: float) -> None:
        self._t = t

    def sleep_until(self, deadline: float) -> None:
        if deadline > self._t:
            self._t = deadline


class Histogram:
    """Log-bucket histogram from 100 ns to 100 s, 40 buckets per decade
    (relative bucket width 6 %); exact count, sum and max."""

    LO = 1e-7
    PER_DECADE = 40
    DECADES = 9

    def __init__(self) -> None:
        self.n_buckets = self.PER_DECADE * self.DECADES + 2
        self.counts = [0] * self.n_buckets
        self.count = 0
        self.total = 0.0
        self.max = 0.0
        self._scale = self.PER_DECADE / math.log(10.0)
        self._log_lo = math.log(self.LO)

    def add(self, x: float) -> None:
        self.count += 1
        self.total += x
        if x > self.max:
            self.max = x
        if x <= self.LO:
            i = 0
        else:
            i = int((math.log(x) - self._log_lo) * self._scale) + 1
            if i >= self.n_buckets:
                i = self.n_buckets - 1
        self.counts[i] += 1

    def upper_edge(self, i: int) -> float:
        return self.LO * 10.0 ** (i / self.PER_DECADE)

    def percentile(self, p: float) -> float:
        """Upper edge of the bucket holding the p-th percentile, capped at max."""
        if not self.count:
            return float("nan")
        target = p / 100.0 * self.count
        acc = 0
        for i, c in enumerate(self.counts):
            acc += c
            if acc >= target and c:
                return self.max if i == self.n_buckets - 1 else min(self.upper_edge(i), self.max)
        return self.max

    def summary(self) -> dict[str, float]:
        return {"p50": self.percentile(50), "p90": self.percentile(90), "p99": self.percentile(99),
                "p99.9": self.percentile(99.9), "max": self.max,
                "mean": self.total / self.count if self.count else float("nan"), "count": self.count}


class LoopMetrics:
    """Per-cycle timing of the loop (docs/hil-can.md 5.6 'How to measure')."""

    def __init__(self) -> None:
        self.lateness = Histogram()
        self.compute = Histogram()
        self.period = Histogram()
        self.feedback_age = Histogram()
        self.prepoll = Histogram()     # the early poll before the deadline ([realtime] prepoll_us)
        self.cycles = 0
        self.overruns = 0            # cycle ended after the next deadline (docs/hil-can.md 5.6)
        self.compute_overruns = 0    # the cycle's own compute exceeded the period
        self.overrun_streak = 0      # consecutive compute overruns (the F3 policy)
        self.max_overrun_streak = 0
        self.max_lag = 0.0
        self.rebases = 0

    def to_dict(self) -> dict[str, Any]:
        return {"cycles": self.cycles, "overruns": self.overruns,
                "overruns_per_1e4": 1e4 * self.overruns / self.cycles if self.cycles else 0.0,
                "compute_overruns": self.compute_overruns,
                "max_overrun_streak": self.max_overrun_streak, "max_lag_s": self.max_lag,
                "rebases": self.rebases, "wake_lateness_s": self.lateness.summary(),
                "compute_s": self.compute.summary(), "period_s": self.period.summary(),
                "feedback_age_s": self.feedback_age.summary(), "prepoll_s": self.prepoll.summary()}


class Pacer:
    """Absolute-deadline pacing; ``wait()`` returns the wake time of cycle k."""

    def __init__(self, period: float, clock: Any, metrics: LoopMetrics, max_catch_up: int = 1):
        self.period = period
        self.clock = clock
        self.metrics = metrics
        self.max_catch_up = max_catch_up
        self.k = 0
        self.w0 = 0.0
        self._last_wake = None
        self._late_run = 0
        self.lag = 0.0

    def start(self, t0: float | None = None) -> None:
        self.w0 = self.clock.now() if t0 is None else t0
        self.k = 0
        self._last_wake = None

    def deadline(self) -> float:
        return self.w0 + self.k * self.period

    def wait(self) -> float:
        deadline = self.deadline()
        self.clock.sleep_until(deadline)
        wake = self.clock.now()
        lateness = wake - deadline
        m = self.metrics
        m.lateness.add(lateness if lateness > 0 else 0.0)
        if lateness > m.max_lag:
            m.max_lag = lateness
        if self._last_wake is not None:
            m.period.add(wake - self._last_wake)
        self._last_wake = wake
        self.lag = lateness
        return wake

    def end_cycle(self, wake: float) -> bool:
        """Record compute time and deadline misses; True if this cycle's own compute
        exceeded the period (a compute overrun: what the overrun-streak policy counts;
        a catch-up cycle that merely started late is not one)."""
        end = self.clock.now()
        m = self.metrics
        m.cycles += 1
        compute = end - wake
        m.compute.add(compute)
        self.k += 1
        if end > self.deadline():
            m.overruns += 1
            self._late_run += 1
            if self._late_run > self.max_catch_up:
                # More than max_catch_up cycles back to back: re-base the schedule
                # instead of bursting (docs/hil-can.md 5.5); t_k = k h stays contiguous.
                self.w0 = end - self.k * self.period
                m.rebases += 1
                self._late_run = 0
        else:
            self._late_run = 0
        heavy = compute > self.period
        if heavy:
            m.compute_overruns += 1
            m.overrun_streak += 1
            if m.overrun_streak > m.max_overrun_streak:
                m.max_overrun_streak = m.overrun_streak
        else:
            m.overrun_streak = 0
        return heavy


@dataclass
class RtSettings:
    sched_fifo: str = "not requested"
    affinity: str = "not requested"
    gc: str = "default"
    mlockall: str = "not requested"
    # what restore_rt puts back (the calling thread's policy and CPUs before)
    prior_policy: Any = None
    prior_affinity: Any = None


def apply_rt_settings(priority: int = 0, cpus: tuple[int, ...] = (), gc_mode: str = "freeze_and_disable") -> RtSettings:
    """Optional SCHED_FIFO, CPU pinning and GC control for the calling thread;
    each is reported as applied or refused (EPERM is normal without rtprio)."""
    s = RtSettings()
    if priority:
        try:
            prior = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            s.prior_policy = prior
            s.sched_fifo = f"SCHED_FIFO {priority}"
        except (PermissionError, OSError, AttributeError) as exc:
            s.sched_fifo = f"refused: {exc}"
        try:
            import ctypes
            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            s.mlockall = "ok" if libc.mlockall(3) == 0 else f"refused: errno {ctypes.get_errno()}"
        except OSError as exc:
            s.mlockall = f"unavailable: {exc}"
    if cpus:
        try:
            prior_cpus = os.sched_getaffinity(0)
            os.sched_setaffinity(0, set(cpus))
            s.prior_affinity = prior_cpus
            s.affinity = f"cpus {sorted(cpus)}"
        except (PermissionError, OSError, AttributeError) as exc:
            s.affinity = f"refused: {exc}"
    if gc_mode == "freeze_and_disable":
        gc.collect()
        gc.freeze()
        gc.disable()
        s.gc = "frozen+disabled"
    return s


def restore_gc(settings: RtSettings) -> None:
    if settings.gc == "frozen+disabled":
        gc.enable()
        gc.unfreeze()


def restore_rt(settings: RtSettings) -> None:
    """Undo :func:`apply_rt_settings` on the calling thread: GC, scheduling policy, CPUs,
    memory lock; a process that goes on (a benchmark, a test, a second run) and every
    process it starts afterwards (they inherit the policy) is back to what it was."""
    restore_gc(settings)
    if settings.prior_policy is not None:
        policy, param = settings.prior_policy
        try:
            os.sched_setscheduler(0, policy, param)
        except (PermissionError, OSError):
            pass
        settings.prior_policy = None
    if settings.prior_affinity is not None:
        try:
            os.sched_setaffinity(0, settings.prior_affinity)
        except (PermissionError, OSError):
            pass
        settings.prior_affinity = None
    if settings.mlockall == "ok":
        try:
            import ctypes
            ctypes.CDLL("libc.so.6", use_errno=True).munlockall()
        except OSError:
            pass


def effective_rt() -> dict[str, Any]:
    """What the kernel reports for the calling thread now (not what was asked for):
    scheduling policy and priority, the CPUs it may run on, and the locked memory
    (``VmLck`` of /proc/self/status, kB; 0 when mlockall did not take effect)."""
    out: dict[str, Any] = {}
    try:
        policy = os.sched_getscheduler(0)
        names = {getattr(os, n): n for n in ("SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", "SCHED_BATCH", "SCHED_IDLE")
                 if hasattr(os, n)}
        out["policy"] = names.get(policy, str(policy))
        out["priority"] = os.sched_getparam(0).sched_priority
    except (OSError, AttributeError):
        out["policy"] = "unknown"
    try:
        out["cpus"] = sorted(os.sched_getaffinity(0))
    except (OSError, AttributeError):
        out["cpus"] = None
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmLck:"):
                    out["locked_kb"] = int(line.split()[1])
    except OSError:
        pass
    return out
