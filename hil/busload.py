"""Rate checks of a gateway file before anything is armed: the CAN bus load of
the loop's steady-state traffic, feedback slower than the loop, and drive
watchdogs too short for the loop's own lateness tolerance (docs/hardware.md,
"Bus load and rates"). ``cfmmr hil --check`` prints the report; every
``cfmmr hil`` run makes it before opening a bus and refuses on an error.

Frame length: the worst-case bit count of a classic CAN 2.0 data frame with
``s`` data bytes, stuff bits included, and the 3-bit interframe space
(Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN) schedulability
analysis: Refuted, revisited and revised", Real-Time Systems 35, 2007, eq. 3):

    C = g + 8 s + 13 + floor((g + 8 s - 1) / 4)

with ``g = 34`` for an 11-bit identifier and ``g = 54`` for a 29-bit one: the
``g + 8 s`` bits from the start of frame to the end of the CRC are exposed to
stuffing (one stuff bit per 4 after the first, in the worst case), the 13 of
CRC delimiter, ACK slot and delimiter, end of frame and interframe space are not.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..orchestrator.problems import Problem
from .config import GatewayConfig, load_dbc, resolve_dbc_path, source_index
from .profiles.base import CyclicFrame, profile_class

LOAD_WARN = 0.70          # warn above this fraction of the bitrate
LOAD_REFUSE = 1.00        # refuse above it: the bus cannot carry one cycle in one period
REFERENCE_BITRATES = (500_000, 1_000_000)   # reported for a bus without a bitrate (virtual)


def frame_bits(dlc: int, extended: bool = False) -> int:
    """Worst-case length in bits of a classic CAN data frame with ``dlc`` bytes (see
    the module docstring for the formula and its source)."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"classic CAN carries 0..8 data bytes, got {dlc}")
    g = 54 if extended else 34
    return g + 8 * dlc + 13 + (g + 8 * dlc - 1) // 4


@dataclass(frozen=True)
class BusFrame:
    """A cyclic frame on one bus, with who sends or consumes it and its rate per cycle."""

    owner: str
    frame: CyclicFrame
    per_cycle: float          # frames per loop cycle (1 for every cycle, h/T otherwise)
    path: tuple               # where its period is set in the gateway file

    @property
    def bits(self) -> int:
        return frame_bits(self.frame.dlc, self.frame.extended)


@dataclass
class BusLoad:
    bus: str
    interface: str
    bitrate: int | None
    frames: list[BusFrame] = field(default_factory=list)

    @property
    def bits_per_cycle(self) -> float:
        return sum(f.bits * f.per_cycle for f in self.frames)

    def load(self, period_s: float, bitrate: int | None = None) -> float:
        """Fraction of ``bitrate`` (default: the bus's) the traffic takes at the loop rate."""
        rate = bitrate or self.bitrate
        return self.bits_per_cycle / period_s / rate

    def max_rate_hz(self, bitrate: int | None = None) -> float:
        """The loop rate at which this traffic fills the bus (with its per-cycle shares held)."""
        return (bitrate or self.bitrate) / self.bits_per_cycle


@dataclass
class RateReport:
    """The figures (one line per bus) and every finding, errors first."""

    period_s: float
    buses: list[BusLoad]
    problems: list[Problem]
    lines: list[str]

    @property
    def errors(self) -> list[Problem]:
        return [p for p in self.problems if p.severity == "error"]

    @property
    def warnings(self) -> list[Problem]:
        return [p for p in self.problems if p.severity == "warning"]

    def to_dict(self) -> dict[str, Any]:
        return {"period_s": self.period_s,
                "buses": {b.bus: {"interface": b.interface, "bitrate": b.bitrate,
                                  "bits_per_cycle": b.bits_per_cycle,
                                  "load": b.load(self.period_s) if b.bitrate else None,
                                  "frames": [{"owner": f.owner, "name": f.frame.name, "id": f.frame.can_id,
                                              "dlc": f.frame.dlc, "extended": f.frame.extended,
                                              "per_cycle": f.per_cycle, "bits": f.bits} for f in b.frames]}
                          for b in self.buses},
                "problems": [str(p) for p in self.problems], "lines": list(self.lines)}


