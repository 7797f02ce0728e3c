"""FMI 3.0 variable types: what each holds, how it travels on the master's value
bus, and which connections between two types lose no information.

The master moves every value as a float64 (`orchestrator.master`: one bus slot
per scalar or array element). That is exact for Float32/Float64, for every
integer type up to 32 bits, for Boolean and for Enumeration items; Int64 and
UInt64 values are exact up to 2^53 in magnitude, and the FMI 3.0 slave refuses
(with the variable and the value) a larger one rather than round it
(`orchestrator.fmi3.slave`). String and Binary values travel as interned
tokens (`orchestrator.fmi3.opaque`: exact, any length) and are written to the
time series as text (Binary as hex). Clocks are refused (docs/fmi3.md).

Lossless connections (`connection_rule`): the same type (String -> String and
Binary -> Binary included); a float widened
(Float32 -> Float64); an integer widened (IntN -> IntM, UIntN -> UIntM, M > N;
UIntN -> IntM, M > N); Enumeration -> Enumeration with the same items. FMI 2.0
types take part under their FMI 3.0 equivalents (Real = Float64, Integer =
Int32, Boolean, String, Enumeration). Everything else narrows, changes the
meaning (integer <-> float, Boolean <-> number) or cannot be carried, and is an
error naming both ends.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: the largest magnitude a float64 holds exactly for every integer below it
EXACT_INT = 2 ** 53


@dataclass(frozen=True)
class TypeInfo:
    """One FMI 3.0 variable type."""

    name: str        # FMI 3.0 element name: Float64, Int8, ...
    kind: str        # float | int | bool | enum | string | binary | clock
    bits: int = 0
    signed: bool = True
    dtype: Any = None   # numpy dtype of the C type (fmi3Boolean is a C bool: 1 byte)
    api: str = ""       # fmi3Get<api>/fmi3Set<api>

    @property
    def lo(self) -> int | None:
        if self.kind != "int":
            return None
        return -(2 ** (self.bits - 1)) if self.signed else 0

    @property
    def hi(self) -> int | None:
        if self.kind != "int":
            return None
        return 2 ** (self.bits - 1) - 1 if self.signed else 2 ** self.bits - 1

    @property
    def numeric(self) -> bool:
        """A number on the float64 bus (exactly, see the module docstring)."""
        return self.kind in ("float", "int", "bool", "enum")

    @property
    def carried(self) -> bool:
        """Connectable and recordable: numbers, and String/Binary as tokens."""
        return self.kind != "clock"


def _int(bits: int, signed: bool) -> TypeInfo:
    name = ("Int" if signed else "UInt") + str(bits)
    return TypeInfo(name, "int", bits, signed, np.dtype(("int" if signed else "uint") + str(bits)), name)


TYPES: dict[str, TypeInfo] = {t.name: t for t in [
    TypeInfo("Float32", "float", 32, True, np.dtype(np.float32), "Float32"),
    TypeInfo("Float64", "float", 64, True, np.dtype(np.float64), "Float64"),
    *(_int(b, s) for b in (8, 16, 32, 64) for s in (True, False)),
    TypeInfo("Boolean", "bool", 8, False, np.dtype(np.bool_), "Boolean"),
    # FMI 3.0 Enumeration values are fmi3Int64 (fmi3Get/SetInt64)
    TypeInfo("Enumeration", "enum", 64, True, np.dtype(np.int64), "Int64"),
    TypeInfo("String", "string", api="String"),
    TypeInfo("Binary", "binary", api="Binary"),
    TypeInfo("Clock", "clock", api="Clock"),
]}

#: the range of an FMI 2.0 Integer (fmi2Integer) and an FMI 3.0 Int32
INT32 = (TYPES["Int32"].lo, TYPES["Int32"].hi)

#: FMI 2.0 type -> the FMI 3.0 type holding the same values
FMI2_EQUIVALENT = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String",
                   "Enumeration": "Enumeration"}

#: types the recorder writes as integers (FMI 2.0 and 3.0 names)
INTEGER_TYPES = frozenset({"Integer", "Boolean", "Enumeration"} | {n for n, t in TYPES.items() if t.kind == "int"})


def article(type_name: str) -> str:
    """"an Int8", "a UInt8", "a Float32"."""
    return f"{'an' if type_name[:1] in 'AEIO' else 'a'} {type_name}"


def info(type_name: str) -> TypeInfo:
    """TypeInfo of an FMI 3.0 type name, or of an FMI 2.0 one (under its FMI 3.0 equivalent)."""
    return TYPES[FMI2_EQUIVALENT.get(type_name, type_name)]


def _items(var: Any, ordered: bool = False) -> tuple[tuple[str, int], ...] | None:
    """The enumeration's (name, value) items: sorted (to compare), or as declared
    (`orchestrator.model_view.Variable.items`, else an fmpy variable's declared type)."""
    pairs = getattr(var, "items", None)
    if pairs is None:
        dt = getattr(var, "declaredType", None)
        items = getattr(dt, "items", None) if dt is not None else None
        if not items:
            return None
        pairs = tuple((str(i.name), int(i.value)) for i in items)
    return pairs if ordered else tuple(sorted(pairs))


def widens(src: TypeInfo, dst: TypeInfo) -> bool:
    """Every value of `src` is a value of `dst` with the same meaning."""
    if src.name == dst.name:
        return True
    if src.kind == dst.kind == "float":
        return dst.bits >= src.bits
    if src.kind == dst.kind == "int":
        if src.signed == dst.signed:
            return dst.bits >= src.bits
        return (not src.signed) and dst.signed and dst.bits > src.bits
    return False


def connection_rule(src_var: Any, dst_var: Any, src_label: str, dst_label: str) -> tuple[str, str] | None:
    """(message, hint) if a connection from `src_var` to `dst_var` would lose
    information or cannot be carried; None if it is lossless. The variables are
    `orchestrator.model_view.Variable`s (or fmpy ModelVariables) of either FMI version."""
    a, b = info(src_var.type), info(dst_var.type)
    for t, label in ((a, src_label), (b, dst_label)):
        if not t.carried:
            return (f"{label} is a {t.name}: clocks cannot be connected (the fixed-step master has no event mode)",
                    "see docs/fmi3.md, 'Refused'")
    if a.kind == b.kind == "enum":
        ia, ib = _items(src_var), _items(dst_var)
        if ia is not None and ib is not None and ia != ib:
            return (f"enumeration mismatch: {src_label} and {dst_label} declare different items "
                    f"({', '.join(f'{n}={v}' for n, v in ia)} vs {', '.join(f'{n}={v}' for n, v in ib)})",
                    "connect enumerations of the same type")
        return None
    if widens(a, b):
        return None
    what = f"{src_label} is {src_var.type}, {dst_label} is {dst_var.type}"
    if a.kind == b.kind and a.kind in ("float", "int"):
        return (f"type mismatch: {what}: the connection would narrow the value and lose information",
                f"connect to {article(a.name)} input or a wider one" + (" of the same signedness" if a.kind == "int" else ""))
    return (f"type mismatch: {what}", "connect variables of the same type (a lossless widening such as "
            "Float32 -> Float64 or Int8 -> Int32 is allowed)")


def check_scalar(t: TypeInfo, value: Any, var: Any = None) -> tuple[str, str | None] | None:
    """(message, hint) if `value` (a TOML scalar) is not a value of type `t` (and of var's min/max/items)."""
    got = type(value).__name__
    if t.kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{t.name} variable needs a number, got {got} {value!r}", "write a number without quotes, e.g. 0.5"
        if not math.isfinite(value):
            return f"{t.name} value must be finite, got {value!r}", None
        if t.bits == 32 and abs(value) > float(np.finfo(np.float32).max):
            return f"value {value!r} does not fit a Float32 (max {float(np.finfo(np.float32).max):.6g})", None
    elif t.kind in ("int", "enum"):
        if isinstance(value, bool) or not isinstance(value, int):
            hint = f"write {int(value)}" if isinstance(value, float) and value.is_integer() else \
                "write an integer without quotes, e.g. 2"
            return f"{t.name} variable needs an integer, got {got} {value!r}", hint
        if t.kind == "int" and not t.lo <= value <= t.hi:
            return f"value {value} does not fit {article(t.name)} ({t.lo} .. {t.hi})", None
        if t.kind == "enum" and var is not None and _items(var) is not None:
            items = _items(var, ordered=True)
            if value not in {v for _, v in items}:
                return (f"value {value} is not an item of the enumeration",
                        "items: " + ", ".join(f"{n} = {v}" for n, v in items))
    elif t.kind == "bool":
        if not isinstance(value, bool):
            return f"Boolean variable needs true or false, got {got} {value!r}", "write true or false without quotes"
    elif t.kind == "string":
        if not isinstance(value, str):
            return f"String variable needs a quoted string, got {got} {value!r}", f'write "{value}"'
    elif t.kind == "binary":
        hint = 'write the bytes as a quoted hex string, e.g. "00ff10"'
        if not isinstance(value, str):
            return f"Binary variable needs a hex string, got {got} {value!r}", hint
        try:
            bytes.fromhex(value)
        except ValueError:
            return f"Binary value {value!r} is not hex text", hint
    else:
        return f"{t.name} variables cannot be set from a scenario", "see docs/fmi3.md, 'Refused'"
    if var is not None and t.kind in ("float", "int", "enum"):
        lo = float(var.min) if getattr(var, "min", None) not in (None, "") else -math.inf
        hi = float(var.max) if getattr(var, "max", None) not in (None, "") else math.inf
        if not lo <= value <= hi:
            return (f"value {value!r} is outside the declared range [{var.min if var.min else '-inf'}, "
                    f"{var.max if var.max else 'inf'}]", "see `cfmmr info` for the variable's min and max")
    return None


def parse_start(t: TypeInfo, text: Any, count: int) -> list | None:
    """The start value(s) of a variable from the modelDescription attribute
    (FMI 3.0 writes an array's start as space-separated values, row-major)."""
    if text is None:
        return None
    if t.kind == "string":
        return [str(text)] * max(count, 1)
    if t.kind == "binary":
        return [bytes.fromhex(str(text))] * max(count, 1)
    parts = str(text).split()
    if t.kind == "bool":
        vals: list = [p in ("true", "1") for p in parts]
    elif t.kind == "float":
        vals = [float(t.dtype.type(p)) for p in parts]
    elif t.kind in ("int", "enum"):
        vals = [int(p) for p in parts]
    else:
        vals = parts
    if len(vals) == 1 and count > 1:
        vals = vals * count     # FMI 3.0: one start value for every element
    return vals
