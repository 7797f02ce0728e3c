"""The declarative description of one FMU: its variables and which core it wraps.

Shared by the build side (fmus.contract, fmus.modeldescription, fmus.build) and the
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
    `contract` is False for variables this project added beyond interfaces.md.
    `depends_on` (outputs only): the inputs this output depends on at the same
    communication point (direct feedthrough); empty for sampled-data outputs.
    `omit_if` (parameters only): this value means "not given", the keyword is then
    left out of the core's constructor so the core's own default applies (used
    where that default depends on another parameter, e.g. a per-axle mass).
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

    def __post_init__(self) -> None:
        object.__setattr__(self, "depends_on", tuple(self.depends_on))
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
        d["variables"] = tuple(Variable(**v) for v in d["variables"])
        d["packages"] = tuple(d["packages"])
        return cls(**d)
