"""Resolution: the merged layers -> a :class:`Scenario`. Expressions are
evaluated, top-level values checked, FMU references resolved to files, and
the feeds of each input decided (the most derived layer wins)."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

from ..problems import Collector, Location, did_you_mean
from ..fmi3.types import INT32
from ..model_description import given_model_description
from .builtin import PREFIX as BUILTIN_PREFIX
from .chain import Layer
from .expr import MAX_INT_BITS, Evaluator, ExpressionError, UpstreamError, is_expr
from .merge import TOP_SYMBOLS, Entry, Feed, Merged
from .model import ALGORITHMS, Connection, InstanceSpec, Scenario, Value
from .project import PROJECT_FMUS, Builder, is_fmu_name, is_project_fmu, resolve_fmu, try_build


def as_number(entry: Entry, key: str, ev: Evaluator, out: Collector, *, integer: bool = False,
               positive: bool = False) -> float | int | None:
    try:
        value = ev.symbol(key) if key in ev.symbols else ev.value(entry.value)
    except UpstreamError:
        return None
    except ExpressionError as exc:
        out.error(str(exc), entry.loc, key, exc.hint)
        return None
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
        out.error(f"{key} must be {kind}, got {value!r}", entry.loc, key,
                  "write e.g. 2" if integer else "write e.g. 0.01 (no quotes)")
        return None
    if isinstance(value, int) and value.bit_length() > MAX_INT_BITS:
        out.error(f"{key} = {value} does not fit in {MAX_INT_BITS} bits", entry.loc, key)
        return None
    if isinstance(value, float) and not math.isfinite(value):
        out.error(f"{key} must be finite, got {value!r}", entry.loc, key)
        return None
    if positive and value <= 0:
        out.error(f"{key} must be positive, got {value!r}", entry.loc, key)
        return None
    return value


def evaluator(merged: Merged, out: Collector) -> Evaluator:
    """The evaluator of a merged scenario's expressions: its let names and top-level values."""
    symbols: dict[str, tuple[Any, Location, str]] = {}
    for name, entry in merged.let.items():
        symbols[name] = (entry.value, entry.loc, f"let.{name}")
    for name in TOP_SYMBOLS:
        if name in merged.top:
            symbols[name] = (merged.top[name].value, merged.top[name].loc, name)
    return Evaluator(symbols, out)


def check_axles(merged: Merged, ev: Evaluator, out: Collector) -> int | None:
    """The top-level ``axles`` (the CFMMR's number of axles), or None when it is not
    set or is refused: an integer from 2 to the architecture's maximum,
    components.kinematic.arc.MAX_AXLES. A refused value is rejected in ``ev``, so
    nothing generated from it is reported again."""
    entry = merged.top.get("axles")
    if entry is None:
        return None
    from ...components.kinematic.arc import MAX_AXLES

    value = as_number(entry, "axles", ev, out, integer=True)
    if value is not None and not 2 <= value <= MAX_AXLES:
        hint = f"the N-axle architecture has 2 to {MAX_AXLES} axles (components/kinematic/arc.py MAX_AXLES)"
        own = merged.shadowed.get("axles")
        if own is not None and own.loc.file:
            hint += f"; the scenario's own axles = {own.value!r} is at {own.loc.file}:{own.loc.line}"
        out.error(f"axles = {value} is outside 2..{MAX_AXLES}", entry.loc, "axles", hint)
        value = None
    if value is None:
        ev.reject("axles")
    return value


