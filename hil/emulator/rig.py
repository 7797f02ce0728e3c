"""A set of emulated drives on one python-can bus with a plant behind them
(docs/hil-can.md 9.1-9.2).

* lockstep: :meth:`EmulatedRig.advance` moves a shared :class:`ManualClock` by h in
  ``tick_s`` substeps: commands received at the start apply, drives update
  (watchdogs), the plant steps every ``plant_dt``, cyclic frames due are sent.
  Deterministic, faster than real time, one thread.
* wall clock: :meth:`start` runs the same substep on an absolute-deadline thread
  (soak, jitter, cross-process tests); :meth:`serving` answers SDO from a helper
  thread while a lockstep gateway runs its blocking CiA 402 start-up.
"""
from __future__ import annotations

import contextlib
import threading
import time
from typing import Any, Iterator

import can

from ..config import resolve_dbc_path
from .cia402_face import Cia402Face
from .core import DriveParams
from .dbc_face import DbcAxisFace, StrainBoardFace
from .odrive_face import OdriveFace

# ODrive firmware 0.6 factory settings of axis.config.can.encoder_msg_rate_ms and
# heartbeat_msg_rate_ms: what an emulated drive sends before the gateway sets them.
ODRIVE_DEFAULT_ENCODER_MS = 10.0
ODRIVE_DEFAULT_HEARTBEAT_MS = 100.0


