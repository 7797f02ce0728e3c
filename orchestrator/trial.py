"""One trial of a campaign: what it is (`Trial`), what it records (`Recording`),
its result (`TrialResult`), its seeds, and running it in this process
(`run_trial`, which the process pool and the Dask workers both call).

The trial runs in a staging folder renamed into place when it ends (`place`), so a
trial folder is never half-written; orchestrator.campaign runs many of them. A
worker keeps its FMU instances from one trial to the next and resets them when the
next trial uses the same FMU files (`WORKER_SLAVES`, orchestrator/slave_pool.py).
"""
from __future__ import annotations

import atexit
import contextlib
import dataclasses
import importlib
import json
import os
import shutil
import socket
import time
import traceback
import uuid
from pathlib import Path
from typing import Any, Iterable

from .model_description import load_model_description as model_description  # one parse per file and process
from .slave_pool import SlavePool

#: variables set from the trial seed when the scenario has them: "inst.var" -> offset;
#: every axle's odometry biases, S1..S8 for the largest chain (docs/naxle.md), so that no
#: axle of an N-axle trial keeps the scenario's bias seed in every trial
MAX_AXLES = 8
SEED_VARIABLES: dict[str, int] = {"plant.seed": 0, **{f"S{j}.bias_seed": j for j in range(1, MAX_AXLES + 1)}}
#: the record choices besides patterns
RECORD_SUMMARY, RECORD_ALL = "summary", "all"
#: temporary trial folders live here until renamed into place
STAGING = ".staging"
#: the FMU instances this worker process (thread) keeps between its trials
WORKER_SLAVES = SlavePool()
atexit.register(WORKER_SLAVES.release)


#: what every trial imports, loaded by `warm_worker` before the first trial arrives: the
#: master and its FMI bindings, the scenario checks, fmpy's and pythonfmu's modules the
#: plant FMU's runtime uses, and PyBullet (not cfmmr.plant's modules: the plant FMU runs
#: its own vendored copy, fmus/python_fmu.py; cfmmr.plant._pybullet only silences
#: PyBullet's banner, and the extension module is one per process)
TRIAL_MODULES = ("cfmmr.orchestrator.runner", "cfmmr.orchestrator.scenario.cache",
                 "cfmmr.orchestrator.runfolder", "cfmmr.orchestrator.recorder",
                 "cfmmr.orchestrator.master", "cfmmr.orchestrator.open_slave",
                 "cfmmr.orchestrator.validate", "fmpy.fmi2", "fmpy.validation", "lxml.etree",
                 "pythonfmu.fmi2slave", "cfmmr.plant._pybullet", "pyarrow.parquet", "numpy",
                 "numpy.random")


def warm_worker() -> None:
    """Import what a trial runs, in a worker process that has no trial yet (the
    campaign's pool starts its workers while it still plans: orchestrator.campaign
    start_pool)."""
    for name in TRIAL_MODULES:
        importlib.import_module(name)


@dataclasses.dataclass(frozen=True)
class Trial:
    """One co-simulation of a campaign."""

    key: str                         # unique, also the run folder name
    scenario: str                    # scenario source (path or builtin:name)
    overrides: tuple[str, ...] = ()  # "inst.var=value"
    seed: int = 0
    group: str = ""                  # the row this trial belongs to (test / sweep point)
    stop_time: float | None = None


@dataclasses.dataclass
class TrialResult:
    key: str
    group: str
    seed: int
    status: str                      # "ok" | "failed"
    message: str | None
    summary: dict | None
    wall_time: float                 # the whole trial in its worker [s]
    out_dir: str
    overrides: list[str] = dataclasses.field(default_factory=list)
    seeds: dict[str, int] = dataclasses.field(default_factory=dict)   # seed variable -> value set
    step_time: float | None = None   # the stepping loop alone (run.json) [s]
    worker: str | None = None        # host:pid that ran it

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class Recording:
    """What each trial records: "summary", "all" or names/patterns; every N ticks."""

    record: str = RECORD_SUMMARY
    every: int = 1

    def __post_init__(self):
        if self.every < 1:
            raise ValueError(f"--record-every must be >= 1, got {self.every}")
        if not self.record.strip():
            raise ValueError("--record must be 'summary', 'all' or names/patterns")

    def apply(self, scenario) -> None:
        """Set the scenario's outputs selection for this choice; ValueError for a
        name that is no variable or a pattern that matches no output."""
        from .runfolder import metrics_kind

        if self.record == RECORD_ALL:
            return
        if self.record == RECORD_SUMMARY:
            if metrics_kind(scenario) == "cfmmr":
                scenario.outputs = []   # the runner adds the metrics' signals
            return                      # no metrics: what `cfmmr run` records
        from .validate import expand_outputs

        chosen: list[str] = []
        for item in (p.strip() for p in self.record.split(",")):
            if not item:
                continue
            scenario.outputs = [item]
            try:
                names = expand_outputs(scenario) or []
            except (KeyError, ValueError):
                names = []
            if not names or not all(self._has(scenario, *n.partition(".")[::2]) for n in names):
                raise ValueError(f"--record: {item!r} names no variable of the scenario "
                                 f"(instances: {', '.join(scenario.instances)})")
            chosen += [n for n in names if n not in chosen]
        scenario.outputs = chosen

    @staticmethod
    def _has(scenario, inst: str, var: str) -> bool:
        spec = scenario.instances.get(inst)
        return spec is not None and any(v.name == var for v in model_description(spec.fmu).modelVariables)


