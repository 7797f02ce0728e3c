"""Run a scenario's controller FMUs in real time against CAN motor controllers:
the scenario's plant instance is replaced by the gateway (docs/hardware.md).

Examples:
  cfmmr hil builtin:default --gateway rig.toml                 # real drives
  cfmmr hil builtin:default --gateway builtin:hil/odrive_virtual --emulate
  cfmmr hil builtin:default --gateway builtin:hil/cia402_virtual --emulate --lockstep --stop-time 10
  cfmmr hil builtin:default --gateway builtin:hil/odrive_virtual_500hz --set step_size=0.002 --emulate

Gateway files: a path, or builtin:hil/<name> for the packaged examples
(odrive_virtual, cia402_virtual; odrive_virtual_500hz and _1khz with feedback at
the loop rate; odrive_virtual_3axles, six axes for builtin:naxle/posture --set
axles=3). Before every run (and with --check) the bus load of each bus is
printed, and a run whose traffic does not fit the bus, or whose feedback is
slower than the loop, is refused (exit 2). What the kernel will grant the
[realtime] table (SCHED_FIFO, the memory lock, the CPUs) is printed too, with a
warning for what it will refuse. --emulate in real time runs the
emulated rig in a process of its own; --lockstep keeps it in this one.
Progress: a live line on a terminal, a plain line per 10 % otherwise. Ctrl-C or SIGTERM: safe stop, drives disarmed, results
kept (status "interrupted"); a second Ctrl-C aborts at once.
A software stop is not an emergency stop: wire a hardware E-stop to the drives' STO.
Exit codes: 0 ok, 1 run failed or faulted, 2 invalid input or start-up refused,
130 interrupted by SIGINT, 143 by SIGTERM.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter   # the examples keep their lines
    parser.add_argument("scenario", help="scenario TOML or builtin:<name>")
    parser.add_argument("--gateway", required=True, metavar="GW.toml",
                        help="gateway configuration (TOML file, or builtin:hil/<name> for a packaged example)")
    parser.add_argument("--out", type=Path, default=None, help="results folder (default runs/<name>-hil-<stamp>)")
    parser.add_argument("--replace", action="store_true",
                        help="--out holds an earlier run: delete its files first (else refused)")
    parser.add_argument("--set", action="append", default=[], metavar="INST.VAR=VALUE", help="scenario override")
    parser.add_argument("--stop-time", type=float, default=None, help="override the scenario stop time [s]")
    parser.add_argument("--fmu-dir", type=Path, default=None, help="where the FMUs are (built on first use)")
    parser.add_argument("--emulate", action="store_true",
                        help="emulated drives + the scenario's plant on the configured virtual bus (no hardware)")
    parser.add_argument("--lockstep", action="store_true", help="with --emulate: manual clock, faster than real time")
    parser.add_argument("--log-can", type=Path, default=None, metavar="FILE.blf|.asc",
                        help="record every CAN frame (python-can Logger, from a second bus handle)")
    parser.add_argument("--check", action="store_true",
                        help="validate the gateway file against the scenario, print the bus load, the rate "
                             "checks and what the kernel will grant [realtime] (made before every run too), and exit")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")


def main(args: argparse.Namespace) -> int:
    from .interrupts import stop_on_signals

    with stop_on_signals() as stop:
        try:
            return _main(args, stop)
        except KeyboardInterrupt:       # before the loop, or a second signal: already disarmed
            print(f"cfmmr hil: interrupted by {stop.name or 'SIGINT'}", file=sys.stderr)
            return stop.exit_code or 130


def _main(args: argparse.Namespace, stop) -> int:
    from .busload import check_rates, describe
    from .config import GatewayConfigError, check_ports, load_gateway_config
    from .machine_check import check_machine
    from ..orchestrator.scenario import build_project_fmus, load_scenario
    from ..orchestrator.problems import ScenarioError

    try:
        cfg = load_gateway_config(args.gateway)  # a path or builtin:hil/odrive_virtual
        scenario = load_scenario(args.scenario, overrides=args.set, stop_time=args.stop_time, fmu_dir=args.fmu_dir,
                                 build=build_project_fmus)
        check_ports(cfg, scenario)
    except (GatewayConfigError, ScenarioError, FileNotFoundError) as exc:
        print(f"cfmmr hil: {exc}", file=sys.stderr)
        return 2
    if stop.signum is not None:
        print(f"cfmmr hil: interrupted by {stop.name} before the run; nothing was armed", file=sys.stderr)
        return stop.exit_code
    rates = check_rates(cfg)      # bus load, feedback periods, watchdogs: printed every time
    machine_lines, machine_warnings = check_machine(cfg)   # what the kernel will grant [realtime]
    report = "\n".join([describe(rates), *machine_lines, *map(str, machine_warnings)])
    if rates.errors:
        print(report, file=sys.stdout if args.check else sys.stderr)
        print(f"cfmmr hil: refused: {len(rates.errors)} rate error(s) in {cfg.source}", file=sys.stderr)
        return 2
    if args.check:
        n_warn = len(rates.warnings) + len(machine_warnings)
        warned = f", {n_warn} warning(s)" if n_warn else ""
        print(f"{args.gateway}: ok ({len(cfg.axes)} axes, replaces {cfg.replaces!r}{warned})")
        print(report)
        return 0
    print(report, file=sys.stderr)
    if args.lockstep and not args.emulate:
        print("cfmmr hil: --lockstep needs --emulate", file=sys.stderr)
        return 2
    from .progress import HilProgress
    from .run import run_hil
    from ..orchestrator.cmd_run import summary_line, verdict, verdict_line
    from ..orchestrator.engine_common import default_out_dir

    out = args.out or default_out_dir(f"{scenario.name}-hil")
    from ..orchestrator.runfolder import claim_run_folder

    try:
        claim_run_folder(out, args.replace)   # never beside another run's files
    except (OSError, ValueError) as exc:
        print(f"cfmmr hil: {exc}", file=sys.stderr)
        return 2
    total = round((scenario.stop_time - scenario.start_time) / scenario.step_size)
    progress = None if args.quiet else HilProgress(total, sys.stderr)
    try:
        res = run_hil(scenario, cfg, out_dir=out, emulate=args.emulate, lockstep=args.lockstep, log_can=args.log_can,
                      quiet=args.quiet, stop=stop, progress=progress)
    except (ValueError, GatewayConfigError) as exc:
        print(f"cfmmr hil: {exc}", file=sys.stderr)
        return 2
    if res.status == "interrupted":
        # one line: what happened, where the results are
        print(f"cfmmr hil: {res.message}; results in {res.out_dir}", file=sys.stderr)
        return stop.exit_code or 130
    loop = res.metrics
    late = loop["wake_lateness_s"]
    print(f"hil loop: {loop['cycles']} cycles, lateness p99 {late['p99'] * 1e3:.3f} ms, "
          f"max {late['max'] * 1e3:.3f} ms, overruns {loop['overruns']}")
    if res.summary:
        print(summary_line(res.summary))   # the same Table I numbers as `cfmmr run`
    elif res.status == "ok":
        print("summary: not available (the robot's pose is not observed without --emulate)")
    if res.message:
        print(f"cfmmr hil: {res.message}", file=sys.stderr)
    # the one verdict line, in the form of `cfmmr run`
    span = f"{loop['cycles']} cycles, {loop['cycles'] * scenario.step_size:g} s simulated"
    print(verdict_line("hil", verdict(res.status, res.summary, getattr(scenario, "own_stop_time", None)),
                       res.out_dir, span))
    return {"ok": 0, "refused": 2}.get(res.status, 1)