class EmulatedRig:
    def __init__(self, bus: can.BusABC, plant: Any, clock: Any, *, tick_s: float = 0.001, plant_dt: float | None = None):
        if tick_s <= 0:
            raise ValueError(f"tick_s must be positive, got {tick_s}")
        self.bus = bus
        self.plant = plant
        self.clock = clock
        self.tick = tick_s
        self.plant_dt = plant_dt or tick_s
        self._plant_every = max(1, round(self.plant_dt / tick_s))
        self.faces: list[Any] = []
        self.drives: list[Any] = []
        self._dispatch: dict[int, list[Any]] = {}
        self._ticks = 0
        self._t_base = clock.now()
        self._lock = threading.RLock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.rx_frames = 0
        self.wall_lateness_max = 0.0
        # False holds the plant still (e.g. while the gateway arms, so an emulated
        # run starts from the same plant state as a co-simulation at t = 0).
        self.plant_running = True
        self.on_plant_step: Any = None     # called after every plant step (e.g. publish the ground truth)

    # -- building -------------------------------------------------------------------
    def bus_for_faces(self) -> can.BusABC:
        return self.bus

    def send(self, msg: can.Message) -> None:
        self.bus.send(msg)

    def add(self, face: Any) -> Any:
        self.faces.append(face)
        if getattr(face, "core", None) is not None:
            self.drives.append(face)
        for cid in face.ids():
            self._dispatch.setdefault(cid, []).append(face)
        return face

    def add_odrive(self, axis: Any, **kw: Any) -> OdriveFace:
        if "watchdog_timeout_s" in kw or "feed_on" in kw:
            kw["params"] = DriveParams(watchdog_timeout_s=kw.pop("watchdog_timeout_s", axis.settings.watchdog_timeout_s),
                                       feed_on=kw.pop("feed_on", "setpoints"))
        kw.setdefault("params", DriveParams(watchdog_timeout_s=axis.settings.watchdog_timeout_s))
        o = axis.settings
        rates = {ep: which for ep, which in ((o.encoder_rate_endpoint, "encoder"), (o.heartbeat_rate_endpoint, "heartbeat"))
                 if ep is not None}
        if rates:
            # the gateway sets these over RxSdo: the drive starts at the firmware's defaults
            kw.setdefault("rate_endpoints", rates)
            kw.setdefault("encoder_ms", ODRIVE_DEFAULT_ENCODER_MS if o.encoder_rate_endpoint is not None
                          else o.expect_encoder_ms)
            kw.setdefault("heartbeat_ms", ODRIVE_DEFAULT_HEARTBEAT_MS if o.heartbeat_rate_endpoint is not None
                          else o.expect_heartbeat_ms)
        else:
            # a drive commissioned as the gateway file declares (docs/hardware.md section 4)
            kw.setdefault("encoder_ms", o.expect_encoder_ms)
            kw.setdefault("heartbeat_ms", o.expect_heartbeat_ms)
        return self.add(OdriveFace(self, axis, **kw))

    def add_cia402(self, axis: Any, **kw: Any) -> Cia402Face:
        return self.add(Cia402Face(self, axis, **kw))

    def add_dbc_axis(self, axis: Any, dbc_path: str, **kw: Any) -> DbcAxisFace:
        kw.setdefault("period_s", axis.settings.feedback_period_ms / 1000)
        return self.add(DbcAxisFace(self, axis, dbc_path, **kw))

    def add_strain_board(self, dbc_path: str, **kw: Any) -> StrainBoardFace:
        return self.add(StrainBoardFace(self, dbc_path, **kw))

    def add_faces(self, cfg: Any, face_kwargs: dict[str, dict] | None = None) -> None:
        """One emulated device per axis of ``cfg``, by its profile (``face_kwargs``: per axis name)."""
        face_kwargs = face_kwargs or {}
        for axis in cfg.axes:
            kw = dict(face_kwargs.get(axis.name, {}))
            if axis.profile == "odrive_cansimple":
                self.add_odrive(axis, **kw)
            elif axis.profile == "cia402":
                self.add_cia402(axis, **kw)
            else:
                self.add_dbc_axis(axis, str(resolve_dbc_path(cfg, axis.settings.file)), **kw)

    def face(self, name: str) -> Any:
        for f in self.drives:
            if f.axis.name == name:
                return f
        raise KeyError(name)

    # -- stepping ---------------------------------------------------------------------
    def poll_rx(self, now: float) -> None:
        while True:
            msg = self.bus.recv(0.0)
            if msg is None:
                return
            self.rx_frames += 1
            for f in self._dispatch.get(msg.arbitration_id, ()):
                f.on_frame(msg, now)

    def _substep(self, t: float) -> None:
        plant = self.plant
        for f in self.drives:
            plant.torque[f.axis.name] = f.applied_wheel_torque()
        self._ticks += 1
        if self._ticks % self._plant_every == 0 and self.plant_running:
            plant.step(self.plant_dt)
            if self.on_plant_step is not None:
                self.on_plant_step()
        for f in self.faces:
            f.tick(t)
        self.poll_rx(t)

    def advance(self, h: float) -> None:
        """Lockstep: move the manual clock by h (a multiple of tick_s)."""
        n = round(h / self.tick)
        with self._lock:
            self.poll_rx(self.clock.now())
            for _ in range(n):
                t = self._t_base + (self._ticks + 1) * self.tick
                self.clock.set(t)
                self._substep(t)

    # -- wall clock ----------------------------------------------------------------------
    def start(self) -> None:
        """Run the substeps on a thread at absolute deadlines of the monotonic clock."""
        if self._thread is not None:
            raise RuntimeError("rig already running")
        self._stop.clear()

        def loop() -> None:
            deadline = time.perf_counter()
            while not self._stop.is_set():
                deadline += self.tick
                remaining = deadline - time.perf_counter()
                if remaining > 0:
                    time.sleep(remaining)
                now = time.perf_counter()
                late = now - deadline
                if late > self.wall_lateness_max:
                    self.wall_lateness_max = late
                if late > 0.05:              # far behind (machine stalled): re-base, do not burst
                    deadline = now
                with self._lock:
                    self._substep(now)

        self._thread = threading.Thread(target=loop, name="emulated-rig", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout=2.0)
            self._thread = None

    @contextlib.contextmanager
    def serving(self, period_s: float = 0.0005) -> Iterator[None]:
        """Answer frames (SDO) from a helper thread without advancing time."""
        stop = threading.Event()

        def loop() -> None:
            while not stop.is_set():
                with self._lock:
                    self.poll_rx(self.clock.now())
                time.sleep(period_s)

        th = threading.Thread(target=loop, name="rig-serving", daemon=True)
        th.start()
        try:
            yield
        finally:
            stop.set()
            th.join(timeout=2.0)
