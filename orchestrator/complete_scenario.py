"""What a valid scenario takes from its FMUs before it runs (this mutates the
scenario, so it runs after validation): the outputs selection with patterns and
bare instance names expanded to "inst.var", and each parameter value given the
Python type of its variable."""
from __future__ import annotations

import fnmatch
from typing import TYPE_CHECKING, Any, Mapping

from .model_view import RECORDABLE_TYPES, ModelView
from .validate_fmus import model_views_for

if TYPE_CHECKING:
    from .scenario.model import Scenario

#: the characters that make an outputs entry a pattern (fnmatch)
PATTERN_CHARS = "*?["


def match_outputs(pattern: str, views: Mapping[str, ModelView]) -> list[str]:
    """The recordable outputs whose "inst.var" matches ``pattern`` (arrays whole)."""
    found = []
    for inst, view in views.items():
        for v in view.declared:
            full = f"{inst}.{v.name}"
            if v.causality == "output" and v.type in RECORDABLE_TYPES and fnmatch.fnmatchcase(full, pattern):
                found.append(full)
    return found


def expand_outputs(scenario: "Scenario", model_descriptions: Mapping[str, Any] | None = None) -> list[str] | None:
    """The outputs selection with patterns and bare instance names expanded
    to "inst.var" (patterns and bare instances select outputs only; an
    explicit name may be any variable, e.g. an input)."""
    if scenario.outputs is None:
        return None
    views, _ = model_views_for(scenario, model_descriptions, report_missing=False)
    result: list[str] = []
    for text in scenario.outputs:
        inst, _, var = text.partition(".")
        if any(c in text for c in PATTERN_CHARS):
            names = match_outputs(text, views)
        elif not var:
            names = match_outputs(f"{inst}.*", views)
        else:
            names = [text]
        result.extend(n for n in names if n not in result)
    return result


def coerce_parameters(scenario: "Scenario", model_descriptions: Mapping[str, Any] | None = None) -> None:
    """Give each value the Python type of its variable (an int written for a
    Real parameter becomes a float), so the master and SSP export need not
    guess. Call after a successful validation."""
    views, _ = model_views_for(scenario, model_descriptions, report_missing=False)
    for inst, spec in scenario.instances.items():
        table = views[inst].variables if inst in views else {}
        for name, value in spec.parameters.items():
            var = table.get(name)
            if var is not None and var.type == "Real" and isinstance(value, int) and not isinstance(value, bool):
                spec.parameters[name] = float(value)
