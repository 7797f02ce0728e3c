"""``--set KEY=VALUE`` overrides: one more layer, above the scenario's files.

KEY is ``inst.var`` (a parameter), a top-level key (``stop_time``),
``let.NAME``, ``metrics.KEY`` or ``instances.INST.fmu|decimation|parameters.VAR``;
VALUE is a TOML value, or a bare word taken as a string (``--set plant.terrain=sand``).
"""
from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Sequence

from ..problems import Collector, Location, did_you_mean
from .merge import SETTABLE_TOP, Entry, Merged, deep_merge
from .model import Value


def parse_value(text: str) -> Value | dict:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text      # a bare word: --set plant.terrain=sand


def apply_overrides(overrides: Sequence[str], merged: Merged, depth: int, out: Collector,
                    part: str = "all") -> None:
    """Apply ``overrides``: ``part = "values"`` only the top-level, let and metrics
    ones (before the [[for]] blocks are expanded: ``--set axles=4`` re-generates),
    ``"instances"`` the others (after: ``--set D3.robust=false`` reaches a generated
    instance), ``"all"`` both."""
    for text in overrides:
        loc = Location("--set", None)
        key, sep, raw = text.partition("=")
        key = key.strip()
        head, _, rest = key.partition(".")
        is_value = (head in SETTABLE_TOP and not rest) or (head in ("let", "metrics") and bool(rest))
        if part != "all" and (part == "values") != is_value:
            continue
        if not sep or not key:
            out.error(f"--set {text!r} is not KEY=VALUE", loc, None, "e.g. --set K.k1=0.25 or --set stop_time=10")
            continue
        value = parse_value(raw.strip())
        if head in SETTABLE_TOP and not rest:
            if head in merged.top:
                merged.shadowed.setdefault(head, merged.top[head])
            merged.top[head] = Entry(value, loc, depth)
        elif head == "let" and rest:
            merged.let[rest] = Entry(value, loc, depth)
        elif head == "metrics" and rest:
            merged.metrics = deep_merge(merged.metrics or {}, {rest: value})
        elif head == "instances" and rest:
            inst, _, sub = rest.partition(".")
            if inst not in merged.instances:
                out.error(f"unknown instance {inst!r}", loc, key, did_you_mean(inst, merged.instances))
            elif sub in ("fmu", "decimation"):
                merged.instances[inst][sub] = Entry(value, loc, depth)
                if sub == "fmu":
                    merged.base_dirs[inst] = Path.cwd()
            elif sub.startswith("parameters.") and len(sub) > len("parameters."):
                merged.parameters[inst][sub[len("parameters."):]] = Entry(value, loc, depth)
            else:
                out.error(f"cannot set {key!r}", loc, key, f"use instances.{inst}.fmu, .decimation or .parameters.<var>")
        elif head in merged.instances and rest:
            merged.parameters[head][rest] = Entry(value, loc, depth)
        else:
            owners = [f"{inst}.{key}" for inst in merged.instances if not rest and key in _variables_of(merged, inst)]
            candidates = [*merged.instances, *SETTABLE_TOP]
            hint = (f"did you mean {' or '.join(map(repr, owners))}? a parameter is set as instance.variable"
                    if owners else did_you_mean(head, candidates)
                    or "KEY is instance.variable or one of " + ", ".join(SETTABLE_TOP))
            out.error(f"unknown instance or key {head!r}", loc, key, hint)


def _variables_of(merged: Merged, inst: str) -> set[str]:
    """The variable names known for an instance before any FMU is read: those its
    files set, and for a project FMU those of its interface contract."""
    names = set(merged.parameters.get(inst, {}))
    fmu = merged.instances.get(inst, {}).get("fmu")
    ref = fmu.value if isinstance(fmu, Entry) else None
    if isinstance(ref, str):
        try:
            from ...fmus.contract import FMU_NAMES, spec
        except ImportError:
            return names
        fmu_type = ref.removesuffix(".python").removesuffix(".fmi3")
        if fmu_type in FMU_NAMES:
            names |= {v.name for v in spec(fmu_type).variables}
    return names

