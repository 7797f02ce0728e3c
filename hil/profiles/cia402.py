"""CANopen CiA 402 drive in cyclic synchronous torque mode (docs/hil-can.md 4, 8.4).

``configure`` (blocking, before the loop) uses the ``canopen`` library's SDO
client: NMT pre-operational, device type 402, CST supported, 0x6076 rated torque
equal to the configuration, producer heartbeat 0x1017, consumer heartbeat 0x1016
on the master node, 0x6007 abort-connection option and 0x605A quick stop,
mode 0x6060 = 10 (read back from 0x6061), and the PDO maps (written in
pre-operational when ``configure_pdos``, then read back and compared: a map that
differs is refused, F23). The drive-side watchdogs (consumer heartbeat, RPDO
event timer, 0x6007) are verified by reading them back.

In the loop nothing blocks (``BaseNode402.state = ...`` would wait up to
0.8 s): NMT start, then one controlword step per cycle from the statusword
(0x06 -> 0x07 -> 0x0F; fault reset is a 0x80 edge, only on an explicit
activate/reset); RPDO1 (controlword, target torque in per mille of 0x6076) per
cycle; the gateway sends SYNC last and the master heartbeat from the loop.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import can

from .. import cia402_od as cod
from ..config import AxisConfig, GatewayConfig
from .base import TWO_PI, CyclicFrame, DriveProfile, Report, register_profile


@dataclass(frozen=True)
class Cia402Config:
    """Per-axis CiA 402 settings (``cia402.*``, docs/hil-can.md 4.3 recommended set)."""

    rated_torque_mnm: int = 1000
    max_torque_permille: int = 1000
    counts_per_rev: int = 4096
    rpdo_event_timer_ms: int | None = None      # required (or consumer_heartbeat_ms)
    producer_heartbeat_ms: int = 100
    consumer_heartbeat_ms: int | None = None
    abort_connection_option: int = 3
    quick_stop_option: int = 2
    configure_pdos: bool = True
    step_timeout_s: float = 0.5


@dataclass(frozen=True)
class CanopenConfig:
    """The ``[canopen]`` table: the gateway as CANopen master on every bus with CiA 402 axes."""

    master_node_id: int = 0x7F
    master_heartbeat_ms: int = 100


def _canopen(cfg: GatewayConfig) -> CanopenConfig:
    """The gateway file's [canopen] table (the loader always sets it when a CiA 402 axis is there)."""
    return cfg.table_as("canopen", CanopenConfig)


class CanopenMaster:
    """Once per bus after every RPDO: SYNC last (drives apply the RPDOs and sample
    their TPDOs, drained at the next cycle), the master heartbeat when due
    (the drives' consumer-heartbeat watchdog, docs/hil-can.md 4.1, 8.2 step 7)."""

    def __init__(self, co: CanopenConfig, tx: Callable[[can.Message], bool]):
        self.tx = tx
        self.period = co.master_heartbeat_ms / 1000.0
        self.sync = can.Message(arbitration_id=0x080, data=b"", dlc=0, is_extended_id=False)
        self.heartbeat = can.Message(arbitration_id=0x700 + co.master_node_id, data=bytes([0x05]), is_extended_id=False)
        self.next_heartbeat = -math.inf

    def tail(self, now: float) -> None:
        self.tx(self.sync)
        if now >= self.next_heartbeat:
            self.tx(self.heartbeat)
            self.next_heartbeat = now + self.period - 1e-9