def resolve(merged: Merged, chain: list[Layer], fmu_dir: Path, out: Collector, build: Builder | None,
             source_label: str, given: Mapping[str, Any] | None = None, check_files: bool = True) -> Scenario:
    ev = evaluator(merged, out)
    locations: dict[str, Location] = {}

    # let entries are checked even when unused, so that a typo in the base shows;
    # each one reports its own error (once) through the evaluator
    for name in merged.let:
        try:
            ev.symbol(name)
        except ExpressionError:
            pass

    def top_number(key: str, default: float | None, **kw: bool) -> float | int | None:
        entry = merged.top.get(key)
        if entry is None:
            if default is None:
                out.error(f"{key} is not set", Location(source_label, None), key,
                          f"add {key} = ... to the scenario (or extend builtin:cfmmr_base)")
            return default
        locations[key] = entry.loc
        return as_number(entry, key, ev, out, **kw)

    step_size = top_number("step_size", None, positive=True)
    stop_time = top_number("stop_time", None)
    start_time = top_number("start_time", 0.0)
    seed = None
    if "seed" in merged.top:
        seed = top_number("seed", None, integer=True)
        # the seed feeds FMI Integer parameters (plant.seed, S*.bias_seed): refused here, at
        # the line that set it, rather than at the parameter line of the base it flows into
        if seed is not None and not INT32[0] <= seed <= INT32[1]:
            out.error(f"seed {seed} does not fit in an FMI Integer (32 bits, {INT32[0]} to {INT32[1]})",
                      merged.top["seed"].loc, "seed", "use a smaller number")
            seed = None
            ev.reject("seed")             # its uses are not reported again
    if "axles" in merged.top:
        locations["axles"] = merged.top["axles"].loc
        check_axles(merged, ev, out)
    if step_size is not None and stop_time is not None and start_time is not None and stop_time <= start_time:
        entry = merged.top["stop_time"]
        out.error(f"stop_time {stop_time} must be after start_time {start_time}", entry.loc, "stop_time")

    algorithm: str = "gauss-seidel"
    if "algorithm" in merged.top:
        entry = merged.top["algorithm"]
        locations["algorithm"] = entry.loc
        alias = {"gs": "gauss-seidel", "gauss_seidel": "gauss-seidel", "seidel": "gauss-seidel"}
        value = entry.value
        value = alias.get(value, value) if isinstance(value, str) else value
        if value not in ALGORITHMS:
            out.error(f"unknown algorithm {entry.value!r}", entry.loc, "algorithm",
                      did_you_mean(str(entry.value), ALGORITHMS) or f"one of {', '.join(ALGORITHMS)}")
        else:
            algorithm = value
    texts = {}
    for key in ("name", "description"):
        if key in merged.top:
            entry = merged.top[key]
            if not isinstance(entry.value, str):
                out.error(f"{key} must be a string", entry.loc, key)
            else:
                texts[key] = entry.value
    # the name of an extending file is its own (or its file stem), not its base's
    name = None
    if "name" in texts and merged.top["name"].depth >= len(chain) - 1:
        name = texts["name"]
    elif chain:
        leaf = chain[-1].label
        name = Path(leaf[len(BUILTIN_PREFIX):] if leaf.startswith(BUILTIN_PREFIX) else leaf).stem

    # instances
    instances: dict[str, InstanceSpec] = {}
    to_build: dict[str, list[str]] = {}
    for inst, entries in merged.instances.items():
        locations[f"instances.{inst}"] = merged.instance_loc[inst]
        fmu_entry = entries.get("fmu")
        if fmu_entry is None:
            out.error(f"instance {inst!r} has no fmu", merged.instance_loc[inst], f"instances.{inst}",
                      f'add fmu = "<name>" (one of {", ".join(PROJECT_FMUS)}) or fmu = "path/to/file.fmu"')
            continue
        locations[f"instances.{inst}.fmu"] = fmu_entry.loc
        if is_expr(fmu_entry.value):          # fmu = { expr = "f'KinematicController_{axles}axles'" }
            try:
                fmu_entry = Entry(ev.value(fmu_entry.value), fmu_entry.loc, fmu_entry.depth)
            except UpstreamError:
                continue
            except ExpressionError as exc:
                out.error(str(exc), fmu_entry.loc, f"instances.{inst}.fmu", exc.hint)
                continue
        if not isinstance(fmu_entry.value, str) or not fmu_entry.value:
            out.error("fmu must be a string (an FMU name or a path)", fmu_entry.loc, f"instances.{inst}.fmu")
            continue
        fmu = resolve_fmu(fmu_entry.value, merged.base_dirs.get(inst, Path.cwd()), fmu_dir)
        decimation = 1
        if "decimation" in entries:
            d_entry = entries["decimation"]
            locations[f"instances.{inst}.decimation"] = d_entry.loc
            d = as_number(d_entry, f"instances.{inst}.decimation", ev, out, integer=True, positive=True)
            decimation = int(d) if d is not None else 1
        params: dict[str, Value] = {}
        for var, p_entry in merged.parameters.get(inst, {}).items():
            pkey = f"instances.{inst}.parameters.{var}"
            locations[pkey] = p_entry.loc
            try:
                value = ev.value(p_entry.value)
            except UpstreamError:
                continue
            except ExpressionError as exc:
                out.error(str(exc), p_entry.loc, pkey, exc.hint)
                continue
            if isinstance(value, (list, dict, tuple)) or not isinstance(value, (bool, int, float, str)):
                out.error(f"value of {inst}.{var} must be a boolean, integer, float or string, "
                          f"got {type(value).__name__}", p_entry.loc, pkey,
                          "an FMU variable is a scalar; dates and arrays are not allowed")
                continue
            params[var] = value
        instances[inst] = InstanceSpec(inst, fmu, params, decimation)
        if not check_files or (given and given_model_description(given, inst, fmu) is not None):
            continue
        ref = fmu_entry.value
        if is_project_fmu(ref) and build:
            # Built when missing and rebuilt when stale (its sources changed since):
            # an up-to-date FMU costs only its fingerprint (hashing its sources).
            to_build.setdefault(ref, []).append(inst)
        elif not fmu.is_file():
            if is_project_fmu(ref):
                out.error(f"FMU {ref!r} is not built: {fmu} not found", fmu_entry.loc, f"instances.{inst}.fmu",
                          "run `cfmmr build` (or set $CFMMR_FMU_DIR)")
            elif is_fmu_name(ref):
                known = sorted({*PROJECT_FMUS, *(p.stem for p in fmu_dir.glob("*.fmu"))})
                out.error(f"unknown FMU {ref!r} (not in {fmu_dir})", fmu_entry.loc, f"instances.{inst}.fmu",
                          did_you_mean(ref, known) or "give a path to the .fmu file, e.g. fmu = \"fmus/My.fmu\"")
            else:
                out.error(f"FMU file not found: {fmu}", fmu_entry.loc, f"instances.{inst}.fmu",
                          "a relative path is relative to the scenario file that names it")
    if to_build:
        why = try_build(build, sorted(to_build), fmu_dir)  # type: ignore[arg-type]
        for ref, insts in to_build.items():
            path = fmu_dir / f"{ref}.fmu"
            if why and path.is_file():
                out.warning(f"FMU {ref!r} could not be brought up to date, running the one in {path} "
                            f"as it is: {why}", locations[f"instances.{insts[0]}.fmu"],
                            f"instances.{insts[0]}.fmu")
            if not path.is_file():
                for inst in insts:
                    out.error(f"FMU {ref!r} is not built: {path} not found"
                              + (f"; {why}" if why else ""), locations[f"instances.{inst}.fmu"],
                              f"instances.{inst}.fmu", "run `cfmmr build` (or set $CFMMR_FMU_DIR)")

    connections, params_drop = resolve_feeds(merged, out)
    for inst, var in params_drop:
        if inst in instances:
            instances[inst].parameters.pop(var, None)
    for i, (conn, loc) in enumerate(connections):
        locations[f"connections[{i}]"] = loc

    outputs: list[str] | None = None
    if merged.outputs is not None:
        entry = merged.outputs
        if not isinstance(entry.value, list) or not all(isinstance(v, str) for v in entry.value):
            out.error('outputs must be a list of "instance.variable" strings (patterns allowed)', entry.loc,
                      "outputs", 'e.g. outputs = ["plant.x_R", "plant.y_R", "S1.*"]')
        else:
            outputs = list(entry.value)
            locations["outputs"] = entry.loc
            for j, text in enumerate(outputs):
                locations[f"outputs[{j}]"] = Location(entry.loc.file, _search_loc(chain, entry.loc, text))

    metrics = merged.metrics
    if metrics is not None:
        locations["metrics"] = merged.metrics_loc or Location(source_label, None)
        metrics = _metric_values(metrics, ev, out, locations["metrics"], "metrics")

    # with a bad step or stop time the rest is still validated (all problems at once);
    # load_scenario raises because an error was recorded
    scenario = Scenario(
        name=name or "scenario", source=source_label,
        step_size=float(step_size) if step_size is not None else math.nan,
        stop_time=float(stop_time) if stop_time is not None else math.nan,
        instances=instances, connections=[c for c, _ in connections], algorithm=algorithm,  # type: ignore[arg-type]
        start_time=float(start_time) if start_time is not None else 0.0, outputs=outputs, metrics=metrics, seed=seed,
        description=texts.get("description", ""), files=[layer.label for layer in chain], locations=locations,
    )
    return scenario


