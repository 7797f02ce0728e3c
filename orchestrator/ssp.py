"""SSP 1.0 export and import of scenarios (docs/architecture.md section 7).

Export (`export_ssp`) writes, as a ``.ssp`` ZIP or as a directory:

- ``SystemStructure.ssd``: one flat ``ssd:System`` with a Component per
  instance (``source="resources/<fmu>.fmu"``), its connected inputs/outputs and
  its set variables as Connectors, the Connections, and
  ``ssd:DefaultExperiment(startTime, stopTime)``;
- the master algorithm, which SSP 1.0 cannot express, as annotations:
  ``osp:Algorithm/osp:FixedStepAlgorithm baseStepSize`` in the
  DefaultExperiment and ``osp:StepSizeHint`` per decimated component, read
  by libcosim (type ``com.opensimulationplatform``), plus our own
  ``org.cfmmr.scenario`` annotation (algorithm, exact base step, decimations,
  outputs, metrics, seed, delayed connections) so that `read_ssp` restores
  the scenario exactly;
- ``resources/<instance>.ssv``: each instance's parameter values (and
  constants of unconnected inputs), bound by an ``ssd:ParameterBinding``;
- ``resources/*.fmu``: the FMUs.

libcosim's SSP parser matches element names with their prefixes (boost
property_tree), so the prefixes ssd/ssc/ssv/osp are fixed, as libcosim uses
them. Step sizes are written so that libcosim's conversion to integer
nanoseconds (which truncates) gives exactly the intended value.

Import (`read_ssp`) reads such a package (ours or a third party's: a flat
system of FMI 2.0 CS components with ParameterBindings from ``.ssv`` files or
inline ParameterValues) back into a `Scenario` and validates it. Not
supported (reported as problems): nested systems, connections to the system's
own connectors, and connection transformations other than the identity.
"""
from __future__ import annotations

import atexit
import json
import math
import shutil
import tempfile
import tomllib
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from .model_description import load_model_description
from .model_view import ModelView, element_names, view_of

if TYPE_CHECKING:
    from .scenario import Scenario

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "cfmmr": "https://github.com/cfmmr/cfmmr/ssp-annotations",
}
OSP_TYPE = "com.opensimulationplatform"
CFMMR_TYPE = "org.cfmmr.scenario"
SSD_NAME = "SystemStructure.ssd"
#: the SSP 1.0 type of a variable by its kind (`model_view.Variable.kind`), for both FMI
#: versions: SSP 1.0 has no Float32/Int8/...: every float is Real, every integer width and
#: an enumeration Integer; a Binary value travels as its hex text (our .ssv reader takes
#: Real/Integer/Boolean/String; the modelDescription keeps the exact type, and validation
#: on import checks the values against it). Anything else (a Clock) is written as Real.
_KIND_TO_SSC = {"float": "Real", "int": "Integer", "enum": "Integer", "bool": "Boolean", "string": "String",
                "binary": "String"}


def ns_duration(seconds: float) -> int:
    """Nanoseconds the way we mean them (rounded), cf. libcosim's truncating cast."""
    return round(seconds * 1e9)


def libcosim_safe_seconds(seconds: float) -> float:
    """The double nearest to `seconds` that libcosim's truncating conversion to
    integer nanoseconds (``duration_cast<nanoseconds>(duration<double>(s))``) maps
    to round(seconds * 1e9) ns; e.g. 0.03 * 1e9 may be 29999999.999999996."""
    target = ns_duration(seconds)
    s = seconds
    for _ in range(64):
        if int(s * 1e9) == target:
            return s
        s = math.nextafter(s, math.inf)
    raise ValueError(f"cannot represent {seconds!r} s as {target} ns")


def _fmt(value: float) -> str:
    return repr(float(value))


def _is_ssp_path(path: Path) -> bool:
    return path.suffix.lower() in (".ssp", ".ssd") or (path.is_dir() and (path / SSD_NAME).is_file())


def is_ssp(source: str | Path) -> bool:
    """Whether a `cfmmr run` argument names an SSP (.ssp, .ssd or a directory with SystemStructure.ssd)."""
    s = str(source)
    if s.startswith("builtin:"):
        return False
    return _is_ssp_path(Path(s))


# -- export ---------------------------------------------------------------------------------

def _model_views(scenario: "Scenario") -> dict[str, ModelView]:
    cache: dict[Path, ModelView] = {}
    out = {}
    for name, spec in scenario.instances.items():
        p = Path(spec.fmu).resolve()
        if p not in cache:
            if not p.is_file():
                raise FileNotFoundError(f"instance {name}: FMU file {p} does not exist")
            cache[p] = view_of(load_model_description(p))
        out[name] = cache[p]
    return out