def _signal_frames(cfg: GatewayConfig) -> list[tuple[str, str, CyclicFrame, tuple]]:
    """(bus, owner, frame, path) of each DBC message the [[signal]] entries read."""
    out, seen = [], set()
    for i, s in enumerate(cfg.signals):
        if (s.bus, s.file, s.message) in seen:
            continue
        seen.add((s.bus, s.file, s.message))
        m = load_dbc(resolve_dbc_path(cfg, s.file)).get_message_by_name(s.message)
        out.append((s.bus, f"signal {s.port}", CyclicFrame(m.name, m.frame_id, m.length, s.period_ms / 1000,
                                                              m.is_extended_frame, ("period_ms",)), ("signal", i)))
    return out


def bus_loads(cfg: GatewayConfig) -> list[BusLoad]:
    """Every bus's steady-state frames, from the profiles and the [[signal]] messages."""
    h = cfg.period_s
    loads = {name: BusLoad(name, b.interface, _bitrate(b.kwargs)) for name, b in cfg.buses.items()}

    def add(bus: str, owner: str, f: CyclicFrame, base: tuple) -> None:
        per = 1.0 if f.period_s is None else h / f.period_s
        loads[bus].frames.append(BusFrame(owner, f, per, base + f.key))

    duties: dict[str, set] = {}
    for i, a in enumerate(cfg.axes):
        cls = profile_class(a.profile)
        for f in cls.cyclic_frames(a, cfg):
            add(a.bus, a.name, f, ("axis", i))
        duties.setdefault(a.bus, set()).add(cls)
    for bus, classes in duties.items():
        for cls in sorted(classes, key=lambda c: c.profile):
            for f in cls.bus_cyclic_frames(cfg):
                add(bus, f"{cls.profile} bus duties", f, (cls.table,) if cls.table else ())
    for bus, owner, f, base in _signal_frames(cfg):
        add(bus, owner, f, base)
    return list(loads.values())


