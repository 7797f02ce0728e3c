"""Emulated CiA 402 drive (docs/hil-can.md 9.1 Cia402Face).

The object dictionary and SDO server are ``canopen.LocalNode``'s (built-in
minimal OD of hil/cia402_od.py); NMT, SYNC, PDOs, heartbeat and EMCY are
handled here because LocalNode neither latches RPDOs nor sends TPDOs on SYNC
(docs/hil-can.md 4.4 gaps 3-4) and its heartbeat runs on a wall-clock thread, which
lockstep cannot use. On SYNC: apply the latched RPDO (controlword, target
torque), step the 402 state machine, send TPDO1/TPDO2 packed from the drive's
own PDO map. Heartbeat producer from 0x1017; consumer of the master's heartbeat
from 0x1016 (timeout -> EMCY 0x8130 and the 0x6007 action); RPDO event timer
(timeout -> EMCY 0x8250 and FAULT); quick stop ramp, then SWITCH ON DISABLED;
fault reset on the 0x80 edge; boot-up message on reboot.
"""
from __future__ import annotations

import struct
from typing import Any

import can

from .. import cia402_od as cod
from .core import DriveCore, DriveParams, motor_turns, wheel_torque


class Cia402Face:
    def __init__(self, rig: Any, axis: Any, *, params: DriveParams = DriveParams(watchdog_timeout_s=None),
                 rated_torque_mnm: int | None = None, counts_per_rev: int | None = None,
                 tpdo_maps: tuple[tuple[int, ...], tuple[int, ...]] | None = None, node_id: int | None = None):
        import canopen

        self.rig = rig
        self.axis = axis
        self.node_id = axis.node_id if node_id is None else node_id
        c = axis.settings
        self.rated = rated_torque_mnm if rated_torque_mnm is not None else c.rated_torque_mnm
        self.cpr = counts_per_rev if counts_per_rev is not None else c.counts_per_rev
        self.core = DriveCore(axis.name, params)
        od = cod.minimal_od(self.node_id, rated_torque_mnm=self.rated,
                            tpdo_maps=tpdo_maps or (cod.TPDO1_MAP, cod.TPDO2_MAP))
        self.node = canopen.LocalNode(self.node_id, od)
        # LocalNode would start a wall-clock heartbeat thread on a 0x1017 write.
        self.node._write_callbacks.remove(self.node.nmt.on_write)
        self.node.add_write_callback(self._on_sdo_write)
        self.network = canopen.Network(rig.bus_for_faces())
        self.node.sdo.network = self.network
        self.nmt = 0x7F
        self.state = "SWITCH ON DISABLED"
        self.cw = 0
        self.target_pm = 0
        self.mode_display = 0
        self.last_rpdo = None
        self.master_hb = None
        self.next_hb = rig.clock.now()
        self.send_tpdos = True
        self.send_heartbeat = True
        self.emcy_sent: list[int] = []
        self.statusword_log: list[tuple[float, str]] = []
        self._consumer_tripped = False
        self._boot(rig.clock.now())

    def ids(self) -> set[int]:
        # Every 0x700 id: the master's heartbeat id is only known once 0x1016 is written.
        n = self.node_id
        return {0x000, 0x080, 0x200 + n, 0x600 + n} | {0x700 + m for m in range(1, 128) if m != n}

    # -- helpers ---------------------------------------------------------------------
    def _u(self, index: int, sub: int) -> int:
        data = self.node.get_data(index, sub)
        obj = self.node.object_dictionary[index]
        obj = obj if sub == 0 and not hasattr(obj, "subindices") else obj[sub]
        return obj.decode_raw(data)

    def _map(self, index: int) -> list[int]:
        return [self._u(index, i) for i in range(1, self._u(index, 0) + 1)]

    def _on_sdo_write(self, index: int, subindex: int, od: Any, data: bytes) -> None:
        if index == 0x6060:
            self.mode_display = struct.unpack("b", data)[0]
            self.node.data_store.setdefault(0x6061, {})[0] = data

    def _send(self, cob: int, data: bytes) -> None:
        self.rig.send(can.Message(arbitration_id=cob, data=data, is_extended_id=False))

    def emcy(self, code: int, now: float) -> None:
        self.emcy_sent.append(code)
        self.core.log(now, f"EMCY 0x{code:04X}")
        self._send(0x80 + self.node_id, struct.pack("<HB5x", code, 0x01 if code else 0x00))

    def _set_state(self, name: str, now: float) -> None:
        if name != self.state:
            self.state = name
            self.statusword_log.append((now, name))
            self.core.log(now, name)
        self.core.armed = name == "OPERATION ENABLED"
        self.core.braking = name == "QUICK STOP ACTIVE"
        if not self.core.armed and not self.core.braking:
            self.core.tau_cmd = 0.0

    def fault(self, code: int, now: float) -> None:
        self.emcy(code, now)
        self._set_state("FAULT", now)

    def _boot(self, now: float) -> None:
        self.nmt = 0x7F
        self._set_state("SWITCH ON DISABLED", now)
        self.last_rpdo = None
        self.master_hb = None
        self._consumer_tripped = False
        self._send(0x700 + self.node_id, b"\x00")

    def reboot(self) -> None:
        """Reset node: boot-up message, PRE-OPERATIONAL, SWITCH ON DISABLED."""
        now = self.rig.clock.now()
        self.core.log(now, "reboot")
        self._boot(now)

    # -- bus side ----------------------------------------------------------------------
    def on_frame(self, msg: can.Message, now: float) -> None:
        cid = msg.arbitration_id
        data = bytes(msg.data)
        n = self.node_id
        if cid == 0x000 and len(data) >= 2 and data[1] in (0, n):
            cs = data[0]
            if cs == 0x01:
                self.nmt = 0x05
                self.last_rpdo = now
            elif cs == 0x02:
                self.nmt = 0x04
            elif cs == 0x80:
                self.nmt = 0x7F
            elif cs in (0x81, 0x82):
                self.reboot()
        elif cid == 0x080:
            self._on_sync(now)
        elif cid == 0x200 + n:
            if self.nmt != 0x05:
                return
            entries = self._map(0x1600)
            if len(data) != sum(e & 0xFF for e in entries) // 8:
                self.emcy(0x8210, now)
                return
            off = 0
            for e in entries:
                size = (e & 0xFF) // 8
                obj = self.node.object_dictionary[e >> 16]
                value = obj.decode_raw(data[off:off + size])
                off += size
                if e >> 16 == 0x6040:
                    self.cw_latched = value
                elif e >> 16 == 0x6071:
                    self.target_latched = value
            self.last_rpdo = now
        elif cid == 0x600 + n:
            self.node.sdo.on_request(cid, data, now)
        elif (cid & 0x780) == 0x700:
            master = self._u(0x1016, 1) >> 16 & 0x7F
            if cid == 0x700 + master:
                self.master_hb = now
                self._consumer_tripped = False

    def _step_402(self, cw: int, now: float) -> None:
        s = self.state
        prev = self.cw
        self.cw = cw
        if s == "FAULT":
            if cw & 0x80 and not prev & 0x80:
                self.emcy(0x0000, now)
                self._set_state("SWITCH ON DISABLED", now)
            return
        if s == "QUICK STOP ACTIVE":
            return
        if not cw & 0x02:                      # disable voltage
            self._set_state("SWITCH ON DISABLED", now)
        elif not cw & 0x04:                    # quick stop (active low)
            self._set_state("QUICK STOP ACTIVE" if s == "OPERATION ENABLED" else "SWITCH ON DISABLED", now)
        elif s == "SWITCH ON DISABLED" and cw & 0x87 == 0x06:
            self._set_state("READY TO SWITCH ON", now)
        elif s == "READY TO SWITCH ON" and cw & 0x8F in (0x07, 0x0F):
            self._set_state("SWITCHED ON", now)
        elif s == "SWITCHED ON":
            if cw & 0x8F == 0x0F and self.mode_display == cod.MODE_CST:
                self._set_state("OPERATION ENABLED", now)
            elif cw & 0x8F == 0x06:
                self._set_state("READY TO SWITCH ON", now)
        elif s == "OPERATION ENABLED":
            if cw & 0x8F == 0x07:
                self._set_state("SWITCHED ON", now)
            elif cw & 0x8F == 0x06:
                self._set_state("READY TO SWITCH ON", now)

    def _on_sync(self, now: float) -> None:
        if self.nmt != 0x05:
            return
        cw = getattr(self, "cw_latched", self.cw)
        self._step_402(cw, now)
        if self.state == "OPERATION ENABLED":
            self.core.command(getattr(self, "target_latched", 0) * self.rated / 1e6, now)
        if not self.send_tpdos:
            return
        name = self.axis.name
        counts = round(motor_turns(self.axis, self.rig.plant.theta[name]) * self.cpr)
        vel = round(motor_turns(self.axis, self.rig.plant.omega[name]) * self.cpr)
        values = {0x6041: cod.SW_VALUE.get(self.state, 0), 0x6064: counts, 0x606C: vel,
                  0x6077: round(self.core.tau_applied * 1e6 / self.rated)}
        for comm, mapping in ((0x1800, 0x1A00), (0x1801, 0x1A01)):
            cob = self._u(comm, 1)
            if cob & 0x80000000:
                continue
            payload = b"".join(self.node.object_dictionary[e >> 16].encode_raw(values.get(e >> 16, 0))
                               for e in self._map(mapping))
            self._send(cob & 0x7FF, payload)

    def applied_wheel_torque(self) -> float:
        vel = motor_turns(self.axis, self.rig.plant.omega[self.axis.name])
        return wheel_torque(self.axis, self.core.torque(vel))

    def tick(self, now: float) -> None:
        eps = 1e-9
        hb_ms = self._u(0x1017, 0)
        if hb_ms and now >= self.next_hb - eps:
            self.next_hb = max(self.next_hb + hb_ms / 1000.0, now - eps)
            if self.send_heartbeat:
                self._send(0x700 + self.node_id, bytes([self.nmt]))
        if self.nmt != 0x05:
            return
        consumer = self._u(0x1016, 1)
        timeout = (consumer & 0xFFFF) / 1000.0
        if consumer and self.master_hb is not None and not self._consumer_tripped and now - self.master_hb > timeout + eps:
            self._consumer_tripped = True
            self.emcy(0x8130, now)
            self._abort_connection(now)
        timer = self._u(0x1400, 5) / 1000.0
        if timer and self.state == "OPERATION ENABLED" and self.last_rpdo is not None and now - self.last_rpdo > timer + eps:
            self.fault(0x8250, now)
        if self.state == "QUICK STOP ACTIVE":
            vel = motor_turns(self.axis, self.rig.plant.omega[self.axis.name])
            if abs(vel) < 0.02:
                self._set_state("SWITCH ON DISABLED", now)

    def _abort_connection(self, now: float) -> None:
        option = struct.unpack("<h", self.node.get_data(0x6007, 0))[0]
        if self.state != "OPERATION ENABLED":
            return
        if option == 1:
            self._set_state("FAULT", now)
        elif option == 2:
            self._set_state("SWITCH ON DISABLED", now)
        elif option == 3:
            self._set_state("QUICK STOP ACTIVE", now)
