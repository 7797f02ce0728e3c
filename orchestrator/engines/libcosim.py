"""Run a scenario on libcosim (libcosimpy 0.0.6) and write the same results folder.

How: the scenario is exported as an SSP package directory (orchestrator.ssp,
FMUs symlinked) with the ``osp:FixedStepAlgorithm`` base step and
``osp:StepSizeHint`` decimations, and loaded with
``CosimExecution.from_ssp_file``; libcosim applies the ``.ssv`` parameter
sets itself. Times are integer nanoseconds: the base step must be a whole
number of ns.

What libcosim computes: its fixed-step algorithm is Jacobi (every simulator
steps on the values of the previous communication point, in a worker thread
pool) with per-simulator decimation, i.e. our master's ``jacobi`` mode. It
passes each doStep t = ns / 1e9 and h = t_next - t, exactly like our master,
so trajectories agree with ours in Jacobi mode bit for bit (checked on the
test FMUs and on the paper's test 1, 60 s), and with our Gauss-Seidel within
the coupling difference.

Observation: Real and Integer variables are recorded by a buffered
time-series observer (which also holds the values at t0 after
initialization); Boolean variables, which libcosim's time-series observer does
not support, are read after every step with a last-value observer; their t0
value is not observable (libcosim initializes inside its first step) and is
written as nan. libcosim does not shorten a decimated simulator's last step,
so the stop time should be a multiple of every instance's step.

A failed step (fmi2Discard/Error/Fatal) ends the run with libcosim's error
message; non-finite recorded outputs are reported like our master does (the
first one in time), and the rows after them are dropped.

End of simulation by an FMU: libcosim (0.10, through libcosimpy 0.0.6) maps
fmi2Discard to "Step not complete" without asking fmi2Terminated, and its C
API gives no access to the FMU instance to ask afterwards. So on this engine
an FMU that ends the simulation (Reference-FMUs' Stair) stays a failure at
the start of the step it refused, and the sample at fmi2LastSuccessfulTime is
lost; run.json says so in its notes (tests/orchestrator/test_master_thirdparty.py::
test_stair_on_libcosim_is_a_failure_with_a_note). Our engine ends such a run normally.

SIGINT / SIGTERM stop the run at the end of the chunk of steps in progress
(one step when Booleans are recorded, else at most 1 % of the run), like our
master (orchestrator.interrupt).
"""
from __future__ import annotations

import ctypes
import datetime as _dt
import shutil
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..engine_common import RunProgress, RunResult, default_out_dir, recorded_columns
from ..interrupt import StopOnSignal
from ..model_description import load_model_description
from ..model_view import ModelView, Variable, view_of
from ..recorder import write_json
from ..runfolder import build_run_info, finish_folder
from . import libcosim_c

if TYPE_CHECKING:
    from ..scenario import Scenario


class LibcosimError(RuntimeError):
    pass


#: what libcosim cannot do (see the module docstring)
TERMINATED_NOTE = ("libcosim reports a step an FMU did not complete (fmi2Discard) as \"Step not complete\" "
                   "and does not ask the FMU whether it ended the simulation (fmi2Terminated): an FMU that "
                   "ends the simulation is a failure on this engine, and its last sample is lost; our "
                   "engine (--engine ours) ends such a run normally")


_last_error = libcosim_c.last_error


def refuse_fmi3(scenario: "Scenario") -> None:
    """libcosim (libcosimpy 0.0.6, FMI Library) loads FMI 1.0/2.0 only; handing it an
    FMI 3.0 FMU crashes the process, so refuse first
    (tests/orchestrator/test_fmi3_invalid.py::test_libcosim_engine_refuses_fmi3).
    An FMU that cannot be read is reported later, with the others' problems."""
    fmi3 = []
    for name, spec in scenario.instances.items():
        path = Path(spec.fmu)
        try:
            md = load_model_description(path) if path.is_file() else None
        except Exception:   # unreadable: reported when the FMUs are read below
            md = None
        if md is not None and view_of(md).is_fmi3:
            fmi3.append(f"{name} ({path.name})")
    if fmi3:
        raise ValueError(f"the libcosim engine cannot load FMI 3.0 FMUs: {', '.join(fmi3)}; "
                         "run this scenario with --engine ours")


