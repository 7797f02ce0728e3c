"""The declarative description of one FMU: its variables and which core it wraps.

Shared by the build side (fmus.contract, fmus.modeldescription, fmus.cmd_build) and the
run side (fmus.runtime.slave, shipped inside every FMU as JSON next to the slave
module), so a variable is declared exactly once: in fmus/models/<name>/description.py.
Standard library only: this module runs inside the FMU.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

CAUSALITIES = ("parameter", "input", "output")
TYPES = ("Real", "Integer", "Boolean", "String")


@dataclass(frozen=True)
class Variable:
    """One FMI ScalarVariable of the contract (docs/interfaces.md) or an added one.

    `core_name` is the key the core uses (constructor keyword for a parameter,
    step() input key, step()/outputs() output key); empty means `name`.
    `contract` is False for variables this project added beyond docs/interfaces.md.
    `depends_on` (outputs only): the inputs this output depends on at the same
    communication point (direct feedthrough); empty for sampled-data outputs.
    `omit_if` (parameters only): this value means "not given", the keyword is then
    left out of the core's constructor so the core's own default applies (used
    where that default depends on another parameter, e.g. a per-axle mass).
    `min`/`max` (Real and Integer parameters): the declared range, inclusive as in
    FMI 2.0 (written to the modelDescription, checked by both backends at
    initialization before the core sees the value; the core may be stricter, e.g.
    a length declared min = 0 must still be > 0).
    `allowed` (String parameters): the documented set of values (e.g. the plant's
    terrains), listed in the description and checked like min/max.
    """

    name: str
    causality: str
    type: str
    description: str
    unit: str = ""
    start: Any = None
    tunable: bool = False
    contract: bool = True
    core_name: str = ""
    depends_on: tuple[str, ...] = ()
    omit_if: Any = None
    min: float | None = None
    max: float | None = None
    allowed: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "depends_on", tuple(self.depends_on))
        object.__setattr__(self, "allowed", tuple(self.allowed))
        if self.causality not in CAUSALITIES:
            raise ValueError(f"variable {self.name}: causality {self.causality!r} not in {CAUSALITIES}")
        if self.type not in TYPES:
            raise ValueError(f"variable {self.name}: type {self.type!r} not in {TYPES}")
        if not self.description:
            raise ValueError(f"variable {self.name}: a description is required")
        if self.causality == "output":
            if self.start is not None:
                raise ValueError(f"output {self.name}: outputs are calculated, no start value")
        elif self.start is None:
            raise ValueError(f"{self.causality} {self.name}: a start value is required")
        if self.type == "Real" and self.start is not None:
            if isinstance(self.start, bool) or not isinstance(self.start, (int, float)) \
                    or not math.isfinite(self.start):
                raise ValueError(f"variable {self.name}: Real start must be finite, got {self.start!r}")
        if self.omit_if is not None and self.causality != "parameter":
            raise ValueError(f"{self.causality} {self.name}: only parameters have omit_if")
        if self.depends_on and self.causality != "output":
            raise ValueError(f"{self.causality} {self.name}: only outputs have dependencies")
        if self.type != "Real" and self.unit:
            raise ValueError(f"variable {self.name}: only Real variables carry a unit")
        if self.min is not None or self.max is not None:
            if self.causality != "parameter" or self.type not in ("Real", "Integer"):
                raise ValueError(f"variable {self.name}: min/max are for Real and Integer parameters")
            if self.min is not None and self.max is not None and not self.min <= self.max:
                raise ValueError(f"variable {self.name}: min {self.min!r} > max {self.max!r}")
            problem = self.range_problem(self.start)
            if problem:
                raise ValueError(f"variable {self.name}: start value {problem}")
        if self.allowed:
            if self.causality != "parameter" or self.type != "String":
                raise ValueError(f"variable {self.name}: a set of allowed values is for String parameters")
            if self.start not in self.allowed:
                raise ValueError(f"variable {self.name}: start {self.start!r} not in {self.allowed}")

    def range_problem(self, value: Any) -> str:
        """'' if value is within the declared range / set, else why not (for messages)."""
        if self.allowed and value not in self.allowed:
            return f"{value!r} is not one of {', '.join(self.allowed)}"
        if self.min is None and self.max is None:
            return ""
        lo = "-inf" if self.min is None else repr(self.min)
        hi = "inf" if self.max is None else repr(self.max)
        if not (isinstance(value, (int, float)) and not isinstance(value, bool)) or value != value \
                or (self.min is not None and value < self.min) or (self.max is not None and value > self.max):
            return f"{value!r} is outside its declared range [{lo}, {hi}]"
        return ""

    @property
    def key(self) -> str:
        return self.core_name or self.name

    @property
    def variability(self) -> str:
        """FMI 2.0 variability: parameters fixed (or tunable), non-Real discrete."""
        if self.causality == "parameter":
            return "tunable" if self.tunable else "fixed"
        return "continuous" if self.type == "Real" else "discrete"


@dataclass(frozen=True)
class ModelSpec:
    """One FMU type.

    core: "package.module:Class" following docs/core-api.md.
    packages: top-level project packages shipped in the FMU's resources.
    step_rate_parameter: if set, every communication step h must make
        h * <that parameter> an integer (the plant's fixed physics substep).
    """

    name: str
    description: str
    core: str
    variables: tuple[Variable, ...]
    packages: tuple[str, ...] = ("components",)
    step_size: float = 0.01
    variable_step: bool = True
    step_rate_parameter: str = ""
    can_get_set_state: bool = True
    can_serialize_state: bool = True
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        seen: set[str] = set()
        for v in self.variables:
            if v.name in seen:
                raise ValueError(f"{self.name}: variable {v.name} declared twice")
            seen.add(v.name)
        if self.can_serialize_state and not self.can_get_set_state:
            raise ValueError(f"{self.name}: canSerializeFMUstate requires canGetAndSetFMUstate")
        inputs = {v.name for v in self.variables if v.causality == "input"}
        for v in self.variables:
            unknown = set(v.depends_on) - inputs
            if unknown:
                raise ValueError(f"{self.name}: output {v.name} depends on non-inputs {sorted(unknown)}")
        if self.step_rate_parameter and self.step_rate_parameter not in seen:
            raise ValueError(f"{self.name}: step_rate_parameter {self.step_rate_parameter} is not a variable")

    @property
    def slave_module(self) -> str:
        """A module name unique per FMU type (pythonfmu issue #228)."""
        return f"cfmmr_{self.name.lower()}_slave"

    def by_causality(self, causality: str) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if v.causality == causality)

    def value_reference(self, name: str) -> int:
        for i, v in enumerate(self.variables):
            if v.name == name:
                return i
        raise KeyError(f"{self.name} has no variable {name!r}")

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> "ModelSpec":
        d = json.loads(text)
        d["variables"] = tuple(Variable(**{**v, "depends_on": tuple(v["depends_on"]),
                                            "allowed": tuple(v.get("allowed", ()))})
                               for v in d["variables"])
        d["packages"] = tuple(d["packages"])
        return cls(**d)