def _metric_values(table: dict, ev: Evaluator, out: Collector, loc: Location, key: str) -> dict:
    """``[metrics]`` with its ``{ expr = ... }`` values evaluated (e.g. the rear axle's
    signal ``x_2 = { expr = "f'plant.axle{axles}.x'" }``); everything else as written."""
    result = {}
    for name, value in table.items():
        if is_expr(value):
            try:
                value = ev.value(value)
            except UpstreamError:
                continue
            except ExpressionError as exc:
                out.error(str(exc), loc, f"{key}.{name}", exc.hint)
                continue
        elif isinstance(value, dict):
            value = _metric_values(value, ev, out, loc, f"{key}.{name}")
        result[name] = value
    return result


def _search_loc(chain: list[Layer], loc: Location, needle: str) -> int | None:
    for layer in chain:
        if layer.label == loc.file and loc.line:
            return layer.index.search_from(loc.line, needle) or loc.line
    return loc.line


def resolve_feeds(merged: Merged, out: Collector) -> tuple[list[tuple[Connection, Location]], list[tuple[str, str]]]:
    """Apply the replacement rule: per input, the most derived layer that feeds
    it (by a connection or a constant in parameters) wins; two feeds of one
    input in the same layer are an error. ``disconnect`` drops the connections
    of the layers below (constants are parameters too: they are not touched)."""
    by_target: dict[tuple[str, str], list[Feed]] = {}
    for feed in merged.feeds:
        by_target.setdefault((feed.conn.dst, feed.conn.dst_var), []).append(feed)
    cut: dict[tuple[str, str], int] = {}          # target -> depth of its disconnect
    for entry in merged.disconnect:
        inst, _, var = entry.value.partition(".")
        target = (inst, var)
        fed_below = [f for f in by_target.get(target, []) if f.depth < entry.depth]
        if not fed_below:
            out.warning(f"disconnect {entry.value!r}: no inherited connection feeds it", entry.loc, "disconnect",
                        "disconnect removes connections of the files this one extends")
        cut[target] = max(cut.get(target, -1), entry.depth)

    kept: list[Feed] = []
    drop_params: list[tuple[str, str]] = []
    for target in by_target:
        feeds = by_target[target]
        const = merged.parameters.get(target[0], {}).get(target[1])
        floor = cut.get(target, -1)
        feeds = [f for f in feeds if f.depth >= floor]
        top = max([f.depth for f in feeds] + ([const.depth] if const is not None else []), default=None)
        if top is None:
            continue
        winners = [f for f in feeds if f.depth == top]
        name = f"{target[0]}.{target[1]}"
        if const is not None and const.depth == top and winners:
            out.error(f"input {name} is fed twice: by {winners[0].conn.source} and by a constant in parameters",
                      winners[0].loc, winners[0].key,
                      f"keep one: remove the connection or instances.{target[0]}.parameters.{target[1]} "
                      f"(at {const.loc.file}:{const.loc.line})")
            continue
        if const is not None and const.depth == top:
            continue              # the constant replaces inherited connections
        if const is not None:
            drop_params.append(target)     # a connection replaces an inherited constant
        if len(winners) > 1:
            sources = ", ".join(f"{w.conn.source} (line {w.loc.line})" for w in winners)
            duplicate = len({w.conn.source for w in winners}) == 1
            out.error(f"input {name} is fed twice: by {sources}", winners[1].loc, winners[1].key,
                      "remove the duplicate connection" if duplicate else
                      "an input takes one connection; in an extending file, a new connection to it "
                      "replaces the inherited one")
        kept.append(winners[0])
    # keep the file order (base first) of the connections
    order = {id(f): n for n, f in enumerate(merged.feeds)}
    kept.sort(key=lambda f: order[id(f)])
    return [(f.conn, f.loc) for f in kept], drop_params
