"""The connection checks of `cfmmr validate`: both ends exist, output -> input, one
feed per input, the types connect (the same FMI 2.0 type; across FMI 3.0 a
lossless mapping of the same dimensions, `orchestrator.fmi3.validation`), the
units match (by name or by base units); and the warning for inputs left
unconnected (they keep their start value)."""
from __future__ import annotations

from typing import TYPE_CHECKING

from .fmi3.validation import connection_problem
from .model_view import RECORDABLE_TYPES, ModelView, Variable
from .problems import Problem, did_you_mean

if TYPE_CHECKING:
    from .scenario.model import Scenario

_BASE_FIELDS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _units_match(a: Variable, view_a: ModelView, b: Variable, view_b: ModelView) -> bool:
    ua, ub = a.unit, b.unit
    if ua is None or ub is None or ua == ub:
        return True
    base_a, base_b = _base_unit(view_a, ua), _base_unit(view_b, ub)
    return base_a is not None and base_a == base_b


def _base_unit(view: ModelView, name: str) -> tuple[float, ...] | None:
    """SI exponents, factor and offset of a declared unit (None if undeclared):
    two names with the same tuple are the same unit (N.m and J)."""
    for unit in view.model_description.unitDefinitions:
        if unit.name == name and unit.baseUnit is not None:
            b = unit.baseUnit
            return (*(float(getattr(b, f, 0) or 0) for f in _BASE_FIELDS),
                    float(getattr(b, "factor", 1) or 1), float(getattr(b, "offset", 0) or 0))
    return None


def _type_problem(src: Variable, dst: Variable, views: dict[str, ModelView], conn) -> tuple[str, str | None] | None:
    """(message, hint) if the types (or dimensions) of the two ends do not connect."""
    if views[conn.src].is_fmi3 or views[conn.dst].is_fmi3:
        return connection_problem(src, dst, conn.source, conn.target)
    if src.type != dst.type:
        return (f"type mismatch: {conn.source} is {src.type}, {conn.target} is {dst.type}",
                "connect variables of the same type")
    if src.type not in RECORDABLE_TYPES:
        return (f"{conn.source} -> {conn.target}: a {src.type} connection cannot be carried (the master's values "
                "are numbers)", "connect Real, Integer, Boolean or Enumeration variables; set a String input as "
                "a constant in parameters")
    return None


def check_connections(scenario: "Scenario", views: dict[str, ModelView], out: list[Problem]) -> list[int]:
    """Appends the connections' problems to `out`; returns the indices of the connections
    that are fully valid (for the loop check)."""
    good: list[int] = []
    fed: dict[tuple[str, str], int] = {}
    names = list(scenario.instances)
    for i, conn in enumerate(scenario.connections):
        key = f"connections[{i}]"
        ok = True
        ends = []
        for side, inst, var, want in (("from", conn.src, conn.src_var, "output"), ("to", conn.dst, conn.dst_var, "input")):
            if inst not in scenario.instances:
                out.append(scenario.problem("error", key, f"unknown instance {inst!r} in {side} = {inst}.{var}",
                                            did_you_mean(inst, names) or f"instances: {', '.join(names)}"))
                ok = False
                ends.append(None)
                continue
            view = views.get(inst)
            if view is None:          # its FMU problem is already reported
                ok = False
                ends.append(None)
                continue
            table = view.variables
            v = table.get(var)
            if v is None:
                same = [n for n, x in table.items() if x.causality == want] or list(table)
                out.append(scenario.problem("error", key, f"{view.model_name} ({inst}) has no variable {var!r} "
                                            f"({side} = {inst}.{var})",
                                            did_you_mean(var, same) or f"see `cfmmr info {view.model_name}`"))
                ok = False
                ends.append(None)
                continue
            ends.append(v)
        src, dst = ends
        if src is not None and src.causality != "output":
            hint = "from/to swapped?" if src.causality == "input" and dst is not None and dst.causality == "output" \
                else "a connection goes from an output to an input"
            out.append(scenario.problem("error", key, f"source {conn.source} is {src.causality}, not an output", hint))
            ok = False
        if dst is not None and dst.causality != "input":
            what = "output wired to output" if dst.causality == "output" else f"destination is {dst.causality}"
            hint = "from/to swapped?" if dst.causality == "output" and src is not None and src.causality == "input" \
                else ("set parameters in instances." + f"{conn.dst}.parameters" if dst.causality == "parameter"
                      else "a connection goes from an output to an input")
            out.append(scenario.problem("error", key, f"{what}: {conn.target} is {dst.causality}, not an input", hint))
            ok = False
        if src is not None and dst is not None:
            bad = _type_problem(src, dst, views, conn)
            if bad:
                out.append(scenario.problem("error", key, bad[0], bad[1]))
                ok = False
            elif not _units_match(src, views[conn.src], dst, views[conn.dst]):
                out.append(scenario.problem("error", key, f"unit mismatch: {conn.source} is in {src.unit}, "
                                            f"{conn.target} is in {dst.unit}",
                                            "connect variables of the same unit (or convert in an FMU)"))
                ok = False
        target = (conn.dst, conn.dst_var)
        if target in fed:
            first = scenario.connections[fed[target]]
            loc = scenario.locate(f"connections[{fed[target]}]")
            out.append(scenario.problem("error", key, f"input {conn.target} is fed twice: by {first.source}"
                                        f"{f' (line {loc.line})' if loc.line else ''} and by {conn.source}",
                                        "an input takes one connection"))
            ok = False
        else:
            fed[target] = i
        if ok:
            good.append(i)
    return good


def check_unconnected(scenario: "Scenario", views: dict[str, ModelView], out: list[Problem]) -> None:
    """A warning per instance with inputs neither connected nor set (arrays element by element)."""
    fed = {(c.dst, c.dst_var) for c in scenario.connections}
    for inst, view in views.items():
        spec = scenario.instances[inst]
        loose = view.unconnected_inputs(inst, fed, spec.parameters)
        if loose:
            listing = ", ".join(f"{v.name} = {v.start if v.start is not None else '?'}" for v in loose)
            out.append(scenario.problem(
                "warning", f"instances.{inst}", f"{len(loose)} unconnected input(s) of {inst} keep their start "
                f"value: {listing}", f"connect them, or set a constant in [instances.{inst}.parameters] to silence this"))
