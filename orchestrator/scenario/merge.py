"""Merging the files of a scenario: each layer of the extends chain (base
first) over the one below it. Tables merge key by key, any other value is
replaced, connections add up (compact forms expanded here); which feed of an
input wins is decided in resolve.py."""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from ..problems import Collector, Location, did_you_mean
from .chain import Layer
from .expr import FUNCTIONS, is_expr
from .model import Connection

TOP_KEYS = ("name", "description", "extends", "start_time", "step_size", "stop_time",
            "algorithm", "seed", "axles", "outputs", "let", "instances", "connections",
            "disconnect", "metrics", "for")
INSTANCE_KEYS = ("fmu", "parameters", "decimation", "description")
CONNECTION_KEYS = ("from", "to", "map", "vars", "pairs", "delay", "description")
#: Top-level values an expression may use (besides ``let`` names).
TOP_SYMBOLS = ("start_time", "step_size", "stop_time", "seed", "axles")
SETTABLE_TOP = ("name", "description", "start_time", "step_size", "stop_time", "algorithm", "seed", "axles")


@dataclass
class Entry:
    """A value with the layer that wrote it."""

    value: Any
    loc: Location
    depth: int


@dataclass
class Feed:
    """A connection written in some layer (after compact forms are expanded)."""

    conn: Connection
    loc: Location
    depth: int
    key: str


NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def flatten(table: Mapping, prefix: str = "") -> Iterable[tuple[str, Any]]:
    """Dotted TOML keys (axle1.x_r = ...) come as nested tables: join them back
    into structured FMU names. ``{ expr = ... }`` is a value, not a table."""
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and not is_expr(value):
            yield from flatten(value, name + ".")
        else:
            yield name, value


def _check_keys(table: Mapping, allowed: Sequence[str], layer: Layer, path: tuple, out: Collector,
                what: str) -> None:
    for key in table:
        if key not in allowed:
            hint = did_you_mean(key, allowed) or f"valid keys: {', '.join(allowed)}"
            out.error(f"unknown key {key!r} in {what}", layer.loc((*path, key)), keypath(path, key), hint)


def keypath(path: Sequence[str | int], last: str | int | None = None) -> str:
    text = ""
    for part in (*path, *(() if last is None else (last,))):
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += ("." if text else "") + part
    return text


class Merged:
    def __init__(self) -> None:
        self.top: dict[str, Entry] = {}
        self.let: dict[str, Entry] = {}
        self.instances: dict[str, dict[str, Entry]] = {}       # name -> fmu/decimation/description
        self.instance_loc: dict[str, Location] = {}
        self.parameters: dict[str, dict[str, Entry]] = {}
        self.feeds: list[Feed] = []
        self.disconnect: list[Entry] = []
        self.metrics: dict | None = None
        self.metrics_loc: Location | None = None
        self.outputs: Entry | None = None
        self.base_dirs: dict[str, Path] = {}                    # instance -> dir of the layer setting fmu
        #: instance -> (depth, line, n) of its first table: the file order, generated instances
        #: at their [[for]] block's place (orchestrator/scenario/loops.py)
        self.instance_rank: dict[str, tuple[int, int, int]] = {}
        self.shadowed: dict[str, Entry] = {}                    # top-level key -> the file's value --set replaced
        self.loops: list[tuple[Layer, Any]] = []                # each layer's [[for]] blocks, expanded after --set


def _put(table: dict[str, Entry], key: str, entry: Entry) -> None:
    """Set ``table[key]`` unless a more derived layer wrote it already (a [[for]]
    block is expanded after the whole chain and --set are merged)."""
    if key not in table or table[key].depth <= entry.depth:
        table[key] = entry


