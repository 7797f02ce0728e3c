"""One gateway loop cycle with pacing, lag/overrun policy and metrics (docs/hil-can.md 8.2):
wait for W_k -> poll (RX, health) -> step (FMUs or a scripted source; they set
the torques and call ``gateway.write()``) -> metrics -> overrun check.
With ``[realtime] prepoll_us`` > 0 (real clock only) the loop also wakes that long
before W_k and drains RX then (``Gateway.prepoll``): the frames that arrived by then
are decoded before the deadline, the poll at W_k decodes only the rest and evaluates
health over all of them (the step still sees every frame
received before W_k; its time is the ``prepoll_s`` histogram, not the cycle's compute).
Shared by ``cfmmr hil``, the benchmark and the tests, so all three exercise the
same policy: lateness > ``lag_fault_s`` or ``max_consecutive_overruns``
overruns in a row is a class A fault (SAFE_STOP).
"""
from __future__ import annotations

from typing import Callable

from .gateway import Gateway
from .rt import LoopMetrics, Pacer
from .safety import FaultClass, Mode


class CycleRunner:
    def __init__(self, gateway: Gateway, step: Callable[[], bool] | None = None,
                 advance: Callable[[], None] = lambda: None, metrics: LoopMetrics | None = None):
        """``step()`` runs while ACTIVE or SAFE_STOP; it returns True if it already
        called ``gateway.write()`` (the master does, through the gateway slave)."""
        self.gw = gateway
        self.step = step
        self.advance = advance
        self.metrics = metrics or LoopMetrics()
        rt = gateway.cfg.realtime
        self.rt = rt
        self.pacer = Pacer(gateway.h, gateway.clock, self.metrics, rt.max_catch_up)
        # lockstep (a manual clock) has nothing to poll early: the rig moves between cycles
        self._prepoll = 0.0 if getattr(gateway.clock, "manual", False) else rt.prepoll_us * 1e-6

    def start(self) -> None:
        self.pacer.start()

    def cycle(self) -> None:
        gw, pacer, m = self.gw, self.pacer, self.metrics
        if self._prepoll:
            clock = gw.clock
            early = pacer.deadline() - self._prepoll
            if clock.now() < early:            # a late cycle goes straight to its deadline
                clock.sleep_until(early)
                t0 = clock.now()
                gw.prepoll()
                m.prepoll.add(clock.now() - t0)
        wake = pacer.wait()
        gw.poll()
        if pacer.lag > self.rt.lag_fault_s:
            gw._fault(FaultClass.A, None, f"real-time lag {pacer.lag * 1e3:.1f} ms > {self.rt.lag_fault_s * 1e3:.0f} ms")
        wrote = False
        if self.step is not None and gw.mode in (Mode.ACTIVE, Mode.SAFE_STOP):
            wrote = self.step()
        if not wrote:
            gw.write()
        m.feedback_age.add(gw.max_age)
        if pacer.end_cycle(wake) and m.overrun_streak >= self.rt.max_consecutive_overruns:
            gw._fault(FaultClass.A, None, f"{m.overrun_streak} consecutive overruns")
        self.advance()
