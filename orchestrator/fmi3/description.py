"""The array and interface helpers `orchestrator.fmi3.slave` imports, on fmpy
ModelDescriptions; they are defined once, for both FMI versions, in
`orchestrator.model_view` (this module only keeps the names the slave uses).
"""
from __future__ import annotations

from typing import Any

from ..model_view import Variable, count, element_names, flat_index, shape_of, split_element, view_of

__all__ = ["count", "element_names", "feedthrough", "flat_index", "interface_problems", "lookup", "shape_of",
           "split_element"]


def feedthrough(md: Any) -> dict[str, set[str]]:
    """`ModelView.feedthrough` of an fmpy ModelDescription."""
    return view_of(md).feedthrough


def interface_problems(md: Any, fmu: str) -> list[tuple[str, str | None]]:
    """`ModelView.interface_problems` of an fmpy ModelDescription."""
    return view_of(md).interface_problems(fmu)


def lookup(md: Any, name: str) -> Variable | None:
    """`ModelView.lookup` of an fmpy ModelDescription."""
    return view_of(md).lookup(name)