def seed_values(seed: int) -> range:
    """The values the seed variables take for trial seed ``seed`` (smallest to largest)."""
    return range(seed * 1000 + 1, seed * 1000 + len(SEED_VARIABLES) + 1)


def seed_overrides(seed: int, available: Iterable[str]) -> list[str]:
    """`--set` overrides for the seed variables that the scenario has."""
    have = set(available)
    values = seed_values(seed)
    return [f"{name}={values[offset]}" for name, offset in SEED_VARIABLES.items() if name in have]


def run_trial(trial: Trial, out_root: str, fmu_dir: str | None = None,
              recording: Recording = Recording(), reuse_instances: bool = True) -> dict:
    """Run one trial in this process into out_root/<key>; return its TrialResult
    as plain data.

    Module-level so that process pools and Dask can pickle it. Never raises for a
    failure of the simulation: the reason is in the result. The trial runs in
    out_root/.staging/<key>-<random> and is renamed to out_root/<key> at the end
    (an older folder of the same key, e.g. of an attempt cut short, is replaced).
    With `reuse_instances` the FMU instances of this worker's previous trial are
    reset and reused when this trial has the same FMU files (`WORKER_SLAVES`);
    without, every instance is new.
    """
    from .scenario.cache import load_with_values
    from .runner import run

    final = Path(out_root) / trial.key
    staging = Path(out_root) / STAGING / f"{trial.key}-{uuid.uuid4().hex[:12]}"
    staging.mkdir(parents=True, exist_ok=True)
    worker = f"{socket.gethostname()}:{os.getpid()}"
    t0 = time.perf_counter()
    seeds: dict[str, int] = {}
    step_time = None
    fdir = Path(fmu_dir) if fmu_dir else None
    try:
        mds, present = _probe(trial, fdir)
        seed_set = seed_overrides(trial.seed, present)
        seeds = {s.partition("=")[0]: int(s.partition("=")[2]) for s in seed_set}
        # = load_scenario(overrides=seed_set + trial.overrides), the files loaded once per
        # scenario and overrides in this process (orchestrator/scenario/cache.py)
        scenario = load_with_values(trial.scenario, seeds, overrides=trial.overrides,
                                    stop_time=trial.stop_time, fmu_dir=fdir, model_descriptions=mds)
        recording.apply(scenario)
        if not reuse_instances:
            WORKER_SLAVES.release()
        with WORKER_SLAVES.reusing(scenario) if reuse_instances else contextlib.nullcontext():
            result = run(scenario, out_dir=staging, quiet=True, record_every=recording.every,
                         handle_signals=False)   # the campaign owns the signals (cmd_campaign)
        if result.status != "ok":
            WORKER_SLAVES.discard()   # an instance that failed is not reused
        step_time = _step_time(staging)
        from .runfolder import metrics_kind

        # a scenario with CFMMR metrics succeeds only with its summary
        ok = result.status == "ok" and (result.summary is not None or metrics_kind(scenario) != "cfmmr")
        res = TrialResult(trial.key, trial.group, trial.seed, "ok" if ok else "failed",
                          result.message if not ok else None, result.summary,
                          time.perf_counter() - t0, str(final), list(trial.overrides), seeds,
                          step_time, worker)
    except Exception as exc:  # the campaign records any failure of one trial
        res = TrialResult(trial.key, trial.group, trial.seed, "failed",
                          f"{type(exc).__name__}: {exc}", None, time.perf_counter() - t0,
                          str(final), list(trial.overrides), seeds, step_time, worker)
        (staging / "error.txt").write_text(traceback.format_exc())
    place(staging, final)
    return res.to_json()


def place(staging: Path, final: Path) -> None:
    """Rename a finished trial folder into place, replacing an older one."""
    if final.exists():
        shutil.rmtree(final)
    os.replace(staging, final)


def _step_time(folder: Path) -> float | None:
    try:
        return float(json.loads((folder / "run.json").read_text())["step_time"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


_PROBE_CACHE: dict[tuple, tuple[dict[str, str], set[str]]] = {}


def _probe(trial: Trial, fmu_dir: Path | None) -> tuple[dict[str, Any], set[str]]:
    """({instance: ModelDescription}, {"inst.var" parameters}) of a trial's
    scenario: resolved without reading FMUs, once per worker process for each
    scenario and overrides (the trials of one sweep point share it)."""
    from .scenario import load_scenario

    key = (trial.scenario, trial.overrides, str(fmu_dir))
    hit = _PROBE_CACHE.get(key)
    if hit is None:
        probe = load_scenario(trial.scenario, overrides=trial.overrides, stop_time=trial.stop_time,
                              fmu_dir=fmu_dir, validate=False)
        fmus = {inst: str(spec.fmu) for inst, spec in probe.instances.items()}
        mds = {inst: model_description(f) for inst, f in fmus.items()}
        params = {f"{inst}.{v.name}" for inst, md in mds.items() for v in md.modelVariables
                  if v.causality == "parameter"}
        hit = _PROBE_CACHE[key] = (fmus, params)
    fmus, params = hit
    return {inst: model_description(f) for inst, f in fmus.items()}, params