def merge_layer(layer: Layer, merged: Merged, out: Collector) -> None:
    data = layer.data
    _check_keys(data, TOP_KEYS, layer, (), out, "scenario")
    for key in SETTABLE_TOP:
        if key in data:
            _put(merged.top, key, Entry(data[key], layer.loc((key,)), layer.depth))

    let = data.get("let", {})
    if not isinstance(let, dict):
        out.error("let must be a table of names", layer.loc(("let",)), "let", "[let] then name = value lines")
    else:
        for name, value in let.items():
            loc = layer.loc(("let", name))
            if not NAME.match(name) or name in TOP_SYMBOLS or name in FUNCTIONS or name in ("params", "pi"):
                out.error(f"invalid let name {name!r}", loc, f"let.{name}",
                          "a let name is an identifier that is not params, pi, a function or a top-level key")
                continue
            _put(merged.let, name, Entry(value, loc, layer.depth))

    if "outputs" in data:
        merged.outputs = Entry(data["outputs"], layer.loc(("outputs",)), layer.depth)

    if "metrics" in data:
        if not isinstance(data["metrics"], dict):
            out.error("metrics must be a table", layer.loc(("metrics",)), "metrics", '[metrics] then kind = "cfmmr"')
        else:
            merged.metrics = deep_merge(merged.metrics or {}, data["metrics"])
            merged.metrics_loc = layer.loc(("metrics",))

    instances = data.get("instances", {})
    if not isinstance(instances, dict):
        out.error("instances must be a table", layer.loc(("instances",)), "instances",
                  '[instances.K] then fmu = "KinematicController"')
        instances = {}
    for name, spec in instances.items():
        path = ("instances", name)
        loc = layer.loc(path)
        if not NAME.match(name):
            out.error(f"invalid instance name {name!r}", loc, keypath(path),
                      "an instance name is an identifier (letters, digits, _), without dots")
            continue
        if not isinstance(spec, dict):
            out.error(f"instance {name!r} must be a table", loc, keypath(path),
                      f'[instances.{name}] then fmu = "..."')
            continue
        _check_keys(spec, INSTANCE_KEYS, layer, path, out, f"instance {name!r}")
        merged.instance_loc.setdefault(name, loc)
        merged.instance_rank.setdefault(name, (layer.depth, loc.line or 0, len(merged.instance_rank)))
        entries = merged.instances.setdefault(name, {})
        for key in ("fmu", "decimation", "description"):
            if key in spec:
                _put(entries, key, Entry(spec[key], layer.loc((*path, key)), layer.depth))
                if key == "fmu" and entries[key].depth == layer.depth:
                    merged.base_dirs[name] = layer.base_dir
        params = spec.get("parameters", {})
        if not isinstance(params, dict):
            out.error("parameters must be a table", layer.loc((*path, "parameters")),
                      keypath(path, "parameters"), f"[instances.{name}.parameters] then var = value")
            continue
        target = merged.parameters.setdefault(name, {})
        for var, value in flatten(params):
            ppath = (*path, "parameters")
            # "axle1.v_s" = ... (quoted) or axle1.v_s = ... (dotted key)
            line = layer.index.line_of((*ppath, var)) if layer.index.has((*ppath, var)) else \
                layer.index.line_of((*ppath, *var.split(".")))
            _put(target, var, Entry(value, Location(layer.label, line), layer.depth))

    connections = data.get("connections", [])
    if not isinstance(connections, list):
        out.error("connections must be an array of tables", layer.loc(("connections",)), "connections",
                  "write each one as [[connections]] with from = ... and to = ...")
        connections = []
    for i, entry in enumerate(connections):
        merged.feeds.extend(_expand_connection(entry, i, layer, out))

    disconnect = data.get("disconnect", [])
    if not isinstance(disconnect, list) or not all(isinstance(d, str) for d in disconnect):
        out.error("disconnect must be a list of \"instance.input\" strings", layer.loc(("disconnect",)),
                  "disconnect", 'e.g. disconnect = ["K.axle1.v_s"]')
    else:
        for target in disconnect:
            merged.disconnect.append(Entry(target, layer.loc(("disconnect",), target), layer.depth))

    if "for" in data:
        merged.loops.append((layer, data["for"]))


def deep_merge(base: dict, child: Mapping) -> dict:
    result = dict(base)
    for key, value in child.items():
        if isinstance(value, dict) and isinstance(result.get(key), dict):
            result[key] = deep_merge(result[key], value)
        else:
            result[key] = value
    return result


