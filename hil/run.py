"""``cfmmr hil``: a scenario's controller FMUs in real time, with the plant
instance replaced by the CAN gateway (docs/hil-can.md 1, 8.2).

The loop thread does, per cycle k: wait for W_k = W_0 + k h (hybrid sleep/spin
on CLOCK_MONOTONIC) -> ``gateway.poll()`` (drain RX, health) -> ``master.step()``
(FMUs; the gateway slave's do_step runs the safety chain and TX) -> record
into preallocated arrays -> pacing metrics. Lateness beyond ``lag_fault_s`` or
more than ``max_consecutive_overruns`` overruns in a row is a class A fault.
After a fault the loop keeps cycling the gateway alone until the safe stop has
finished, then stops. Nothing on the loop thread writes files; run.json,
timeseries.parquet (and summary.json when the emulated plant's ground truth is
available) are written afterwards.

``emulate=True`` puts emulated drives (their profile's face) and the
scenario's own plant (``plant.CfmmrPlant`` with the replaced instance's
parameters) on a ``virtual`` bus; ``lockstep=True`` runs that on a manual clock
(deterministic, faster than real time).
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import math
import os
import platform
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .buslog import BusLogger
from .busload import check_rates
from .config import GatewayConfig, GatewayConfigError, check_ports
from .interrupts import StopRequest
from .progress import HilProgress
from .safety import FaultClass, Mode, StartupError


@dataclass
class HilResult:
    status: str              # "ok" | "failed" | "refused" | "interrupted"
    out_dir: Path
    message: str | None
    faults: list[str]
    metrics: dict
    final: dict              # last recorded values (emulation: ground truth too)
    wall_time: float
    summary: dict | None = None      # summary.json (orchestrator.metrics), when the pose is known
    signum: int | None = None        # the signal that interrupted the run


def _plant_parameters(scenario: Any, name: str) -> dict:
    params = dict(scenario.instances[name].parameters)
    return {k: v for k, v in params.items() if "." not in k}


def run_hil(scenario: Any, cfg: GatewayConfig, *, out_dir: Path, emulate: bool = False, lockstep: bool = False,
            plant_core: Any = None, log_can: Path | None = None, quiet: bool = True,
            on_cycle: Callable[[Any, int], None] | None = None, stop: StopRequest | None = None,
            progress: HilProgress | None = None) -> HilResult:
    """Set up (gateway or emulated rig, CAN log, gateway slave, master), arm, run, and
    write the results folder. Every setup stage is a context manager on one
    ExitStack, so a failure at any stage releases what the earlier ones opened
    (buses, the rig's and the logger's threads, FMU instances); the gateway's
    shutdown (disarm) runs first. ``stop`` (set by a signal handler) ends the run at
    the next cycle with the configured safe stop: status "interrupted"."""
    from ..orchestrator.master import Master
    from ..orchestrator.recorder import Recorder
    from ..orchestrator.runfolder import build_run_info, finish_folder
    from ..orchestrator.engine_common import integer_columns, recorded_columns
    from ..orchestrator.slave import SlaveError

    from .gateway import Gateway
    from .loop import CycleRunner
    from .rt import LoopMetrics, Pacer, apply_rt_settings, effective_rt, restore_rt  # noqa: F401
    from .slave import GatewaySlave

    if abs(scenario.step_size - cfg.period_s) > 1e-12:
        raise ValueError(f"gateway period_s = {cfg.period_s} s differs from the scenario step size {scenario.step_size} s")
    if lockstep and not emulate:
        raise ValueError("lockstep needs emulated drives (emulate=True)")
    bindings = check_ports(cfg, scenario)
    rates = check_rates(cfg)          # before any bus is opened (docs/hardware.md "Bus load and rates")
    if rates.errors:
        raise GatewayConfigError(rates.problems)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stop = stop or StopRequest()
    harness = None
    truth = None
    with contextlib.ExitStack() as stack:
        rig = None
        in_process = emulate and (lockstep or plant_core is not None)   # a plant object cannot cross processes
        if emulate:
            ports = {b.axis: (b.torque_input, b.position_output) for b in bindings}
            strain = None
            if cfg.strain == "signals" and cfg.signals:
                from .config import resolve_dbc_path
                strain = str(resolve_dbc_path(cfg, cfg.signals[0].file))
        if in_process:
            from .emulator.harness import Harness
            from .emulator.plant import CfmmrPlantAdapter
            plant = CfmmrPlantAdapter(plant_core, ports=ports, **({} if plant_core is not None else
                                                                   _plant_parameters(scenario, cfg.replaces)))
            harness = stack.enter_context(Harness(cfg, plant, lockstep=lockstep, plant_dt=scenario.step_size,
                                                  strain_board=strain))
            harness.rig.plant_running = False      # the robot stands still while the drives arm
            gateway = harness.gateway
            truth = lambda: plant.extra  # noqa: E731 - emulation-only ground truth
            start_values = {k: float(v) for k, v in plant.extra.items() if isinstance(v, (int, float))}
        elif emulate:
            # The rig in its own process behind an SLCAN adapter on a Unix-domain socket: this process runs the loop only.
            from dataclasses import replace
            from .config import BusConfig
            from .emulator.rig_process import RigProcess
            rig = stack.enter_context(RigProcess(cfg, plant_parameters=_plant_parameters(scenario, cfg.replaces),
                                                 ports=ports, plant_dt=scenario.step_size, strain_board=strain,
                                                 log_can=log_can,
                                                 sched_fifo_priority=max(0, cfg.realtime.sched_fifo_priority - 1)))
            (bname, _), = cfg.buses.items()
            gateway = stack.enter_context(Gateway(replace(cfg, buses={bname: BusConfig(
                bname, {"interface": "slcan", "channel": rig.url})})))
            shared = rig.truth
            truth = shared.snapshot   # emulation-only ground truth: one read of the rig's shared array per call
            start_values = {k: shared[k] for k in shared}
        else:
            gateway = stack.enter_context(Gateway(cfg))
            start_values = {}
        if log_can is not None and rig is None:
            stack.enter_context(BusLogger(cfg, log_can))
        slave = GatewaySlave(gateway, scenario, bindings, ground_truth=truth, start_values=start_values)
        master = stack.enter_context(Master(scenario, slaves={cfg.replaces: slave}))
        stack.callback(gateway.shutdown)     # last in, first out: disarm before anything closes
        cols, notes = recorded_columns(scenario, master.has_variable)
        dropped = [c for c in cols if not master.has_variable(c)]
        cols = [c for c in cols if master.has_variable(c)]
        cols += [f"{cfg.replaces}.{v}" for v in slave.variables
                 if (v.endswith((".tau_applied", ".saturated", ".valid", ".age")) or v == "gw_mode")
                 and f"{cfg.replaces}.{v}" not in cols]
        if dropped:
            notes.append(f"not available through the gateway (not recorded): {', '.join(dropped)}")
        master.set_recording(cols)
        ints = integer_columns(master.slaves, cols)
        rec = Recorder(cols, master.bus, [master.index[c] for c in cols], master.n_ticks, master.time_of,
                       integer_columns=ints)
        metrics = LoopMetrics()
        rt = cfg.realtime
        clock = gateway.clock
        pacer = Pacer(cfg.period_s, clock, metrics, rt.max_catch_up)
        h = cfg.period_s
        advance = (lambda: harness.rig.advance(h)) if (harness is not None and lockstep) else (lambda: None)
        status, message = "ok", None
        started = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        wall0 = time.perf_counter()
        settings = None
        effective = None
        if harness is not None and not lockstep:
            harness.rig.start()
        n = master.n_ticks
        try:
            master.initialize()
            rec.record(0)
            # Start-up (verification + arming) on the same loop, before the FMUs' time starts.
            try:
                if harness is not None:
                    with harness.rig.serving():
                        gateway.configure()
                else:
                    gateway.configure()
                # Before arming: the GC pass and the scheduler change take tens of ms, a gap
                # without setpoints between the armed drives and the run trips their watchdogs.
                settings = apply_rt_settings(rt.sched_fifo_priority, tuple(rt.cpu_affinity), rt.gc)
                effective = effective_rt()      # what took effect (run.json "realtime"."effective")
                gateway.activate()
                pacer.start()
                for _ in range(round(rt.startup_timeout_s / h) + 1):
                    wake = pacer.wait()
                    gateway.poll()
                    gateway.write()
                    pacer.end_cycle(wake)
                    if stop.signum is not None:
                        break
                    if gateway.mode in (Mode.ACTIVE, Mode.FAULTED):
                        advance()
                        break
                    advance()
                if stop.signum is not None:
                    raise _Stop()
                if gateway.mode != Mode.ACTIVE:
                    raise StartupError(gateway.startup_error or f"not ACTIVE within {rt.startup_timeout_s} s "
                                       f"(mode {gateway.mode.name})")
            except StartupError as exc:
                status, message = "refused", f"activate() refused, every axis disarmed: {exc}"
                raise _Stop() from None
            metrics.__init__()      # the report covers the run, not the start-up
            if harness is not None:
                harness.rig.plant_running = True
            if rig is not None:
                rig.set_plant_running(True)
            if progress is not None:
                progress.start(f"cfmmr hil: drives armed, running {n} cycles of {h * 1e3:g} ms"
                               f"{' (lockstep)' if lockstep else ''}")
            fmu_ok = [True]

            def fmu_step() -> bool:
                if not fmu_ok[0] or master.tick >= n:
                    return False
                before = gateway.cycle_index
                try:
                    master.step()
                    rec.record(master.tick)
                except SlaveError as exc:
                    fmu_ok[0] = False
                    gateway._fault(FaultClass.A, None, f"FMU error: {exc}")
                return gateway.cycle_index != before

            def fields() -> dict[str, str]:
                return {"cycle": f"{master.tick}/{n}",
                        "lateness p99": f"{metrics.lateness.percentile(99) * 1e3:.3f} ms", "mode": gateway.mode.name}

            runner = CycleRunner(gateway, fmu_step, advance, metrics)
            runner.start()
            sft = cfg.safety
            stop_after = math.inf
            k = 0
            while (k < n and gateway.mode == Mode.ACTIVE) or (gateway.mode == Mode.SAFE_STOP and k < stop_after):
                if stop.signum is not None and gateway.stop_cause is None:
                    gateway.interrupt(f"interrupted by {stop.name} at t = {master.time:.3f} s")
                runner.cycle()
                if on_cycle is not None:
                    on_cycle(gateway, k)
                k += 1
                if progress is not None:
                    progress.update(master.tick, fields)
                if gateway.mode == Mode.SAFE_STOP and stop_after == math.inf:
                    stop_after = k + round((sft.safe_stop_timeout_s + 2 * h) / h)
            if gateway.faults:
                status = "failed"
                message = "; ".join(str(f) for f in gateway.faults)
        except _Stop:
            pass
        except KeyboardInterrupt:
            status, message = "interrupted", "interrupted (Ctrl-C twice): aborted, drives disarmed"
        finally:
            if progress is not None:
                progress.close()
            if settings is not None:
                restore_rt(settings)
            wall = time.perf_counter() - wall0
            final_truth = dict(truth()) if truth is not None else {}
        if stop.signum is not None and status != "interrupted":
            status = "interrupted"
            cause = gateway.stop_cause or f"interrupted by {stop.name} during start-up (t = {master.time:.3f} s)"
            done = "safe stop done, drives disarmed" if gateway.stop_cause else "drives disarmed"
            message = (f"{cause}: {done}"
                       + (f"; faults: {'; '.join(str(f) for f in gateway.faults)}" if gateway.faults else ""))
    # (the ExitStack has disarmed, closed the buses and stopped the threads, terminated the FMUs)
    # run.json: the one schema of every engine (orchestrator.runfolder, docs/run-folder.md)
    info = build_run_info(
        scenario, engine="hil", status=status, message=message, started=started, algorithm=master.algorithm,
        order=master.order, start_time=master.start_time, stop_time=master.stop_time,
        step_size=master.step_size, end_time=float(rec.time[rec.rows - 1]) if rec.rows else None,
        ticks=master.tick, rows=rec.rows, wall_time=wall,
        instance_time=master.instance_seconds(), instance_steps=master.instance_steps(),
        interrupted_by=(signal.Signals(stop.signum).name if stop.signum is not None else "SIGINT")
        if status == "interrupted" else None, replaced=[cfg.replaces],
        notes=notes + ["strain outputs held at their start values" if cfg.strain == "hold"
                       else "strain from [[signal]]"],
        extra={"gateway_config": cfg.source, "emulated": emulate, "lockstep": lockstep,
               "gateway": {**gateway.status(), "rate_check": rates.to_dict()}, "loop": {**metrics.to_dict(), "master_loop": master.loop_used},
               "realtime": {"sched_fifo": getattr(settings, "sched_fifo", None),
                            "affinity": getattr(settings, "affinity", None),
                            "gc": getattr(settings, "gc", None), "mlockall": getattr(settings, "mlockall", None),
                            "clock": "manual (lockstep)" if lockstep else "CLOCK_MONOTONIC (perf_counter)",
                            "spin_us": rt.spin_us, "effective": effective},
               "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                           "python": platform.python_version(), "loadavg": os.getloadavg()}})
    columns = rec.columns_dict() if rec.rows else {"time": []}
    summary = finish_folder(scenario, out_dir, columns, ints, info, quiet)
    final = {c: float(columns[c][-1]) for c in columns if len(columns[c])} if rec.rows else {}
    final.update({f"truth.{k}": float(v) for k, v in final_truth.items() if isinstance(v, (int, float))})
    return HilResult(status, out_dir, message, [str(f) for f in gateway.faults], metrics.to_dict(), final, wall,
                     summary, stop.signum)


class _Stop(Exception):
    pass
