"""``[realtime] prepoll_us``: the early poll before each deadline (hil/loop.py).

- out of [0, period) it is refused with the file, line and key;
- the early poll drains and decodes but does not evaluate health, so a reading that
  jumped (decoded early) still marks the cycle's feedback invalid at the deadline;
- on a real clock every cycle with time before its deadline polls early (the
  ``prepoll_s`` histogram counts them), and the run stays ACTIVE; on the lockstep
  (manual) clock it is off, so lockstep runs are unchanged.
"""
from __future__ import annotations

import can
import pytest

from cfmmr.hil import odrive_codec as oc
from cfmmr.hil.loop import CycleRunner
from cfmmr.hil.safety import Mode

TAU = [0.2, 0.2, -0.2, 0.2]


def test_prepoll_us_of_a_period_or_more_is_refused_with_its_line(make_cfg):
    from cfmmr.hil.config import GatewayConfigError
    from tests.hil.conftest import config_text
    replace = {"spin_us = 200\n": "spin_us = 200\nprepoll_us = 10000\n"}
    line = config_text("odrive", replace).splitlines().index("prepoll_us = 10000") + 1
    with pytest.raises(GatewayConfigError) as info:
        make_cfg("odrive", replace)
    assert f".toml:{line}: realtime.prepoll_us: prepoll_us must be in [0, the period 10000 us), got 10000" \
        in str(info.value)


def test_a_jump_decoded_by_the_early_poll_still_invalidates_the_cycle(harness):
    h = harness("odrive")
    gw = h.gateway
    for _ in range(5):
        h.step(TAU)
    assert gw.valid[0]
    q_turns = gw.profiles[0].state.q / gw.profiles[0]._k_pos
    jumped = oc.ENCODER_STRUCT.pack(q_turns + 50.0, 0.0)      # 50 turns in one period: a reboot's jump
    h.faulty.inject_rx(can.Message(arbitration_id=oc.frame_id(1, oc.ENCODER_ESTIMATES), data=jumped, dlc=8,
                                   is_extended_id=False))
    gw.prepoll()
    assert gw.profiles[0].state.jump          # decoded, not yet evaluated
    gw.poll()
    assert not gw.valid[0] and gw.valid[1]


def test_the_loop_polls_early_on_a_real_clock_and_not_in_lockstep(make_cfg, harness, monkeypatch):
    lock = harness("odrive", {"spin_us = 200\n": "spin_us = 200\nprepoll_us = 2000\n"})
    runner = CycleRunner(lock.gateway, lambda: (lock.gateway.tau_cmd.__setitem__(slice(None), TAU), False)[1],
                         lambda: lock.rig.advance(lock.h))
    runner.start()
    for _ in range(10):
        runner.cycle()
    assert runner.metrics.prepoll.count == 0 and runner.metrics.cycles == 10

    # real time, the monitors widened for a loaded machine (tests/hil/conftest.py); each
    # cycle's time to its deadline as it begins, and whether it polled early
    from tests.hil.conftest import run_wall_clock, wall_clock_replacements
    prepoll = 3e-3
    seen: list[tuple[float, bool]] = []
    cycle = CycleRunner.cycle

    def observed(self):
        before = self.metrics.prepoll.count
        margin = self.pacer.deadline() - self.gw.clock.now()
        cycle(self)
        seen.append((margin, self.metrics.prepoll.count > before))

    monkeypatch.setattr(CycleRunner, "cycle", observed)
    cfg = make_cfg("odrive", {"spin_us = 200\n": "spin_us = 200\nprepoll_us = 3000\n", **wall_clock_replacements()})
    gw, runner = run_wall_clock(cfg, TAU, 30)
    assert gw.mode == Mode.ACTIVE and not gw.faults
    assert len(seen) == 30 and runner.metrics.prepoll.count == sum(polled for _, polled in seen)
    # a cycle that begins more than prepoll_us before its deadline polls early, one that
    # begins later (the first, which starts at its deadline, or one after a long cycle
    # on a loaded machine) goes straight to the deadline; within 0.5 ms of the
    # threshold the clock moved between the two reads, so either is right
    clear = [(margin > prepoll, polled) for margin, polled in seen if abs(margin - prepoll) > 0.5e-3]
    assert all(early == polled for early, polled in clear), seen
    assert sum(early for early, _ in clear) >= 5, seen      # the test saw cycles poll early
