"""The gateway configuration as hil/config.py returns it: frozen dataclasses, one
per TOML table (bus, realtime, safety, axis, signal) and the whole
`GatewayConfig`. The drive profiles read them; the loader builds them.

A profile's own settings are plain fields: ``AxisConfig.settings`` (its ``[axis]
<section>.*`` keys) and ``GatewayConfig.tables[<table>]`` (its top-level table), read
typed through ``axis.settings_as(OdriveConfig)`` and ``cfg.table_as("canopen",
CanopenConfig)``, which check the type and name the axis or table when it is wrong.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, TypeVar

T = TypeVar("T")


@dataclass(frozen=True)
class BusConfig:
    name: str
    kwargs: Mapping[str, Any]

    @property
    def interface(self) -> str:
        return str(self.kwargs["interface"])


@dataclass(frozen=True)
class RealtimeConfig:
    """Loop pacing and overrun policy (docs/hil-can.md 5.5, 5.6, 8.2 step 9)."""

    spin_us: float = 200.0
    #: wake this long before each deadline and drain RX then (poll), so that the cycle
    #: at the deadline decodes only what arrived since; 0: off (hil/loop.py)
    prepoll_us: float = 0.0
    sched_fifo_priority: int = 0
    cpu_affinity: tuple[int, ...] = ()
    gc: str = "freeze_and_disable"
    max_catch_up: int = 1
    lag_fault_s: float = 0.020
    max_consecutive_overruns: int = 3
    max_rx_per_cycle: int = 64
    startup_timeout_s: float = 2.0


@dataclass(frozen=True)
class SafetyConfig:
    """Safe stop and plausibility thresholds (docs/hil-can.md 5.2, 8.5, 8.6)."""

    safe_stop: str = "damping"
    damping_nm_per_rad_s: float = 0.02
    standstill_rad_s: float = 0.05
    standstill_hold_s: float = 0.2
    safe_stop_timeout_s: float = 1.5
    rearm_requires_zero_cmd_nm: float = 0.05
    frozen_timeout_s: float = 0.2
    frozen_min_torque_nm: float = 0.05
    saturation_warn_s: float = 2.0
    ramp_in_s: float = 0.5


@dataclass(frozen=True)
class AxisConfig:
    name: str
    profile: str
    bus: str
    node_id: int
    direction: int
    gear_ratio: float
    torque_limit_nm: float          # wheel side
    torque_slew_nm_per_s: float     # wheel side
    feedback_timeout_s: float
    heartbeat_timeout_s: float
    torque_port: str | None
    position_port: str | None
    feedback_max_speed_rad_s: float = 200.0     # a reading beyond is refused (wheel side)
    feedback_max_position_rad: float = 1e6
    section: str | None = None                  # the profile's settings key, e.g. "odrive"
    settings: Any = None                        # its Settings dataclass instance (None: no section)

    def settings_as(self, kind: type[T]) -> T:
        """The profile's settings as ``kind`` (its ``Settings`` class); TypeError naming
        the axis and its profile when they are of another kind (or absent)."""
        if not isinstance(self.settings, kind):
            raise TypeError(f"axis {self.name!r} ({self.profile}) has no {kind.__name__} settings "
                            f"(its section: {self.section or 'none'})")
        return self.settings

    def wheel_to_motor(self, tau_wheel: float) -> float:
        """tau_m = dir tau_w / G (docs/hil-can.md 3.4 'Units')."""
        return self.direction * tau_wheel / self.gear_ratio


@dataclass(frozen=True)
class SignalConfig:
    """One generic DBC RX signal mapped to a gateway output (e.g. strain1)."""

    port: str
    bus: str
    file: str
    message: str
    signal: str
    scale: float = 1.0
    offset: float = 0.0
    timeout_s: float = 0.05
    counter_signal: str | None = None
    period_ms: float = 10.0         # the board's period for this message (its firmware setting)


@dataclass(frozen=True)
class GatewayConfig:
    source: str
    replaces: str
    strain: str
    period_s: float
    buses: Mapping[str, BusConfig]
    realtime: RealtimeConfig
    safety: SafetyConfig
    axes: tuple[AxisConfig, ...]
    signals: tuple[SignalConfig, ...] = ()
    tables: Mapping[str, Any] = field(default_factory=dict)   # profile-owned top-level tables

    def table_as(self, name: str, kind: type[T]) -> T:
        """The profile-owned top-level table ``[name]`` as ``kind`` (its ``Table`` class),
        e.g. ``table_as("canopen", CanopenConfig)``; KeyError naming the tables there are."""
        table = self.tables.get(name)
        if not isinstance(table, kind):
            raise KeyError(f"gateway configuration {self.source} has no [{name}] table of "
                           f"{kind.__name__} (tables: {', '.join(sorted(self.tables)) or 'none'})")
        return table

    def axis(self, name: str) -> AxisConfig:
        for a in self.axes:
            if a.name == name:
                return a
        raise KeyError(name)

    def base_dir(self) -> Path:
        p = Path(self.source)
        return p.parent if p.suffix else Path.cwd()
