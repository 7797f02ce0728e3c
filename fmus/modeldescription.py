"""Write a conformant FMI 2.0 CS modelDescription.xml from a ModelSpec.

What pythonfmu 0.7.0 gets wrong and this writer does (docs/architecture.md 5.2, 6.1):
variability discrete for Integer/Boolean/String and fixed for parameters,
ModelStructure/InitialUnknowns, UnitDefinitions with BaseUnit exponents for every
unit used, a description on every variable, honest capability flags, and
dependencies: an output's Outputs/Unknown lists the inputs it depends on at the
same communication point (empty for the sampled-data cores), its InitialUnknowns
entry lists the parameters plus those same inputs.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

from .contract import UNITS
from .runtime.spec import ModelSpec, Variable

LOG_CATEGORIES = {
    "logStatusWarning": "Log messages with fmi2Warning status.",
    "logStatusDiscard": "Log messages with fmi2Discard status.",
    "logStatusError": "Log messages with fmi2Error status (always forwarded).",
    "logStatusFatal": "Log messages with fmi2Fatal status.",
    "logAll": "Log all messages.",
}


def capability_flags(spec: ModelSpec, model_identifier: str, *, native: bool = False) -> dict[str, str]:
    """The CoSimulation element's attributes; every value is a statement about the FMU.

    native: the FMU is the C build (fmus/native_fmu.py): it needs nothing
    outside itself; a Python-backed one runs in an external Python environment
    (the one it was built with).
    """
    b = lambda x: "true" if x else "false"  # noqa: E731
    return {
        "modelIdentifier": model_identifier,
        "needsExecutionTool": b(not native),
        "canHandleVariableCommunicationStepSize": b(spec.variable_step),
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        # Python (or the C framework's own calloc) owns the memory; the host's
        # allocateMemory is never called.
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": b(spec.can_get_set_state),
        "canSerializeFMUstate": b(spec.can_serialize_state),
        "providesDirectionalDerivative": "false",
    }


def add_units_logs_experiment(root: ET.Element, spec: ModelSpec, log_categories: dict[str, str]) -> list[str]:
    """UnitDefinitions, LogCategories and DefaultExperiment, in that order (the same
    elements in FMI 2.0 and 3.0, modeldescription3.py); returns the units used."""
    used = sorted({v.unit for v in spec.variables if v.unit})
    if used:
        units = ET.SubElement(root, "UnitDefinitions")
        for name in used:
            exponents, displays = UNITS[name]
            unit = ET.SubElement(units, "Unit", {"name": name})
            ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in exponents.items()})
            for dname, factor in displays:
                ET.SubElement(unit, "DisplayUnit", {"name": dname, "factor": repr(factor)})

    cats = ET.SubElement(root, "LogCategories")
    for name, text in log_categories.items():
        ET.SubElement(cats, "Category", {"name": name, "description": text})

    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stepSize": repr(spec.step_size)})
    return used


def start_text(v: Variable) -> str:
    if v.type == "Real":
        return repr(float(v.start))
    if v.type == "Integer":
        return str(int(v.start))
    if v.type == "Boolean":
        return "true" if v.start else "false"
    return str(v.start)


def number_text(v: Variable, x: float) -> str:
    return repr(float(x)) if v.type == "Real" else str(int(x))


def model_description(spec: ModelSpec, guid: str, generation_tool: str, *,
                      source_files: tuple[str, ...] | None = None) -> bytes:
    """The modelDescription.xml of `spec` (modelIdentifier = spec.name).

    source_files (native FMUs): the C files under sources/ that build the binary,
    declared in CoSimulation/SourceFiles (FMI 2.0 2.3.6) so that a host can build
    a platform that is not shipped (fmpy.build.build_platform_binary).
    """
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0",
        "modelName": spec.name,
        "guid": guid,
        "description": spec.description,
        "generationTool": generation_tool,
        "variableNamingConvention": "structured",
        "numberOfEventIndicators": "0",
    })
    cs = ET.SubElement(root, "CoSimulation", capability_flags(spec, spec.name,
                                                               native=source_files is not None))
    if source_files:
        files = ET.SubElement(cs, "SourceFiles")
        for name in source_files:
            ET.SubElement(files, "File", {"name": name})

    add_units_logs_experiment(root, spec, LOG_CATEGORIES)

    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(spec.variables):
        attrs = {"name": v.name, "valueReference": str(vr), "description": v.description,
                 "causality": v.causality, "variability": v.variability}
        if v.causality == "output":
            attrs["initial"] = "calculated"
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        tattrs = {}
        if v.unit:
            tattrs["unit"] = v.unit
        if v.min is not None:
            tattrs["min"] = number_text(v, v.min)
        if v.max is not None:
            tattrs["max"] = number_text(v, v.max)
        if v.start is not None:
            tattrs["start"] = start_text(v)
        ET.SubElement(sv, v.type, tattrs)

    index = {v.name: i + 1 for i, v in enumerate(spec.variables)}
    params = [index[v.name] for v in spec.by_causality("parameter")]
    ms = ET.SubElement(root, "ModelStructure")
    outputs = spec.by_causality("output")
    if outputs:
        o = ET.SubElement(ms, "Outputs")
        for v in outputs:
            deps = sorted(index[n] for n in v.depends_on)
            ET.SubElement(o, "Unknown", {"index": str(index[v.name]),
                                         "dependencies": " ".join(map(str, deps))})
        iu = ET.SubElement(ms, "InitialUnknowns")
        for v in outputs:
            deps = sorted(params + [index[n] for n in v.depends_on])
            ET.SubElement(iu, "Unknown", {"index": str(index[v.name]),
                                          "dependencies": " ".join(map(str, deps))})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"