def run_libcosim(scenario: "Scenario", *, out_dir: Path | None = None, quiet: bool = False,
                 algorithm: str | None = None, record_every: int = 1) -> RunResult:
    """Run `scenario` on libcosim; see the module docstring."""
    from ...extras import require

    require("libcosim", "the libcosim engine")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    from ..master_rules import MasterError, step_fraction, tick_count
    from ..ssp import build_package, ns_duration

    refuse_fmi3(scenario)
    notes: list[str] = []
    if algorithm == "gauss-seidel":
        raise ValueError("libcosim's fixed-step algorithm is Jacobi; use --algorithm jacobi "
                         "(or our engine for Gauss-Seidel)")
    if scenario.algorithm != "jacobi" and algorithm is None:
        notes.append(f"the scenario asks for {scenario.algorithm}; libcosim's fixed-step algorithm is Jacobi")
    h = float(scenario.step_size)
    h_ns = ns_duration(h)
    if h_ns <= 0 or abs(h_ns * 1e-9 - h) > 1e-12 * max(h, 1.0) * 1e3:
        raise ValueError(f"step_size {h!r} s is not a whole number of nanoseconds (libcosim's time unit)")
    n_ticks = tick_count(scenario.start_time, scenario.stop_time, step_fraction(h))
    for name, spec in scenario.instances.items():
        if n_ticks % spec.decimation:
            notes.append(f"{name}: the stop time is not a multiple of its step "
                         f"({spec.decimation} x {h} s); libcosim does not shorten its last step")

    views: dict[str, ModelView] = {}
    cache: dict[Path, ModelView] = {}
    for name, spec in scenario.instances.items():
        p = Path(spec.fmu).resolve()
        if p not in cache:
            try:
                cache[p] = view_of(load_model_description(p))
            except Exception as e:   # missing file, invalid XML, fmpy's ValidationError
                raise MasterError(f"instance {name}: {spec.fmu}: invalid FMU ({type(e).__name__}: {e})") from None
        views[name] = cache[p]

    def var(full: str) -> Variable | None:
        inst, _, v = full.partition(".")
        view = views.get(inst)
        return None if view is None else view.variables.get(v)

    cols, more = recorded_columns(scenario, lambda full: var(full) is not None)
    notes += more
    out_dir = Path(out_dir) if out_dir is not None else default_out_dir(scenario.name)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    pkg = Path(tempfile.mkdtemp(prefix="cfmmr-libcosim-"))
    status, message = "ok", None
    steps_done = 0
    wall = load = 0.0
    t_load = time.perf_counter()
    try:
        build_package(scenario, pkg, link_fmus=True, algorithm="jacobi")
        log_output_level(CosimLogLevel.ERROR)
        try:
            ex = CosimExecution.from_ssp_file(str(pkg))
        except AssertionError:
            raise LibcosimError(f"libcosim could not load the exported SSP: {_last_error()}") from None
        idx = {name: ex.slave_index_from_instance_name(name) for name in scenario.instances}
        missing = [n for n, i in idx.items() if i is None]
        if missing:
            raise LibcosimError(f"libcosim did not create instance(s) {', '.join(missing)}")
        from libcosimpy.CosimObserver import CosimObserver

        ts = CosimObserver.create_time_series(buffer_size=n_ticks + 1)
        lv = CosimObserver.create_last_value()
        ex.add_observer(ts)
        ex.add_observer(lv)
        kinds: list[tuple[str, int, int, str]] = []  # (column, slave, vr, kind)
        integer_columns = []
        for c in cols:
            v = var(c)
            inst = c.partition(".")[0]
            t = "Integer" if v.type == "Enumeration" else v.type
            if t not in ("Real", "Integer", "Boolean"):
                raise MasterError(f"cannot record {c}: {v.type} variables are not supported on libcosim")
            if t != "Real":
                integer_columns.append(c)
            if t == "Real":
                ok = ts.start_time_series(idx[inst], v.value_reference, CosimVariableType.REAL)
            elif t == "Integer":
                ok = ts.start_time_series(idx[inst], v.value_reference, CosimVariableType.INTEGER)
            else:
                ok = True
            if not ok:
                raise LibcosimError(f"libcosim cannot observe {c}: {_last_error()}")
            kinds.append((c, idx[inst], v.value_reference, t))
        bools = [(i, s, vr) for i, (c, s, vr, t) in enumerate(kinds) if t == "Boolean"]
        bool_rows = np.full((n_ticks + 1, len(bools)), np.nan) if bools else None

        # Booleans are read after every step; otherwise steps go in chunks of <= 1 % of the run
        # (a signal stops the run at the end of the chunk in progress)
        chunk = 1 if bools else max(1, min(1000, n_ticks // 100))
        progress = RunProgress(n_ticks, lambda k: scenario.start_time + k * h, float(scenario.stop_time), quiet)
        wall0 = time.perf_counter()
        load = wall0 - t_load
        stop: list[str] = []
        bool_vrs: dict[int, list[tuple[int, int]]] = {}   # slave -> [(bool column j, vr)]
        for j, (_, sl, vr) in enumerate(bools):
            bool_vrs.setdefault(sl, []).append((j, vr))

        def abort(name: str) -> str:
            """The second signal (interrupt.StopOnSignal): libcosim holds the time series in its
            own memory until the run ends, so only run.json, marked incomplete, can be written."""
            now = time.perf_counter()
            info = build_run_info(
                scenario, engine="libcosim", status="interrupted",
                message=f"aborted at once by a second {name} (t = {scenario.start_time + steps_done * h:.9g} s)",
                started=started, algorithm="jacobi", order=list(scenario.instances),
                start_time=scenario.start_time, stop_time=scenario.stop_time, step_size=h, end_time=None,
                ticks=steps_done, rows=0, record_every=record_every, wall_time=load + now - wall0, init_time=load,
                step_time=now - wall0, interrupted_by=name,
                notes=notes + ["timeseries.parquet not written: libcosim keeps the time series in memory until "
                               "the run ends"])
            info["end_reason"] = "aborted"
            write_json(out_dir / "run.json", info)
            return f"run.json in {out_dir} (incomplete; libcosim's rows are lost)"

        try:
            with StopOnSignal(stop.append, on_abort=abort):
                while steps_done < n_ticks and not stop:
                    k = min(chunk, n_ticks - steps_done)
                    if not ex.step(k):
                        status = "failed"
                        err = _last_error()
                        # the steps of this chunk completed before the failure are kept
                        reached = (int(ex.status().current_time) - ns_duration(scenario.start_time)) // h_ns
                        steps_done = max(steps_done, min(int(reached), n_ticks))
                        message = (f"libcosim step from t = {scenario.start_time + steps_done * h:.9g} s "
                                   f"failed: {err}")
                        break
                    steps_done += k
                    for sl, items in bool_vrs.items():
                        vals = lv.last_boolean_values(sl, [vr for _, vr in items])
                        for (j, _), v in zip(items, vals):
                            bool_rows[steps_done, j] = float(v)
                    progress(steps_done)
        except KeyboardInterrupt:   # a signal outside the main thread's handler
            stop.append("SIGINT")
        finally:
            wall = time.perf_counter() - wall0
            progress.close(steps_done)
        interrupted_by = stop[0] if stop and status == "ok" else None
        if interrupted_by:
            status = "interrupted"
            message = f"interrupted by {interrupted_by} at t = {scenario.start_time + steps_done * h:.9g} s"

        # fetch the time series: steps 0 .. steps_done
        n = steps_done + 1
        data = np.full((n, len(cols)), np.nan)
        sampled = np.zeros((n, len(cols)), dtype=bool)
        times = np.arange(n) * h_ns + ns_duration(scenario.start_time)
        get_real = libcosim_c.real_samples()
        get_int = libcosim_c.integer_samples()
        ts_ptr = ctypes.cast(ts.ptr(), ctypes.c_void_p)
        steps_arr = (ctypes.c_int64 * n)()
        times_arr = (ctypes.c_int64 * n)()
        for i, (c, s, vr, t) in enumerate(kinds):
            if t == "Boolean":
                continue
            vals = (ctypes.c_double * n)() if t == "Real" else (ctypes.c_int * n)()
            got = (get_real if t == "Real" else get_int)(ts_ptr, s, vr, 0, n, vals, steps_arr, times_arr)
            if got < 0:
                raise LibcosimError(f"libcosim time series of {c}: {_last_error()}")
            col = np.frombuffer(vals, dtype=np.float64 if t == "Real" else np.intc)[:got].astype(float)
            st = np.frombuffer(steps_arr, dtype=np.int64)[:got]
            keep = st < n
            data[st[keep], i] = col[keep]
            sampled[st[keep], i] = True
        # a decimated simulator is only sampled after its own steps: hold its last value
        for i in range(len(cols)):
            if kinds[i][3] == "Boolean" or sampled[:, i].all():
                continue
            last = np.maximum.accumulate(np.where(sampled[:, i], np.arange(n), -1))
            ok = last >= 0
            data[ok, i] = data[last[ok], i]
        if bools:
            for j, (i, _, _) in enumerate(bools):
                data[:, i] = bool_rows[:n, j]
        # non-finite outputs stop the run like in our master (Booleans at t0 excepted)
        check = [i for i, (c, s, vr, t) in enumerate(kinds) if t != "Boolean" and var(c).causality == "output"]
        if check:
            bad = ~np.isfinite(data[:, check])
            if bad.any():
                row = int(np.flatnonzero(bad.any(axis=1))[0])
                col = cols[check[int(np.flatnonzero(bad[row])[0])]]
                inst, _, v = col.partition(".")
                status = "failed"
                message = (f"instance {inst} at t = {scenario.start_time + row * h:.9g} s: output {v} is "
                           f"{data[row, check[int(np.flatnonzero(bad[row])[0])]]!r} (non-finite)")
                data, times, n = data[:row], times[:row], row
        time_col = times.astype(np.float64) / 1e9  # correctly rounded, like the master's t_k
        # every record_every-th step, and the last point (like our master's runner)
        sel = np.arange(0, len(time_col), record_every)
        if len(time_col) and sel[-1] != len(time_col) - 1 and status != "failed":
            sel = np.append(sel, len(time_col) - 1)
        columns = {"time": time_col[sel]}
        for i, c in enumerate(cols):
            columns[c] = data[sel, i]
    finally:
        shutil.rmtree(pkg, True)
    end_time = float(columns["time"][-1]) if len(columns["time"]) else None
    sim = (end_time - scenario.start_time) if end_time is not None else 0.0
    notes += ["libcosim does not report the time spent per instance"]
    if any(t == "Boolean" for *_, t in kinds):
        notes.append("Boolean values at t0 are not observable on libcosim (written as nan; the metrics "
                     "treat them as unknown)")
    if status == "failed" and "Step not complete" in (message or ""):
        notes.append(TERMINATED_NOTE)
    info = build_run_info(
        scenario, engine="libcosim", status=status, message=message, started=started, algorithm="jacobi",
        order=list(scenario.instances), start_time=scenario.start_time, stop_time=scenario.stop_time,
        step_size=h, end_time=end_time, ticks=steps_done, rows=len(columns["time"]),
        record_every=record_every, wall_time=load + wall, init_time=load, step_time=wall,
        # simulated seconds per wall-clock second of the stepping loop (loading excluded;
        # libcosim initializes the FMUs inside its first step, which is included)
        real_time_factor=(sim / wall) if wall > 0 else None,
        interrupted_by=interrupted_by, notes=notes)
    summary = finish_folder(scenario, out_dir, columns, integer_columns, info, quiet)
    return RunResult(status=status, out_dir=out_dir, message=message, summary=summary, wall_time=load + wall,
                     interrupted_by=interrupted_by)