def _ssc_type(kind: str) -> str:
    return _KIND_TO_SSC.get(kind, "Real")


def _ssv_parameters(parameters: dict[str, Any], view: ModelView) -> dict[str, Any]:
    """The parameters with each array value split into element parameters ``name[i]`` /
    ``name[i,j]`` (row-major), which `read_ssp` reads back as element parameters (SSP 1.0
    has no arrays; array connections stay connections between the array connectors)."""
    import numpy as np

    out: dict[str, Any] = {}
    for name, value in parameters.items():
        var = view.variables.get(name)
        shape = var.shape if var is not None else ()
        if shape and isinstance(value, list):
            flat = np.asarray(value, dtype=object).ravel().tolist()
            out.update(zip(element_names(name, shape), flat))
        else:
            out[name] = value
    return out


def _ssv_value(parent: ET.Element, kind: str, value: Any) -> None:
    t = _ssc_type(kind)
    if t == "Real":
        v = _fmt(value)
    elif t == "Integer":
        v = str(int(value))
    elif t == "Boolean":
        v = "true" if bool(value) else "false"
    else:
        v = str(value)
    ET.SubElement(parent, f"{{{NS['ssv']}}}{t}", {"value": v})


def _indent(elem: ET.Element) -> None:
    ET.indent(elem, space="  ")


def _write_xml(root: ET.Element, path: Path) -> None:
    _indent(root)
    tree = ET.ElementTree(root)
    tree.write(path, encoding="UTF-8", xml_declaration=True)


