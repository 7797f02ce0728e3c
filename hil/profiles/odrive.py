"""ODrive CANSimple (firmware 0.6) in torque mode (docs/hil-can.md 3, 8.4).

Start-up, stepped from the loop:
1. observe: Heartbeat and Encoder_Estimates must both arrive at their
   configured periods (encoder period 0 or heartbeat off is refused, F23; a
   heartbeat rate about twice the expected one means two nodes share the id, F15),
   counted over the time that actually passed once the receive queue is drained,
   with the heartbeats drained in one poll (a backlog) as one reception;
2. watchdog check, once per gateway life: ``sdo`` reads enable_watchdog and
   watchdog_timeout through RxSdo/TxSdo; ``probe`` arms the axis at zero torque,
   withholds setpoints and expects WATCHDOG_TIMER_EXPIRED within 1.5 x the
   configured timeout plus a heartbeat (F23 "watchdog disabled");
3. arm: Clear_Errors -> Set_Controller_Mode(TORQUE, PASSTHROUGH) ->
   Set_Input_Torque(0) -> Set_Axis_State(CLOSED_LOOP) -> wait for a Heartbeat
   with Axis_State == 8 and no error (docs/hil-can.md 3.4).
Setpoints are sent from the loop every cycle; there is no independent poller
(it would feed the watchdog on 0.5 firmware, F1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import can

from .. import odrive_codec as oc
from ..config import AxisConfig, GatewayConfig
from .. import feedback_block as fb
from ..feedback_block import KIND_ENCODER, KIND_HEARTBEAT, P_JUMP_RAD, BlockAxisState, FeedbackBlock, axis_params
from .base import TWO_PI, AxisState, CyclicFrame, DriveProfile, Report, register_profile

AXIS_STATE_NAMES = {0: "UNDEFINED", 1: "IDLE", 2: "STARTUP_SEQUENCE", 8: "CLOSED_LOOP_CONTROL"}


@dataclass(frozen=True)
class OdriveConfig:
    """Per-axis ODrive settings (``odrive.*``). ``watchdog_check``: "probe" lets the
    watchdog expire once at start-up and expects WATCHDOG_TIMER_EXPIRED (works on any
    firmware); "sdo" reads the two endpoints (ids from the firmware's
    flat_endpoints.json, docs/hil-can.md 12.2)."""

    watchdog_timeout_s: float | None = None
    watchdog_check: str = "probe"
    enable_watchdog_endpoint: int | None = None
    watchdog_timeout_endpoint: int | None = None
    expect_heartbeat_ms: float = 100.0
    expect_encoder_ms: float = 10.0
    arm_timeout_s: float = 1.0
    # Endpoint ids of axis.config.can.encoder_msg_rate_ms / heartbeat_msg_rate_ms
    # (the firmware's flat_endpoints.json): when given, start-up writes the two
    # expected periods over RxSdo and reads them back before it observes them.
    encoder_rate_endpoint: int | None = None
    heartbeat_rate_endpoint: int | None = None

    def rate_writes(self) -> list[tuple[str, int, int]]:
        """(setting, endpoint, value in ms) of every message rate the gateway sets."""
        return [(name, ep, round(ms)) for name, ep, ms in
                (("encoder_msg_rate_ms", self.encoder_rate_endpoint, self.expect_encoder_ms),
                 ("heartbeat_msg_rate_ms", self.heartbeat_rate_endpoint, self.expect_heartbeat_ms)) if ep is not None]


class OdriveAxisState(AxisState):
    """The plain AxisState of an axis outside a feedback block, with the heartbeat's
    fields (the block's slots hold them otherwise: hil/feedback_block.py)."""

    __slots__ = ("hb_axis_state", "hb_axis_error", "procedure_result", "hb_receptions")

    def __init__(self, name: str):
        super().__init__(name)
        self.hb_axis_state = self.hb_axis_error = self.procedure_result = self.hb_receptions = 0


@register_profile
class OdriveProfile(DriveProfile):
    profile = "odrive_cansimple"
    aliases = ("odrive_cansimple@0.6",)
    section = "odrive"
    Settings = OdriveConfig
    node_ids = range(0, 64)
    node_family = "odrive"

    @classmethod
    def hint(cls, name: str) -> str | None:
        return "firmware 0.5 (ODrive v3.6) is not implemented yet" if name.startswith("odrive") and "@0.5" in name \
            else None

    @classmethod
    def can_ids(cls, axis: Any, cfg: GatewayConfig | None = None, report: Report | None = None,
                path: tuple = ()) -> set[int]:
        """All 32 commands of the node: node << 5 | cmd (docs/hil-can.md 3.1)."""
        return {(axis.node_id << 5) | c for c in range(32)}

    @classmethod
    def check_axis(cls, a: AxisConfig, cfg: GatewayConfig, report: Report, p: tuple) -> None:
        """docs/hil-can.md 8.3 validation rules: the drive-side watchdog is mandatory and
        between 3 loop periods and the safe-stop timeout; timeouts >= 2 frame periods."""
        o = a.settings_as(OdriveConfig)
        period_s = cfg.period_s
        if o.watchdog_timeout_s is None:
            report(p + ("odrive",), "missing odrive.watchdog_timeout_s: the drive-side watchdog is the last line of defence",
                   "set it on the drive (axis.config.enable_watchdog, watchdog_timeout) and here, e.g. 0.1")
        else:
            wd = o.watchdog_timeout_s
            if not 3 * period_s <= wd <= cfg.safety.safe_stop_timeout_s:
                report(p + ("odrive", "watchdog_timeout_s"),
                       f"watchdog {wd} s must be >= 3 loop periods ({3 * period_s:.3f} s) and <= safe_stop_timeout_s")
        if o.watchdog_check not in ("probe", "sdo"):
            report(p + ("odrive", "watchdog_check"), f"unknown watchdog_check {o.watchdog_check!r}", "'probe' or 'sdo'")
        if o.watchdog_check == "sdo" and (o.enable_watchdog_endpoint is None or o.watchdog_timeout_endpoint is None):
            report(p + ("odrive", "watchdog_check"), "watchdog_check = 'sdo' needs enable_watchdog_endpoint and watchdog_timeout_endpoint",
                   "endpoint ids from the firmware's flat_endpoints.json")
        for key, lo, hi in (("expect_encoder_ms", 0.0, 1e4), ("expect_heartbeat_ms", 0.0, 1e5), ("arm_timeout_s", 0.0, 60.0)):
            v = getattr(o, key)
            if not lo < v <= hi:
                report(p + ("odrive", key), f"odrive.{key} = {v!r} must be in ({lo:g}, {hi:g}]")
                return
        for key, ep, ms in (("expect_encoder_ms", o.encoder_rate_endpoint, o.expect_encoder_ms),
                            ("expect_heartbeat_ms", o.heartbeat_rate_endpoint, o.expect_heartbeat_ms)):
            if ep is not None and ms != round(ms):
                report(p + ("odrive", key), f"odrive.{key} = {ms!r} is set on the drive in whole ms (uint32)",
                       f"use {max(1, round(ms))}")
        if a.feedback_timeout_s < 2 * o.expect_encoder_ms / 1000:
            report(p + ("feedback_timeout_s",), f"feedback_timeout_s must be >= 2 x the encoder period ({o.expect_encoder_ms} ms)")
        if a.heartbeat_timeout_s < 2 * o.expect_heartbeat_ms / 1000:
            report(p + ("heartbeat_timeout_s",), f"heartbeat_timeout_s must be >= 2 x the heartbeat period ({o.expect_heartbeat_ms} ms)")

    @classmethod
    def cyclic_frames(cls, a: AxisConfig, cfg: GatewayConfig) -> list[CyclicFrame]:
        """Set_Input_Torque every cycle (from the loop), Encoder_Estimates and Heartbeat
        at the drive's configured rates (axis.config.can.*_msg_rate_ms); every other
        cyclic message of the drive must be off (docs/hardware.md)."""
        o, n = a.settings_as(OdriveConfig), a.node_id
        return [CyclicFrame("Set_Input_Torque", oc.frame_id(n, oc.SET_INPUT_TORQUE), oc.TORQUE_STRUCT.size),
                CyclicFrame("Encoder_Estimates", oc.frame_id(n, oc.ENCODER_ESTIMATES), oc.ENCODER_STRUCT.size,
                            o.expect_encoder_ms / 1000, key=("odrive", "expect_encoder_ms")),
                CyclicFrame("Heartbeat", oc.frame_id(n, oc.HEARTBEAT), oc.HEARTBEAT_DLC,
                            o.expect_heartbeat_ms / 1000, key=("odrive", "expect_heartbeat_ms"))]

    @classmethod
    def feedback_period(cls, a: AxisConfig, cfg: GatewayConfig) -> tuple[float, tuple] | None:
        return a.settings_as(OdriveConfig).expect_encoder_ms / 1000, ("odrive", "expect_encoder_ms")

    @classmethod
    def watchdogs(cls, a: AxisConfig, cfg: GatewayConfig) -> list[tuple[str, float, tuple]]:
        wd = a.settings_as(OdriveConfig).watchdog_timeout_s
        return [] if wd is None else [("drive watchdog (axis.config.watchdog_timeout)", wd, ("odrive", "watchdog_timeout_s"))]

    def __init__(self, axis: AxisConfig, cfg: GatewayConfig, tx: Callable[[can.Message], bool], shared: dict[str, Any]):
        super().__init__(axis, cfg, tx, shared)
        self.settings = axis.settings_as(OdriveConfig)
        if "odrive_codec" not in shared:
            shared["odrive_codec"] = oc.OdriveCodec()
        self.codec: oc.OdriveCodec = shared["odrive_codec"]
        self._rx_backlog = shared.get("rx_backlog", [False])    # the gateway's: frames still queued
        n = axis.node_id
        self.node = n
        self._ids = {oc.frame_id(n, c) for c in (oc.HEARTBEAT, oc.GET_ERROR, oc.TX_SDO, oc.ENCODER_ESTIMATES, oc.GET_TORQUES)}
        self.torque_msg = can.Message(arbitration_id=oc.frame_id(n, oc.SET_INPUT_TORQUE), data=bytearray(8),
                                      is_extended_id=False)
        self._k_pos = axis.direction * TWO_PI / axis.gear_ratio   # turns (motor) -> rad (wheel)
        # the axis' numbers in a slot of the gateway's feedback block (hil/feedback_block.py),
        # which hil/_slcan.c decodes Encoder_Estimates and Heartbeat into; without the C
        # paths a plain state, which the Python decoders read and write directly
        if fb.in_use():
            block = shared.setdefault("feedback_block", FeedbackBlock())
            self.state = BlockAxisState(axis.name, block, block.allocate(axis_params(axis, self._k_pos, self._jump_rad)))
        else:
            self.state = OdriveAxisState(axis.name)
        self.hb_axis_state = 0
        self.hb_axis_error = 0
        self.procedure_result = 0
        self.sdo_replies: dict[int, int] = {}
        self.watchdog_verified = False
        self.rates_set = False
        self.phase = "idle"
        self._t0 = 0.0
        self._hb0 = self._fb0 = 0
        self._hb_receptions = self._rx0 = 0     # heartbeats received at distinct poll instants
        self._capped_since = math.inf           # first of the polls in a row that stopped at the cap
        self._last_hb_state_time = -math.inf

    def rx_ids(self) -> set[int]:
        return set(self._ids)

    def fast_ids(self) -> dict[int, int]:
        """{11-bit id: slot * 4 + kind} of the frames hil/_slcan.c decodes into this axis'
        slot (hil/feedback_block.py); none for a subclass, whose decoding may differ."""
        if type(self) is not OdriveProfile or not isinstance(self.state, BlockAxisState):
            return {}
        k = self.state.slot
        return {oc.frame_id(self.node, oc.ENCODER_ESTIMATES): 4 * k + KIND_ENCODER,
                oc.frame_id(self.node, oc.HEARTBEAT): 4 * k + KIND_HEARTBEAT}

    fast_names = AXIS_STATE_NAMES      # Heartbeat's Axis_State -> drive_status, as on_frame names it

    # the heartbeat's fields live in the axis' state (in a block: its slot, which C writes)
    hb_axis_state = property(lambda s: s.state.hb_axis_state, lambda s, v: setattr(s.state, "hb_axis_state", v))
    hb_axis_error = property(lambda s: s.state.hb_axis_error, lambda s, v: setattr(s.state, "hb_axis_error", v))
    procedure_result = property(lambda s: s.state.procedure_result,
                                lambda s, v: setattr(s.state, "procedure_result", v))
    _hb_receptions = property(lambda s: s.state.hb_receptions, lambda s, v: setattr(s.state, "hb_receptions", v))

    @property
    def jump_rad(self) -> float:
        return self._jump_rad

    @jump_rad.setter
    def jump_rad(self, v: float) -> None:
        self._jump_rad = v
        st = getattr(self, "state", None)
        if isinstance(st, BlockAxisState):
            st.block.set_param(st.slot, P_JUMP_RAD, v)

    # -- decode ------------------------------------------------------------------
    def on_frame(self, msg: can.Message, now: float) -> None:
        st = self.state
        cmd = msg.arbitration_id & 0x1F
        data = msg.data
        if msg.is_remote_frame:
            return
        if cmd == oc.ENCODER_ESTIMATES:
            if len(data) < 8:
                st.malformed += 1
                return
            raw = oc.ENCODER_STRUCT.unpack_from(data)      # (pos, vel): also the frozen-payload record
            k = self._k_pos
            self.accept_feedback(k * raw[0], k * raw[1], raw, now)   # refuses NaN/Inf
        elif cmd == oc.HEARTBEAT:
            if len(data) < 7:
                st.malformed += 1
                return
            err, state, proc, _flags = oc.HEARTBEAT_STRUCT.unpack_from(data)
            self.hb_axis_error, self.hb_axis_state, self.procedure_result = err, state, proc
            if now != st.hb_time:          # a new reception instant (a drained backlog shares one)
                self._hb_receptions += 1
            st.hb_time = now
            st.hb_count += 1
            st.drive_errors = err
            st.drive_ready = state == oc.AXIS_STATE_CLOSED_LOOP and err == 0
            st.drive_status = AXIS_STATE_NAMES.get(state, str(state))
        elif cmd == oc.GET_ERROR:
            if len(data) < 8:
                st.malformed += 1
                return
            active, reason = oc.ERROR_STRUCT.unpack_from(data)
            st.detail = (f"Active_Errors=0x{active:08X} {oc.decode_error_bits(active)}; "
                         f"Disarm_Reason=0x{reason:08X} {oc.decode_error_bits(reason)}")
        elif cmd == oc.TX_SDO:
            if len(data) < 8:
                st.malformed += 1
                return
            _, values = self.codec.decode(msg.arbitration_id, data)
            self.sdo_replies[int(values["Endpoint_ID"])] = int(values["Value"])

    # -- commands ----------------------------------------------------------------
    def _send(self, cmd: int, values: dict | None = None, remote: bool = False) -> bool:
        if remote:
            m = can.Message(arbitration_id=oc.frame_id(self.node, cmd), is_remote_frame=True, dlc=8, is_extended_id=False)
        else:
            data = self.codec.encode(cmd, values or {})
            m = can.Message(arbitration_id=oc.frame_id(self.node, cmd), data=data, dlc=len(data), is_extended_id=False)
        return self.tx(m)

    def write(self, tau_motor: float, now: float) -> None:
        # The conditioner guarantees finiteness; this guards the encoder anyway (F10).
        if not math.isfinite(tau_motor):
            tau_motor = 0.0
        oc.TORQUE_STRUCT.pack_into(self.torque_msg.data, 0, tau_motor)
        self.tx(self.torque_msg)

    def estop(self, now: float) -> None:
        self._send(oc.ESTOP)

    def disarm(self, now: float) -> None:
        self._send(oc.SET_AXIS_STATE, {"Axis_Requested_State": oc.AXIS_STATE_IDLE})

    def request_diagnostics(self, now: float) -> None:
        self._send(oc.GET_ERROR, remote=True)

    def _arm_commands(self) -> None:
        self._send(oc.CLEAR_ERRORS, {"Identify": 0})
        self._send(oc.SET_CONTROLLER_MODE, {"Control_Mode": oc.CONTROL_MODE_TORQUE, "Input_Mode": oc.INPUT_MODE_PASSTHROUGH})
        self.write(0.0, 0.0)
        self._send(oc.SET_AXIS_STATE, {"Axis_Requested_State": oc.AXIS_STATE_CLOSED_LOOP})

    # -- start-up stepper ----------------------------------------------------
    def startup_begin(self, now: float, verify: bool) -> None:
        rates = self.settings.rate_writes()
        self.phase = ("rates_send" if rates and not self.rates_set else "observe") if verify else "arm_send"
        self._t0 = now
        self._hb0, self._fb0 = self.state.hb_count, self.state.fb_count
        self._rx0 = self._hb_receptions
        self.state.drive_ready = False

    def _observe_window(self) -> float:
        o = self.settings
        return max(3.5 * o.expect_heartbeat_ms, 5 * o.expect_encoder_ms) / 1000.0

    def startup_step(self, now: float) -> bool:
        o = self.settings
        st = self.state
        el = now - self._t0
        if self.phase == "rates_send":
            # Write each period, then read it back in the same burst (whether a 0.6
            # firmware acknowledges a write with TxSdo or not, the read answers).
            self.sdo_replies.clear()
            for _, ep, ms in o.rate_writes():
                self._send(oc.RX_SDO, {"Opcode": oc.SDO_WRITE, "Endpoint_ID": ep, "Reserved": 0, "Value": ms})
                self._send(oc.RX_SDO, {"Opcode": oc.SDO_READ, "Endpoint_ID": ep, "Reserved": 0, "Value": 0})
            self.phase, self._t0 = "rates_wait", now
            return False
        if self.phase == "rates_wait":
            pending = [(name, ep, ms) for name, ep, ms in o.rate_writes() if self.sdo_replies.get(ep) != ms]
            if not pending:
                self.rates_set = True
                self.startup_begin(now, verify=True)         # observe from here: the new periods only
                return False
            if el > o.arm_timeout_s:
                name, ep, ms = pending[0]
                got = self.sdo_replies.get(ep)
                self.fail(f"axis.config.can.{name} = {ms} ms not confirmed over RxSdo (endpoint {ep}): "
                          + ("no TxSdo reply (wrong endpoint id for this firmware?)" if got is None
                             else f"reads back {got}"))
            return False
        if self.phase == "observe":
            window = self._observe_window()
            # a window is judged on every frame it received: not while polls stop at the
            # cap, for up to one window of such polls (a flood that never ends is judged as it is)
            if not self._rx_backlog[0]:
                self._capped_since = math.inf
            elif self._capped_since == math.inf:
                self._capped_since = now
            if el < window or (self._rx_backlog[0] and now - self._capped_since < window):
                return False
            # Rates over the time actually observed (el: a loop that stalled past the window
            # has received el seconds of frames, not window seconds). A second node on the id
            # doubles the heartbeats *received at distinct instants*; frames drained together
            # in one poll (a backlog queued while the loop or the transport stalled) are one
            # reception, however many they are (tests/hil/test_faults.py, F15).
            n_hb, n_fb = st.hb_count - self._hb0, st.fb_count - self._fb0
            n_rx = self._hb_receptions - self._rx0
            exp_hb = el / (o.expect_heartbeat_ms / 1000)
            exp_fb = el / (o.expect_encoder_ms / 1000)
            if n_hb == 0:
                self.fail(f"no Heartbeat in {el:.2f} s (heartbeat disabled, wrong node id or bitrate?)")
            if n_fb == 0:
                self.fail(f"no Encoder_Estimates in {el:.2f} s: encoder_msg_rate_ms is 0 or the encoder is off; "
                          f"set it to {o.expect_encoder_ms:g} ms")
            if n_rx > 1.6 * exp_hb + 1:
                self.fail(f"{n_hb} heartbeats in {el:.2f} s ({n_rx} polls received them), expected about "
                          f"{exp_hb:.0f}: two nodes share node id {self.node}")
            if n_fb < 0.6 * exp_fb:
                self.fail(f"Encoder_Estimates period about {1e3 * el / n_fb:.0f} ms, configured {o.expect_encoder_ms:g} ms")
            if n_hb < 0.6 * exp_hb - 1:
                self.fail(f"Heartbeat period about {1e3 * el / n_hb:.0f} ms, configured {o.expect_heartbeat_ms:g} ms")
            if self.watchdog_verified:
                self.phase = "arm_send"
            elif o.watchdog_check == "sdo":
                self.phase = "sdo_send"
            else:
                self.phase = "probe_send"
            self._t0 = now
            return False
        if self.phase == "sdo_send":
            self.sdo_replies.clear()
            for ep in (o.enable_watchdog_endpoint, o.watchdog_timeout_endpoint):
                self._send(oc.RX_SDO, {"Opcode": oc.SDO_READ, "Endpoint_ID": ep, "Reserved": 0, "Value": 0})
            self.phase = "sdo_wait"
            return False
        if self.phase == "sdo_wait":
            en = self.sdo_replies.get(o.enable_watchdog_endpoint)
            to = self.sdo_replies.get(o.watchdog_timeout_endpoint)
            if en is not None and to is not None:
                timeout = oc.struct.unpack("<f", oc.struct.pack("<I", to))[0]
                if en != 1:
                    self.fail("axis.config.enable_watchdog is False on the drive: enable it (drive-side watchdog is mandatory)")
                if abs(timeout - o.watchdog_timeout_s) > 1e-3:
                    self.fail(f"drive watchdog_timeout = {timeout:g} s, configured {o.watchdog_timeout_s:g} s")
                self.watchdog_verified = True
                self.phase, self._t0 = "arm_send", now
            elif el > o.arm_timeout_s:
                self.fail("no TxSdo reply to the watchdog endpoint reads (wrong endpoint ids for this firmware?)")
            return False
        if self.phase == "probe_send":
            self._arm_commands()
            self.phase, self._t0 = "probe_wait", now
            return False
        if self.phase == "probe_wait":
            budget = 1.5 * o.watchdog_timeout_s + 1.5 * o.expect_heartbeat_ms / 1000
            if st.hb_time > self._t0 and self.hb_axis_error & oc.WATCHDOG_TIMER_EXPIRED:
                self.watchdog_verified = True
                self.phase, self._t0 = "arm_send", now
            elif el > budget:
                self.disarm(now)
                if self.hb_axis_state == oc.AXIS_STATE_CLOSED_LOOP:
                    self.fail(f"drive watchdog did not expire {budget * 1e3:.0f} ms after the last setpoint: "
                              f"enable axis.config.enable_watchdog with watchdog_timeout = {o.watchdog_timeout_s:g} s")
                self.fail(f"axis never entered CLOSED_LOOP_CONTROL during the watchdog probe "
                          f"(Axis_Error=0x{self.hb_axis_error:08X} {oc.decode_error_bits(self.hb_axis_error)}, "
                          f"Procedure_Result={self.procedure_result})")
            return False
        if self.phase == "arm_send":
            self._arm_commands()
            self.phase, self._t0 = "arm_wait", now
            return False
        if self.phase == "arm_wait":
            self.write(0.0, now)      # keeps the watchdog fed while the axis arms
            if st.hb_time > self._t0 and self.hb_axis_state == oc.AXIS_STATE_CLOSED_LOOP and self.hb_axis_error == 0:
                self.phase = "armed"
                return True
            if el > o.arm_timeout_s:
                self.disarm(now)
                self.fail(f"no Heartbeat with CLOSED_LOOP_CONTROL within {o.arm_timeout_s:g} s "
                          f"(Axis_State={self.hb_axis_state}, Axis_Error=0x{self.hb_axis_error:08X} "
                          f"{oc.decode_error_bits(self.hb_axis_error)}, Procedure_Result={self.procedure_result})")
            return False
        return self.phase == "armed"

    # -- health --------------------------------------------------------------------
    def drive_fault(self, now: float) -> str | None:
        lost = self.heartbeat_lost(now)
        if lost:
            return lost
        if self.hb_axis_error:
            return (f"drive error Axis_Error=0x{self.hb_axis_error:08X} {oc.decode_error_bits(self.hb_axis_error)} "
                    f"(Axis_State={AXIS_STATE_NAMES.get(self.hb_axis_state, self.hb_axis_state)})")
        if self.hb_axis_state != oc.AXIS_STATE_CLOSED_LOOP:
            return f"drive not armed: Axis_State={AXIS_STATE_NAMES.get(self.hb_axis_state, self.hb_axis_state)} (drive reset or disarm)"
        return None
