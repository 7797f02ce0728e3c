"""Gateway + emulated drives + plant wired together, in lockstep or wall-clock time.

``Harness(cfg, plant)`` opens two handles on each configured bus (python-can's
``virtual`` delivers every frame to every other handle on the channel): one for
the gateway (optionally wrapped in :class:`FaultyBus`), one for the rig, and
adds one emulated face per axis by its profile. Lockstep cycle (docs/hil-can.md 9.2):
``gateway.poll()`` -> torques in -> ``gateway.write()`` -> ``rig.advance(h)``.
"""
from __future__ import annotations

from typing import Any, Callable, Sequence

import can

from ..config import GatewayConfig
from .dbc_face import strain_layout
from .rig import EmulatedRig
from ..gateway import Gateway, run_startup
from ..rt import ManualClock, MonotonicClock
from ..transport import FaultyBus, open_bus


class Harness:
    def __init__(self, cfg: GatewayConfig, plant: Any, *, lockstep: bool = True, faulty: bool = False, seed: int = 0,
                 plant_dt: float | None = None, tick_s: float = 0.001, add_faces: bool = True,
                 face_kwargs: dict[str, dict] | None = None, strain_board: str | None = None):
        if len(cfg.buses) != 1:
            raise ValueError("Harness supports one bus")
        self.cfg = cfg
        self.h = cfg.period_s
        self.clock = ManualClock() if lockstep else MonotonicClock(cfg.realtime.spin_us * 1e-6)
        self.lockstep = lockstep
        (bname, bcfg), = cfg.buses.items()
        if bcfg.kwargs.get("interface") != "virtual":
            raise ValueError(f"Harness needs a 'virtual' bus, bus {bname!r} is {bcfg.kwargs.get('interface')!r}")
        kw = dict(bcfg.kwargs)
        self.rig = None
        self.gw_raw: can.BusABC | None = None
        self.rig_bus: can.BusABC | None = None
        self.gw_bus: can.BusABC | None = None
        try:
            self.gw_raw = open_bus(kw)
            self.rig_bus = open_bus(kw)
            self.gw_bus = FaultyBus(self.gw_raw, self.clock, seed) if faulty else self.gw_raw
            self._build(cfg, plant, bname, tick_s, plant_dt, add_faces, face_kwargs, strain_board)
        except BaseException:
            self.close()        # the buses opened before the failure are not leaked
            raise

    def _build(self, cfg, plant, bname, tick_s, plant_dt, add_faces, face_kwargs, strain_board) -> None:
        self.rig = EmulatedRig(self.rig_bus, plant, self.clock, tick_s=tick_s, plant_dt=plant_dt)
        self.plant = plant
        if add_faces:
            self.rig.add_faces(cfg, face_kwargs)
        if strain_board:
            self.rig.add_strain_board(strain_board, periods={s.message: s.period_ms / 1000 for s in cfg.signals},
                                      layout=strain_layout(cfg.signals))
        self.gateway = Gateway(cfg, clock=self.clock, buses={bname: self.gw_bus})
        self.cycles = 0

    @property
    def faulty(self) -> FaultyBus:
        if not isinstance(self.gw_bus, FaultyBus):
            raise RuntimeError("harness built without faulty=True")
        return self.gw_bus

    def start(self, max_cycles: int = 500) -> None:
        """configure (SDO served by a helper thread), activate, step until ACTIVE."""
        with self.rig.serving():
            self.gateway.configure()
        self.gateway.activate()
        if self.lockstep:
            run_startup(self.gateway, lambda: self.rig.advance(self.h), max_cycles)
            self.rig.advance(self.h)
        else:
            import time
            run_startup(self.gateway, lambda: time.sleep(self.h), max_cycles)

    def step(self, torques: Sequence[float] | Callable[[Gateway], Sequence[float]] | None = None, *,
             send: bool = True) -> None:
        """One lockstep cycle; ``send=False`` models a hung loop (no poll/write at all)."""
        gw = self.gateway
        if send:
            gw.poll()
            if torques is not None:
                values = torques(gw) if callable(torques) else torques
                for i, t in enumerate(values):
                    gw.tau_cmd[i] = t
            gw.write()
        self.rig.advance(self.h)
        self.cycles += 1

    def run(self, seconds: float, torques: Any = None, **kw: Any) -> None:
        for _ in range(round(seconds / self.h)):
            self.step(torques, **kw)

    def close(self) -> None:
        """Stop the rig's thread and close both handles; idempotent."""
        if self.rig is not None:
            self.rig.stop()
        for bus in {id(b): b for b in (self.gw_bus, self.gw_raw, self.rig_bus) if b is not None}.values():
            try:
                bus.shutdown()
            except Exception:  # noqa: BLE001 - closing twice is harmless
                pass

    def __enter__(self) -> "Harness":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
