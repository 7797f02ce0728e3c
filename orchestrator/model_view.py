"""One FMU's modelDescription the same way for FMI 2.0 and FMI 3.0: the view that
validation, the runner, the libcosim engine and the SSP export read.

fmpy reads both versions into one `ModelDescription` class, but with the
version's own spellings: FMI 2.0 types Real/Integer, FMI 3.0 types Float64,
Int8, ..., ``shape`` for FMI 3.0 arrays, ``clocks``, the platform folder
``linux64`` (2.0) or ``x86_64-linux`` (3.0). `ModelView` puts them onto one
model, the way FMPy's model_description.py normalises FMI 3.0 attributes:

* `ModelView.variables`: every variable by name, and every element of a
  fixed-size array as ``name[i]`` / ``name[i,j]`` (1-based, row-major: the
  order FMI 3.0 serializes arrays in), each a `Variable`: causality,
  variability, the exact FMI type name and its normalised kind
  (`orchestrator.fmi3.types`), value reference, start, unit, min/max and
  enumeration items. A scenario connects, sets or records an element like a
  scalar.
* `ModelView.feedthrough`: ModelStructure output dependencies per output and
  per output element (absent = every input, ``""`` = none; an element depends
  on the inputs and every element of the input arrays its array depends on).
* the co-simulation capabilities (`can_get_set_state`, ...), the clocks and
  `interface_problems`: why the fixed-step master cannot co-simulate an FMI
  3.0 FMU (Model Exchange or Scheduled Execution only, clocks, unknown types,
  bad start values).
* `ModelView.platform_binary`: the archive member the run loads on this platform.
* `expand_arrays`: a scenario's array connections and outputs as element ones,
  for the master (one float64 bus slot per element).
"""
from __future__ import annotations

import dataclasses
import itertools
import re
import weakref
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any, Mapping

from .fmi3.types import TYPES, info, parse_start
from .master_rules import MasterError

if TYPE_CHECKING:
    from .scenario import Scenario

_ELEMENT = re.compile(r"^(?P<base>.+)\[(?P<idx>\s*\d+\s*(?:,\s*\d+\s*)*)\]$")

#: what the master connects and records: numbers on its float64 value bus, and String
#: (FMI 2.0 and 3.0) and Binary (3.0) values as tokens into a table of the distinct values
#: (orchestrator/fmi3/opaque.py; tests/orchestrator/test_fmi3_mixed.py, test_fmi3_types.py)
RECORDABLE_TYPES = frozenset({"Real", "Integer", "Boolean", "Enumeration", "String"} | set(TYPES))


# -- array elements ---------------------------------------------------------------------

def shape_of(var: Any) -> tuple[int, ...]:
    """The dimensions of a variable (fmpy's or a `Variable`), () for a scalar."""
    return tuple(getattr(var, "shape", None) or ())


def count_of(shape: tuple[int, ...]) -> int:
    n = 1
    for d in shape:
        n *= d
    return n


def count(var: Any) -> int:
    """Number of scalar values of a variable (1 for a scalar)."""
    return count_of(shape_of(var))


def element_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """Row-major element names: y[1], y[2] / A[1,1], A[1,2], ...; none for a scalar (shape ())."""
    if not shape:
        return []
    return [f"{name}[{','.join(str(i + 1) for i in idx)}]"
            for idx in itertools.product(*(range(n) for n in shape))]


def split_element(name: str) -> tuple[str, tuple[int, ...]] | None:
    """("A", (1, 2)) for "A[1,2]" (1-based indices), None for a plain name."""
    m = _ELEMENT.match(name)
    if not m:
        return None
    return m.group("base"), tuple(int(p) for p in m.group("idx").split(","))


def flat_index(shape: tuple[int, ...], idx: tuple[int, ...]) -> int | None:
    """Row-major offset of the 1-based index `idx`, None if out of range."""
    if len(idx) != len(shape) or any(not 1 <= i <= n for i, n in zip(idx, shape)):
        return None
    off = 0
    for i, n in zip(idx, shape):
        off = off * n + (i - 1)
    return off


# -- the view -----------------------------------------------------------------------------

def _text(value: Any) -> str | None:
    return None if value in (None, "") else str(value)


