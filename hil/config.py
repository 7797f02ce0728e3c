"""Gateway configuration: a TOML file read with ``tomllib`` into frozen
dataclasses, validated with located messages (file:line: key: message (hint)).

Layout (docs/hil-can.md 8.3, adapted to the CFMMR scenario; see docs/hardware.md):

```toml
[gateway]
replaces = "plant"              # the scenario instance the gateway stands in for
strain = "hold"                 # "hold" (start values) or "signals" ([[signal]] rx)
period_s = 0.01                 # loop period; must equal the scenario's step size

[realtime]                      # loop (docs/hil-can.md 5.6, 8.2)
spin_us = 200
prepoll_us = 0                  # > 0: drain RX this long before each deadline (docs/hardware.md)
[bus.main]                      # handed verbatim to the interface class (never can.rc)
interface = "socketcan"
channel = "can0"
bitrate = 500000

[defaults.axis]                 # merged under every [[axis]]
profile = "odrive_cansimple"
...
[[axis]]
name = "wheel_fl"
node_id = 1
torque_port = "D1.tau_left"     # FMU output driving this axis
position_port = "S1.theta_left" # FMU input fed by this axis' encoder
odrive.watchdog_timeout_s = 0.1 # dotted keys keep line numbers exact
```

Each drive profile owns its settings section (``odrive.*``, ``cia402.*``, ``dbc.*``),
any top-level table (``[canopen]``), node-id range, CAN ids and rules: they live in
its module (hil/profiles/, or another package's: entry points of the group
``cfmmr.drive_profile``, hil/profiles/base.py), this loader only calls them. Limits
have physical upper bounds (``LIMITS``), so no finite but absurd value (a torque
limit of 1e39 N.m) reaches a codec.

Validation (every error at once, nothing is armed on error): unknown keys and
profiles, missing bus interface/channel, duplicate node ids, CAN-id overlaps
across profiles on one bus (all ids each profile uses, docs/hil-can.md 3.4 "mixed-bus
hazards"), missing or inconsistent drive watchdogs and timeouts (docs/hil-can.md 8.3
rules), port syntax; :func:`check_ports` then checks the ports against a scenario.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..orchestrator.problems import Problem, SourceIndex, did_you_mean
# the dataclasses it builds (importable from here, as they always were)
from .config_types import AxisConfig, BusConfig, GatewayConfig, RealtimeConfig, SafetyConfig, SignalConfig

SAFE_STOPS = ("damping", "zero_torque", "disarm")
WHEELS = ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")

# Physical upper bounds of the per-axis numbers (wheel side): far above any wheeled
# robot (a car's wheel torque is about 3e3 N.m), far below what overflows a float32
# codec (3.4e38) after the gear ratio. (lower bound exclusive, upper bound inclusive)
LIMITS: dict[str, tuple[float, float]] = {
    "gear_ratio": (0.0, 1e3),
    "torque_limit_nm": (0.0, 1e4),
    "torque_slew_nm_per_s": (0.0, 1e6),
    "feedback_timeout_s": (0.0, 10.0),
    "heartbeat_timeout_s": (0.0, 10.0),
    "feedback_max_speed_rad_s": (0.0, 1e4),
    "feedback_max_position_rad": (0.0, 1e9),
}


class GatewayConfigError(ValueError):
    """A gateway configuration that must not be used; ``.problems`` lists all findings."""

    def __init__(self, problems: Sequence[Problem]):
        self.problems = list(problems)
        errors = [p for p in self.problems if p.severity == "error"]
        super().__init__(f"{len(errors)} error(s) in gateway configuration:\n"
                         + "\n".join(str(p) for p in errors or self.problems))


# --------------------------------------------------------------------------- #

_AXIS_KEYS = {"name", "profile", "bus", "node_id", "direction", "gear_ratio", "torque_limit_nm",
              "torque_slew_nm_per_s", "feedback_timeout_s", "heartbeat_timeout_s", "torque_port",
              "position_port", "feedback_max_speed_rad_s", "feedback_max_position_rad"}
_TOP_KEYS = {"gateway", "realtime", "safety", "bus", "defaults", "axis", "signal"}


def _profiles() -> dict[str, type]:
    """Every installed profile class that loads, by name (imports their modules)."""
    from .profiles.base import loadable_profiles
    return loadable_profiles()[0]


def source_index(cfg: GatewayConfig) -> SourceIndex | None:
    """The key -> line map of the file `cfg` was read from (None: not from a file), for
    the checks that locate their findings after loading (hil/busload.py,
    hil/machine_check.py)."""
    path = Path(cfg.source)
    return SourceIndex(path.read_text()) if path.is_file() else None


def _dc_fields(cls) -> dict[str, Any]:
    return {f.name: f for f in cls.__dataclass_fields__.values()}


class _Loader:
    def __init__(self, text: str, file: str):
        self.file = file
        self.index = SourceIndex(text)
        self.problems: list[Problem] = []

    def err(self, path: Sequence[Any], message: str, hint: str | None = None, severity: str = "error") -> None:
        key = ".".join(str(p) if not isinstance(p, int) else f"[{p}]" for p in path).replace(".[", "[")
        problem = Problem(severity, message, self.file, self.index.line_of(path), key or None, hint)
        if str(problem) not in {str(q) for q in self.problems}:   # a [defaults.axis] error once, not per axis
            self.problems.append(problem)

    def table(self, cls, data: Mapping[str, Any], path: tuple, skip: Sequence[str] = ()) -> Any:
        fields = _dc_fields(cls)
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key in skip:
                continue
            if key not in fields:
                self.err(path + (key,), f"unknown key {key!r}", did_you_mean(key, fields))
                continue
            kwargs[key] = self._coerce(fields[key], value, path + (key,))
        try:
            return cls(**{k: v for k, v in kwargs.items() if v is not _BAD})
        except TypeError as exc:
            self.err(path, str(exc))
            return cls.__new__(cls)

    def _coerce(self, f, value: Any, path: tuple) -> Any:
        t = str(f.type)
        if isinstance(value, bool) and "bool" not in t:
            self.err(path, f"expected a number or string, got {value!r}")
            return _BAD
        if t.startswith("float"):
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                self.err(path, f"expected a finite number, got {value!r}")
                return _BAD
            return float(value)
        if t.startswith("int"):
            if not isinstance(value, int):
                self.err(path, f"expected an integer, got {value!r}")
                return _BAD
            return value
        if t.startswith("tuple"):
            if not isinstance(value, list):
                self.err(path, f"expected a list, got {value!r}")
                return _BAD
            return tuple(value)
        return value


class _Bad:
    pass


_BAD = _Bad()




def resolve_gateway_path(spec: str | Path) -> Path:
    """A gateway file path, or ``builtin:hil/<name>``: a packaged example of
    cfmmr.hil.examples, resolved by the one ``builtin:`` resolver of the scenarios
    (cfmmr.orchestrator.scenario.builtin: package data, so it works from any folder
    and in a non-editable install). An unknown name is a GatewayConfigError with the
    nearest name."""
    from ..orchestrator.scenario import builtin

    try:
        return builtin.resolve(spec)
    except FileNotFoundError as exc:
        text = str(spec)
        raise GatewayConfigError([Problem("error", str(exc), text, None, None, None)]) from None


def load_gateway_config(source: str | Path | Mapping[str, Any], *, file: str | None = None) -> GatewayConfig:
    """Load and validate a file, a ``builtin:hil/<name>`` example or a mapping; raise
    :class:`GatewayConfigError` listing every error."""
    if isinstance(source, Mapping):
        data, text, file = dict(source), "", file or "<dict>"
    else:
        path = resolve_gateway_path(source)
        file = str(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise GatewayConfigError([Problem("error", f"cannot read gateway file: {exc.strerror}", file)]) from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise GatewayConfigError([Problem("error", f"invalid TOML: {exc}", file)]) from None
    ld = _Loader(text, file)
    cfg = _build(ld, data, file)
    if cfg is not None:
        _validate(ld, cfg)
    errors = [p for p in ld.problems if p.severity == "error"]
    if errors or cfg is None:
        raise GatewayConfigError(ld.problems)
    return cfg


def _build(ld: _Loader, data: Mapping[str, Any], file: str) -> GatewayConfig | None:
    top = _TOP_KEYS | {c.table for c in _profiles().values() if c.table}
    for key in data:
        if key not in top:
            ld.err((key,), f"unknown table {key!r}", did_you_mean(key, top))
    gw = dict(data.get("gateway", {}))
    replaces = gw.pop("replaces", "plant")
    strain = gw.pop("strain", "hold")
    period_s = gw.pop("period_s", 0.01)
    for key in gw:
        ld.err(("gateway", key), f"unknown key {key!r}", "known: replaces, strain, period_s")
    if isinstance(period_s, bool) or not isinstance(period_s, (int, float)) or not 0 < period_s <= 1:
        ld.err(("gateway", "period_s"), f"period_s must be in (0, 1] s, got {period_s!r}")
        period_s = 0.01
    if strain not in ("hold", "signals"):
        ld.err(("gateway", "strain"), f"unknown strain source {strain!r}", "use 'hold' or 'signals'")

    buses: dict[str, BusConfig] = {}
    for name, kw in dict(data.get("bus", {})).items():
        if not isinstance(kw, dict):
            ld.err(("bus", name), "expected a table of can.Bus keyword arguments")
            continue
        for req in ("interface", "channel"):
            if req not in kw:
                ld.err(("bus", name), f"missing {req!r}",
                       "give interface and channel explicitly: can.rc and ~/.canrc are never consulted")
        if "interface" in kw:
            from can.interfaces import VALID_INTERFACES   # python-can's public registry (hil/can_compat.py)
            if kw["interface"] not in VALID_INTERFACES:
                ld.err(("bus", name, "interface"), f"unknown CAN interface {kw['interface']!r}",
                       did_you_mean(str(kw["interface"]), VALID_INTERFACES) or "see python-can's interface list")
        buses[name] = BusConfig(name, dict(kw))
    if not buses:
        ld.err(("bus",), "no [bus.NAME] table", "e.g. [bus.main] interface = 'socketcan', channel = 'can0'")

    realtime = ld.table(RealtimeConfig, data.get("realtime", {}), ("realtime",))
    pre = getattr(realtime, "prepoll_us", 0.0)
    if not 0 <= pre < 1e6 * float(period_s):
        ld.err(("realtime", "prepoll_us"), f"prepoll_us must be in [0, the period {1e6 * float(period_s):g} us), "
               f"got {pre:g}", "e.g. a fifth of the period; 0 turns the early poll off")
    safety = ld.table(SafetyConfig, data.get("safety", {}), ("safety",))
    classes = _profiles()
    sections = {c.section: c for c in classes.values() if c.section}
    tables: dict[str, Any] = {}
    for c in classes.values():
        if c.table:
            tables[c.table] = ld.table(c.Table, data.get(c.table, {}), (c.table,))

    defaults = dict(data.get("defaults", {}).get("axis", {}))
    for key in defaults:
        if key not in _AXIS_KEYS - {"name"} and key not in sections:
            ld.err(("defaults", "axis", key), f"unknown axis key {key!r}", did_you_mean(key, _AXIS_KEYS | set(sections)))
    axes: list[AxisConfig] = []
    raw_axes = data.get("axis", [])
    if not raw_axes:
        ld.err(("axis",), "no [[axis]] entries", f"define the wheel axes {', '.join(WHEELS)}")
    for i, raw in enumerate(raw_axes):
        merged = {**{k: v for k, v in defaults.items() if k not in sections}, **raw}
        for sec in sections:
            if sec in defaults or sec in raw:
                merged[sec] = {**defaults.get(sec, {}), **raw.get(sec, {})}
        axes.append(_axis(ld, merged, raw, i, buses, classes, sections, defaults))
    signals: list[SignalConfig] = []
    for i, raw in enumerate(data.get("signal", [])):
        raw = dict(raw)
        raw.setdefault("bus", next(iter(buses), "main"))
        signals.append(ld.table(SignalConfig, raw, ("signal", i)))
    return GatewayConfig(file, replaces, strain, float(period_s), buses, realtime, safety,
                         tuple(axes), tuple(signals), tables)


def _axis(ld: _Loader, raw: Mapping[str, Any], own: Mapping[str, Any], i: int, buses: Mapping[str, BusConfig],
          classes: Mapping[str, type], sections: Mapping[str, type], defaults: Mapping[str, Any]) -> AxisConfig:
    """One [[axis]] (``raw``: merged with [defaults.axis]; ``own``: as written in the axis)."""
    from .profiles.base import canonical_name, installed_hint, loadable_profiles
    path = ("axis", i)
    name = raw.get("name")
    if not isinstance(name, str) or not name:
        ld.err(path, "axis without a name", f"one of {', '.join(WHEELS)}")
        name = f"axis{i}"
    given = raw.get("profile", "")
    profile = canonical_name(str(given))
    cls = classes.get(profile)
    broken = loadable_profiles()[1].get(profile) if cls is None else None
    if broken is not None:
        ld.err(path + ("profile",), str(broken), "fix or uninstall that package")
    elif cls is None:
        hints = [h for h in (c.hint(str(given)) for c in classes.values()) if h]
        near = did_you_mean(str(given), classes)
        hint = hints[0] if hints else f"{near + '; ' if near else ''}{installed_hint()}"
        ld.err(path + ("profile",), f"unknown profile {given!r}", hint)
    for key in raw:
        if key in _AXIS_KEYS:
            continue
        if key in sections:
            if cls is not None and key != cls.section and key in own:
                ld.err(path + (key,), f"{key}.* settings on a {profile!r} axis",
                       f"{profile} reads {cls.section + '.*' if cls.section else 'no section'}")
            continue
        ld.err(path + (key,), f"unknown axis key {key!r}", did_you_mean(key, _AXIS_KEYS | set(sections)))
    bus = raw.get("bus", next(iter(buses), "main"))
    if buses and bus not in buses:
        ld.err(path + ("bus",), f"unknown bus {bus!r}", did_you_mean(bus, buses) or f"defined: {', '.join(buses)}")

    def where(key: str) -> tuple:
        # a value inherited from [defaults.axis] is reported where it is written
        return path + (key,) if key in own or key not in defaults else ("defaults", "axis", key)

    def num(key: str, default: Any) -> float:
        lo, hi = LIMITS[key]
        v = raw.get(key, default)
        if v is None or isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= lo:
            ld.err(where(key), f"{key} must be a finite positive number, got {v!r}")
            return default if isinstance(default, float) else 1.0
        if v > hi:
            ld.err(where(key), f"{key} = {v!r} is beyond the physical bound {hi:g}",
                   "a typo or a unit error? (bounds: hil/config.py LIMITS)")
            return hi
        return float(v)

    node_id = raw.get("node_id")
    if cls is not None and cls.node_ids is None and node_id is None:
        node_id = 0
    if not isinstance(node_id, int) or isinstance(node_id, bool) or node_id < 0:
        ld.err(path + ("node_id",), f"node_id must be a non-negative integer, got {node_id!r}")
        node_id = -1
    elif cls is not None and cls.node_ids is not None and node_id not in cls.node_ids:
        r = cls.node_ids
        ld.err(path + ("node_id",), f"{profile} node_id must be {r.start}..{r.stop - 1}, got {node_id}")
    direction = raw.get("direction", 1)
    if direction not in (1, -1) or isinstance(direction, bool):
        ld.err(path + ("direction",), f"direction must be 1 or -1, got {direction!r}")
        direction = 1
    ports = {}
    for key in ("torque_port", "position_port"):
        v = raw.get(key)
        if v is not None and (not isinstance(v, str) or v.count(".") < 1 or v.startswith(".")):
            ld.err(path + (key,), f"{key} must be 'instance.variable', got {v!r}", "e.g. 'D1.tau_left'")
            v = None
        ports[key] = v
    settings = None
    if cls is not None and cls.section:
        settings = ld.table(cls.Settings, raw.get(cls.section, {}), path + (cls.section,))
    return AxisConfig(
        name=name, profile=profile, bus=bus, node_id=node_id, direction=direction,
        gear_ratio=num("gear_ratio", 1.0), torque_limit_nm=num("torque_limit_nm", None),
        torque_slew_nm_per_s=num("torque_slew_nm_per_s", None),
        feedback_timeout_s=num("feedback_timeout_s", 0.030), heartbeat_timeout_s=num("heartbeat_timeout_s", 0.300),
        torque_port=ports["torque_port"], position_port=ports["position_port"],
        feedback_max_speed_rad_s=num("feedback_max_speed_rad_s", 200.0),
        feedback_max_position_rad=num("feedback_max_position_rad", 1e6),
        section=cls.section if cls is not None else None, settings=settings)


# --------------------------------------------------------------------------- #
# Cross-field rules                                                            #
# --------------------------------------------------------------------------- #

def can_ids(axis: Any, cfg: GatewayConfig | None = None) -> set[int]:
    """Every 11-bit id the axis' profile uses (docs/hil-can.md 3.1, 4.1)."""
    from .profiles.base import profile_class
    return profile_class(axis.profile).can_ids(axis, cfg)


