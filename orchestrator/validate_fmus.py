"""Which FMUs of a scenario can be used: each instance's modelDescription as a
`ModelView`, with a located problem for every FMU that cannot be (missing,
unreadable, invalid, no binary for this platform, not an FMI 2.0 / 3.0
co-simulation FMU, clocks)."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from .model_description import given_model_description, load_model_description
from .model_view import ModelView, view_of
from .problems import Problem, display_path
from .validate_binary import missing_binary

if TYPE_CHECKING:
    from .scenario.model import Scenario


def model_views_for(scenario: "Scenario", given: Mapping[str, Any] | None = None,
                    report_missing: bool = True) -> tuple[dict[str, ModelView], list[Problem]]:
    """Instance name -> the `ModelView` of its FMU, and the problems of the FMUs left out.
    ``given`` (fmpy ModelDescriptions keyed by instance name, FMU path or FMU stem) takes
    precedence over reading the files."""
    views: dict[str, ModelView] = {}
    problems: list[Problem] = []
    for name, spec in scenario.instances.items():
        key = f"instances.{name}.fmu"
        md = given_model_description(given, name, Path(spec.fmu)) if given else None
        view = None
        if md is None:
            path = Path(spec.fmu)
            if not path.exists():
                if report_missing:
                    problems.append(scenario.problem("error", key, f"FMU file not found: {path}",
                                                     "a relative path is relative to the scenario file"))
                continue
            try:
                md = load_model_description(path)
            except Exception as exc:  # fmpy raises bare Exception for bad XML/zip, ValidationError for the rest
                problems.append(_unreadable(scenario, key, name, path, exc))
                continue
            view = view_of(md)
            if md.coSimulation is not None and md.fmiVersion in ("2.0", "3.0"):
                # reported, and the FMU's modelDescription is still checked below (types,
                # units, ranges, connections): every problem at once
                why = missing_binary(path, view)
                if why:
                    problems.append(scenario.problem("error", key, f"instance {name}: {why}",
                                                     "the FMU must be exported for this platform"))
        view = view or view_of(md)
        if view.is_fmi3:
            refused = view.interface_problems(str(spec.fmu))
            problems.extend(scenario.problem("error", key, msg, hint) for msg, hint in refused)
            if not refused:
                views[name] = view
            continue
        if view.fmi_version != "2.0":
            problems.append(scenario.problem("error", key, f"{spec.fmu} is FMI {md.fmiVersion}; only FMI 2.0 "
                                             "co-simulation FMUs are supported"))
            continue
        if md.coSimulation is None:
            problems.append(scenario.problem("error", key, f"{spec.fmu} has no CoSimulation interface",
                                             "export the FMU for co-simulation"))
            continue
        views[name] = view
    return views, problems


def _unreadable(scenario: "Scenario", key: str, inst: str, path: Path, exc: Exception) -> Problem:
    from fmpy.model_description import ValidationError

    if isinstance(exc, ValidationError):
        listing = "; ".join(str(p) for p in exc.problems[:5]) + (
            f"; ... ({len(exc.problems)} problems)" if len(exc.problems) > 5 else "")
        return scenario.problem("error", key, f"instance {inst}: invalid modelDescription.xml in {display_path(path)}: {listing}",
                                "the FMU does not conform to FMI 2.0; fix its exporter")
    return scenario.problem("error", key, f"instance {inst}: cannot read the modelDescription.xml of {display_path(path)}: "
                            f"{type(exc).__name__}: {exc}", "is it an FMI 2.0 .fmu file?")
