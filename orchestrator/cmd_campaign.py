"""Run a campaign: the paper's Table I (`cfmmr campaign table1`) or a sweep of any
scenario (`cfmmr campaign SCENARIO --sweep inst.var=v1,v2 --trials N`).

Trials run in parallel processes (default: one per core) or on a Dask cluster
(--dask tcp://host:port, or --dask local:N for N local worker processes). Each
trial keeps its summary and the signals the metrics need (--record all: every
signal `cfmmr run` records; or names and patterns as in a scenario's outputs).
The campaign folder holds one folder per trial and trials.csv, one row per
finished trial with units in its header; at the end the sweep's table (or
Table I) is printed and written. Finished trials are not rerun, so an
interrupted campaign (Ctrl-C: exit 130, SIGTERM: exit 143) resumes where it
stopped when the same command is run again. See docs/campaigns.md.
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import signal
import sys
import time
from pathlib import Path
from typing import Sequence

#: exit codes of an interrupted campaign: 128 + the signal number (shell convention)
EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = ("examples:\n"
                     "  cfmmr campaign table1 --trials 5\n"
                     "  cfmmr campaign scenarios/table1/test1.toml --sweep K.k1=0.2,0.3 --trials 4 --stop-time 10\n"
                     "  cfmmr campaign table1 --dask tcp://scheduler:8786 --record all\n")
    parser.add_argument("what", help="'table1' or a scenario file / builtin:name")
    parser.add_argument("--trials", type=int, default=5, help="trials per test or sweep point (default 5)")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
    parser.add_argument("--dask", metavar="ADDRESS", default=None,
                        help="run on a Dask distributed scheduler, e.g. tcp://127.0.0.1:8786, "
                             "or local:N for a local cluster of N worker processes")
    parser.add_argument("--dask-results", choices=("auto", "client", "shared"), default="auto",
                        help="client: workers send each trial's files back (no shared filesystem "
                             "needed); shared: workers write into --out themselves; auto (default): "
                             "shared on a local:N cluster, client elsewhere")
    parser.add_argument("--out", type=Path, default=None, help="campaign folder (default runs/campaign-<what>)")
    parser.add_argument("--replace", action="store_true",
                        help="--out holds another campaign (or an earlier run): delete its files first "
                             "(without it such a folder is refused; the same campaign resumes)")
    parser.add_argument("--stop-time", type=float, default=None, help="override every trial's stop time [s]")
    parser.add_argument("--tests", default=None, help="table1 only: comma-separated test numbers (default all)")
    parser.add_argument("--sweep", action="append", default=[], metavar="INST.VAR=V1,V2,...",
                        help="sweep a parameter (repeatable: the cartesian product is run)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="INST.VAR=VALUE",
                        help="override a value in every trial")
    parser.add_argument("--first-seed", type=int, default=1, help="seed of trial 1 (trial k uses first + k - 1)")
    parser.add_argument("--record", default="summary", metavar="WHAT",
                        help="signals each trial keeps: summary (the metrics' signals, default), all "
                             "(what `cfmmr run` records), or names/patterns, e.g. 'plant.*,K.psi'")
    parser.add_argument("--record-every", type=int, default=1, metavar="N",
                        help="record one row every N base steps (default 1; the summary is computed "
                             "from the recorded rows)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


class _Signals:
    """SIGINT/SIGTERM raise campaign.Interrupted once; a second signal aborts at once."""

    def __enter__(self):
        from .campaign import Interrupted

        def handler(signum, frame):
            for s in EXIT_SIGNAL:
                signal.signal(s, signal.SIG_DFL)
            raise Interrupted(signum)

        self.previous = {s: signal.signal(s, handler) for s in EXIT_SIGNAL}
        return self

    def __exit__(self, *exc):
        for s, h in self.previous.items():
            signal.signal(s, h)
        return False


def main(args: argparse.Namespace) -> int:
    from .campaign import Interrupted

    out = args.out or Path("runs") / f"campaign-{Path(args.what).stem}"
    with _Signals():
        try:
            return _main(args, out)
        except Interrupted as exc:
            done = _count_finished(out)
            print(f"cfmmr campaign: interrupted ({exc}): {done} finished trials kept in {out}; "
                  f"run the same command again to resume", file=sys.stderr)
            return EXIT_SIGNAL.get(exc.signum, 1)


def _count_finished(out: Path) -> int:
    try:
        from .campaign_table import read_trials

        return len(read_trials(out)[0])
    except (OSError, StopIteration, ValueError):
        return 0


def _main(args: argparse.Namespace, out: Path) -> int:
    from . import campaign, table1
    from .fig6 import CampaignFig6
    from .fmi3.types import INT32

    if args.trials < 1:
        print("cfmmr campaign: --trials must be >= 1", file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print("cfmmr campaign: --workers must be >= 1", file=sys.stderr)
        return 2
    # the extras it will need, before any trial runs (MissingExtraError: exit 2, orchestrator/cli.py)
    from ..extras import require

    if args.dask:
        require("dask", "cfmmr campaign --dask")
    if args.what == "table1":
        require("plot", "cfmmr campaign table1 (its Fig. 6 panels)")
    low, high = campaign.seed_values(args.first_seed)[0], campaign.seed_values(args.first_seed + args.trials - 1)[-1]
    if low < INT32[0] or high > INT32[1]:
        print(f"cfmmr campaign: --first-seed {args.first_seed} with --trials {args.trials} sets seed variables "
              f"from {low} to {high} ({', '.join(campaign.SEED_VARIABLES)} = 1000 k + 1..{len(campaign.SEED_VARIABLES)} for trial seed k), "
              f"outside an FMI Integer's {INT32[0]} to {INT32[1]}", file=sys.stderr)
        return 2
    try:
        recording = campaign.Recording(args.record, args.record_every)
        if args.what == "table1":
            if args.sweep:
                raise ValueError("--sweep does not apply to table1")
            tests = _parse_tests(args.tests)
            trials = table1.trials(args.trials, stop_time=args.stop_time, tests=tests,
                                   first_seed=args.first_seed)
            if args.overrides:
                trials = [campaign.Trial(t.key, t.scenario, tuple(args.overrides), t.seed, t.group,
                                         t.stop_time) for t in trials]
        else:
            trials = _sweep_trials(args)
    except ValueError as exc:
        print(f"cfmmr campaign: {exc}", file=sys.stderr)
        return 2
    # The workers start (and import what a trial runs) while this process checks
    # the FMUs and the recording and plans the campaign folder.
    pool = None if args.dask else campaign.start_pool(min(args.workers or os.cpu_count() or 1, len(trials)))
    try:
        fmu_dir = _ensure_fmus(trials)
        _check_recording(trials[0], recording, fmu_dir)
    except BaseException as exc:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
        if isinstance(exc, ValueError):
            print(f"cfmmr campaign: {exc}", file=sys.stderr)
            return 2
        raise
    t0 = time.perf_counter()
    ran: list[str] = []
    figures = (CampaignFig6(out, [t.key for t in trials], {t.key: t.group for t in trials})
               if args.what == "table1" else None)

    def on_result(res: dict) -> None:
        ran.append(res["key"])
        if figures is not None:
            figures.on_result(res)

    try:
        results = campaign.run_campaign(trials, out, workers=args.workers, dask_address=args.dask,
                                        fmu_dir=fmu_dir, quiet=args.quiet, recording=recording,
                                        dask_results=args.dask_results, replace=args.replace,
                                        on_result=on_result, pool=pool)
    except BaseException as exc:
        if figures is not None:
            figures.close()     # the drawings already started finish; no new ones
        if isinstance(exc, ValueError):     # e.g. --dask local:x
            print(f"cfmmr campaign: {exc}", file=sys.stderr)
            return 2
        raise
    wall = time.perf_counter() - t0
    failed = [r for r in results if r["status"] != "ok"]
    (out / "campaign.json").write_text(json.dumps({
        "what": args.what, "trials": len(results), "failed": len(failed), "wall_time": wall,
        "workers": args.workers, "dask": args.dask, "record": args.record,
        "record_every": args.record_every,
        "results": [{k: r[k] for k in ("key", "group", "seed", "status", "message")} for r in results],
    }, indent=2))
    if args.what == "table1":
        rows = table1.aggregate(results)
        table1.write_csv(rows, out / "table1.csv")
        table1.write_markdown(rows, out / "table1.md")
        figures.close(results)
        print(f"wrote {out / 'table1.md'} and {out / 'table1.csv'}")
    else:
        print(sweep_table(out))
    for r in failed:
        print(f"  failed {r['key']} (seed {r['seed']}): {r['message']}", file=sys.stderr)
    print(verdict_line(len(results), len(failed), len(ran), wall, out))
    return 1 if results and len(failed) == len(results) else 0


def verdict_line(trials: int, failed: int, ran: int, wall: float, out: Path) -> str:
    """The campaign's last line, in the form of `cfmmr run`'s: how many trials, how
    many failed, how many ran now (a resumed campaign) and where the results are."""
    from .cmd_run import verdict_line as line

    word = "ok" if not failed else f"trials failed ({failed} of {trials})"
    if ran == 0:
        return line("campaign", word, out, f"{trials} trials already done, 0 run")
    done_before = f", {trials - ran} already done" if ran < trials else ""
    return line("campaign", word, out, f"{trials} trials, {failed} failed, {ran} run{done_before}, "
                                       f"{wall:.1f} s wall")


def _check_recording(trial, recording, fmu_dir: Path | None) -> None:
    """A --record choice that names no variable is an input error (exit 2), not
    a failure of every trial."""
    from .scenario import load_scenario
    from .problems import ScenarioError

    try:
        scenario = load_scenario(trial.scenario, overrides=trial.overrides, stop_time=trial.stop_time,
                                 fmu_dir=fmu_dir)
    except ScenarioError:
        return   # the trials report it, each with its own overrides
    recording.apply(scenario)


def sweep_table(out: Path) -> str:
    """Aggregate the campaign's trials.csv (no time series read), write
    sweep.csv and return the console table."""
    from .campaign_table import format_sweep, read_trials, sweep_rows, write_sweep_csv

    rows, units = read_trials(out)
    agg = sweep_rows(rows)
    write_sweep_csv(agg, units, out / "sweep.csv")
    return format_sweep(agg, units)


def _ensure_fmus(trials: Sequence = ()) -> Path | None:
    """Build the four project FMUs, and the other project FMUs the trials name (the
    N-axle ones of a sweep over axles), before the first trial: trials never build."""
    try:
        from ..fmus.cmd_build import ensure_built
    except ImportError:
        return None
    paths = ensure_built()
    fmu_dir = Path(next(iter(paths.values()))).parent if paths else None
    if fmu_dir is not None:
        more = sorted(_project_fmus_of(trials, fmu_dir) - set(paths))
        if more:
            ensure_built(fmu_dir, more)
    return fmu_dir


def _project_fmus_of(trials: Sequence, fmu_dir: Path) -> set[str]:
    """The project FMUs (by name) the trials' scenarios use; a scenario that does not
    resolve is skipped here (its trials report why)."""
    from .scenario import ScenarioError, load_scenario
    from .scenario.project import is_project_fmu

    names: set[str] = set()
    for scenario, overrides in dict.fromkeys((t.scenario, tuple(t.overrides)) for t in trials):
        try:
            sc = load_scenario(scenario, overrides=overrides, fmu_dir=fmu_dir, validate=False)
        except (ScenarioError, OSError):
            continue
        names |= {spec.fmu.stem for spec in sc.instances.values()
                  if spec.fmu.parent == fmu_dir and is_project_fmu(spec.fmu.stem)}
    return names


def _parse_tests(text: str | None) -> tuple[int, ...]:
    from .table1 import TESTS

    if not text:
        return tuple(TESTS)
    try:
        tests = tuple(int(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise ValueError(f"--tests must be comma-separated numbers, got {text!r}") from None
    bad = [t for t in tests if t not in TESTS]
    if bad:
        raise ValueError(f"--tests: no test {bad[0]} in Table I (1-7)")
    return tests


def _sweep_trials(args):
    from .campaign import Trial
    from .scenario.merge import SETTABLE_TOP

    axes = []
    for item in args.sweep:
        name, sep, values = item.partition("=")
        if not sep or ("." not in name and name.strip() not in SETTABLE_TOP) or not values:
            raise ValueError(f"--sweep must be INST.VAR=V1,V2,... or a top-level key "
                             f"({', '.join(SETTABLE_TOP)})=V1,V2,..., got {item!r}")
        axes.append([f"{name.strip()}={v.strip()}" for v in values.split(",") if v.strip()])
    points = list(itertools.product(*axes)) if axes else [()]
    trials = []
    for p, point in enumerate(points):
        group = ",".join(point) or "base"
        for k in range(args.trials):
            trials.append(Trial(key=f"p{p + 1}-trial{k + 1}", scenario=args.what,
                                overrides=tuple(args.overrides) + tuple(point),
                                seed=args.first_seed + k, group=group, stop_time=args.stop_time))
    return trials