@register_profile
class Cia402Profile(DriveProfile):
    profile = "cia402"
    section = "cia402"
    Settings = Cia402Config
    table = "canopen"
    Table = CanopenConfig
    node_ids = range(1, 128)
    node_family = "canopen"

    # -- configuration time ------------------------------------------------------
    @classmethod
    def can_ids(cls, axis: Any, cfg: GatewayConfig | None = None, report: Report | None = None,
                path: tuple = ()) -> set[int]:
        """EMCY, TPDO1/2, RPDO1/2, SDO and heartbeat of the node (CiA 301 predefined set)."""
        n = axis.node_id
        return {0x80 + n, 0x180 + n, 0x280 + n, 0x200 + n, 0x300 + n, 0x580 + n, 0x600 + n, 0x700 + n}

    @classmethod
    def bus_ids(cls, cfg: GatewayConfig) -> set[int]:
        """NMT, SYNC and the master's heartbeat."""
        return {0x000, 0x080, 0x700 + _canopen(cfg).master_node_id}

    @classmethod
    def cyclic_frames(cls, a: AxisConfig, cfg: GatewayConfig) -> list[CyclicFrame]:
        """RPDO1 every cycle; TPDO1 and TPDO2 on every SYNC (once per cycle); the
        drive's producer heartbeat (0x1017)."""
        n, c = a.node_id, a.settings_as(Cia402Config)
        return [CyclicFrame("RPDO1", 0x200 + n, cod.RPDO1.size),
                CyclicFrame("TPDO1", 0x180 + n, cod.TPDO1.size),
                CyclicFrame("TPDO2", 0x280 + n, cod.TPDO2.size),
                CyclicFrame("heartbeat", 0x700 + n, 1, c.producer_heartbeat_ms / 1000,
                            key=("cia402", "producer_heartbeat_ms"))]

    @classmethod
    def bus_cyclic_frames(cls, cfg: GatewayConfig) -> list[CyclicFrame]:
        """SYNC every cycle (DLC 0, no counter) and the master's heartbeat."""
        co = _canopen(cfg)
        return [CyclicFrame("SYNC", 0x080, 0),
                CyclicFrame("master heartbeat", 0x700 + co.master_node_id, 1, co.master_heartbeat_ms / 1000,
                            key=("master_heartbeat_ms",))]

    @classmethod
    def watchdogs(cls, a: AxisConfig, cfg: GatewayConfig) -> list[tuple[str, float, tuple]]:
        ms = a.settings_as(Cia402Config).rpdo_event_timer_ms
        return [] if ms is None else [("RPDO event timer (drive watchdog)", ms / 1000, ("cia402", "rpdo_event_timer_ms"))]

    @classmethod
    def check_table(cls, cfg: GatewayConfig, report: Report) -> None:
        m = _canopen(cfg).master_node_id
        if not 1 <= m <= 127:
            report(("canopen", "master_node_id"), f"master_node_id must be 1..127, got {m}")
        if not 10 <= _canopen(cfg).master_heartbeat_ms <= 60000:
            report(("canopen", "master_heartbeat_ms"), f"master_heartbeat_ms must be 10..60000, got {_canopen(cfg).master_heartbeat_ms}")

    @classmethod
    def check_axis(cls, a: AxisConfig, cfg: GatewayConfig, report: Report, p: tuple) -> None:
        """A drive-side watchdog is mandatory (consumer heartbeat and/or RPDO event
        timer, docs/hil-can.md 4.3), with a reaction (0x6007 != 0) and sane periods."""
        c = a.settings_as(Cia402Config)
        period_s, sft = cfg.period_s, cfg.safety
        if c.consumer_heartbeat_ms is None and c.rpdo_event_timer_ms is None:
            report(p + ("cia402",), "missing drive watchdog: set cia402.consumer_heartbeat_ms and/or cia402.rpdo_event_timer_ms")
        if c.abort_connection_option == 0:
            report(p + ("cia402", "abort_connection_option"), "0x6007 = 0 means the drive does nothing on communication loss",
                   "use 3 (quick stop), 2 (disable voltage) or 1 (fault)")
        for key, lo, hi in (("rated_torque_mnm", 1, 2**32 - 1), ("max_torque_permille", 1, 32767),
                            ("counts_per_rev", 1, 2**31 - 1), ("producer_heartbeat_ms", 1, 65535)):
            v = getattr(c, key)
            if not lo <= v <= hi:
                report(p + ("cia402", key), f"cia402.{key} = {v!r} must be {lo}..{hi}")
                return
        if c.rpdo_event_timer_ms is not None and not 3 * period_s * 1000 <= c.rpdo_event_timer_ms <= sft.safe_stop_timeout_s * 1000:
            report(p + ("cia402", "rpdo_event_timer_ms"), "RPDO event timer must be >= 3 loop periods and <= safe_stop_timeout_s")
        if c.consumer_heartbeat_ms is not None and c.consumer_heartbeat_ms < 2 * _canopen(cfg).master_heartbeat_ms:
            report(p + ("cia402", "consumer_heartbeat_ms"), "consumer heartbeat timeout must be >= 2 x canopen.master_heartbeat_ms")
        if a.heartbeat_timeout_s < 2 * c.producer_heartbeat_ms / 1000:
            report(p + ("heartbeat_timeout_s",), f"heartbeat_timeout_s must be >= 2 x the producer heartbeat ({c.producer_heartbeat_ms} ms)")

    # -- per bus -------------------------------------------------------------------
    @classmethod
    def configure_bus(cls, bus: can.BusABC, profiles: list[DriveProfile]) -> None:
        """SDO checks of every CiA 402 axis on ``bus`` through a canopen client with a
        temporary Notifier, stopped before the loop drains the bus itself."""
        import canopen
        network = canopen.Network(bus)
        notifier = can.Notifier(bus, network.listeners, timeout=0.005)
        try:
            for p in profiles:
                p.configure(network)
        finally:
            notifier.stop()
        while bus.recv(0.0) is not None:   # SDO traffic is not loop input
            pass

    @classmethod
    def bus_master(cls, cfg: GatewayConfig, tx: Callable[[can.Message], bool]) -> CanopenMaster:
        return CanopenMaster(_canopen(cfg), tx)

    def __init__(self, axis: AxisConfig, cfg: GatewayConfig, tx: Callable[[can.Message], bool], shared: dict[str, Any]):
        super().__init__(axis, cfg, tx, shared)
        n = axis.node_id
        self.node = n
        c = self.settings = axis.settings_as(Cia402Config)
        self.rpdo_msg = can.Message(arbitration_id=0x200 + n, data=bytearray(cod.RPDO1.size), is_extended_id=False)
        self.nmt_start = can.Message(arbitration_id=0x000, data=bytes([0x01, n]), is_extended_id=False)
        self._k_pos = axis.direction * TWO_PI / (c.counts_per_rev * axis.gear_ratio)
        self._k_trq = 1e6 / c.rated_torque_mnm        # N.m -> per mille
        self._max_pm = min(c.max_torque_permille, 32767)
        self.statusword = 0
        self.sw_name = "unknown"
        self.nmt_state = -1
        self.cw = 0
        self.phase = "idle"
        self._t0 = 0.0
        self._allow_fault_reset = False
        self._last_cw_sent = 0

    def rx_ids(self) -> set[int]:
        n = self.node
        return {0x180 + n, 0x280 + n, 0x80 + n, 0x700 + n}

    # -- decode ------------------------------------------------------------------
    def on_frame(self, msg: can.Message, now: float) -> None:
        st = self.state
        cid = msg.arbitration_id - self.node
        data = msg.data
        if cid == 0x180:
            if len(data) != cod.TPDO1.size:
                st.malformed += 1
                return
            sw, counts = cod.TPDO1.unpack_from(data)
            self._set_sw(sw)
            q = self._k_pos * counts
            qd = st.qd if math.isfinite(st.qd) else 0.0
            raw_vel = st.raw[1] if st.raw else None
            self.accept_feedback(q, qd, (counts, raw_vel), now)
        elif cid == 0x280:
            if len(data) != cod.TPDO2.size:
                st.malformed += 1
                return
            vel, _trq = cod.TPDO2.unpack_from(data)
            self.accept_velocity(self._k_pos * vel, (st.raw[0] if st.raw else None, vel), now)
        elif cid == 0x80:
            if len(data) < 3:
                st.malformed += 1
                return
            code = data[0] | data[1] << 8
            if code:
                st.emcy_code, st.emcy_time = code, now
                st.detail = f"EMCY 0x{code:04X} ({cod.emcy_name(code)}), error register 0x{data[2]:02X}"
        elif cid == 0x700:
            if len(data) < 1:
                st.malformed += 1
                return
            state = data[0] & 0x7F
            if state == 0x00:
                st.boot_seen = True
                st.reset_events += 1
            self.nmt_state = state
            st.hb_time = now
            st.hb_count += 1

    def _set_sw(self, sw: int) -> None:
        self.statusword = sw
        self.sw_name = cod.sw_state(sw)
        self.state.drive_status = self.sw_name
        self.state.drive_ready = self.sw_name == "OPERATION ENABLED"

    # -- blocking start-up over SDO -----------------------------------------------
    def configure(self, network: Any) -> None:
        import canopen
        c = self.settings
        node = canopen.RemoteNode(self.node, cod.minimal_od(self.node))
        network.add_node(node)
        node.sdo.RESPONSE_TIMEOUT = 0.5
        node.nmt.send_command(0x80)     # pre-operational: SDO yes, PDO no

        def entry(index: int, sub: int):
            obj = node.sdo[index]
            return obj if isinstance(obj, canopen.sdo.SdoVariable) else obj[sub]

        def read(index: int, sub: int = 0) -> int:
            try:
                return entry(index, sub).raw
            except Exception as exc:  # noqa: BLE001 - SdoAbortedError / SdoCommunicationError
                self.fail(f"SDO read 0x{index:04X}:{sub:02X} failed: {exc}")

        def write(index: int, sub: int, value: int) -> None:
            try:
                entry(index, sub).raw = value
            except Exception as exc:  # noqa: BLE001
                self.fail(f"SDO write 0x{index:04X}:{sub:02X} = {value} failed: {exc}")

        def write_verify(index: int, sub: int, value: int, what: str) -> None:
            write(index, sub, value)
            got = read(index, sub)
            if got != value:
                self.fail(f"{what} (0x{index:04X}:{sub:02X}) reads back {got}, wrote {value}")

        dtype = read(0x1000)
        if dtype & 0xFFFF != 0x192:
            self.fail(f"device type 0x{dtype:08X} is not a CiA 402 drive")
        if not read(0x6502) & cod.SUPPORTED_CST:
            self.fail("cyclic synchronous torque (CST, mode 10) not in 0x6502 supported modes")
        rated = read(0x6076)
        if rated != c.rated_torque_mnm:
            self.fail(f"0x6076 motor rated torque is {rated} mN.m on the drive, configured rated_torque_mnm = {c.rated_torque_mnm}")
        write_verify(0x6072, 0, self._max_pm, "max torque")
        write_verify(0x1017, 0, c.producer_heartbeat_ms, "producer heartbeat")
        m = _canopen(self.cfg).master_node_id
        if c.consumer_heartbeat_ms is not None:
            write_verify(0x1016, 1, (m << 16) | c.consumer_heartbeat_ms, "consumer heartbeat (drive watchdog)")
        write_verify(0x6007, 0, c.abort_connection_option, "abort connection option")
        write_verify(0x605A, 0, c.quick_stop_option, "quick stop option")
        write(0x6060, 0, cod.MODE_CST)
        if read(0x6061) != cod.MODE_CST:
            self.fail(f"mode display 0x6061 = {read(0x6061)} after selecting CST (10)")
        n = self.node
        wanted = [(0x1400, 0x1600, 0x200 + n, cod.RPDO1_MAP, c.rpdo_event_timer_ms),
                  (0x1800, 0x1A00, 0x180 + n, cod.TPDO1_MAP, None),
                  (0x1801, 0x1A01, 0x280 + n, cod.TPDO2_MAP, None)]
        if c.configure_pdos:
            for comm, mapping, cob, entries, timer in wanted:
                # CiA 301 remap sequence: invalidate, sub0 = 0, entries, sub0 = n, validate.
                write(comm, 1, cob | 0x80000000)
                write(comm, 2, 1)
                if timer is not None:
                    write(comm, 5, timer)
                write(mapping, 0, 0)
                for i, e in enumerate(entries, start=1):
                    write(mapping, i, e)
                write(mapping, 0, len(entries))
                write(comm, 1, cob)
        for comm, mapping, cob, entries, timer in wanted:
            name = {0x1400: "RPDO1", 0x1800: "TPDO1", 0x1801: "TPDO2"}[comm]
            got_cob = read(comm, 1)
            if got_cob != cob:
                self.fail(f"{name} COB-ID 0x{got_cob:08X}, expected 0x{cob:03X} (enabled)")
            if read(comm, 2) != 1:
                self.fail(f"{name} transmission type {read(comm, 2)}, expected 1 (every SYNC)")
            count = read(mapping, 0)
            got = tuple(read(mapping, i) for i in range(1, count + 1))
            if got != tuple(entries):
                self.fail(f"PDO map differs: {name} maps [{', '.join(f'0x{e:08X}' for e in got)}], "
                          f"expected [{', '.join(f'0x{e:08X}' for e in entries)}]")
            if timer is not None and read(comm, 5) != timer:
                self.fail(f"{name} event timer {read(comm, 5)} ms, configured {timer} ms (drive watchdog)")
        network.nodes.pop(self.node, None)

    # -- loop-side stepper ----------------------------------------------------------
    def startup_begin(self, now: float, verify: bool) -> None:
        self.phase = "nmt"
        self._t0 = now
        self._allow_fault_reset = True
        self.state.boot_seen = False
        self.state.emcy_code = 0
        self.state.detail = ""
        self.state.drive_ready = False

    def _send_rpdo(self, cw: int, permille: int) -> None:
        cod.RPDO1.pack_into(self.rpdo_msg.data, 0, cw, permille)
        self._last_cw_sent = cw
        self.tx(self.rpdo_msg)

    def startup_step(self, now: float) -> bool:
        c = self.settings
        el = now - self._t0
        if self.phase == "nmt":
            self.tx(self.nmt_start)
            self.phase, self._t0 = "nmt_wait", now
            self._send_rpdo(cod.CW_DISABLE_VOLTAGE, 0)
            return False
        if self.phase == "nmt_wait":
            self._send_rpdo(cod.CW_DISABLE_VOLTAGE, 0)
            if self.nmt_state == 0x05 and self.state.hb_time > self._t0:
                self.phase, self._t0 = "enable", now
            elif el > c.step_timeout_s + c.producer_heartbeat_ms / 1000:
                self.fail(f"no heartbeat reporting OPERATIONAL within {el * 1e3:.0f} ms of NMT start "
                          f"(NMT state {cod.NMT_STATES.get(self.nmt_state, self.nmt_state)})")
            return False
        if self.phase == "enable":
            name = self.sw_name
            if name == "OPERATION ENABLED":
                self._send_rpdo(cod.CW_ENABLE, 0)
                self.phase = "armed"
                return True
            if name == "FAULT":
                if not self._allow_fault_reset:
                    self.fail("drive in FAULT")
                cw = cod.CW_FAULT_RESET if self._last_cw_sent != cod.CW_FAULT_RESET else cod.CW_DISABLE_VOLTAGE
            elif name == "SWITCH ON DISABLED":
                cw = cod.CW_SHUTDOWN
            elif name == "READY TO SWITCH ON":
                cw = cod.CW_SWITCH_ON
            elif name == "SWITCHED ON":
                cw = cod.CW_ENABLE
            else:
                cw = cod.CW_DISABLE_VOLTAGE
            self._send_rpdo(cw, 0)
            if el > 4 * c.step_timeout_s:
                self.fail(f"402 state machine stuck in {name} (statusword 0x{self.statusword:04X}, "
                          f"{self.state.detail or 'no EMCY'})")
            return False
        return self.phase == "armed"

    # -- per cycle ----------------------------------------------------------------------
    def write(self, tau_motor: float, now: float) -> None:
        pm = round(tau_motor * self._k_trq) if math.isfinite(tau_motor) else 0
        if pm > self._max_pm:
            pm = self._max_pm
        elif pm < -self._max_pm:
            pm = -self._max_pm
        self._send_rpdo(cod.CW_ENABLE, pm)

    def estop(self, now: float) -> None:
        self._send_rpdo(cod.CW_QUICK_STOP, 0)

    def disarm(self, now: float) -> None:
        # Quick stop: the drive brakes on its own ramp (0x605A) before disabling.
        self._send_rpdo(cod.CW_QUICK_STOP, 0)

    def hold_safe(self, now: float) -> None:
        self._send_rpdo(cod.CW_QUICK_STOP, 0)

    def drive_fault(self, now: float) -> str | None:
        st = self.state
        lost = self.heartbeat_lost(now)
        if lost:
            return lost
        if st.boot_seen:
            return "drive reset (NMT boot-up seen)"
        if st.emcy_code:
            return f"{st.detail}; drive state {self.sw_name}"
        if self.nmt_state != 0x05:
            return f"NMT state {cod.NMT_STATES.get(self.nmt_state, self.nmt_state)}, expected OPERATIONAL"
        if self.sw_name != "OPERATION ENABLED":
            return f"drive state {self.sw_name} (statusword 0x{self.statusword:04X})"
        return None
