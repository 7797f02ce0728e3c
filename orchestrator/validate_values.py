"""Whether a scenario value fits a variable: its type, the FMI Integer range, the
declared min/max and an enumeration's items (FMI 2.0 here; FMI 3.0 types, arrays
and their messages by `orchestrator.fmi3.validation`)."""
from __future__ import annotations

import math
from typing import Any

from .fmi3.types import INT32
from .fmi3.validation import check_value as check_fmi3_value
from .model_view import ModelView, Variable


def check_value(view: ModelView, var: Variable, value: Any) -> tuple[str, str | None] | None:
    """(message, hint) if ``value`` cannot be set to `var` of the FMU `view`, else None."""
    return check_fmi3_value(var, value) if view.is_fmi3 else check_fmi2_value(var, value)


def check_fmi2_value(var: Variable, value: Any) -> tuple[str, str | None] | None:
    """(message, hint) if ``value`` does not fit the FMI 2.0 variable's type or range."""
    kind = var.type
    got = type(value).__name__
    if kind == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"Real variable needs a number, got {got} {value!r}", "write a number without quotes, e.g. 0.5"
        if not math.isfinite(value):
            return f"Real value must be finite, got {value!r}", None
    elif kind in ("Integer", "Enumeration"):
        if isinstance(value, bool) or not isinstance(value, int):
            hint = f"write {int(value)}" if isinstance(value, float) and value.is_integer() else \
                "write an integer without quotes, e.g. 2"
            return f"{kind} variable needs an integer, got {got} {value!r}", hint
        if not INT32[0] <= value <= INT32[1]:
            return (f"{value} does not fit in an FMI Integer (32 bits, {INT32[0]} to {INT32[1]})",
                    "an FMU would receive a wrapped value; use a smaller number")
    elif kind == "Boolean":
        if not isinstance(value, bool):
            return f"Boolean variable needs true or false, got {got} {value!r}", "write true or false without quotes"
    elif kind == "String":
        if not isinstance(value, str):
            return f"String variable needs a quoted string, got {got} {value!r}", f'write "{value}"'
    if kind in ("Real", "Integer", "Enumeration"):
        lo_text, hi_text = _declared(var, "min"), _declared(var, "max")
        lo = float(lo_text) if lo_text is not None else -math.inf
        hi = float(hi_text) if hi_text is not None else math.inf
        if not lo <= value <= hi:
            return (f"value {value!r} is outside the declared range [{lo_text if lo_text is not None else '-inf'}, "
                    f"{hi_text if hi_text is not None else 'inf'}]", "see `cfmmr info` for the variable's min and max")
    if kind == "Enumeration" and var.items:
        items = {v: n for n, v in var.items}
        if value not in items:
            listing = ", ".join(f"{v} ({n})" for v, n in sorted(items.items()))
            return f"{value!r} is not an item of {var.declared_type.name}", f"one of {listing}"
    return None


def _declared(var: Variable, attr: str) -> str | None:
    """The variable's min or max, else its declared type's (FMI 2.0: the variable's overrides)."""
    value = getattr(var, attr)
    if value is None and var.declared_type is not None:
        value = getattr(var.declared_type, attr, None)
    return None if value in (None, "") else str(value)