def _validate(ld: _Loader, cfg: GatewayConfig) -> None:
    period_s = cfg.period_s
    names: dict[str, int] = {}
    for i, a in enumerate(cfg.axes):
        if a.name in names:
            ld.err(("axis", i, "name"), f"duplicate axis name {a.name!r}", f"first defined as axis [{names[a.name]}]")
        names.setdefault(a.name, i)
    classes = _profiles()
    known = [(i, a, classes[a.profile]) for i, a in enumerate(cfg.axes) if a.profile in classes]
    # Duplicate node ids, then id overlaps between everything that claims ids on a bus.
    claims: dict[tuple[str, int], tuple[str, tuple]] = {}
    seen_nodes: dict[tuple[str, str, int], int] = {}
    for i, a, cls in known:
        key = (a.bus, cls.node_family or cls.profile, a.node_id)
        if cls.node_ids is not None and key in seen_nodes:
            j = seen_nodes[key]
            ld.err(("axis", i, "node_id"), f"duplicate node id {a.node_id} on bus {a.bus!r}",
                   f"already used by axis {cfg.axes[j].name!r}")
            continue
        seen_nodes[key] = i
        _claim(ld, claims, a.bus, cls.can_ids(a, cfg, ld.err, ("axis", i)), a.name, ("axis", i, "node_id"))
    used = {}
    for i, a, cls in known:
        used.setdefault(cls, set()).add(a.bus)
    for cls, bus_names in used.items():
        cls.check_table(cfg, ld.err)
        for bus in sorted(bus_names):
            _claim(ld, claims, bus, cls.bus_ids(cfg), f"{cls.profile} bus duties", (cls.table or "axis",))
    first_of: dict[tuple, SignalConfig] = {}
    for i, s in enumerate(cfg.signals):
        if not 0 < s.period_ms <= 1e4:
            ld.err(("signal", i, "period_ms"), f"period_ms must be in (0, 10000] ms, got {s.period_ms!r}")
        first = first_of.setdefault((s.bus, s.file, s.message), s)
        if s.period_ms != first.period_ms:
            ld.err(("signal", i, "period_ms"), f"period_ms = {s.period_ms:g} differs from {first.port}'s "
                   f"{first.period_ms:g} ms: one message, one period", "give every signal of the message the same period_ms")
        _claim(ld, claims, s.bus, _dbc_ids(ld, cfg, s, ("signal", i), {s.message}), f"signal {s.port}",
               ("signal", i, "message"), allow_same_owner_msg=True)
    # Timeouts and watchdogs (docs/hil-can.md 8.3 validation rules).
    sft = cfg.safety
    if sft.safe_stop not in SAFE_STOPS:
        ld.err(("safety", "safe_stop"), f"unknown safe_stop {sft.safe_stop!r}", f"one of {', '.join(SAFE_STOPS)}")
    for i, a, cls in known:
        p = ("axis", i)
        if a.feedback_timeout_s < 2 * period_s:
            ld.err(p + ("feedback_timeout_s",), f"feedback_timeout_s = {a.feedback_timeout_s} s is under 2 loop periods")
        cls.check_axis(a, cfg, ld.err, p)


