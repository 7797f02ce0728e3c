"""Validate a resolved scenario against each FMU's modelDescription: `validate`
runs every check, in the order of `validate`'s body, and returns every problem.

Every check reports every problem it finds, with the file and line from
``Scenario.locations`` and a hint (the nearest name via difflib, the declared
range, ...). The checks of this module, and where the others live:

* time: the step count (stop_time - start_time) / step_size is a whole number
  (the master's own rule, orchestrator/master_rules.py tick_count) and at most
  MAX_STEPS; the decimations' least common multiple within the master's limit;
* instances (orchestrator/validate_fmus.py): the FMU is readable, its
  modelDescription.xml valid against the schema and fmpy's checks (units
  declared, ...), FMI 2.0 or 3.0 co-simulation, with a binary for this
  platform (orchestrator/validate_binary.py: what the run loads);
* parameters: the variable exists, has causality parameter (or is an input:
  then the value is a constant for that unconnected input), is not a constant,
  the value fits the variable (orchestrator/validate_values.py: the TOML type,
  an Integer in the FMI Integer (int32), the declared min/max, an
  Enumeration's items); then the FMU-specific checks of MODEL_CHECKS
  (validate_cfmmr.py for the project's FMUs: terrain, gauge positions, whole
  physics steps; an FMU generated per axle count gets its family's);
* connections and unconnected inputs (orchestrator/validate_connections.py):
  instances and variables exist, output -> input, one feed per input, same
  type, same unit (names, or the same base units); an unconnected input is a
  warning (the start value is used);
* outputs selection: every name or pattern matches; every FMI 2.0 and 3.0 type is
  recorded (String and Binary as text, orchestrator/fmi3/opaque.py) and connected;
* algebraic loops (orchestrator/validate_loops.py): a cycle through connections
  and direct-feedthrough edges from ModelStructure/Outputs (``dependencies``
  absent = the output depends on every input, ``""`` = on none). An error under
  Gauss-Seidel, where the step order cannot honour it; a warning under Jacobi,
  which delays every connection by one step anyway.

The FMUs are read through `orchestrator.model_view` (one view for FMI 2.0 and 3.0).
"""
from __future__ import annotations

import fnmatch
import math
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

from . import validate_cfmmr
from .complete_scenario import PATTERN_CHARS, coerce_parameters, expand_outputs, match_outputs
from .model_view import RECORDABLE_TYPES, ModelView, feedthrough
from .problems import Problem, did_you_mean, nearest, sort_problems
from .validate_connections import check_connections, check_unconnected
from .validate_fmus import model_views_for
from .validate_loops import algebraic_loops, check_loops
from .validate_values import check_value

if TYPE_CHECKING:
    from .scenario.model import Scenario

# expand_outputs, coerce_parameters (complete_scenario), feedthrough (model_view) and
# algebraic_loops (validate_loops) stay importable from here, where their callers import them
__all__ = ["MAX_STEPS", "MODEL_CHECKS", "RECORDABLE_TYPES", "SETTABLE_CAUSALITIES", "algebraic_loops",
           "coerce_parameters", "expand_outputs", "feedthrough", "validate"]

SETTABLE_CAUSALITIES = ("parameter", "input")
#: most base steps of one run: beyond it a run takes days and its results do not fit
#: on a disk (docs/scenario-format.md, "Limits")
MAX_STEPS = 10**8

#: modelName -> static checks of an instance's values that its modelDescription cannot
#: declare (String sets, relations between values): f(scenario, instance, md) -> problems,
#: md the fmpy ModelDescription. The project's FMUs' checks, listed in validate_cfmmr.py.
ModelCheck = Callable[["Scenario", str, Any], list[Problem]]
MODEL_CHECKS: Mapping[str, Sequence[ModelCheck]] = validate_cfmmr.CHECKS


# --------------------------------------------------------------------------- #
# Checks                                                                       #
# --------------------------------------------------------------------------- #

def _last_written(scenario: "Scenario", keys: Sequence[str]) -> str:
    """Of `keys`, the one written by the most derived layer (--set / --stop-time above
    every file, a file above the files it extends); the first on a tie."""
    files = list(getattr(scenario, "files", []) or [])

    def rank(key: str) -> int:
        loc = scenario.locations.get(key)
        if loc is None:
            return -1
        return files.index(loc.file) if loc.file in files else len(files)

    return max(keys, key=rank)


def _check_time(scenario: "Scenario", out: list[Problem]) -> None:
    """The run's step count, by the master's own rule, and bounded."""
    from .master_rules import MasterError, step_fraction, tick_count

    values = (scenario.step_size, scenario.stop_time, scenario.start_time)
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values) or scenario.step_size <= 0 \
            or scenario.stop_time <= scenario.start_time:
        return                                   # already reported where they were written
    try:
        n = tick_count(scenario.start_time, scenario.stop_time, step_fraction(scenario.step_size))
    except MasterError as exc:
        # reported where the user wrote the last of the three (a test's step_size over its base's stop_time)
        out.append(scenario.problem("error", _last_written(scenario, ("stop_time", "step_size", "start_time")),
                                    str(exc), "stop_time - start_time must be a whole number of step_size"))
        return
    if n > MAX_STEPS:
        out.append(scenario.problem(
            "error", "stop_time", f"stop_time {scenario.stop_time:g} s at step_size {scenario.step_size:g} s is "
            f"{n:.3g} steps ({n + 1:.3g} samples of each recorded variable); at most {MAX_STEPS:.0e} per run",
            "lower stop_time or raise step_size"))


