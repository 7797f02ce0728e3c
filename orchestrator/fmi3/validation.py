"""The FMI 3.0 value and connection rules (`cfmmr validate` reports them as located
`Problem`s, `Fmi3Slave` refuses a parameter by them); the variables are
`orchestrator.model_view.Variable`s:

* a parameter value fits its type's range (Int8 is -128..127, ...), the
  declared min/max and, for an enumeration, its items; an array takes a TOML
  array (flat, or nested row by row) of exactly its number of elements;
* a connection is lossless (`types.connection_rule`) and joins two scalars
  (or array elements), or two arrays of the same shape.
"""
from __future__ import annotations

from typing import Any

from ..model_view import count, count_of, shape_of
from .types import TYPES, check_scalar, connection_rule, info


def _flatten(value: Any) -> list | None:
    if not isinstance(value, list):
        return None
    out: list = []
    for v in value:
        if isinstance(v, list):
            inner = _flatten(v)
            if inner is None:
                return None
            out.extend(inner)
        else:
            out.append(v)
    return out


def check_value(var: Any, value: Any) -> tuple[str, str | None] | None:
    """(message, hint) if `value` cannot be set to the FMI 3.0 variable (or element) `var`."""
    if var.type not in TYPES:
        return f"{var.type} variables cannot be set from a scenario", None
    t = info(var.type)
    shape = shape_of(var)
    if shape:
        flat = _flatten(value)
        dims = "[" + ",".join(map(str, shape)) + "]"
        if flat is None:
            return (f"{var.name} is a {var.type} array {dims}: give a TOML array of {count(var)} values",
                    f"e.g. {var.name} = [{', '.join(['0'] * min(count(var), 4))}{', ...' if count(var) > 4 else ''}]"
                    f", or set one element as \"{var.name}[1{',1' * (len(shape) - 1)}]\"")
        if len(flat) != count(var):
            return (f"{var.name} is a {var.type} array {dims} of {count(var)} elements; got {len(flat)} values",
                    "give one value per element (row-major)")
        for k, v in enumerate(flat):
            bad = check_scalar(t, v, var)
            if bad:
                return f"element {k + 1}: {bad[0]}", bad[1]
        return None
    if isinstance(value, list):
        return f"{var.name} is a scalar {var.type}; got an array", None
    return check_scalar(t, value, var)


def connection_problem(src: Any, dst: Any, src_label: str, dst_label: str) -> tuple[str, str | None] | None:
    """(message, hint) if the connection src -> dst (either FMI version) is not allowed."""
    sa, sb = shape_of(src), shape_of(dst)
    if sa != sb:
        def dims(s: tuple[int, ...]) -> str:
            return "a scalar" if not s else f"an array [{','.join(map(str, s))}] ({count_of(s)} elements)"
        return (f"array size mismatch: {src_label} is {dims(sa)}, {dst_label} is {dims(sb)}",
                "connect arrays of the same dimensions, or single elements as name[i]")
    return connection_rule(src, dst, src_label, dst_label)