def _items(declared_type: Any) -> tuple[tuple[str, int], ...] | None:
    items = getattr(declared_type, "items", None) if declared_type is not None else None
    return tuple((str(i.name), int(i.value)) for i in items) if items else None


@dataclass(frozen=True)
class Variable:
    """One variable, or one element of an array variable, of either FMI version."""

    name: str
    causality: str
    variability: str
    #: the exact FMI type name: Real, Integer, ... (2.0), Float64, Int8, ..., Clock (3.0)
    type: str
    #: float | int | bool | enum | string | binary | clock, or "unknown" for a type neither version has
    kind: str
    value_reference: int
    #: the variable's own unit, else its declared type's (None: none)
    unit: str | None
    #: min and max as the variable itself declares them (text; None: not given)
    min: str | None
    max: str | None
    #: the enumeration's (name, value) items in declared order (None: not an enumeration or no items)
    items: tuple[tuple[str, int], ...] | None
    #: dimensions: () for a scalar and for an array element
    shape: tuple[int, ...]
    #: the fmpy ModelVariable (of the array, for an element)
    source: Any = dataclasses.field(repr=False, compare=False)
    #: the element's row-major position in its array (None: not an element)
    offset: int | None = None
    #: the fmpy SimpleType it declares (FMI 2.0 gives min, max and items there)
    declared_type: Any = dataclasses.field(default=None, repr=False, compare=False)

    @property
    def start(self) -> Any:
        """The start value as declared (text) for a variable, the element's value for an element."""
        if self.offset is None:
            return self.source.start
        vals = parse_start(info(self.type), self.source.start, count(self.source))
        return None if vals is None else vals[self.offset]

    @property
    def clocked(self) -> bool:
        return bool(getattr(self.source, "clocks", None))


def _variable(v: Any) -> Variable:
    dt = getattr(v, "declaredType", None)
    unit = getattr(v, "unit", None)
    if unit is None and dt is not None:
        unit = getattr(dt, "unit", None)
    try:
        kind = info(v.type).kind
    except KeyError:
        kind = "unknown"
    return Variable(v.name, v.causality, v.variability, v.type, kind, v.valueReference, unit or None,
                    _text(getattr(v, "min", None)), _text(getattr(v, "max", None)), _items(dt), shape_of(v),
                    v, None, dt)