def _bitrate(kwargs: Any) -> int | None:
    v = kwargs.get("bitrate")
    return int(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 else None


def watchdog_floor_s(cfg: GatewayConfig) -> float:
    """The shortest drive watchdog the loop cannot trip by lateness it tolerates: the
    largest gap between two setpoints without a fault of the gateway's own (one period
    plus ``realtime.lag_fault_s`` of wake lateness), plus one period for the drive's
    own sampling of its watchdog and the frame in flight."""
    return 2 * cfg.period_s + cfg.realtime.lag_fault_s


def check_rates(cfg: GatewayConfig) -> RateReport:
    """Bus load per bus, feedback periods against the loop period, watchdogs and
    feedback timeouts against the loop's lateness tolerance; every finding located."""
    index = source_index(cfg)
    file = cfg.source
    problems: list[Problem] = []
    lines: list[str] = []
    h = cfg.period_s
    rate = 1.0 / h

    def report(severity: str, path: tuple, message: str, hint: str | None = None, axis: str | None = None) -> None:
        if index is not None and path[:1] == ("axis",) and len(path) > 2 and index.line_of(path) == index.line_of(path[:2]):
            path = ("defaults", "axis") + path[2:]      # not in the [[axis]] itself: inherited, reported once
            axis = "every axis inheriting it"
        if axis:
            message = f"{axis}: {message}"
        key = ".".join(str(p) if not isinstance(p, int) else f"[{p}]" for p in path).replace(".[", "[")
        problem = Problem(severity, message, file, index.line_of(path) if index is not None else None, key or None, hint)
        if str(problem) not in {str(q) for q in problems}:
            problems.append(problem)

    loads = bus_loads(cfg)
    for b in loads:
        bits = b.bits_per_cycle
        n = sum(f.per_cycle for f in b.frames)
        head = f"bus {b.bus!r}: {bits:.0f} bits per cycle ({n:.2f} frames, worst-case stuffing) at {rate:g} Hz"
        if b.bitrate is None:
            refs = ", ".join(f"{b.load(h, r) * 100:.0f} % of {r // 1000} kbit/s" for r in REFERENCE_BITRATES)
            lines.append(f"{head} = {bits * rate / 1000:.0f} kbit/s; no bitrate given ({b.interface}): "
                         f"a real bus would be loaded to {refs}")
            for r in REFERENCE_BITRATES:
                if b.load(h, r) > LOAD_REFUSE:
                    lines.append(f"bus {b.bus!r}: a real {r // 1000} kbit/s bus could not carry this traffic at "
                                 f"{rate:g} Hz (at most {b.max_rate_hz(r):.0f} Hz)")
            if b.interface != "virtual":
                report("warning", ("bus", b.bus), f"bus {b.bus!r} ({b.interface}) states no bitrate: its load "
                       "cannot be checked", "add bitrate = the rate the interface is set to (e.g. 500000)")
            continue
        load = b.load(h)
        lines.append(f"{head} = {load * 100:.1f} % of {b.bitrate / 1000:g} kbit/s "
                     f"(full at {b.max_rate_hz():.0f} Hz)")
        where = ("bus", b.bus, "bitrate")
        if load > LOAD_REFUSE:
            report("error", where, f"bus {b.bus!r} load {load * 100:.1f} % at {rate:g} Hz: {bits:.0f} bits per cycle "
                   f"do not fit in {h * 1e3:g} ms at {b.bitrate / 1000:g} kbit/s",
                   f"at most {b.max_rate_hz():.0f} Hz on this bus: a higher bitrate, fewer frames per cycle or a second bus")
        elif load > LOAD_WARN:
            report("warning", where, f"bus {b.bus!r} load {load * 100:.1f} % at {rate:g} Hz is above "
                   f"{LOAD_WARN * 100:.0f} %: little room for retransmissions after errors and for SDO or diagnostics")

    for i, a in enumerate(cfg.axes):
        cls = profile_class(a.profile)
        fb = cls.feedback_period(a, cfg)
        if fb is not None and fb[0] > h + 1e-9:
            report("error", ("axis", i) + fb[1], f"loop period {h * 1e3:g} ms is shorter than its feedback "
                   f"period {fb[0] * 1e3:g} ms: the controllers would see the same reading on "
                   f"{round(fb[0] / h) - 1} of {round(fb[0] / h)} cycles",
                   f"set the drive's feedback period to {h * 1e3:g} ms (and here), or run the loop at "
                   f"{1 / fb[0]:g} Hz", a.name)
        floor = watchdog_floor_s(cfg)
        for name, timeout, key in cls.watchdogs(a, cfg):
            if timeout < floor - 1e-12:
                report("warning", ("axis", i) + key, f"{name} {timeout * 1e3:g} ms is under "
                       f"{floor / h:g} loop periods ({floor * 1e3:g} ms = 2 x {h * 1e3:g} ms + lag_fault_s "
                       f"{cfg.realtime.lag_fault_s * 1e3:g} ms): lateness the loop tolerates can trip it",
                       f"at least {floor * 1e3:g} ms", a.name)
        fb_s = fb[0] if fb is not None else h
        if a.feedback_timeout_s < fb_s + 2 * h - 1e-12:
            report("warning", ("axis", i, "feedback_timeout_s"),
                   f"feedback_timeout_s {a.feedback_timeout_s * 1e3:g} ms is under the feedback period "
                   f"plus 2 loop periods ({(fb_s + 2 * h) * 1e3:g} ms): one frame arriving just after a cycle's "
                   f"drain and one late frame would make it stale", axis=a.name)
    checked = set()
    for i, s in enumerate(cfg.signals):
        if (s.bus, s.file, s.message) in checked:      # one report per message, not per signal in it
            continue
        checked.add((s.bus, s.file, s.message))
        p = s.period_ms / 1000
        if p > h + 1e-9:
            report("error", ("signal", i, "period_ms"), f"signal {s.port}: loop period {h * 1e3:g} ms is shorter "
                   f"than the board's period {s.period_ms:g} ms for {s.message}",
                   f"set the board to {h * 1e3:g} ms (and period_ms here)")
        if s.timeout_s < p + 2 * h - 1e-12:
            report("warning", ("signal", i, "timeout_s"), f"signal {s.port}: timeout_s {s.timeout_s * 1e3:g} ms is "
                   f"under its period plus 2 loop periods ({(p + 2 * h) * 1e3:g} ms)")
    problems.sort(key=lambda q: q.severity != "error")
    return RateReport(h, loads, problems, lines)


def describe(report: RateReport) -> str:
    """The figures, then every warning and error, one per line."""
    return "\n".join(report.lines + [str(p) for p in report.problems])


__all__ = ["frame_bits", "bus_loads", "check_rates", "describe", "RateReport", "BusLoad", "watchdog_floor_s",
           "LOAD_WARN", "LOAD_REFUSE"]