def _check_decimations(scenario: "Scenario", out: list[Problem]) -> None:
    from .master_rules import MAX_PATTERN

    period, named = 1, []
    for name, spec in scenario.instances.items():
        d = spec.decimation
        if isinstance(d, bool) or not isinstance(d, int) or d < 1:
            out.append(scenario.problem("error", f"instances.{name}.decimation",
                                        f"decimation must be an integer >= 1, got {d!r}"))
            continue
        if d > 1:
            period = period * d // math.gcd(period, d)
            named.append(name)
    if period > MAX_PATTERN:
        listing = ", ".join(f"{n} = {scenario.instances[n].decimation}" for n in named)
        key = max((f"instances.{n}.decimation" for n in named),
                  key=lambda k: (scenario.locate(k).file or "", scenario.locate(k).line or 0))
        out.append(scenario.problem(
            "error", key, f"the decimations' least common multiple is {period} base steps, above the "
            f"master's limit of {MAX_PATTERN} (decimations {listing})",
            "use decimations with common factors (e.g. 2, 4, 10), whose least common multiple is small"))

def _check_parameters(scenario: "Scenario", views: dict[str, ModelView], fed: set[tuple[str, str]],
                      out: list[Problem]) -> None:
    for inst, spec in scenario.instances.items():
        view = views.get(inst)
        if view is None:
            continue
        table = view.variables
        settable = [n for n, v in table.items() if v.causality in SETTABLE_CAUSALITIES and v.variability != "constant"]
        for name, value in spec.parameters.items():
            key = f"instances.{inst}.parameters.{name}"
            var = table.get(name)
            if var is None:
                out.append(scenario.problem("error", key, f"{view.model_name} ({inst}) has no variable {name!r}",
                                            did_you_mean(name, settable) or "see `cfmmr info` for its variables"))
                continue
            if var.causality not in SETTABLE_CAUSALITIES:
                out.append(scenario.problem(
                    "error", key, f"{inst}.{name} has causality {var.causality}, it cannot be set",
                    "only parameters (and inputs, as constants) are set in parameters"
                    + (f"; did you mean {nearest(name, settable)!r}?" if nearest(name, settable) else "")))
                continue
            if var.variability == "constant":
                out.append(scenario.problem("error", key, f"{inst}.{name} is a constant of the FMU, it cannot be set"))
                continue
            if var.causality == "input" and (inst, name) in fed:
                out.append(scenario.problem("error", key, f"input {inst}.{name} is fed twice: by a connection and "
                                            "by this constant", "remove one of them"))
                continue
            bad = check_value(view, var, value)
            if bad:
                out.append(scenario.problem("error", key, f"{inst}.{name}: {bad[0]}", bad[1]))
                continue
        if not any(p.severity == "error" and (p.key or "").startswith(f"instances.{inst}.parameters.")
                   for p in out):
            for check in validate_cfmmr.checks_for(view.model_name):
                out.extend(check(scenario, inst, view.model_description))


def _check_outputs(scenario: "Scenario", views: dict[str, ModelView], out: list[Problem]) -> None:
    if scenario.outputs is None:
        return
    for j, text in enumerate(scenario.outputs):
        key = f"outputs[{j}]"
        inst, _, var = text.partition(".")
        if any(c in inst for c in PATTERN_CHARS) or any(c in var for c in PATTERN_CHARS):
            unread = [n for n in scenario.instances if n not in views and fnmatch.fnmatchcase(n, inst)]
            if unread:
                continue            # an FMU that could not be read is reported; its outputs are unknown
            if not match_outputs(text, views):
                out.append(scenario.problem("error", key, f"output pattern {text!r} matches no output",
                                            "patterns use * and ?, e.g. \"plant.axle1.*\""))
            continue
        if inst not in scenario.instances:
            out.append(scenario.problem("error", key, f"unknown instance {inst!r} in outputs entry {text!r}",
                                        did_you_mean(inst, scenario.instances)))
            continue
        view = views.get(inst)
        if view is None or not var:
            continue
        table = view.variables
        if var not in table:
            out.append(scenario.problem("error", key, f"{view.model_name} ({inst}) has no variable {var!r}",
                                        did_you_mean(var, table)))
        elif table[var].type not in RECORDABLE_TYPES:
            out.append(scenario.problem("error", key, f"{inst}.{var} is a {table[var].type} variable; the run "
                                        "records numbers only (Real, Integer, Boolean, Enumeration)",
                                        "remove it from outputs (its value is in run.json when it is a parameter)"))



def validate(scenario: "Scenario", model_descriptions: Mapping[str, Any] | None = None, *,
             report_missing: bool = True) -> list[Problem]:
    """Every problem of ``scenario`` against its FMUs, sorted by file and line.

    ``model_descriptions`` maps an instance name (or an FMU path or stem) to an
    fmpy ModelDescription to use instead of reading the FMU file.
    """
    views, out = model_views_for(scenario, model_descriptions, report_missing)
    fed = {(c.dst, c.dst_var) for c in scenario.connections}
    _check_time(scenario, out)
    _check_decimations(scenario, out)
    _check_parameters(scenario, views, fed, out)
    good = check_connections(scenario, views, out)
    check_unconnected(scenario, views, out)
    _check_outputs(scenario, views, out)
    check_loops(scenario, views, good, out)
    return sort_problems(out)
