"""The gateway core: one loop cycle = ``poll()`` (drain RX, decode, health) then
``write()`` (safety chain, TX), with the FMU side in between (docs/hil-can.md 8.2).

State machine and fault classes follow docs/hil-can.md 8.6:

* class A (command side: non-finite torque, FMU error, RT lag or overrun
  streak) -> SAFE_STOP with ``safety.safe_stop`` (``damping``: tau = -K_d qd
  until every |qd| < standstill for standstill_hold_s, then disarm; bounded by
  safe_stop_timeout_s) -> FAULTED;
* class B (stale or frozen feedback, heartbeat loss, drive error or reset) ->
  zero torque and disarm on *all* axes, error details fetched -> FAULTED;
* class C (bus-off, send() exceptions) -> TX stops in the same cycle -> FAULTED;
  the drives protect themselves by their watchdogs; bus recovery does not re-arm;
* E-stop -> ODrive Estop / CiA 402 quick stop to every axis in the same cycle.

FAULTED is latched: only :meth:`Gateway.reset` (operator; interlocks: E-stop
released, every command |tau| small, feedback fresh, bus up) re-arms, with the
full start-up (state confirmation) and a torque ramp-in. Every time is taken
from the injected monotonic clock (never ``msg.timestamp``, which is epoch).
"""
from __future__ import annotations

import math
from array import array
from typing import Any, Callable, Mapping

import can

from . import can_compat, feedback_block
from .config import GatewayConfig
from .feedback_block import KIND_READER, FeedbackBlock, reader_spec
from .profiles.base import DriveProfile, make_profile
from .profiles.dbc import SignalReader
from .rt import ManualClock, MonotonicClock
from .safety import Conditioner, Fault, FaultClass, Mode, StartupError
from .transport import CAN_ERR_BUSOFF, CAN_ERR_CRTL, CAN_ERR_RESTARTED, open_bus