def _endpoint(text: Any, side: str, loc: Location, key: str, out: Collector) -> tuple[str, str] | None:
    """'D1.tau_left' -> ('D1', 'tau_left'); 'K.axle1' -> ('K', 'axle1'); 'K' -> ('K', '')."""
    if not isinstance(text, str) or not text.strip():
        out.error(f"{side} must be a string \"instance.variable\"", loc, key, f'e.g. {side} = "D1.tau_left"')
        return None
    inst, _, var = text.strip().partition(".")
    if not NAME.match(inst):
        out.error(f"{side} = {text!r} does not start with an instance name", loc, key,
                  f'e.g. {side} = "D1.tau_left"')
        return None
    return inst, var


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _expand_connection(entry: Any, i: int, layer: Layer, out: Collector) -> list[Feed]:
    """One ``[[connections]]`` element -> its connections: a single pair
    (from/to are full variables) or the compact form (from/to are an instance,
    optionally with a name prefix, plus ``vars``, ``map`` and/or ``pairs``)."""
    path: tuple = ("connections", i)
    start = layer.index.element_line(("connections",), i, "from")
    base = Location(layer.label, start)
    key = keypath(path)
    if not isinstance(entry, dict):
        out.error("a connection must be a table with from and to", base, key,
                  '[[connections]] from = "D1.tau_left" to = "plant.axle1.tau_left"')
        return []
    _check_keys(entry, CONNECTION_KEYS, layer, path, out, "connection")
    for side in ("from", "to"):
        if side not in entry:
            out.error(f"connection without {side!r}", base, key, 'every connection has from = "..." and to = "..."')
            return []
    src = _endpoint(entry["from"], "from", base, keypath(path, "from"), out)
    dst = _endpoint(entry["to"], "to", base, keypath(path, "to"), out)
    if src is None or dst is None:
        return []

    def loc(needle: str) -> Location:
        return Location(layer.label, layer.index.search_from(start, needle) or start)

    pairs: list[tuple[str, str, str]] = []   # (src name, dst name, needle for the line)
    compact = [k for k in ("vars", "map", "pairs") if k in entry]
    if not compact:
        if not src[1] or not dst[1]:
            out.error(f"connection {entry['from']!r} -> {entry['to']!r} needs a variable on both sides",
                      base, key, "a single connection is from = \"inst.var\", to = \"inst.var\"; "
                      "for many, add vars = [...], map = {...} or pairs = [[...], ...]")
            return []
        pairs.append((src[1], dst[1], str(entry["to"])))
    vars_ = entry.get("vars", [])
    if not isinstance(vars_, list) or not all(isinstance(v, str) for v in vars_):
        out.error("vars must be a list of variable names", base, keypath(path, "vars"),
                  'e.g. vars = ["x_s", "y_s", "phi_s"] (same name on both sides)')
        vars_ = []
    pairs.extend((v, v, v) for v in vars_)
    map_ = entry.get("map", {})
    if not isinstance(map_, dict):
        out.error("map must be a table source = destination", base, keypath(path, "map"),
                  'e.g. map = { "axle1.x_r" = "x_r" }')
        map_ = {}
    for a, b in flatten(map_):
        if not isinstance(b, str):
            out.error(f"map entry {a!r} must name a destination variable", loc(a), keypath(path, "map"),
                      f'e.g. "{a}" = "x"')
            continue
        pairs.append((a, b, a))
    plist = entry.get("pairs", [])
    if not isinstance(plist, list):
        plist = [plist]
    for pair in plist:
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(p, str) for p in pair)):
            out.error(f"pairs entries are [source, destination] string pairs, got {pair!r}", base,
                      keypath(path, "pairs"), 'e.g. pairs = [["ekf_x", "n_x"], ["ekf_y", "n_y"]]')
            continue
        pairs.append((pair[0], pair[1], pair[0]))
    delay = entry.get("delay", False)
    if not isinstance(delay, bool):
        out.error(f"delay must be true or false, got {delay!r}", loc("delay"), keypath(path, "delay"),
                  "delay = true: the destination reads the source's value of the previous "
                  "communication point (a one-step transport delay)")
        delay = False
    feeds = []
    for a, b, needle in pairs:
        conn = Connection(src[0], _join(src[1], a) if compact else a, dst[0], _join(dst[1], b) if compact else b,
                          delay)
        feeds.append(Feed(conn, loc(needle), layer.depth, key))
    return feeds