def _claim(ld, claims, bus, ids, owner, path, allow_same_owner_msg=False) -> None:
    for cid in sorted(ids):
        prev = claims.get((bus, cid))
        if prev is not None and prev[0] != owner and not (allow_same_owner_msg and prev[0].startswith("signal ") and owner.startswith("signal ")):
            ld.err(path, f"CAN id 0x{cid:03X} of {owner} overlaps {prev[0]} on bus {bus!r}",
                   "pick node ids whose id ranges do not collide (ODrive: node<<5|cmd; CANopen: COB-ID + node)")
            return
        claims.setdefault((bus, cid), (owner, path))


_DBC_CACHE: dict[str, Any] = {}


def load_dbc(path: Path):
    import cantools
    key = str(path)
    if key not in _DBC_CACHE:
        _DBC_CACHE[key] = cantools.database.load_file(key)
    return _DBC_CACHE[key]


def resolve_dbc_path(cfg: GatewayConfig, file: str) -> Path:
    if file.startswith("builtin:"):
        return Path(__file__).with_name("dbc") / (file.split(":", 1)[1] + ".dbc")
    p = Path(file)
    return p if p.is_absolute() else cfg.base_dir() / p


def dbc_ids(report: Any, cfg: GatewayConfig, file: str, path: tuple,
            wanted: Mapping[str, Mapping[str, str | None]]) -> set[int]:
    """Frame ids of the DBC messages ``wanted`` ({message: {key: signal name}}) in
    ``file``; every missing message or signal is reported at ``path`` (+ key)."""
    if not file:
        return set()
    try:
        db = load_dbc(resolve_dbc_path(cfg, file))
    except Exception as exc:  # noqa: BLE001 - any load failure is a config error here
        report(path + ("file",), f"cannot load DBC {file!r}: {exc}")
        return set()
    names = [m.name for m in db.messages]
    ids = set()
    for name, sigs_wanted in wanted.items():
        if not name:
            continue
        try:
            msg = db.get_message_by_name(name)
        except KeyError:
            report(path, f"message {name!r} not in {file}", did_you_mean(name, names))
            continue
        ids.add(msg.frame_id)
        sigs = [s.name for s in msg.signals]
        for key, sname in sigs_wanted.items():
            if sname and sname not in sigs:
                report(path + (key,), f"signal {sname!r} not in message {name!r}", did_you_mean(sname, sigs))
    return ids


