"""Run a scenario (TOML, builtin:<name> or an SSP package) and write its results
folder (timeseries.parquet, run.json, summary.json; see docs/run-folder.md).

The last line is the run's one verdict, in the form `cfmmr hil` and `cfmmr
campaign` use too: "run ok: FOLDER (...)", "run trial failed (reason): ..."
(the run completed at the scenario's own stop time but the Table I trial
criterion is not met; a run shortened by --stop-time says the criterion was not
judged), "run failed: ..." or "cfmmr run: interrupted by SIGINT ...".

Exit codes:
  0    the run completed (at its stop time, or where an FMU ended the simulation),
       whether or not the trial criterion of its metrics is met
  1    the run failed (partial results are kept)
  2    invalid input (every problem is listed)
  130  interrupted by SIGINT (Ctrl-C), 143 by SIGTERM: the run stops at the next
       step boundary and keeps its results; a second Ctrl-C aborts at once"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", nargs="?", default="builtin:default",
                        help="scenario TOML file, builtin:<name>, or an SSP (.ssp, .ssd, or a folder "
                             "holding SystemStructure.ssd) (default: builtin:default)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="results folder (default: runs/<scenario>-<timestamp>/)")
    parser.add_argument("--replace", action="store_true",
                        help="--out names a folder holding an earlier run: delete that run's files first "
                             "(without it such a folder is refused)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="INST.VAR=VALUE",
                        help="override a parameter or a top-level value, e.g. --set K.k1=0.25 (repeatable)")
    parser.add_argument("--stop-time", type=float, default=None, metavar="T", help="override the stop time [s]")
    parser.add_argument("--engine", choices=("ours", "libcosim"), default="ours",
                        help="co-simulation engine (default: ours)")
    parser.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), default=None,
                        help="override the scenario's master algorithm")
    parser.add_argument("--record-every", type=int, default=1, metavar="N",
                        help="record one row every N base steps (default: 1)")
    parser.add_argument("--fmu-dir", type=Path, default=None,
                        help="folder of the project FMUs (default: $CFMMR_FMU_DIR, else the per-user FMU cache, fmus/cache.py)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no warnings")


def _load(args: argparse.Namespace):
    from .ssp import is_ssp, read_ssp

    if is_ssp(args.scenario):
        scenario = read_ssp(args.scenario, overrides=args.overrides, stop_time=args.stop_time)
        # the package's own stop time (its DefaultExperiment), where the trial criterion applies
        scenario.own_stop_time = (read_ssp(args.scenario, overrides=args.overrides).stop_time
                                  if args.stop_time is not None else scenario.stop_time)
        return scenario
    from .scenario import build_project_fmus, load_scenario

    return load_scenario(args.scenario, overrides=args.overrides, stop_time=args.stop_time, fmu_dir=args.fmu_dir,
                         build=build_project_fmus)


def summary_line(summary: dict) -> str:
    """The Table I numbers of summary.json, each with its unit (SI, as in the file)."""
    import math

    from .metrics import SUMMARY_UNITS

    parts = []
    for k in ("E", "e_phi", "E_k", "E_d", "E_s", "Delta"):
        v = summary.get(k)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            unit = SUMMARY_UNITS[k]
            text = f"{k} = {v:.4f} {unit}"
            if unit == "rad" and math.isfinite(v):
                text += f" ({math.degrees(v):.2f} deg)"
            parts.append(text)
    return "summary: " + ", ".join(parts) if parts else ""


def verdict(status: str, summary: dict | None, own_stop_time: float | None = None) -> str:
    """One verdict for the run: its status, and for CFMMR metrics the Table I trial
    criterion, judged only at the scenario's own stop time `own_stop_time` (a run
    shortened by --stop-time is not a failed trial; None: judged wherever it ended)."""
    if status != "ok" or not summary or "success" not in summary:
        return status
    t_f = summary.get("t_final")
    if own_stop_time is not None and isinstance(t_f, (int, float)) and abs(t_f - own_stop_time) > 1e-9 * max(
            1.0, abs(own_stop_time)):
        return (f"ok (trial criterion not judged: it applies at the scenario's stop time "
                f"{own_stop_time:g} s, this run ended at {t_f:g} s)")
    return "ok" if summary["success"] else f"trial failed ({summary.get('failure')})"


def verdict_line(command: str, verdict_text: str, out_dir: object, detail: str) -> str:
    """`cfmmr run`, `hil` and `campaign` end with this one line: "COMMAND VERDICT: FOLDER (DETAIL)"."""
    return f"{command} {verdict_text}: {out_dir} ({detail})"


def _signal_exit(name: str | None) -> int:
    from .interrupt import exit_code

    return exit_code(name or "SIGINT")


def main(args: argparse.Namespace) -> int:
    from .master import MasterError
    from .problems import ScenarioError
    from .slave import SlaveError

    if args.engine == "libcosim":
        from ..extras import require

        require("libcosim", "cfmmr run --engine libcosim")   # exit 2 (orchestrator/cli.py)
    try:
        scenario = _load(args)
    except ScenarioError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        print(f"cfmmr run: {args.scenario}: invalid scenario ({len(exc.errors)} error(s))", file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:
        print(f"cfmmr run: {args.scenario}: {exc}", file=sys.stderr)
        return 2
    except ImportError as exc:   # e.g. the plant's checks need pybullet in this Python
        print(f"cfmmr run: {args.scenario}: {exc} (install it into this Python: {sys.executable})",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cfmmr run: interrupted by SIGINT before the run started", file=sys.stderr)
        return _signal_exit("SIGINT")
    if args.out is not None:
        from .runfolder import claim_run_folder

        try:
            claim_run_folder(args.out, args.replace)
        except (OSError, ValueError) as exc:
            print(f"cfmmr run: {exc}", file=sys.stderr)
            return 2
    if not args.quiet:
        for w in getattr(scenario, "warnings", []):
            print(w, file=sys.stderr)
    from .runner import run

    try:
        result = run(scenario, out_dir=args.out, quiet=args.quiet, algorithm=args.algorithm,
                     engine=args.engine, record_every=args.record_every)
    except (MasterError, ValueError, OSError, SlaveError) as exc:
        # invalid input: bad FMU (no binary, invalid modelDescription), loop, step...
        print(f"cfmmr run: {args.scenario}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cfmmr run: interrupted by SIGINT before the first step", file=sys.stderr)
        return _signal_exit("SIGINT")
    except Exception as exc:  # never a traceback for the user; CFMMR_DEBUG=1 shows it
        if os.environ.get("CFMMR_DEBUG"):
            raise
        from .engines.libcosim import LibcosimError

        if isinstance(exc, LibcosimError):
            print(f"cfmmr run: {args.scenario}: libcosim: {exc}", file=sys.stderr)
            return 1
        print(f"cfmmr run: internal error: {type(exc).__name__}: {exc} (set CFMMR_DEBUG=1 for the traceback)",
              file=sys.stderr)
        return 1
    if result.status == "interrupted":
        # one line, blaming no FMU
        print(f"cfmmr run: {result.message}; results so far in {result.out_dir}", file=sys.stderr)
        return _signal_exit(result.interrupted_by)
    if result.status == "ok":
        if result.summary:
            line = summary_line(result.summary)
            if line:
                print(line)
        span = f"{scenario.stop_time - scenario.start_time:g} s simulated"
        if result.terminated_by:
            tb = result.terminated_by
            span = (f"{tb['instance']} ended the simulation at t = {tb['time']:.9g} s (fmi2Terminated); "
                    f"{(tb['time'] or scenario.start_time) - scenario.start_time:g} s simulated")
        print(verdict_line("run", verdict(result.status, result.summary, getattr(scenario, "own_stop_time", None)),
                           result.out_dir, f"{span} in {result.wall_time:.2f} s"))
        return 0
    print(f"run {result.status}: {result.message}", file=sys.stderr)
    print(f"partial results in {result.out_dir}", file=sys.stderr)
    return 1