class ModelView:
    """The version-neutral view of one fmpy ModelDescription (see the module docstring)."""

    def __init__(self, md: Any):
        self.model_description = md
        self.fmi_version = str(getattr(md, "fmiVersion", ""))
        self.model_name = md.modelName
        #: the declared variables in document order (arrays whole, no elements)
        self.declared: list[Variable] = [_variable(v) for v in md.modelVariables]
        self.variables: dict[str, Variable] = {}
        for var in self.declared:
            self.variables[var.name] = var
            for k, n in enumerate(element_names(var.name, var.shape)):
                self.variables[n] = dataclasses.replace(var, name=n, shape=(), offset=k)

    @property
    def is_fmi3(self) -> bool:
        return self.fmi_version.startswith("3.")

    def lookup(self, name: str) -> Variable | None:
        """The variable or array element `name` (an index may carry spaces: ``A[1, 2]``), or None."""
        var = self.variables.get(name)
        if var is not None:
            return var
        parts = split_element(name)
        return None if parts is None else self.variables.get(f"{parts[0]}[{','.join(map(str, parts[1]))}]")

    # -- the co-simulation interface ----------------------------------------------------
    @property
    def co_simulation(self) -> bool:
        """Whether the FMU has a CoSimulation interface (the only one the master drives)."""
        return self.model_description.coSimulation is not None

    @property
    def can_get_set_state(self) -> bool:
        return bool(getattr(self.model_description.coSimulation, "canGetAndSetFMUstate", False))

    @property
    def can_serialize_state(self) -> bool:
        return bool(getattr(self.model_description.coSimulation, "canSerializeFMUstate", False))

    @property
    def early_return_allowed(self) -> bool:
        return bool(getattr(self.model_description.coSimulation, "mightReturnEarlyFromDoStep", False))

    @property
    def other_interfaces(self) -> list[str]:
        """The interfaces besides co-simulation: "Model Exchange", "Scheduled Execution"."""
        return [n for n, i in (("Model Exchange", self.model_description.modelExchange),
                               ("Scheduled Execution", getattr(self.model_description, "scheduledExecution", None)))
                if i is not None]

    @property
    def clocks(self) -> list[str]:
        """The Clock variables (FMI 3.0)."""
        return [v.name for v in self.declared if v.type == "Clock"]

    @property
    def clocked(self) -> list[str]:
        """The variables that tick with a clock (FMI 3.0)."""
        return [v.name for v in self.declared if v.clocked]

    @property
    def platform_binary(self) -> str | None:
        """The co-simulation binary the run loads on this platform (an archive member), or None."""
        import fmpy

        if self.model_description.coSimulation is None:
            return None
        # FMI 2.0 names the platform folder linux64/win64/darwin64, FMI 3.0 by its
        # platform tuple (x86_64-linux, ...): fmpy's two names for this platform
        folder = fmpy.platform if self.fmi_version.startswith("2.") else fmpy.platform_tuple
        return f"binaries/{folder}/{self.model_description.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"

    def interface_problems(self, fmu: str) -> list[tuple[str, str | None]]:
        """(message, hint) for every reason the master cannot co-simulate this FMI 3.0 FMU."""
        out: list[tuple[str, str | None]] = []
        if self.model_description.coSimulation is None:
            others = self.other_interfaces
            out.append((f"{fmu} is an FMI 3.0 FMU without a CoSimulation interface"
                        + (f" ({' and '.join(others)} only)" if others else ""),
                        "export the FMU for co-simulation; the orchestrator does not integrate Model Exchange FMUs"))
            return out
        clocks, clocked = self.clocks, self.clocked
        if clocks or clocked:
            detail = []
            if clocks:
                detail.append(f"Clock variable(s) {', '.join(clocks)}")
            if clocked:
                detail.append(f"clocked variable(s) {', '.join(clocked)}")
            out.append((f"{fmu} uses FMI 3.0 clocks ({'; '.join(detail)}): clocks need event mode, which the "
                        "fixed-step master does not drive", "see docs/fmi3.md, 'Refused'"))
        for v in self.declared:
            if v.type not in TYPES:
                out.append((f"{fmu}: variable {v.name} has an unknown type {v.type!r}", None))
                continue
            bad = start_problem(v)
            if bad:
                out.append((f"{fmu}: modelDescription.xml: {bad}", "a defect of the FMU: ask its exporter"))
        return out

    # -- structure ------------------------------------------------------------------------
    @cached_property
    def feedthrough(self) -> dict[str, set[str]]:
        """Output (and output element) name -> the inputs (and input elements) it depends on
        at the same communication point; dependencies absent = every input."""
        inputs = [v for v in self.model_description.modelVariables if v.causality == "input"]

        def expand(vars_: list) -> set[str]:
            names: set[str] = set()
            for v in vars_:
                names.add(v.name)
                names.update(element_names(v.name, shape_of(v)))
            return names

        listed: dict[str, set[str]] = {}
        for unknown in self.model_description.outputs:
            deps = inputs if unknown.dependencies is None else \
                [d for d in unknown.dependencies if d.causality == "input"]
            listed[unknown.variable.name] = expand(deps)
        for v in self.declared:
            if v.causality == "output" and v.name not in listed:
                listed[v.name] = expand(inputs)   # missing from ModelStructure (non-conformant): assume the worst
        for v in self.declared:
            if v.causality == "output" and v.shape:
                for n in element_names(v.name, v.shape):
                    listed[n] = listed[v.name]
        return listed

    def unconnected_inputs(self, inst: str, fed: set[tuple[str, str]], parameters: Any) -> list[Variable]:
        """Inputs neither connected nor set: a whole array when none of it is, else its
        free elements one by one."""
        out: list[Variable] = []
        for v in self.declared:
            if v.causality != "input" or (inst, v.name) in fed or v.name in parameters:
                continue
            if not v.shape:
                out.append(v)
                continue
            names = element_names(v.name, v.shape)
            free = [n for n in names if (inst, n) not in fed and n not in parameters]
            out.extend([v] if len(free) == len(names) else [self.variables[n] for n in free])
        return out