def build_package(scenario: "Scenario", directory: Path, *, link_fmus: bool = False,
                  algorithm: str | None = None) -> Path:
    """Write the SSP contents of `scenario` into `directory`; return the .ssd path.

    link_fmus: symlink the FMUs into resources/ instead of copying them (for a
    throw-away package, e.g. the libcosim engine's).
    """
    for prefix in ("ssd", "ssc", "ssv", "osp", "cfmmr"):
        ET.register_namespace(prefix, NS[prefix])
    views = _model_views(scenario)
    directory = Path(directory)
    res = directory / "resources"
    res.mkdir(parents=True, exist_ok=True)
    # one resource per distinct FMU file; stems disambiguated
    fmu_names: dict[Path, str] = {}
    for name, spec in scenario.instances.items():
        p = Path(spec.fmu).resolve()
        if p in fmu_names:
            continue
        stem, k = p.stem, 2
        taken = set(fmu_names.values())
        target = f"{stem}.fmu"
        while target in taken:
            target = f"{stem}_{k}.fmu"
            k += 1
        fmu_names[p] = target
        dst = res / target
        if dst.exists() or dst.is_symlink():
            dst.unlink()
        if link_fmus:
            dst.symlink_to(p)
        else:
            shutil.copyfile(p, dst)

    h = float(scenario.step_size)
    ssd = ET.Element(f"{{{NS['ssd']}}}SystemStructureDescription",
                     {"name": scenario.name, "version": "1.0"})
    system = ET.SubElement(ssd, f"{{{NS['ssd']}}}System", {"name": scenario.name})
    elements = ET.SubElement(system, f"{{{NS['ssd']}}}Elements")
    used: dict[str, dict[str, str]] = {n: {} for n in scenario.instances}  # inst -> var -> kind
    for c in scenario.connections:
        used[c.src].setdefault(c.src_var, "output")
        used[c.dst].setdefault(c.dst_var, "input")
    for name, spec in scenario.instances.items():
        variables = views[name].variables
        for pname in spec.parameters:
            if pname not in variables:
                raise ValueError(f"instance {name}: {Path(spec.fmu).name} has no variable {pname!r}")
            caus = variables[pname].causality
            used[name].setdefault(pname, "input" if caus == "input" else "parameter")
        comp = ET.SubElement(elements, f"{{{NS['ssd']}}}Component", {
            "name": name, "type": "application/x-fmu-sharedlibrary",
            "source": f"resources/{fmu_names[Path(spec.fmu).resolve()]}", "implementation": "CoSimulation"})
        connectors = ET.SubElement(comp, f"{{{NS['ssd']}}}Connectors")
        for var, kind in used[name].items():
            v = variables.get(var)
            if v is None:
                raise ValueError(f"connection to {name}.{var}: {Path(spec.fmu).name} has no variable {var!r}")
            con = ET.SubElement(connectors, f"{{{NS['ssd']}}}Connector", {"name": var, "kind": kind})
            # the unit the variable itself declares (not its declared type's), on FMI 2.0 Reals
            own_unit = getattr(v.source, "unit", None)
            attrs = {"unit": own_unit} if v.type == "Real" and own_unit else {}
            ET.SubElement(con, f"{{{NS['ssc']}}}{_ssc_type(v.kind)}", attrs)
        if spec.parameters:
            ssv_name = f"resources/{name}.ssv"
            pset = ET.Element(f"{{{NS['ssv']}}}ParameterSet", {"version": "1.0", "name": name})
            params = ET.SubElement(pset, f"{{{NS['ssv']}}}Parameters")
            for pname, value in _ssv_parameters(spec.parameters, views[name]).items():
                p = ET.SubElement(params, f"{{{NS['ssv']}}}Parameter", {"name": pname})
                _ssv_value(p, variables[pname].kind, value)
            _write_xml(pset, directory / ssv_name)
            bindings = ET.SubElement(comp, f"{{{NS['ssd']}}}ParameterBindings")
            ET.SubElement(bindings, f"{{{NS['ssd']}}}ParameterBinding",
                          {"type": "application/x-ssp-parameter-set", "source": ssv_name})
        if spec.decimation != 1:
            ann = ET.SubElement(comp, f"{{{NS['ssd']}}}Annotations")
            a = ET.SubElement(ann, f"{{{NS['ssc']}}}Annotation", {"type": OSP_TYPE})
            ET.SubElement(a, f"{{{NS['osp']}}}StepSizeHint",
                          {"value": _fmt(libcosim_safe_seconds(spec.decimation * h))})
    conns = ET.SubElement(system, f"{{{NS['ssd']}}}Connections")
    for c in scenario.connections:
        ET.SubElement(conns, f"{{{NS['ssd']}}}Connection", {
            "startElement": c.src, "startConnector": c.src_var, "endElement": c.dst, "endConnector": c.dst_var})
    exp = ET.SubElement(ssd, f"{{{NS['ssd']}}}DefaultExperiment",
                        {"startTime": _fmt(scenario.start_time), "stopTime": _fmt(scenario.stop_time)})
    ann = ET.SubElement(exp, f"{{{NS['ssd']}}}Annotations")
    a = ET.SubElement(ann, f"{{{NS['ssc']}}}Annotation", {"type": OSP_TYPE})
    alg = ET.SubElement(a, f"{{{NS['osp']}}}Algorithm")
    ET.SubElement(alg, f"{{{NS['osp']}}}FixedStepAlgorithm", {"baseStepSize": _fmt(libcosim_safe_seconds(h))})
    meta = {
        "name": scenario.name,
        "algorithm": algorithm or scenario.algorithm,
        "step_size": h,
        "decimation": {n: s.decimation for n, s in scenario.instances.items()},
        "outputs": scenario.outputs,
        "metrics": scenario.metrics,
        "seed": scenario.seed,
        "source": str(getattr(scenario, "source", "")),
        # one-step transport delays (Connection.delay), which SSP 1.0 cannot express
        "delayed": [str(c) for c in scenario.connections if c.delay],
    }
    top = ET.SubElement(ssd, f"{{{NS['ssd']}}}Annotations")
    a = ET.SubElement(top, f"{{{NS['ssc']}}}Annotation", {"type": CFMMR_TYPE})
    el = ET.SubElement(a, f"{{{NS['cfmmr']}}}Scenario", {"format": "json"})
    el.text = json.dumps(meta, sort_keys=True)
    path = directory / SSD_NAME
    _write_xml(ssd, path)
    return path


def export_ssp(scenario: "Scenario", out: Path | str) -> Path:
    """Write `scenario` as SSP 1.0: a ZIP if `out` ends with .ssp, else a directory."""
    out = Path(out)
    if out.suffix.lower() == ".ssp":
        with tempfile.TemporaryDirectory(prefix="cfmmr-ssp-") as tmp:
            build_package(scenario, Path(tmp))
            out.parent.mkdir(parents=True, exist_ok=True)
            with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
                for p in sorted(Path(tmp).rglob("*")):
                    if p.is_file():
                        z.write(p, p.relative_to(tmp).as_posix())
        return out
    build_package(scenario, out)
    return out


# -- import ---------------------------------------------------------------------------------

_EXTRACTED: list[Path] = []


