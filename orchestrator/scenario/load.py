"""The entry point: load, resolve and validate a scenario (docs/scenario-format.md)."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

from ..problems import Collector, Location, ScenarioError, sort_problems
from .chain import load_chain
from .merge import Entry, Merged, merge_layer
from .model import Scenario, resolved_dict
from .overrides import apply_overrides
from .project import Builder, build_project_fmus, default_fmu_dir
from .loops import expand_loops
from .resolve import check_axles, evaluator, resolve


def load_scenario(source: str | Path, *, overrides: Sequence[str] = (), stop_time: float | None = None,
                  fmu_dir: Path | None = None, model_descriptions: Mapping[str, Any] | None = None,
                  build: Builder | bool | None = None, validate: bool = True) -> Scenario:
    """Load, resolve and validate a scenario.

    ``source`` is a TOML path or ``builtin:<name>``; ``overrides`` are the
    CLI's ``--set KEY=VALUE`` (KEY = ``inst.var``, a top-level key such as
    ``stop_time``, ``let.NAME`` or ``instances.K.decimation``); ``stop_time``
    overrides the file's. Loading builds nothing: a project FMU missing from
    ``fmu_dir`` is an error, unless the caller passes a ``build`` function
    (:func:`~.project.build_project_fmus`, or ``True`` for it), which is
    called once with the missing names. ``model_descriptions`` (instance name
    -> fmpy ModelDescription) replaces reading the FMUs, for tests.
    ``validate=False`` only resolves the files (no FMU is read or built;
    outputs patterns stay unexpanded).

    Raises :class:`ScenarioError` listing every problem (errors and warnings)
    if there is any error; warnings alone go to ``Scenario.warnings``.
    """
    builder: Builder | None = build_project_fmus if build is True else (build or None)  # type: ignore[assignment]
    out = Collector()
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else default_fmu_dir()
    chain = load_chain(source, out)
    label = str(source)
    if out.has_errors or not chain:
        raise ScenarioError(sort_problems(out.problems))
    merged = Merged()
    for layer in chain:
        merge_layer(layer, merged, out)
    top_depth = len(chain)
    own = merged.top.get("stop_time")
    apply_overrides(overrides, merged, top_depth, out, "values")
    if stop_time is not None:
        set_stop = [o for o in overrides if o.partition("=")[0].strip() == "stop_time"]
        if set_stop:
            # two ways of saying one thing: refuse rather than pick one silently
            out.error(f"--set {set_stop[-1]} and --stop-time {stop_time:g} both set the stop time",
                      Location("--stop-time", None), "stop_time", "give only one of them")
        merged.top["stop_time"] = Entry(stop_time, Location("--stop-time", None), top_depth)
    # an axle count outside 2..8 leaves the instances named after it out: what is
    # validated against them would only repeat that one error (resolve reports it)
    scratch = Collector()
    ev = evaluator(merged, scratch)
    axles_refused = "axles" in merged.top and check_axles(merged, ev, scratch) is None
    if merged.loops:
        expand_loops(merged, ev, out)      # after --set: axles=4 re-generates
    apply_overrides(overrides, merged, top_depth, out, "instances")
    scenario = resolve(merged, chain, fmu_dir, out, builder if validate else None, label,
                       model_descriptions, check_files=validate)
    if out.has_errors and (not validate or axles_refused):
        raise ScenarioError(sort_problems(out.problems))
    if validate:
        from ..validate import coerce_parameters, expand_outputs, validate as _validate
        problems = _validate(scenario, model_descriptions, report_missing=False)
        out.problems.extend(problems)
        if not out.has_errors:
            scenario.outputs = expand_outputs(scenario, model_descriptions)
            coerce_parameters(scenario, model_descriptions)
    if out.has_errors:
        raise ScenarioError(sort_problems(out.problems))
    scenario.warnings = sort_problems(p for p in out.problems if p.severity == "warning")
    scenario.resolved = resolved_dict(scenario)
    scenario.own_stop_time = scenario.stop_time if merged.top.get("stop_time") is own else \
        _own_stop_time(merged, own, chain, fmu_dir, label, model_descriptions)
    return scenario


def _own_stop_time(merged: Merged, own: Entry | None, chain: list, fmu_dir: Path, label: str,
                   model_descriptions: Mapping[str, Any] | None) -> float | None:
    """The stop time the files give (an expression such as params.task.stop_time
    included), with the other overrides applied: resolved once more without the
    stop-time override, reading no FMU."""
    if own is None:
        return None
    import copy
    import math

    again = copy.copy(merged)
    again.top = {**merged.top, "stop_time": own}
    try:
        t = resolve(again, chain, fmu_dir, Collector(), None, label, model_descriptions, check_files=False).stop_time
    except Exception:   # the run itself is resolved already; without this number it is simply judged as is
        return None
    return t if math.isfinite(t) else None