def _dbc_ids(ld, cfg, item: SignalConfig, path, messages) -> set[int]:
    return dbc_ids(ld.err, cfg, item.file, path,
                   {item.message: {"signal": item.signal, "counter_signal": item.counter_signal}})


# --------------------------------------------------------------------------- #
# Ports against a scenario                                                     #
# --------------------------------------------------------------------------- #

@dataclass(frozen=True)
class PortBinding:
    """An axis' FMU ports resolved to the replaced instance's variables."""

    axis: str
    torque_input: str | None     # e.g. "axle1.tau_left" (a variable of the gateway slave)
    position_output: str | None  # e.g. "axle1.theta_left"


def check_ports(cfg: GatewayConfig, scenario: Any, model_descriptions: Mapping[str, Any] | None = None) -> list[PortBinding]:
    """Resolve every axis port through the scenario's connections to the replaced
    instance; raise GatewayConfigError naming the port that does not exist."""
    ld = _Loader(Path(cfg.source).read_text() if Path(cfg.source).is_file() else "", cfg.source)
    if cfg.replaces not in scenario.instances:
        ld.err(("gateway", "replaces"), f"scenario has no instance {cfg.replaces!r}",
               did_you_mean(cfg.replaces, scenario.instances))
        raise GatewayConfigError(ld.problems)
    mds = dict(model_descriptions or {})
    bindings = []
    for i, a in enumerate(cfg.axes):
        tin = pout = None
        for key, want_src in (("torque_port", True), ("position_port", False)):
            port = getattr(a, key)
            if port is None:
                continue
            inst, var = port.split(".", 1)
            if inst not in scenario.instances:
                ld.err(("axis", i, key), f"port {port!r}: no instance {inst!r} in scenario {scenario.name!r}",
                       did_you_mean(inst, scenario.instances))
                continue
            md = mds.get(inst) or _model_description(scenario.instances[inst])
            if md is not None:
                variables = {v.name: v for v in md.modelVariables}
                v = variables.get(var)
                want = "output" if want_src else "input"
                if v is None:
                    ld.err(("axis", i, key), f"port {port!r}: {inst} has no variable {var!r}", did_you_mean(var, variables))
                    continue
                if v.causality != want:
                    ld.err(("axis", i, key), f"port {port!r} is an {v.causality}, expected an {want}")
                    continue
            match = [c for c in scenario.connections
                     if (want_src and c.src == inst and c.src_var == var and c.dst == cfg.replaces)
                     or (not want_src and c.dst == inst and c.dst_var == var and c.src == cfg.replaces)]
            if not match:
                ld.err(("axis", i, key), f"port {port!r} is not connected to {cfg.replaces!r} in the scenario",
                       "the gateway takes the place of that instance's connections")
                continue
            if want_src:
                tin = match[0].dst_var
            else:
                pout = match[0].src_var
        bindings.append(PortBinding(a.name, tin, pout))
    if any(p.severity == "error" for p in ld.problems):
        raise GatewayConfigError(ld.problems)
    return bindings


def _model_description(spec: Any):
    try:
        from fmpy import read_model_description
        fmu = Path(spec.fmu)
        return read_model_description(str(fmu)) if fmu.exists() else None
    except Exception:  # noqa: BLE001 - unreadable FMUs are the scenario validator's business
        return None