def _extract(ssp: Path) -> Path:
    d = Path(tempfile.mkdtemp(prefix=f"cfmmr-{ssp.stem}-"))
    if not _EXTRACTED:
        atexit.register(lambda: [shutil.rmtree(p, True) for p in _EXTRACTED])
    _EXTRACTED.append(d)
    with zipfile.ZipFile(ssp) as z:
        for member in z.namelist():
            target = (d / member).resolve()
            if not str(target).startswith(str(d.resolve())):
                raise ValueError(f"{ssp}: unsafe path {member!r} in the archive")
        z.extractall(d)
    return d


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _read_parameter_set(pset: ET.Element) -> dict[str, Any]:
    out: dict[str, Any] = {}
    params = pset.find(_q("ssv", "Parameters"))
    for p in (params if params is not None else []):
        name = p.get("name")
        for child in p:
            tag = child.tag.split("}")[-1]
            raw = child.get("value")
            if tag == "Real":
                out[name] = float(raw)
            elif tag in ("Integer", "Enumeration"):
                out[name] = int(raw)
            elif tag == "Boolean":
                out[name] = raw.strip().lower() in ("true", "1")
            elif tag == "String":
                out[name] = raw
            break
    return out


def _parse_override(text: str) -> tuple[str, Any]:
    if "=" not in text:
        raise ValueError(f"--set {text!r}: expected inst.var=value")
    key, raw = (s.strip() for s in text.split("=", 1))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def read_ssp(source: str | Path, *, overrides: Sequence[str] = (), stop_time: float | None = None,
             validate: bool = True) -> "Scenario":
    """Read an SSP (.ssp archive, .ssd file or directory) into a validated `Scenario`.

    Raises `ScenarioError` listing every problem.
    """
    from .scenario import Connection, InstanceSpec, Scenario
    from .problems import Problem, ScenarioError

    src = Path(source)
    label = str(source)
    problems: list[Problem] = []

    def err(msg: str, key: str | None = None, hint: str | None = None) -> None:
        problems.append(Problem("error", msg, label, None, key, hint))

    if not src.exists():
        raise ScenarioError([Problem("error", "file not found", label)])
    if src.is_file() and src.suffix.lower() == ".ssp":
        root_dir = _extract(src)
        ssd_path = root_dir / SSD_NAME
    elif src.is_file():
        ssd_path, root_dir = src, src.parent
    else:
        ssd_path, root_dir = src / SSD_NAME, src
    if not ssd_path.is_file():
        raise ScenarioError([Problem("error", f"no {SSD_NAME} in the package", label)])
    try:
        ssd = ET.parse(ssd_path).getroot()
    except ET.ParseError as e:
        raise ScenarioError([Problem("error", f"{ssd_path.name}: {e}", label)]) from None
    if ssd.tag != _q("ssd", "SystemStructureDescription"):
        raise ScenarioError([Problem("error", f"{ssd_path.name} is not an SSP 1.0 SystemStructureDescription", label)])

    meta: dict = {}
    for a in ssd.findall(f"{_q('ssd', 'Annotations')}/{_q('ssc', 'Annotation')}"):
        if a.get("type") == CFMMR_TYPE:
            el = a.find(_q("cfmmr", "Scenario"))
            if el is not None and el.text:
                meta = json.loads(el.text)
    system = ssd.find(_q("ssd", "System"))
    if system is None:
        raise ScenarioError([Problem("error", "no ssd:System", label)])
    base_step = None
    start, stop = 0.0, None
    exp = ssd.find(_q("ssd", "DefaultExperiment"))
    if exp is not None:
        start = float(exp.get("startTime", 0.0))
        stop = float(exp.get("stopTime")) if exp.get("stopTime") is not None else None
        fs = exp.find(f".//{_q('osp', 'FixedStepAlgorithm')}")
        if fs is not None:
            raw = fs.get("baseStepSize") or fs.get("stepSize")
            base_step = float(raw) if raw else None
    step = meta.get("step_size", base_step)
    if step is None:
        err("no base step size", "DefaultExperiment",
            "add an osp:FixedStepAlgorithm baseStepSize annotation to ssd:DefaultExperiment")
    if stop_time is not None:
        stop = stop_time
    if stop is None:
        err("no stop time", "DefaultExperiment", "give ssd:DefaultExperiment stopTime or --stop-time")

    instances: dict[str, InstanceSpec] = {}
    elements = system.find(_q("ssd", "Elements"))
    for comp in (elements if elements is not None else []):
        tag = comp.tag.split("}")[-1]
        name = comp.get("name")
        if tag == "System":
            err(f"nested system {name!r} is not supported (flatten it)", f"Elements.{name}")
            continue
        if tag != "Component":
            continue
        ctype = comp.get("type", "application/x-fmu-sharedlibrary")
        if ctype != "application/x-fmu-sharedlibrary":
            err(f"component {name}: type {ctype} is not an FMU", f"Elements.{name}")
            continue
        if comp.get("implementation", "any") == "ModelExchange":
            err(f"component {name}: ModelExchange is not supported (co-simulation only)", f"Elements.{name}")
        fmu = (ssd_path.parent / comp.get("source", "")).resolve()
        params: dict[str, Any] = {}
        for binding in comp.findall(f"{_q('ssd', 'ParameterBindings')}/{_q('ssd', 'ParameterBinding')}"):
            prefix = binding.get("prefix", "")
            if binding.get("source"):
                ssv = ssd_path.parent / binding.get("source")
                if not ssv.is_file():
                    err(f"component {name}: parameter file {binding.get('source')} not found", f"Elements.{name}")
                    continue
                pset = ET.parse(ssv).getroot()
            else:
                pset = binding.find(f"{_q('ssd', 'ParameterValues')}/{_q('ssv', 'ParameterSet')}")
                if pset is None:
                    continue
            for k, v in _read_parameter_set(pset).items():
                params[k[len(prefix):] if prefix and k.startswith(prefix) else k] = v
        dec = meta.get("decimation", {}).get(name)
        if dec is None:
            dec = 1
            hint_el = comp.find(f"{_q('ssd', 'Annotations')}/{_q('ssc', 'Annotation')}/{_q('osp', 'StepSizeHint')}")
            if hint_el is not None and step:
                ratio = float(hint_el.get("value")) / float(step)
                dec = max(1, int(round(ratio)))
                if abs(ratio - dec) > 1e-6:
                    err(f"component {name}: StepSizeHint {hint_el.get('value')} is not a multiple of the "
                        f"base step {step}", f"Elements.{name}")
        instances[name] = InstanceSpec(name=name, fmu=fmu, parameters=params, decimation=int(dec))

    connections: list[Connection] = []
    delayed = set(meta.get("delayed", []))
    conns = system.find(_q("ssd", "Connections"))
    for i, c in enumerate(conns if conns is not None else []):
        a, b = c.get("startElement"), c.get("endElement")
        text = f"{a}.{c.get('startConnector')} -> {b}.{c.get('endConnector')}"
        if not a or not b:
            err(f"connection {text}: connections to the system's own connectors are not supported",
                f"connections[{i}]")
            continue
        lt = c.find(_q("ssc", "LinearTransformation"))
        if lt is not None and (float(lt.get("factor", 1.0)) != 1.0 or float(lt.get("offset", 0.0)) != 0.0):
            err(f"connection {text}: LinearTransformation is not supported by our master",
                f"connections[{i}]", "run it with --engine libcosim, or fold the factor into an FMU")
            continue
        if any(t is not None for t in (c.find(_q("ssc", "BooleanMappingTransformation")),
                                       c.find(_q("ssc", "IntegerMappingTransformation")),
                                       c.find(_q("ssc", "EnumerationMappingTransformation")))):
            err(f"connection {text}: mapping transformations are not supported", f"connections[{i}]")
            continue
        conn = Connection(a, c.get("startConnector"), b, c.get("endConnector"))
        connections.append(Connection(conn.src, conn.src_var, conn.dst, conn.dst_var,
                                      str(conn) in delayed))

    top: dict[str, Any] = {}
    for text in overrides:
        try:
            key, value = _parse_override(text)
        except ValueError as e:
            err(str(e), "--set")
            continue
        inst, _, var = key.partition(".")
        if key in ("stop_time", "start_time", "step_size", "algorithm", "seed"):
            top[key] = value
        elif inst in instances and var:
            instances[inst].parameters[var] = value
        else:
            err(f"--set {text}: no instance {inst!r} (instances: {', '.join(instances)})", "--set")
    if problems:
        raise ScenarioError(problems)
    scenario = Scenario(
        name=meta.get("name") or ssd.get("name") or src.stem,
        source=label,
        step_size=float(top.get("step_size", step)),
        stop_time=float(top.get("stop_time", stop)),
        start_time=float(top.get("start_time", start)),
        instances=instances,
        connections=connections,
        algorithm=top.get("algorithm", meta.get("algorithm", "gauss-seidel")),
        outputs=meta.get("outputs"),
        metrics=meta.get("metrics"),
        seed=top.get("seed", meta.get("seed")),
    )
    if validate:
        from .validate import validate as _validate

        found = _validate(scenario)
        errors = [p for p in found if p.severity == "error"]
        if errors:
            raise ScenarioError(found)
        scenario.warnings = [p for p in found if p.severity == "warning"]
    try:
        from .scenario import resolved_dict

        scenario.resolved = resolved_dict(scenario)
    except Exception:
        pass
    return scenario
