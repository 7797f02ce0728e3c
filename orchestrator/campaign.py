"""Campaigns: many co-simulations of scenario variants and seeds, in parallel.

A campaign is a list of trials, each one scenario with `--set`-style overrides and
its own seed. Trials run in worker processes on this machine (pybullet and the
Python FMUs hold the GIL, so threads would serialise them: docs/plant-pybullet.md 3.4), one
per core by default, or on a Dask distributed cluster (orchestrator.campaign_dask).
The FMUs are built once, before the first trial; trials never build them. One trial
(its definition, recording and run in a worker process) is orchestrator.trial.

Each trial runs into a temporary folder that is renamed to ``<campaign>/<key>``
when it ends, so a trial folder is never half-written; the campaign then writes
its ``trial.json`` (the trial's result) and appends its row to ``trials.csv``
(orchestrator.campaign_table). A trial whose folder holds a readable
``trial.json`` is finished and is not rerun (resume). A trial that raises, or
whose worker process dies, is recorded as failed with its reason and the
campaign goes on. Ctrl-C / SIGTERM (`Interrupted`) stops the workers; finished
trials are kept.

What a trial records (`record`): "summary" (default) keeps the signals the
metrics need (orchestrator.metrics.REQUIRED_SIGNALS) at every step, so its
summary can be recomputed from its file (a scenario without CFMMR metrics
keeps what `cfmmr run` records); "all" keeps what `cfmmr run` records
for the scenario; anything else is a comma-separated list of names and patterns
as in a scenario's ``outputs`` (the metrics' signals are always added).
`record_every` decimates every recorded signal (the summary is then computed
from the decimated rows).

The trial seed drives every random source of the CFMMR scenarios: the plant's
rocks and sensor noise, and each axle's odometry biases (`SEED_VARIABLES`).
"""
from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import math
import multiprocessing
import os
import shutil
import signal
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

# one trial (its definition, recording and run in a worker) is orchestrator.trial; its
# names stay importable from here, where campaigns are made
from .trial import (RECORD_ALL, RECORD_SUMMARY, SEED_VARIABLES, STAGING, Recording, Trial,  # noqa: F401
                    TrialResult, model_description, run_trial, seed_overrides, seed_values, warm_worker)

#: the campaign's trials as asked for; a folder is resumed only by the same plan
PLAN = "plan.json"
#: files a campaign writes at its top level besides its trial folders
CAMPAIGN_FILES = (PLAN, "campaign.json", "trials.csv", "sweep.csv", "table1.csv", "table1.md", STAGING)


