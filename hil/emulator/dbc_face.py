"""Emulated devices for the generic DBC profile: a torque-controlled axis and the
strain-gauge board of hil/dbc/cfmmr_strain.dbc (with a 4-bit alive counter)."""
from __future__ import annotations

import math
from typing import Any, Sequence

import can

from ..config import load_dbc
from .core import DriveCore, DriveParams, motor_turns, wheel_torque
from .odrive_face import _next


class DbcAxisFace:
    """Decodes the torque message, sends position/velocity every ``period_s``; the
    command timeout is ``DriveParams.watchdog_timeout_s``."""

    def __init__(self, rig: Any, axis: Any, dbc_path: str, *, params: DriveParams = DriveParams(), period_s: float = 0.01):
        self.rig, self.axis = rig, axis
        db = load_dbc(dbc_path)
        d = axis.settings
        self.tmsg = db.get_message_by_name(d.torque_message)
        self.fmsg = db.get_message_by_name(d.feedback_message)
        self.core = DriveCore(axis.name, params)
        self.core.armed = True
        self.period = period_s
        self.next_fb = rig.clock.now()
        self.counter = 0
        self.send_feedback = True

    def ids(self) -> set[int]:
        return {self.tmsg.frame_id}

    def on_frame(self, msg: can.Message, now: float) -> None:
        try:
            v = self.tmsg.decode(bytes(msg.data), decode_choices=False)
        except Exception:  # noqa: BLE001
            return
        self.core.command(float(v[self.axis.settings.torque_signal]), now)
        self.core.feed(now)
        if not self.core.armed and not self.core.errors:
            self.core.armed = True

    def applied_wheel_torque(self) -> float:
        vel = motor_turns(self.axis, self.rig.plant.omega[self.axis.name])
        return wheel_torque(self.axis, self.core.torque(vel))

    def tick(self, now: float) -> None:
        self.core.update(now)
        self.core.errors = 0    # a generic device re-enables on the next command
        if now >= self.next_fb - 1e-9:
            self.next_fb = _next(self.next_fb, self.period, now)
            if not self.send_feedback:
                return
            d = self.axis.settings
            k = 1.0 if d.position_unit == "rev" else 2 * math.pi
            name = self.axis.name
            values = {s.name: 0 for s in self.fmsg.signals}
            values[d.position_signal] = k * motor_turns(self.axis, self.rig.plant.theta[name])
            if d.velocity_signal:
                values[d.velocity_signal] = k * motor_turns(self.axis, self.rig.plant.omega[name])
            if d.counter_signal:
                values[d.counter_signal] = self.counter
                self.counter = (self.counter + 1) % 16
            self.rig.send(can.Message(arbitration_id=self.fmsg.frame_id, data=self.fmsg.encode(values), is_extended_id=False))


#: message -> ((DBC signal, plant output), ...): hil/dbc/cfmmr_strain.dbc on the two-axle plant
Layout = Sequence[tuple[str, Sequence[tuple[str, str]]]]
TWO_AXLE_LAYOUT: Layout = (
    ("Strain_A", (("Strain1", "strain1"), ("Strain2", "strain2"), ("Strain3", "strain3"))),
    ("Strain_B", (("Strain4", "strain4"), ("Strain5", "strain5"))))


def strain_layout(signals: Sequence[Any]) -> Layout:
    """The board's messages as the gateway file's [[signal]] entries read them (each
    message once, in the order of its first entry; its signals to their ports, e.g.
    ``seg2.strain4`` of an N-axle plant); the two-axle layout when there are none."""
    by_message: dict[str, list[tuple[str, str]]] = {}
    for s in signals:
        by_message.setdefault(s.message, []).append((s.signal, s.port))
    return tuple((m, tuple(sigs)) for m, sigs in by_message.items()) or TWO_AXLE_LAYOUT


class StrainBoardFace:
    """Publishes the plant's strain outputs (``plant.extra``) in DBC messages, each at its own period."""

    def __init__(self, rig: Any, dbc_path: str, layout: Layout = TWO_AXLE_LAYOUT, period_s: float = 0.01,
                 periods: dict[str, float] | None = None):
        self.rig = rig
        db = load_dbc(dbc_path)
        self.layout = [(db.get_message_by_name(m), sigs) for m, sigs in layout]
        # one timer per message: ``periods`` (message name -> s) as the [[signal]] entries declare
        self.periods = [(periods or {}).get(m, period_s) for m, _ in layout]
        self.next = [rig.clock.now()] * len(self.layout)
        self.counters = [0] * len(self.layout)
        self.core = None
        self.send_feedback = True

    def ids(self) -> set[int]:
        return set()

    def on_frame(self, msg: can.Message, now: float) -> None:
        pass

    def tick(self, now: float) -> None:
        for i, (msg, sigs) in enumerate(self.layout):
            if now < self.next[i] - 1e-9:
                continue
            self.next[i] = _next(self.next[i], self.periods[i], now)
            if not self.send_feedback:
                continue
            extra = self.rig.plant.extra
            values = {"Counter": self.counters[i]}
            for sig, port in sigs:
                lo, hi = msg.get_signal_by_name(sig).minimum, msg.get_signal_by_name(sig).maximum
                values[sig] = min(max(float(extra.get(port, 0.0)), lo), hi)
            self.rig.send(can.Message(arbitration_id=msg.frame_id, data=msg.encode(values),
                                      is_extended_id=msg.is_extended_frame))
            self.counters[i] = (self.counters[i] + 1) % 16