class Gateway:
    """Gateway over the configured buses; ``buses`` may be given (tests, FaultyBus)."""

    def __init__(self, cfg: GatewayConfig, *, clock: Any = None, buses: Mapping[str, can.BusABC] | None = None):
        self.cfg = cfg
        self.clock = clock or MonotonicClock(cfg.realtime.spin_us * 1e-6)
        self.h = cfg.period_s
        self._own_buses = buses is None
        self.buses: dict[str, can.BusABC] = {}
        self._closed = False
        try:
            if buses is not None:
                self.buses.update(buses)
            else:
                for name, b in cfg.buses.items():
                    self.buses[name] = open_bus(b.kwargs)
            self._build(cfg)
        except BaseException:
            self.close()          # a bus opened before the failure is not leaked
            raise

    def _build(self, cfg: GatewayConfig) -> None:
        self.mode = Mode.DISCONNECTED
        self.faults: list[Fault] = []
        self.warnings: list[str] = []
        self.cycle_index = 0
        self._now = 0.0
        self.tx_enabled = True
        self.bus_off = False
        self.estop_asserted = False
        self._estop_done = False
        self._pending_disarm = False
        self._diag_axes: set[int] = set()
        self.startup_error: str | None = None
        self.stop_cause: str | None = None        # operator stop (interrupt), not a fault
        self.counters = {"rx_frames": 0, "rx_unknown": 0, "rx_cap_hit": 0, "error_frames": 0,
                         "error_warnings": 0, "tx_frames": 0, "tx_errors": 0, "bus_restarts": 0}
        self._feedback_log: list | None = None    # (axis index, q, qd) per decode when recording
        # "rx_backlog": [True] while the last poll stopped at max_rx_per_cycle (frames still
        # queued), so that a start-up check does not count an incomplete window
        self._rx_backlog = [False]
        shared: dict[str, Any] = {"rx_backlog": self._rx_backlog}
        self.profiles: list[DriveProfile] = []
        self.dispatch: dict[str, dict[int, Callable]] = {name: {} for name in self.buses}
        self._tx = {name: self._make_tx(name) for name in self.buses}
        for i, axis in enumerate(cfg.axes):
            p = make_profile(axis, cfg, self._tx[axis.bus], shared)
            self.profiles.append(p)
        # The feedback block (hil/feedback_block.py) of the axes whose cyclic feedback
        # hil/_slcan.c decodes, per bus the table of their ids, and the health plan of
        # those axes: (axis index, slot, conditioner), filled below.
        self.block = shared.get("feedback_block")
        # CFMMR_HIL_FEEDBACK=python (or no hil/_slcan.c): every frame through the profiles'
        # Python decoders, health, pull and writes frame by frame (as before the block)
        self.native_feedback = feedback_block.in_use()
        self._fast_ids: dict[str, dict[int, int]] = {name: {} for name in self.buses}
        self._fast_names: dict[str, dict] = {}
        self._in_block: set[int] = set()
        for i, (axis, p) in enumerate(zip(cfg.axes, self.profiles)):
            ids = p.fast_ids() if self.block is not None and len(cfg.axes) <= 64 and self.native_feedback else {}
            if ids:
                self._fast_ids[axis.bus].update(ids)
                self._fast_names[axis.bus] = type(p).fast_names
                self._in_block.add(i)
        self._fast: dict[str, tuple | None] = {}
        self.readers: list[SignalReader] = []
        groups: dict[tuple, list] = {}
        for s in cfg.signals:
            groups.setdefault((s.bus, s.file, s.message), []).append(s)
        self._fast_readers: dict[str, list[tuple]] = {name: [] for name in self.buses}
        for (bus, _, _), sigs in groups.items():
            r = SignalReader(cfg, sigs)
            self.readers.append(r)
            self.dispatch[bus][r.frame_id] = r.on_frame
            spec = reader_spec(r) if self.native_feedback else None
            if spec is not None:               # its frames decoded in C too (hil/_slcan.c reader_frame)
                self._fast_ids[bus][r.frame_id] = 4 * len(self._fast_readers[bus]) + KIND_READER
                self._fast_readers[bus].append(spec)
        if self.block is None and any(self._fast_readers.values()):
            self.block = FeedbackBlock()       # no axis of the block: the readers' table alone
        self._bind_decoders()
        n = len(cfg.axes)
        self.conditioners = [Conditioner(a.torque_limit_nm / a.gear_ratio, a.torque_slew_nm_per_s / a.gear_ratio, self.h)
                             for a in cfg.axes]
        # per axis, bound once for _evaluate: (index, profile, axis, state, feedback timeout,
        # whether hil/_slcan.c health() evaluates it)
        self._health = [(i, p, p.axis, p.state, p.axis.feedback_timeout_s, i in self._in_block)
                        for i, p in enumerate(self.profiles)]
        self._plan = tuple((i, self.profiles[i].state.slot, self.conditioners[i]) for i in sorted(self._in_block))
        self._all_in_block = len(self._in_block) == n
        # per axis, bound once for _write_active: (index, profile, conditioner, direction, gear ratio)
        self._chain = [(i, p, c, p.axis.direction, p.axis.gear_ratio)
                       for i, (p, c) in enumerate(zip(self.profiles, self.conditioners))]
        self.tau_cmd = [0.0] * n          # wheel side, from the FMUs
        self.tau_applied = [0.0] * n      # wheel side, after the chain
        self.saturated = [False] * n
        self.valid = [False] * n
        self.age = array("d", [math.inf] * n)     # a float per axis, written in place (also by C)
        self.max_age = 0.0
        self._torque_high_since = [math.inf] * n
        self._safe_stop_t0 = 0.0
        self._standstill_since = math.inf
        self._active_since = math.inf
        self._ramp = False
        # Per (bus, profile class): the profile's blocking set-up and its per-cycle bus
        # duties after every axis (e.g. CiA 402: SYNC last, master heartbeat).
        self._groups: dict[tuple[str, type], list[DriveProfile]] = {}
        for axis, p in zip(cfg.axes, self.profiles):
            self._groups.setdefault((axis.bus, type(p)), []).append(p)
        self.bus_masters = [m for (bname, cls) in self._groups
                             if (m := cls.bus_master(cfg, self._tx[bname])) is not None]
        # Buses that can send a cycle's frames in one write (hil/can_compat.py): batched
        # from start-up on (the blocking set-up before, e.g. CiA 402 SDO, needs each
        # request on the wire at once), flushed at the end of every write().
        self._deferring = [(name, b) for name, b in self.buses.items() if hasattr(b, "flush_deferred")]
        # The cycle's torque frames in one C call (hil/can_compat.py put_torque_lines) when
        # every axis is an ODrive axis of the block on one bus that batches its writes:
        # (bus, the Set_Input_Torque ids in axis order, the motor-side torques).
        self._torque_batch = None
        if self._all_in_block and len(self.buses) == 1:
            (bus,) = self.buses.values()
            if hasattr(bus, "put_torque_lines"):
                self._torque_batch = (bus, tuple(p.torque_msg.arbitration_id for p in self.profiles), [0.0] * n)
        # Per bus, bound once: its dispatch table and the transport's bulk receive if it has one.
        self._bind_rx()

    def _bind_rx(self) -> None:
        self._rx = [(name, b, self.dispatch[name], getattr(b, "drain", None), self._fast.get(name))
                    for name, b in self.buses.items()]

    # ------------------------------------------------------------------ context manager
    def __enter__(self) -> "Gateway":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.shutdown()

    def close(self) -> None:
        """Close the buses this gateway opened (idempotent; no frame is sent)."""
        if self._closed:
            return
        self._closed = True
        if self._own_buses:
            for bus in self.buses.values():
                try:
                    bus.shutdown()
                except Exception:  # noqa: BLE001 - keep closing the others
                    pass

    # ------------------------------------------------------------------ helpers
    def _make_tx(self, bname: str) -> Callable[[can.Message], bool]:
        send = self.buses[bname].send       # bound once: the buses are fixed for the gateway's life
        counters = self.counters

        def tx(msg: can.Message) -> bool:
            if not self.tx_enabled:
                return False
            try:
                send(msg)
            except (can.CanError, OSError) as exc:
                counters["tx_errors"] += 1
                self._fault(FaultClass.C, None, f"send() failed on bus {bname!r}: {exc}")
                return False
            counters["tx_frames"] += 1
            return True
        return tx

    @property
    def feedback_log(self) -> list | None:
        """(axis index, q, qd) of every accepted reading while a list is set (replay tests)."""
        return self._feedback_log

    @feedback_log.setter
    def feedback_log(self, log: list | None) -> None:
        self._feedback_log = log
        self._bind_decoders()

    def _bind_decoders(self) -> None:
        """The axes' entries of the dispatch tables (in place: ``_rx`` holds the tables):
        each profile's ``on_frame`` itself, or through the logging wrapper while a
        feedback log is kept, so the per-frame path has no extra call otherwise."""
        for i, (axis, p) in enumerate(zip(self.cfg.axes, self.profiles)):
            for cid in p.rx_ids():
                self.dispatch[axis.bus][cid] = self._decoder(i, p) if self._feedback_log is not None else p.on_frame
        # the C decode of the cyclic feedback: off while a feedback log is kept (every
        # reading then goes through the logging wrapper)
        self._fast = {bname: self.block.fast_args(self.block.id_table(ids), self._fast_names.get(bname, {}),
                                                  tuple(self._fast_readers[bname]))
                      for bname, ids in self._fast_ids.items() if ids and self._feedback_log is None}
        if hasattr(self, "_rx"):
            self._bind_rx()

    def _decoder(self, i: int, p: DriveProfile) -> Callable[[can.Message, float], None]:
        def decode(msg: can.Message, now: float) -> None:
            n = p.state.fb_count
            p.on_frame(msg, now)
            if self._feedback_log is not None and p.state.fb_count != n:
                self._feedback_log.append((i, p.state.q, p.state.qd))
        return decode

    def axis_index(self, name: str) -> int:
        for i, a in enumerate(self.cfg.axes):
            if a.name == name:
                return i
        raise KeyError(f"no axis {name!r}; axes: {[a.name for a in self.cfg.axes]}")

    def _fault(self, klass: str, axis: str | None, cause: str) -> None:
        now = self._now
        if self.mode == Mode.FAULTED and klass not in (FaultClass.C, FaultClass.E):
            return
        self.faults.append(Fault(self.cycle_index, now, klass, axis, cause))
        if klass == FaultClass.A:
            if self.mode == Mode.ACTIVE:
                self.mode = Mode.SAFE_STOP
                self._safe_stop_t0 = now
                self._standstill_since = math.inf
            return
        if klass == FaultClass.C:
            self.tx_enabled = False
        else:
            self._pending_disarm = True
        self.mode = Mode.FAULTED

    # ------------------------------------------------------------------ life cycle
    def configure(self) -> None:
        """Blocking set-up before the loop, per bus and profile (``configure_bus``; e.g.
        CiA 402 SDO checks over a canopen client)."""
        self._now = self.clock.now()
        try:
            for (bname, cls), profiles in self._groups.items():
                cls.configure_bus(self.buses[bname], profiles)
        except StartupError as exc:
            self.startup_error = str(exc)
            self.faults.append(Fault(0, self._now, FaultClass.CONFIG, None, str(exc)))
            self.mode = Mode.FAULTED
            raise
        self.mode = Mode.CONFIGURED

    def activate(self) -> None:
        """Start the verification + arming stepper (progresses in write())."""
        if self.mode not in (Mode.CONFIGURED,):
            raise RuntimeError(f"activate() needs CONFIGURED, gateway is {self.mode.name}")
        self._begin_startup(ramp=False)

    def _begin_startup(self, ramp: bool) -> None:
        # Frames queued before this point (e.g. while the FMUs loaded) are history, not
        # observations: counting them would fake heartbeat rates in the start-up checks.
        for bus in self.buses.values():
            for _ in range(100000):
                if bus.recv(0.0) is None:
                    break
        now = self.clock.now()
        self._now = now
        for _, b in self._deferring:
            b.defer_writes = True
        self.mode = Mode.STARTUP
        self._ramp = ramp
        self.startup_error = None
        for i, p in enumerate(self.profiles):
            p.startup_begin(now, verify=True)
            self.conditioners[i].reset()
            self._torque_high_since[i] = math.inf

    def estop(self) -> None:
        """Software E-stop: acted on in this cycle's write(); latches FAULTED."""
        self.estop_asserted = True
        self._estop_done = False

    def release_estop(self) -> None:
        self.estop_asserted = False

    def reset(self) -> None:
        """Operator re-arm. Refused (RuntimeError naming why) unless every interlock holds."""
        now = self.clock.now()
        reasons = []
        if self.estop_asserted:
            reasons.append("E-stop still asserted")
        thr = self.cfg.safety.rearm_requires_zero_cmd_nm
        for a, t in zip(self.cfg.axes, self.tau_cmd):
            if not math.isfinite(t) or abs(t) > thr:
                reasons.append(f"{a.name}: torque command {t!r} N.m exceeds {thr} N.m (reset the controllers first)")
        if self.bus_off:
            reasons.append("bus-off not recovered")
        for a, p in zip(self.cfg.axes, self.profiles):
            if now - p.state.pos_time > a.feedback_timeout_s:
                reasons.append(f"{a.name}: feedback stale")
        if self.mode not in (Mode.FAULTED, Mode.CONFIGURED):
            reasons.append(f"gateway is {self.mode.name}, not FAULTED")
        if reasons:
            raise RuntimeError("reset refused: " + "; ".join(reasons))
        self.tx_enabled = True
        self._pending_disarm = False
        self._diag_axes.clear()
        self._begin_startup(ramp=True)

    def shutdown(self) -> None:
        """Disarm every axis (if the bus allows) and close the buses this gateway opened;
        safe to call twice."""
        if self._closed:
            return
        self._now = self.clock.now()
        try:
            if self.tx_enabled and self.mode in (Mode.STARTUP, Mode.ACTIVE, Mode.SAFE_STOP, Mode.FAULTED):
                for p in self.profiles:
                    self._guarded(p.disarm, self._now)
                self._tail(self._now)
                self._flush()
        finally:
            self.mode = Mode.DISCONNECTED
            self.close()

    def interrupt(self, cause: str) -> None:
        """Operator stop (SIGINT/SIGTERM), not a fault: from ACTIVE the configured safe
        stop (as class A), then disarm and latch FAULTED; while arming, disarm at once."""
        self.stop_cause = cause
        self.warnings.append(f"cycle {self.cycle_index}: {cause}")
        if self.mode == Mode.ACTIVE:
            self.mode = Mode.SAFE_STOP
            self._safe_stop_t0 = self._now
            self._standstill_since = math.inf
        elif self.mode == Mode.STARTUP:
            self._pending_disarm = True
            self.mode = Mode.FAULTED

    # ------------------------------------------------------------------ the cycle
    def poll(self) -> None:
        """Drain RX (capped per bus), decode, evaluate health; outputs are then current."""
        now = self.clock.now()
        self._now = now
        self._receive(now)
        self._evaluate(now)

    def prepoll(self) -> None:
        """Drain RX and decode, without the health evaluation (the early poll before a
        deadline, hil/loop.py): the cycle's ``poll`` evaluates once, at the deadline,
        over everything received, so that a flag a frame raised (a jump, a refused
        reading) still marks the cycle's feedback invalid."""
        now = self.clock.now()
        self._now = now
        self._receive(now)

    def _receive(self, now: float) -> None:
        cap = self.cfg.realtime.max_rx_per_cycle
        c = self.counters
        capped = False
        for bname, bus, table, drain, fast in self._rx:
            if drain is not None:
                # The transport's bulk receive (hil/can_compat.py: SLCAN): every pending
                # frame straight to its handler, no can.Message built per frame; with
                # ``fast``, the cyclic feedback of the block's axes decoded in C.
                try:
                    n, unknown = drain(table, now, cap, fast)
                except (can.CanError, OSError, ValueError) as exc:      # ValueError: a malformed line
                    self._fault(FaultClass.C, None, f"recv() failed on bus {bname!r}: {exc}")
                    continue
                c["rx_unknown"] += unknown
                if n >= cap:
                    c["rx_cap_hit"] += 1
                    capped = True
                c["rx_frames"] += n
                continue
            n = 0
            native = can_compat._native if fast is not None else None
            while n < cap:
                try:
                    msg = bus.recv(0.0)
                except (can.CanError, OSError) as exc:
                    self._fault(FaultClass.C, None, f"recv() failed on bus {bname!r}: {exc}")
                    break
                if msg is None:
                    break
                n += 1
                if msg.is_error_frame:
                    self._on_error_frame(bname, msg)
                    continue
                if native is not None and native.feed(fast, msg, now):   # the block's feedback, in C
                    continue
                handler = table.get(msg.arbitration_id)
                if handler is None:
                    c["rx_unknown"] += 1
                else:
                    handler(msg, now)
            else:
                c["rx_cap_hit"] += 1
                capped = True
            c["rx_frames"] += n
        self._rx_backlog[0] = capped

    def _on_error_frame(self, bname: str, msg: can.Message) -> None:
        self.counters["error_frames"] += 1
        flags = msg.arbitration_id
        if flags & CAN_ERR_BUSOFF:
            self.bus_off = True
            self._fault(FaultClass.C, None, f"bus-off on bus {bname!r} (CAN_ERR_BUSOFF)")
        elif flags & CAN_ERR_RESTARTED:
            # The controller is back, but every drive is in an unknown state: stay FAULTED.
            self.bus_off = False
            self.counters["bus_restarts"] += 1
            self.warnings.append(f"cycle {self.cycle_index}: bus {bname!r} restarted; reset() needed")
        elif flags & CAN_ERR_CRTL:
            self.counters["error_warnings"] += 1

    def _evaluate(self, now: float) -> None:
        sft = self.cfg.safety
        active = self.mode == Mode.ACTIVE or self.mode == Mode.SAFE_STOP
        max_age = 0.0
        valid, ages, high = self.valid, self.age, self._torque_high_since
        frozen = sft.frozen_timeout_s
        c = can_compat._native
        mask = 0
        in_c = c is not None and bool(self._plan)
        if in_c:
            # the block's axes in C (hil/_slcan.c health): valid, age, the flags cleared, and
            # the axes whose checks below must run (a fault or a warning to name)
            blk = self.block
            mask = c.health(blk.d, blk.i, blk.p, self._plan, now, active, frozen, self.h, sft.saturation_warn_s,
                            high, valid, ages, blk.max_age)
            max_age = blk.max_age[0]
            if not mask and self._all_in_block:
                self.max_age = max_age
                return
        for i, p, a, st, timeout, in_block in self._health:
            if in_c and in_block:
                if not mask >> i & 1:
                    continue
                age = now - st.pos_time          # as health() computed it, for the messages
                fresh = age <= timeout
            else:
                age = now - st.pos_time
                fresh = age <= timeout
                valid[i] = fresh and not st.jump and not st.rejected_now
                st.jump = False
                st.rejected_now = False
                ages[i] = age
                if age > max_age and st.fb_count:
                    max_age = age
                if not active:
                    continue
            if not fresh:
                self._fault(FaultClass.B, a.name, f"feedback stale: age {age * 1e3:.0f} ms > {a.feedback_timeout_s * 1e3:.0f} ms")
                continue
            since = high[i]
            pc = st.payload_change_time
            if now - (since if since >= pc else pc) > frozen:      # max(since, pc), as before
                self._fault(FaultClass.B, a.name, f"frozen feedback: payload unchanged for {sft.frozen_timeout_s * 1e3:.0f} ms "
                                                  f"while |tau| > {sft.frozen_min_torque_nm} N.m")
                continue
            problem = p.drive_fault(now)
            if problem:
                self._diag_axes.add(i)
                self._fault(FaultClass.B, a.name, problem)
            if self.conditioners[i].saturated_cycles * self.h > sft.saturation_warn_s:
                self.warnings.append(f"cycle {self.cycle_index}: {a.name} saturated for more than {sft.saturation_warn_s} s")
                self.conditioners[i].saturated_cycles = 0
        self.max_age = max_age

    def write(self) -> None:
        """Safety chain and TX for this cycle, according to the mode. Nothing escapes:
        an exception inside (a codec refusing a value, a profile bug) is a class A
        fault naming it, every axis is disarmed and the gateway latches FAULTED."""
        now = self.clock.now()
        self._now = now
        try:
            self._write(now)
        except Exception as exc:  # noqa: BLE001 - the loop must reach its safe state, never unwind
            self._internal_fault(now, f"write() failed: {type(exc).__name__}: {exc}")
        self._flush()
        self.cycle_index += 1

    def _flush(self) -> None:
        for bname, bus in self._deferring:
            try:
                bus.flush_deferred()
            except (can.CanError, OSError) as exc:
                self.counters["tx_errors"] += 1
                self._fault(FaultClass.C, None, f"send() failed on bus {bname!r}: {exc}")

    def _guarded(self, fn: Callable[[float], None], now: float) -> None:
        try:
            fn(now)
        except Exception as exc:  # noqa: BLE001 - one axis' failure must not stop the others' disarm
            self.warnings.append(f"cycle {self.cycle_index}: {getattr(fn, '__qualname__', fn)} failed: "
                                 f"{type(exc).__name__}: {exc}")

    def _internal_fault(self, now: float, cause: str) -> None:
        self.faults.append(Fault(self.cycle_index, now, FaultClass.A, None, cause))
        self.mode = Mode.FAULTED
        self._pending_disarm = False
        if self.tx_enabled:
            for p in self.profiles:
                self._guarded(p.disarm, now)
            try:
                self._tail(now)
            except Exception:  # noqa: BLE001
                pass
        self._zero_outputs()

    def _write(self, now: float) -> None:
        if self.tx_enabled:
            if self.estop_asserted and not self._estop_done:
                for p in self.profiles:
                    p.estop(now)
                self._estop_done = True
                self._fault(FaultClass.E, None, "software E-stop asserted")
                self._pending_disarm = False
                self._zero_outputs()
            elif self.mode == Mode.ACTIVE:
                self._write_active(now)
            elif self.mode == Mode.SAFE_STOP:
                self._write_safe_stop(now)
            elif self.mode == Mode.STARTUP:
                self._step_startup(now)
            elif self.mode == Mode.FAULTED:
                if self._pending_disarm:
                    for p in self.profiles:
                        p.disarm(now)
                    for i in self._diag_axes:
                        self.profiles[i].request_diagnostics(now)
                    self._diag_axes.clear()
                    self._pending_disarm = False
                    self._zero_outputs()
                else:
                    for p in self.profiles:
                        p.hold_safe(now)
            if self.tx_enabled and self.mode != Mode.CONFIGURED:
                self._tail(now)
        else:
            self._zero_outputs()

    def cycle(self) -> None:
        self.poll()
        self.write()

    def _zero_outputs(self) -> None:
        for i in range(len(self.tau_applied)):
            self.tau_applied[i] = 0.0
            self.saturated[i] = False

    def _write_active(self, now: float) -> None:
        for i, t in enumerate(self.tau_cmd):
            if not math.isfinite(t):
                self._fault(FaultClass.A, self.cfg.axes[i].name, f"non-finite torque command {t!r} from the FMU")
        if self.mode != Mode.ACTIVE:
            self._write_safe_stop(now)
            return
        if self._ramp:
            scale = min(1.0, (now - self._active_since) / self.cfg.safety.ramp_in_s)
            if scale >= 1.0:
                self._ramp = False
        else:
            scale = 1.0
        thr = self.cfg.safety.frozen_min_torque_nm
        cmd, applied, saturated, high = self.tau_cmd, self.tau_applied, self.saturated, self._torque_high_since
        inf = math.inf
        batch = self._torque_batch
        taus = batch[2] if batch is not None and batch[0].defer_writes and can_compat._native is not None else None
        # the chain of every axis inline (wheel_to_motor, condition, write, _record_applied
        # with the same expressions): the per-cycle path without a call per step; with
        # ``taus`` the frames are written after the loop, in one call
        for i, p, c, d, g in self._chain:
            c.scale = scale
            tau_m = c.condition(d * cmd[i] / g, True)
            if taus is None:
                p.write(tau_m, now)
            else:
                taus[i] = tau_m
            w = d * tau_m * g
            applied[i] = w
            saturated[i] = c.saturated
            if abs(w) > thr:
                if high[i] == inf:
                    high[i] = now
            else:
                high[i] = inf
        if taus is not None:
            if batch[0].put_torque_lines(batch[1], taus):
                self.counters["tx_frames"] += len(taus)
            else:                      # a torque beyond float32 (never within the limits): the reference's path
                for p, t in zip(self.profiles, taus):
                    p.write(t, now)

    def _record_applied(self, i, a, c, tau_m, now, thr) -> None:
        w = a.direction * tau_m * a.gear_ratio
        self.tau_applied[i] = w
        self.saturated[i] = c.saturated
        if abs(w) > thr:
            if self._torque_high_since[i] == math.inf:
                self._torque_high_since[i] = now
        else:
            self._torque_high_since[i] = math.inf

    def _write_safe_stop(self, now: float) -> None:
        sft = self.cfg.safety
        if sft.safe_stop == "disarm" or now - self._safe_stop_t0 > sft.safe_stop_timeout_s:
            if sft.safe_stop != "disarm":
                self.warnings.append(f"cycle {self.cycle_index}: safe stop timed out after {sft.safe_stop_timeout_s} s; disarming")
            self._finish_safe_stop(now)
            return
        still = True
        for i, p in enumerate(self.profiles):
            a = p.axis
            qd = p.state.qd if math.isfinite(p.state.qd) else 0.0
            if abs(qd) >= sft.standstill_rad_s:
                still = False
            tau_w = -sft.damping_nm_per_rad_s * qd if sft.safe_stop == "damping" else 0.0
            c = self.conditioners[i]
            tau_m = c.condition(a.wheel_to_motor(tau_w), True)
            p.write(tau_m, now)
            self._record_applied(i, a, c, tau_m, now, math.inf)
        if still:
            if self._standstill_since == math.inf:
                self._standstill_since = now
            if now - self._standstill_since >= sft.standstill_hold_s - 1e-9:
                self._finish_safe_stop(now)
        else:
            self._standstill_since = math.inf

    def _finish_safe_stop(self, now: float) -> None:
        for p in self.profiles:
            p.disarm(now)
        self._zero_outputs()
        self.mode = Mode.FAULTED

    def _step_startup(self, now: float) -> None:
        ready = True
        try:
            for p in self.profiles:
                if not p.startup_step(now):
                    ready = False
        except StartupError as exc:
            self.startup_error = str(exc)
            for p in self.profiles:
                p.disarm(now)
            self.faults.append(Fault(self.cycle_index, now, FaultClass.CONFIG, None, str(exc)))
            self.mode = Mode.FAULTED
            return
        if ready:
            self.mode = Mode.ACTIVE
            self._active_since = now

    def _tail(self, now: float) -> None:
        """The profiles' per-bus duties after every axis' setpoint (CiA 402: SYNC last)."""
        for m in self.bus_masters:
            m.tail(now)

    # ------------------------------------------------------------------ outputs
    def strain_value(self, port: str, default: float) -> float:
        for r in self.readers:
            if port in r.values:
                return r.values[port]
        return default

    def status(self) -> dict[str, Any]:
        return {"mode": self.mode.name, "faults": [str(f) for f in self.faults], "warnings": list(self.warnings),
                "stop_cause": self.stop_cause,
                "startup_error": self.startup_error, "counters": dict(self.counters),
                "axes": {p.axis.name: {"drive_status": p.state.drive_status, "malformed": p.state.malformed,
                                       "invalid_feedback": p.state.invalid_feedback,
                                       "reset_events": p.state.reset_events, "detail": p.state.detail,
                                       "feedback_frames": p.state.fb_count, "heartbeats": p.state.hb_count}
                         for p in self.profiles}}


def run_startup(gw: Gateway, advance: Callable[[], None], max_cycles: int = 500) -> None:
    """Step ``gw`` (and the world via ``advance``) until ACTIVE; raise StartupError if refused."""
    for _ in range(max_cycles):
        gw.poll()
        gw.write()
        if gw.mode == Mode.ACTIVE:
            return
        if gw.mode == Mode.FAULTED:
            raise StartupError(gw.startup_error or "; ".join(str(f) for f in gw.faults))
        advance()
    raise StartupError(f"gateway not ACTIVE after {max_cycles} cycles (mode {gw.mode.name})")


__all__ = ["Gateway", "run_startup", "ManualClock", "MonotonicClock"]
