"""Show an FMU's interface: its variables (name, causality, variability, type,
unit, start, range, description), its direct feedthrough and its capability
flags. FMU is a project FMU name (built on first use) or a path to a .fmu."""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

CAUSALITY_ORDER = ("parameter", "calculatedParameter", "input", "output", "local", "independent")
CAPABILITIES = ("canHandleVariableCommunicationStepSize", "canGetAndSetFMUstate", "canSerializeFMUstate",
                "canInterpolateInputs", "providesDirectionalDerivative", "needsExecutionTool",
                "canBeInstantiatedOnlyOncePerProcess", "canNotUseMemoryManagementFunctions",
                "maxOutputDerivativeOrder")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("fmu", help="FMU name (KinematicController, DynamicController, SensorFusion, CfmmrPlant, "
                                    "or any <name>.fmu in the FMU folder) or a path to a .fmu file")
    parser.add_argument("--fmu-dir", type=Path, default=None,
                        help="folder of the project FMUs (default: $CFMMR_FMU_DIR, else the per-user FMU cache, fmus/cache.py)")
    parser.add_argument("--causality", default=None, metavar="LIST",
                        help="show only these causalities, comma-separated (e.g. input,output)")
    parser.add_argument("--json", action="store_true", help="print the interface as JSON")


def locate_fmu(ref: str, fmu_dir: Path | None) -> Path:
    """Path of an FMU given by name or path; builds a missing project FMU.
    Raises FileNotFoundError with a hint."""
    from .scenario.project import (PROJECT_FMUS, build_project_fmus, default_fmu_dir, is_fmu_name,
                                   is_project_fmu, resolve_fmu, try_build)
    from .problems import did_you_mean

    fmu_dir = Path(fmu_dir) if fmu_dir is not None else default_fmu_dir()
    path = Path(ref)
    if path.exists():
        return path
    path = resolve_fmu(ref, Path.cwd(), fmu_dir)
    if path.exists():
        return path
    if is_project_fmu(ref):
        why = try_build(build_project_fmus, [ref], fmu_dir)   # `cfmmr info` asks for the build
        if path.exists():
            return path
        raise FileNotFoundError(f"FMU {ref!r} is not built: {path} not found" + (f"; {why}" if why else "")
                                + " (hint: run `cfmmr build`)")
    if is_fmu_name(ref):
        known = sorted({*PROJECT_FMUS, *(p.stem for p in fmu_dir.glob("*.fmu"))})
        hint = did_you_mean(ref, known) or "give a path to a .fmu file"
        raise FileNotFoundError(f"unknown FMU {ref!r} (not in {fmu_dir}) (hint: {hint})")
    raise FileNotFoundError(f"FMU file not found: {path}")


def _rows(md, wanted: set[str] | None) -> list[dict]:
    rows = []
    for v in md.modelVariables:
        if wanted and v.causality not in wanted:
            continue
        unit = v.unit or (getattr(v.declaredType, "unit", None) if v.declaredType is not None else None)
        lo, hi = getattr(v, "min", None), getattr(v, "max", None)
        rows.append({
            "name": v.name, "causality": v.causality, "variability": v.variability, "type": v.type,
            "unit": unit or "", "start": "" if v.start is None else str(v.start),
            "range": f"[{lo if lo is not None else ''}, {hi if hi is not None else ''}]"
            if lo is not None or hi is not None else "",
            "description": v.description or "",
        })
    order = {c: i for i, c in enumerate(CAUSALITY_ORDER)}
    return sorted(rows, key=lambda r: order.get(r["causality"], len(order)))   # stable: file order within


def _table(rows: list[dict], columns: list[str]) -> str:
    widths = {c: max(len(c), *(len(r[c]) for r in rows)) if rows else len(c) for c in columns}
    lines = ["  ".join(c.ljust(widths[c]) for c in columns).rstrip()]
    lines.append("  ".join("-" * widths[c] for c in columns))
    for r in rows:
        lines.append("  ".join(r[c].ljust(widths[c]) for c in columns).rstrip())
    return "\n".join(lines)