#: the view of each ModelDescription still alive: validation, the outputs expansion and the
#: parameter coercion of one scenario load read the same (cached) ModelDescriptions
_VIEWS: "weakref.WeakKeyDictionary[Any, ModelView]" = weakref.WeakKeyDictionary()


def view_of(md: Any) -> ModelView:
    """The `ModelView` of an fmpy ModelDescription, built once per ModelDescription object
    (a view passes through)."""
    if isinstance(md, ModelView):
        return md
    try:
        view = _VIEWS.get(md)
    except TypeError:          # an object without weak references: not cached
        return ModelView(md)
    if view is None:
        view = _VIEWS[md] = ModelView(md)
    return view


def feedthrough(md: Any) -> dict[str, set[str]]:
    """`ModelView.feedthrough` of an fmpy ModelDescription."""
    return view_of(md).feedthrough


def start_problem(var: Any) -> str | None:
    """What is wrong with a variable's declared start value(s), or None."""
    t = TYPES[var.type]
    if var.start is None or not t.numeric:
        return None
    parts = str(var.start).split()
    n = count(var)
    if len(parts) not in (1, n):
        dims = "[" + ",".join(map(str, shape_of(var))) + "]"
        return f"start of {var.name} has {len(parts)} values; its dimensions {dims} need {n}"
    for p in parts:
        try:
            value = int(p) if t.kind in ("int", "enum") else (p in ("true", "1") if t.kind == "bool" else float(p))
        except ValueError:
            return f"start value {p!r} of {var.name} is not {'an' if t.name[0] in 'AEIO' else 'a'} {t.name}"
        if t.kind == "bool" and p not in ("true", "false", "1", "0"):
            return f"start value {p!r} of {var.name} is not a Boolean (true or false)"
        if t.kind == "int" and not t.lo <= value <= t.hi:
            return f"start value {value} of {var.name} does not fit {'an' if t.name[0] in 'AEIO' else 'a'} {t.name} ({t.lo} .. {t.hi})"
    return None


# -- scenarios: array connections and outputs as element ones ---------------------------------

def _array_shape(slave: Any, var: str) -> tuple[int, ...] | None:
    """The dimensions of array `var` of an FMU slave (from its modelDescription), None for
    anything else (a scalar, an element, a slave without a modelDescription)."""
    md = getattr(slave, "model_description", None)
    if md is None or not str(getattr(md, "fmiVersion", "")).startswith("3."):
        return None     # FMI 2.0 has no arrays
    for v in md.modelVariables:
        if v.name == var:
            return shape_of(v) or None
    return None


def expand_arrays(scenario: "Scenario", slaves: Mapping[str, Any]) -> "Scenario":
    """`scenario` with array connections and outputs expanded into element ones, for
    the master, which publishes and records one float64 per element (a copy: the loaded
    scenario and run.json keep what was written; the same object when there is nothing
    to expand). ``A.y -> B.u`` becomes ``A.y[i,j] -> B.u[i,j]`` in row-major order; the
    time series then has one column per element, named as FMI 3.0 structured names."""
    conns, changed = [], False
    for c in scenario.connections:
        sa = _array_shape(slaves.get(c.src), c.src_var)
        sb = _array_shape(slaves.get(c.dst), c.dst_var)
        if sa is None and sb is None:
            conns.append(c)
            continue
        if sa != sb:
            def dims(s):
                return "a scalar" if not s else "[" + ",".join(map(str, s)) + "]"
            raise MasterError(f"connection {c.source} -> {c.target}: array size mismatch "
                              f"({c.source} is {dims(sa)}, {c.target} is {dims(sb)})")
        for a, b in zip(element_names(c.src_var, sa), element_names(c.dst_var, sb)):
            conns.append(dataclasses.replace(c, src_var=a, dst_var=b))
        changed = True
    outputs = scenario.outputs
    if outputs is not None:
        new: list[str] = []
        for full in outputs:
            inst, _, var = full.partition(".")
            shape = _array_shape(slaves.get(inst), var)
            names = [f"{inst}.{e}" for e in element_names(var, shape)] if shape else [full]
            new.extend(n for n in names if n not in new)
        changed = changed or new != outputs
        outputs = new
    if not changed:
        return scenario
    return dataclasses.replace(scenario, connections=conns, outputs=outputs)