class Interrupted(BaseException):
    """SIGINT / SIGTERM during a campaign (a BaseException, like KeyboardInterrupt,
    so that no `except Exception` of a trial swallows it)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class CampaignProgress:
    """`progress.Progress` of a campaign: trials finished of those to run, failures,
    elapsed time and ETA (a bar on a terminal, plain lines per 10 % elsewhere)."""

    def __init__(self, total: int, quiet: bool = False, label: str = "campaign"):
        from .progress import Progress

        self.total = total
        self.done = self.failed = 0
        self.bar = Progress(max(total, 1), label, quiet=quiet, delay_s=0.0)

    def _detail(self) -> str:
        elapsed = self.bar.elapsed()
        eta = elapsed / self.done * (self.total - self.done) if self.done else 0.0
        return (f"{self.done}/{self.total} trials, {self.failed} failed, elapsed {elapsed:.0f} s, "
                f"ETA {eta:.0f} s")

    def update(self, result: Mapping) -> None:
        self.done += 1
        self.failed += result["status"] != "ok"
        self.bar.update(self.done, self._detail)

    def close(self) -> None:
        self.bar.close(self.done if self.total else None, self._detail)


def run_campaign(trials: Sequence[Trial], out_root: Path, *, workers: int | None = None,
                 dask_address: str | None = None, fmu_dir: Path | None = None,
                 quiet: bool = False, on_result: Callable[[dict], None] | None = None,
                 recording: Recording = Recording(), dask_results: str = "auto",
                 on_started: Callable[[dict], None] | None = None, replace: bool = False,
                 pool: cf.ProcessPoolExecutor | None = None) -> list[dict]:
    """Run every trial not already finished in out_root; return all results in trial order.

    out_root is resumed only when its plan.json holds the same trials and recording
    (the one deliberate reuse of a folder); a folder of another campaign or of
    anything else is refused (ValueError) unless `replace`
    (`claim_campaign_folder`).

    dask_address: a scheduler address (or "local:N" for a LocalCluster of N
    worker processes) to run on Dask instead of the process pool; dask_results:
    "client" (workers return each trial's files to this process, no shared
    filesystem needed), "shared" (workers write into out_root, which they must
    see at the same path) or "auto" (shared on "local:N", client elsewhere:
    orchestrator.campaign_dask.resolve_results). on_started gets {"key", "worker", "pid"} when a trial
    starts on a Dask worker. pool: a process pool from `start_pool` to run on
    (shut down here, used or not). Raises `Interrupted` (after stopping the
    workers) when the campaign is interrupted; everything finished is kept.
    """
    from .campaign_table import TrialTable

    out_root = Path(out_root)
    keys = [t.key for t in trials]
    try:
        if len(set(keys)) != len(keys):
            raise ValueError("campaign: trial keys must be unique")
        claim_campaign_folder(out_root, trials, recording, replace)
        shutil.rmtree(out_root / STAGING, ignore_errors=True)   # attempts cut short earlier
        results: dict[str, dict] = {}
        todo: list[Trial] = []
        for t in trials:
            done = _load_finished(out_root / t.key)
            if done is not None:
                results[t.key] = done
            else:
                todo.append(t)
        table = TrialTable(out_root, **table_layout(trials, fmu_dir))
        table.rewrite(results[k] for k in keys if k in results)
    except BaseException:
        if pool is not None:     # refused before any trial (e.g. another campaign's folder)
            pool.shutdown(cancel_futures=True)
        raise
    progress = CampaignProgress(len(todo), quiet)

    def record(res: dict) -> None:
        if res["key"] in results:   # a result delivered twice is counted once
            return
        folder = out_root / res["key"]
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / "trial.json.part"
        tmp.write_text(json.dumps(res, indent=2, default=_json_default))
        os.replace(tmp, folder / "trial.json")
        table.append(res)
        results[res["key"]] = res
        progress.update(res)
        if on_result:
            on_result(res)

    try:
        if pool is not None and (not todo or dask_address):
            pool.shutdown(cancel_futures=True)
            pool = None
        if todo:
            fmu = str(fmu_dir) if fmu_dir else None
            if dask_address:
                from ..extras import require

                require("dask", "a campaign on Dask")
                from .campaign_dask import run_dask

                run_dask(todo, str(out_root), fmu, dask_address, record, recording=recording,
                         results=dask_results, on_started=on_started)
            else:
                _run_pool(todo, str(out_root), fmu, workers or os.cpu_count() or 1, record, recording,
                          pool)
                pool = None
    finally:
        if pool is not None:     # a failure before _run_pool took the pool over
            pool.shutdown(cancel_futures=True)
        progress.close()
        # what is left there is of attempts cut short (a lost worker, an interrupt)
        shutil.rmtree(out_root / STAGING, ignore_errors=True)
    return [results[k] for k in keys]


def plan(trials: Sequence[Trial], recording: Recording) -> dict:
    """What identifies a campaign: its trials (key, scenario, overrides, seed, group,
    stop time) and what each records."""
    return {"trials": [dataclasses.asdict(t) | {"overrides": list(t.overrides)} for t in trials],
            "record": recording.record, "record_every": recording.every}


def claim_campaign_folder(out_root: Path, trials: Sequence[Trial], recording: Recording,
                          replace: bool = False) -> None:
    """Resume the same campaign, or start in an empty (or `replace`d) folder; never
    mix the trials of two campaigns (orchestrator.runfolder.claim_folder)."""
    from .runfolder import RUN_FILES, claim_folder

    want = json.loads(json.dumps(plan(trials, recording)))
    path = out_root / PLAN
    if path.is_file() and not replace:
        try:
            have = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            have = {}
        problem = _plan_mismatch(have, want)
        if problem:
            raise ValueError(f"campaign folder {out_root} holds another campaign ({problem}); pass --replace "
                             "to delete it first, or choose another --out")
    else:
        def owned(p: Path) -> bool:
            if p.name in CAMPAIGN_FILES or (p.name.startswith("fig6_") and p.suffix == ".png"):
                return True
            return p.is_dir() and all(c.name in RUN_FILES or c.name in ("trial.json", "trial.json.part")
                                      for c in p.iterdir())

        claim_folder(out_root, replace, owned, what="campaign folder")
    out_root.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(PLAN + ".part")
    tmp.write_text(json.dumps(want, indent=2))
    os.replace(tmp, path)


def _plan_mismatch(have: dict, want: dict) -> str | None:
    """Why a folder's plan is not resumed by `want` (None: it is). More trials than
    before extend the campaign; a trial key asked for with other values, a trial of the
    folder no longer asked for, or another recording is another campaign."""
    for k in ("record", "record_every"):
        if have.get(k) != want[k]:
            return f"{k} {have.get(k)!r}, asked for {want[k]!r}"
    old = {t["key"]: t for t in have.get("trials", [])}
    new = {t["key"]: t for t in want["trials"]}
    for key, t in new.items():
        if key in old and old[key] != t:
            diff = [f for f in t if old[key].get(f) != t[f]]
            return f"trial {key} ran with other {', '.join(diff)}"
    gone = [k for k in old if k not in new]
    if gone:
        return f"its trials {', '.join(gone[:3])}{', ...' if len(gone) > 3 else ''} are not in this campaign"
    return None


def _structural(overrides: Sequence[str]) -> tuple[str, ...]:
    """The overrides that can change a scenario's instances: top-level keys (`axles`)
    and `let.` values, which `[[for]]` blocks and expressions read; not "inst.var"."""
    return tuple(o for o in overrides
                 if "." not in (key := o.partition("=")[0].strip()) or key.startswith("let."))


def table_layout(trials: Sequence[Trial], fmu_dir: Path | None) -> dict[str, Any]:
    """The trials.csv columns of a campaign: its swept variables (with their
    units from the FMUs) and the seed variables its scenarios have."""
    from .campaign_table import sweep_values

    swept = list(dict.fromkeys(n for t in trials for n in sweep_values(t.overrides)))
    units: dict[str, str | None] = {}
    seeds: list[str] = []
    if trials:
        try:
            from .scenario import load_scenario
            from .recorder import variable_units

            # every distinct scenario and structural overrides of the campaign: a sweep of
            # `axles` generates other instances (S3..SN) at each point, while a sweep of
            # instance variables (K.k1=...) keeps them, and loading once per such point
            # would put a scenario load per sweep point into the campaign's start-up
            params: set[str] = set()
            for source, overrides in dict.fromkeys((t.scenario, _structural(t.overrides)) for t in trials):
                sc = load_scenario(source, overrides=overrides, fmu_dir=Path(fmu_dir) if fmu_dir else None,
                                   validate=False)
                mds = {n: model_description(s.fmu) for n, s in sc.instances.items()}
                units.update({c: u for c, u in variable_units(mds, swept).items() if units.get(c) is None})
                params |= {f"{n}.{v.name}" for n, md in mds.items() for v in md.modelVariables
                           if v.causality == "parameter"}
            seeds = [s for s in SEED_VARIABLES if s in params]
        except Exception:   # a broken first scenario fails its trials (each says why); the table still works
            seeds = list(SEED_VARIABLES)
    try:
        from . import metrics

        metric_units = getattr(metrics, "UNITS", None)
    except ImportError:
        metric_units = None
    return {"swept": swept, "swept_units": units, "seed_variables": seeds, "metric_units": metric_units}


def _ignore_sigint() -> None:
    # Ctrl-C on a terminal reaches the whole process group: the workers leave
    # it to the campaign process, which stops them (no traceback from each).
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _new_pool(workers: int) -> cf.ProcessPoolExecutor:
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=_ignore_sigint)


def start_pool(workers: int) -> cf.ProcessPoolExecutor:
    """The campaign's process pool of `workers` processes, started now: each worker
    imports what a trial runs (`warm_worker`) while the caller still loads and
    plans the campaign; pass it to `run_campaign`, which shuts it down."""
    pool = _new_pool(workers)
    for _ in range(workers):    # one task per worker spawns each process now
        pool.submit(warm_worker)
    return pool


class LongestFirst:
    """The order a process pool runs a campaign's trials in, to keep its tail short:
    the first trial of every group (test or sweep point) first, in trial order, so
    each group's duration is measured early; then, of the groups with trials left,
    the one whose finished trials took longest on average (ties in trial order).
    With the short trials last, the workers finish close together (longest
    processing time first). The order changes no result: every trial is
    independent and seeded, and a reused FMU instance is reset bit for bit
    (orchestrator/slave_pool.py)."""

    def __init__(self, trials: Sequence[Trial]):
        self._left: dict[str, list[Trial]] = {}
        for t in trials:
            self._left.setdefault(t.group, []).append(t)
        self._unseen = list(self._left)
        self._walls: dict[str, list[float]] = {}

    def __bool__(self) -> bool:
        return any(self._left.values())

    def pop(self) -> Trial:
        while self._unseen:
            group = self._unseen.pop(0)
            if self._left[group]:
                return self._left[group].pop(0)

        def expected(group: str) -> float:
            walls = self._walls.get(group)
            return sum(walls) / len(walls) if walls else math.inf

        group = max((g for g, left in self._left.items() if left), key=expected)
        return self._left[group].pop(0)

    def observe(self, trial: Trial, wall_time: float | None) -> None:
        if isinstance(wall_time, (int, float)) and math.isfinite(wall_time):
            self._walls.setdefault(trial.group, []).append(float(wall_time))


def _run_pool(trials: list[Trial], out_root: str, fmu_dir: str | None, workers: int,
              record: Callable[[dict], None], recording: Recording = Recording(),
              pool: cf.ProcessPoolExecutor | None = None) -> None:
    """Process pool (`pool` if given, started by `start_pool`), the trials in
    `LongestFirst` order, two per worker in flight so a worker never waits for the
    next. A worker that dies takes its in-flight trials down with it: those are
    rerun one by one in a fresh single-worker pool to find the culprit, the others
    go on in a fresh pool."""
    order = LongestFirst(trials)
    suspects: list[Trial] = []
    pool = pool or _new_pool(min(workers, len(trials)))
    in_flight: dict[cf.Future, Trial] = {}
    try:
        while order or in_flight:
            broken = False
            while order and len(in_flight) < 2 * workers:
                t = order.pop()
                try:
                    in_flight[pool.submit(run_trial, t, out_root, fmu_dir, recording)] = t
                except cf.process.BrokenProcessPool:
                    suspects.append(t)
                    broken = True
                    break
            done, _ = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                t = in_flight.pop(fut)
                try:
                    res = fut.result()
                except cf.process.BrokenProcessPool:
                    suspects.append(t)
                    broken = True
                    continue
                record(res)
                order.observe(t, res.get("wall_time"))
            if broken:
                suspects.extend(in_flight.values())
                in_flight.clear()
                pool.shutdown(wait=True, cancel_futures=True)
                pool = _new_pool(min(workers, len(trials)))
        pool.shutdown()
        for t in suspects:
            pool = _new_pool(1)
            try:
                record(pool.submit(run_trial, t, out_root, fmu_dir, recording).result())
            except cf.process.BrokenProcessPool:
                record(TrialResult(t.key, t.group, t.seed, "failed",
                                   "worker process died while running this trial", None, 0.0,
                                   str(Path(out_root) / t.key), list(t.overrides)).to_json())
            pool.shutdown()
    except BaseException:
        # interrupted: stop the workers now rather than wait for their trials
        pool.shutdown(wait=False, cancel_futures=True)
        for p in multiprocessing.active_children():
            p.terminate()
        for p in multiprocessing.active_children():
            p.join(5)
        # then let the pool's manager thread finish (it sees its workers gone): on Python
        # 3.11 its atexit hook otherwise races the thread closing its wakeup pipe and
        # prints an OSError traceback at exit (seen once in three loaded suite runs)
        pool.shutdown(wait=True)
        raise


def _load_finished(folder: Path) -> dict | None:
    path = folder / "trial.json"
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _json_default(obj):
    if hasattr(obj, "item"):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")

