"""Generate a native FMU's C variable table (model_variables.h) from the contract.

The one place the C side learns names, value references, types, causality,
start values and ranges: fmus/models/<model>/description.py (the ModelSpec) and
components/parameters.py (through the spec's start values and the mapping's
constants). Per model, fmus/models/<model>/native.py says only which C core it
wraps and where a variable's value lives when that is not the default field
(`params.<name>` for a parameter, `inputs.<name>` for an input,
`state.out.<name>` for an output, '.' -> '_' as in components/c/cfmmr_common.h;
String parameters get a slot in `strings`). The generated header holds:

- MODEL_IDENTIFIER, MODEL_GUID and the core's header;
- `struct ModelData`: the host-visible parameters, the core's resolved copy of
  them (`core`), the held inputs, the core's state (outputs included) and the
  String slots: the whole of an FMU state, one plain struct;
- `cf_variables[]`: per value reference name, type, causality, offsetof/sizeof of
  its field, start, min/max; compile-time checks that every field has the size of
  its FMI type;
- `cf_set_constants()`: the core parameters that are not FMU variables, from the
  parameter set; and the mapping's `defines` (e.g. per-axle defaults).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

from .runtime.spec import ModelSpec, Variable

GUID_PLACEHOLDER = "@GUID@"


@dataclass(frozen=True)
class NativeMapping:
    """How one FMU type maps onto its C core (components/c/cfmmr_<core>.h).

    core: the core's stem: "kinematic" -> cfmmr_kinematic.h, CfmmrKinematicParams,
        CfmmrKinematicInputs, CfmmrKinematicState ("naxle_dynamic" ->
        cfmmr_naxle_dynamic.h, CfmmrNaxleDynamicParams, ...).
    model_source: the model's mapping file in fmus/native/models/.
    fields: variable name -> C member path in ModelData where not the default.
    constants: member path (in params) -> value, for core parameters that are not
        FMU variables (filled at fmi2Instantiate and fmi2Reset).
    defines: C macro name -> number, for the mapping file (e.g. a per-axle default).
    """

    core: str
    model_source: str
    fields: dict[str, str] = field(default_factory=dict)
    constants: dict[str, float | int] = field(default_factory=dict)
    defines: dict[str, float | int] = field(default_factory=dict)

    @property
    def header(self) -> str:
        return f"cfmmr_{self.core}.h"

    @property
    def prefix(self) -> str:
        """"kinematic" -> CfmmrKinematic, "naxle_dynamic" -> CfmmrNaxleDynamic."""
        return "Cfmmr" + "".join(part.capitalize() for part in self.core.split("_"))


def c_name(name: str) -> str:
    """A contract name as a C identifier ('axle1.v_s' -> 'axle1_v_s')."""
    return re.sub(r"\W", "_", name)


def string_slot(name: str) -> str:
    return "CF_STR_" + c_name(name).upper()


def c_number(x: float | int) -> str:
    """A C literal that reads back as exactly x (repr round-trips a double)."""
    if isinstance(x, bool):
        return "1" if x else "0"
    if isinstance(x, int):
        return str(x)
    if not math.isfinite(x):
        raise ValueError(f"a C constant must be finite, got {x!r}")
    text = repr(float(x))
    return text if ("." in text or "e" in text) else text + ".0"


def c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def member(v: Variable, mapping: NativeMapping) -> str:
    """Where variable v lives in ModelData."""
    if v.name in mapping.fields:
        return mapping.fields[v.name]
    if v.type == "String":
        return f"strings[{string_slot(v.name)}]"
    region = {"parameter": "params", "input": "inputs", "output": "state.out"}[v.causality]
    return f"{region}.{c_name(v.key)}"


_TYPE = {"Real": "CF_REAL", "Integer": "CF_INTEGER", "Boolean": "CF_BOOLEAN", "String": "CF_STRING"}
_CAUSALITY = {"parameter": "CF_PARAMETER", "input": "CF_INPUT", "output": "CF_OUTPUT"}
_SIZE = {"Real": "sizeof(double)", "Integer": "sizeof(int)", "Boolean": "sizeof(int)",
         "String": "CF_STRING_CAP"}


def _entry(v: Variable, mapping: NativeMapping) -> str:
    m = member(v, mapping)
    start, start_string = "0.0", "NULL"
    if v.type == "String":
        start_string = c_string(str(v.start))
    elif v.start is not None:
        start = c_number(float(v.start) if v.type == "Real" else int(v.start))
    has_min, has_max = int(v.min is not None), int(v.max is not None)
    lo = c_number(float(v.min)) if v.min is not None else "0.0"
    hi = c_number(float(v.max)) if v.max is not None else "0.0"
    return (f"    {{{c_string(v.name)}, {_TYPE[v.type]}, {_CAUSALITY[v.causality]}, "
            f"offsetof(ModelData, {m}), sizeof(((ModelData *)0)->{m}), {start}, {start_string}, "
            f"{has_min}, {has_max}, {lo}, {hi}}}")


def model_variables_header(spec: ModelSpec, mapping: NativeMapping, guid: str = GUID_PLACEHOLDER) -> str:
    """The text of model_variables.h for `spec` (value reference = index, as
    fmus.modeldescription numbers them)."""
    p = mapping.prefix
    strings = [v for v in spec.variables if v.type == "String" and v.name not in mapping.fields]
    lines = [
        f"/* model_variables.h of {spec.name}: GENERATED by cfmmr.fmus.cgen from",
        f" * the description of {spec.name} (fmus/models) and components/parameters.py.",
        " * Do not edit: rebuild with `cfmmr build`. */",
        "#ifndef CF_MODEL_VARIABLES_H",
        "#define CF_MODEL_VARIABLES_H",
        "",
        "#include <stddef.h>",
        "",
        '#include "model.h"',
        f'#include "{mapping.header}"',
        "",
        f"#define MODEL_IDENTIFIER {c_string(spec.name)}",
        f"#define MODEL_GUID {c_string(guid)}",
        f"#define CF_N_VARIABLES {len(spec.variables)}",
        "",
    ]
    for i, v in enumerate(strings):
        lines.append(f"#define {string_slot(v.name)} {i}")
    for name, value in mapping.defines.items():
        lines.append(f"#define {name} {c_number(value)}")
    lines += [
        "",
        "typedef struct ModelData {",
        f"    {p}Params params;   /* the parameters as the host set them */",
        f"    {p}Params core;     /* what the core runs with (model_initialize) */",
        f"    {p}Inputs inputs;   /* the inputs as the host set them */",
        f"    {p}State state;     /* the core's state; the outputs are state.out */",
        f"    char strings[{max(1, len(strings))}][CF_STRING_CAP];",
        "} ModelData;",
        "",
        "/* every variable's field has the size of its FMI type (else: a negative array size) */",
    ]
    for i, v in enumerate(spec.variables):
        m = member(v, mapping)
        lines.append(f"typedef char cf_size_check_{i}[sizeof(((ModelData *)0)->{m}) == {_SIZE[v.type]} ? 1 : -1];")
    # The table and the constants are the framework's (framework.c defines
    # CF_FRAMEWORK_IMPL); the model's mapping file sees only the types and macros.
    lines += ["", "#ifdef CF_FRAMEWORK_IMPL", "static const cf_variable cf_variables[CF_N_VARIABLES] = {"]
    lines.append(",\n".join(f"{_entry(v, mapping)}  /* vr {i} */" for i, v in enumerate(spec.variables)))
    lines += ["};"]
    lines += _array_table(spec)
    lines += ["", "/* core parameters that are not FMU variables, from the parameter set */",
              "static void cf_set_constants(ModelData *m)", "{"]
    for path, value in mapping.constants.items():
        lines.append(f"    m->params.{path} = {c_number(value)};")
    if not mapping.constants:
        lines.append("    (void)m;")
    lines += ["}", "#endif /* CF_FRAMEWORK_IMPL */", "", "#endif", ""]
    return "\n".join(lines)


def array_heads(spec: ModelSpec) -> dict[str, int]:
    """FMI 3.0 arrays (spec.extra["arrays"]: name -> element count, declared as the
    elements "<name>[1]" .. "<name>[count]"): {name: value reference of element 1}."""
    heads = {}
    for name, count in spec.extra.get("arrays", {}).items():
        first = spec.value_reference(f"{name}[1]")
        if [v.name for v in spec.variables[first:first + count]] != [f"{name}[{j}]" for j in range(1, count + 1)]:
            raise ValueError(f"{spec.name}: the elements of array {name} must be consecutive variables")
        heads[name] = first
    return heads


def _array_table(spec: ModelSpec) -> list[str]:
    """For an FMU with arrays (FMI 3.0 only): CF_ARRAYS, the structural parameter's
    value reference and, per value reference, what it is (fmus/native/fmi3/framework.c)."""
    heads = array_heads(spec)
    if not heads:
        return []
    kind = [0] * len(spec.variables)
    for name, first in heads.items():
        kind[first] = 1
        for i in range(first + 1, first + spec.extra["arrays"][name]):
            kind[i] = 2
    return ["", "/* FMI 3.0 arrays of the structural parameter CF_DIMENSION_VR: per value reference,",
            " * 0 a scalar, 1 an array (the value reference of its element 1), 2 a later element */",
            "#define CF_ARRAYS 1",
            f"#define CF_DIMENSION_VR {spec.value_reference(spec.extra['structural'])}",
            "static const unsigned char cf_element_kind[CF_N_VARIABLES] = {",
            "    " + ", ".join(map(str, kind)), "};"]


def flatten_constants(prefix: str, values: dict[str, Any]) -> dict[str, float | int]:
    """{name: scalar or sequence} -> {"name": x, "name[i]": x_i} member paths."""
    out: dict[str, float | int] = {}
    for name, value in values.items():
        if isinstance(value, (tuple, list)):
            for i, x in enumerate(value):
                out[f"{prefix}{name}[{i}]"] = x
        else:
            out[f"{prefix}{name}"] = value
    return out