def describe(md, wanted: set[str] | None = None) -> dict:
    """The interface as plain data (also the --json output)."""
    from .model_view import feedthrough

    cs = md.coSimulation
    capabilities = {name: getattr(cs, name, None) for name in CAPABILITIES} if cs is not None else {}
    experiment = md.defaultExperiment
    return {
        "modelName": md.modelName, "fmiVersion": md.fmiVersion, "guid": md.guid,
        "description": md.description, "generationTool": md.generationTool,
        "modelIdentifier": cs.modelIdentifier if cs is not None else None,
        "coSimulation": cs is not None, "modelExchange": md.modelExchange is not None,
        "capabilities": capabilities,
        "defaultExperiment": None if experiment is None else {
            "startTime": experiment.startTime, "stopTime": experiment.stopTime, "stepSize": experiment.stepSize},
        "variables": _rows(md, wanted),
        "feedthrough": {out: sorted(deps) for out, deps in feedthrough(md).items()},
    }


def render(info: dict) -> str:
    lines = [f"{info['modelName']}  (FMI {info['fmiVersion']}"
             + (", co-simulation" if info["coSimulation"] else "")
             + (", model exchange" if info["modelExchange"] else "")
             + (f", modelIdentifier {info['modelIdentifier']}" if info["modelIdentifier"] else "") + ")"]
    if info["description"]:
        lines.append(info["description"])
    if info["generationTool"]:
        lines.append(f"generated by {info['generationTool']}, guid {info['guid']}")
    caps = info["capabilities"]
    flags = [name for name, value in caps.items() if value is True]
    lines.append("capabilities: " + (", ".join(flags) if flags else "none")
                 + (f"; maxOutputDerivativeOrder {caps['maxOutputDerivativeOrder']}"
                    if caps.get("maxOutputDerivativeOrder") else ""))
    if info["defaultExperiment"]:
        de = info["defaultExperiment"]
        lines.append("default experiment: " + ", ".join(f"{k} {v}" for k, v in de.items() if v is not None))
    rows = info["variables"]
    columns = ["name", "causality", "variability", "type", "unit", "start"]
    if any(r["range"] for r in rows):
        columns.append("range")
    columns.append("description")
    lines.append("")
    lines.append(f"{len(rows)} variable(s):")
    lines.append(_table(rows, columns))
    groups: dict[tuple[str, ...], list[str]] = {}     # outputs with the same inputs on one line
    for output, deps in info["feedthrough"].items():
        if deps:
            groups.setdefault(tuple(deps), []).append(output)
    lines.append("")
    if groups:
        lines.append("direct feedthrough (outputs <- the inputs they depend on at the same communication point):")
        lines.extend(f"  {', '.join(outs)} <- {', '.join(deps)}" for deps, outs in groups.items())
    else:
        lines.append("direct feedthrough: none (no output depends on a same-time input)")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    try:
        path = locate_fmu(args.fmu, args.fmu_dir)
    except FileNotFoundError as exc:
        print(f"cfmmr info: {exc}", file=sys.stderr)
        return 2
    try:
        from .model_description import load_model_description
        md = load_model_description(path)
    except Exception as exc:  # fmpy raises bare Exception for a bad zip or XML
        if os.environ.get("CFMMR_DEBUG"):
            raise
        print(f"cfmmr info: cannot read the modelDescription.xml of {path}: {type(exc).__name__}: {exc} "
              "(hint: is it an FMI 2.0 .fmu file?)", file=sys.stderr)
        return 2
    wanted = {c.strip() for c in args.causality.split(",") if c.strip()} if args.causality else None
    if wanted:
        bad = wanted - set(CAUSALITY_ORDER)
        if bad:
            print(f"cfmmr info: unknown causality {', '.join(sorted(bad))} "
                  f"(hint: one of {', '.join(CAUSALITY_ORDER)})", file=sys.stderr)
            return 2
    info = describe(md, wanted)
    info["path"] = str(path)
    print(json.dumps(info, indent=2) if args.json else render(info))
    return 0
