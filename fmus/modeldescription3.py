"""Write the FMI 3.0 co-simulation modelDescription.xml of a native FMU from the
same ModelSpec as the FMI 2.0 one (fmus.modeldescription).

The mapping (docs/fmi3.md, "Export"): Real -> Float64, Integer -> Int32,
Boolean and String as they are; names, value references (index in the spec,
as in FMI 2.0), descriptions, causality, variability, start, min/max and units
unchanged. What FMI 3.0 adds: the instantiationToken (the FMI 2.0 guid's role),
one independent variable `time` (FMI 3.0 requires exactly one; its value
reference is len(spec.variables), after the model's own, so the model's value
references are those of the FMI 2.0 build), and ModelStructure by value
reference. Co-simulation only, no event mode, no clocks. Arrays only where the
spec declares them (spec.extra["arrays"], fmus.cgen.array_heads): one array
variable with a Dimension of the structural parameter spec.extra["structural"]
(a UInt64 structuralParameter), whose value reference is its element 1's; every
other FMU is scalars only and its modelDescription is what it was.
`fmpy validate` reports no problem for it (tests/fmus/test_fmi3_export.py).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

from .cgen import array_heads
from .modeldescription import add_units_logs_experiment, number_text, start_text
from .runtime.spec import ModelSpec

LOG_CATEGORIES = {
    "logStatusWarning": "Log messages with fmi3Warning status.",
    "logStatusDiscard": "Log messages with fmi3Discard status.",
    "logStatusError": "Log messages with fmi3Error status (always forwarded).",
    "logStatusFatal": "Log messages with fmi3Fatal status.",
    "logAll": "Log all messages.",
}

#: FMI 2.0 type of the contract -> FMI 3.0 element (no loss: same C storage).
FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def time_value_reference(spec: ModelSpec) -> int:
    """The value reference of the independent variable `time` (fmi3/framework.c CF_VR_TIME)."""
    return len(spec.variables)


def capability_flags(spec: ModelSpec, model_identifier: str) -> dict[str, str]:
    """The CoSimulation element's attributes; every value is a statement about the FMU."""
    b = lambda x: "true" if x else "false"  # noqa: E731
    return {
        "modelIdentifier": model_identifier,
        "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": b(spec.can_get_set_state),
        "canSerializeFMUState": b(spec.can_serialize_state),
        "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false",
        "providesPerElementDependencies": "false",
        "canHandleVariableCommunicationStepSize": b(spec.variable_step),
        "maxOutputDerivativeOrder": "0",
        "providesIntermediateUpdate": "false",
        "mightReturnEarlyFromDoStep": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false",
        "hasEventMode": "false",
        "providesEvaluateDiscreteStates": "false",
    }


def model_description(spec: ModelSpec, token: str, generation_tool: str) -> bytes:
    """The FMI 3.0 modelDescription.xml of `spec` (modelIdentifier = spec.name).
    FMI 3.0 declares the source files in sources/buildDescription.xml
    (build_description), not here."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0",
        "modelName": spec.name,
        "instantiationToken": token,
        "description": spec.description,
        "generationTool": generation_tool,
        "variableNamingConvention": "structured",
    })
    ET.SubElement(root, "CoSimulation", capability_flags(spec, spec.name))

    used = add_units_logs_experiment(root, spec, LOG_CATEGORIES)

    mv = ET.SubElement(root, "ModelVariables")
    time_attrs = {"name": "time", "valueReference": str(time_value_reference(spec)),
                  "description": "Simulation time (the FMU's current communication point)",
                  "causality": "independent", "variability": "continuous"}
    if "s" in used:   # a unit must be defined in UnitDefinitions to be used
        time_attrs["unit"] = "s"
    ET.SubElement(mv, "Float64", time_attrs)
    arrays = {first: name for name, first in array_heads(spec).items()}
    hidden = {i for name, first in array_heads(spec).items()
              for i in range(first + 1, first + spec.extra["arrays"][name])}
    structural = spec.extra.get("structural", "")
    for vr, v in enumerate(spec.variables):
        if vr in hidden:   # an array's later elements: the array is one variable (its element 1's vr)
            continue
        attrs = {"name": arrays.get(vr, v.name), "valueReference": str(vr), "description": v.description,
                 "causality": v.causality, "variability": v.variability}
        if v.name == structural:
            attrs["causality"] = "structuralParameter"
        if v.causality == "output":
            attrs["initial"] = "calculated"
        if v.unit and v.type == "Real":
            attrs["unit"] = v.unit
        if v.min is not None:
            attrs["min"] = number_text(v, v.min)
        if v.max is not None:
            attrs["max"] = number_text(v, v.max)
        if v.start is not None and v.causality != "output" and v.type != "String":
            # an array's start: one value per element of the start dimension
            attrs["start"] = " ".join([start_text(v)] * (int(_start_of(spec, structural)) if vr in arrays else 1))
        el = ET.SubElement(mv, "UInt64" if v.name == structural else FMI3_TYPE[v.type], attrs)
        if v.type == "String" and v.start is not None and v.causality != "output":
            ET.SubElement(el, "Start", {"value": start_text(v)})
        if vr in arrays:
            ET.SubElement(el, "Dimension", {"valueReference": str(spec.value_reference(structural))})

    vref = {v.name: i for i, v in enumerate(spec.variables)}
    params = [vref[v.name] for v in spec.by_causality("parameter")]
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [v for v in spec.by_causality("output") if vref[v.name] not in hidden]
    for v in outputs:
        deps = sorted(vref[n] for n in v.depends_on)
        ET.SubElement(ms, "Output", {"valueReference": str(vref[v.name]),
                                     "dependencies": " ".join(map(str, deps))})
    for v in outputs:
        deps = sorted(params + [vref[n] for n in v.depends_on])
        ET.SubElement(ms, "InitialUnknown", {"valueReference": str(vref[v.name]),
                                             "dependencies": " ".join(map(str, deps))})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _start_of(spec: ModelSpec, name: str) -> object:
    return next(v.start for v in spec.variables if v.name == name)


def build_description(spec: ModelSpec, source_files: tuple[str, ...]) -> bytes:
    """sources/buildDescription.xml (FMI 3.0 2.5.1.1): how to build the binary from
    sources/ (all files in one folder, C99), for a platform that is not shipped."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    bc = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": spec.name})
    fs = ET.SubElement(bc, "SourceFileSet", {"language": "C99"})
    for name in source_files:
        ET.SubElement(fs, "SourceFile", {"name": name})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"
