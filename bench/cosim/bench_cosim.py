"""Co-simulation overhead benchmark: test 1 of the paper, 60 s.

Measures, in one process run:
  1. the full co-simulation (K, D1, D2, S1, S2, plant) with our master,
     Gauss-Seidel (the default) and Jacobi;
  2. the plant FMU alone replaying the torques recorded in (1), with the same
     FMI calls per step as in the co-simulation (set the 4 torques, doStep, get
     the outputs the co-simulation reads), no master, no recording; the replay
     must reproduce the co-simulated plant trajectory bit for bit (checked);
  3. the same co-simulation on libcosim (Jacobi, from the exported SSP).

Reports wall time of the stepping loop (initialization excluded), real-time
factor (simulated s per wall s) and the ratios: full / plant alone (target
<= 1.05, bench/RESULTS.md), as best over best and as the median of alternated
pairs (--repeat R: R pairs of a co-simulation and a plant-alone replay, in flipped
order every other repeat, so the VM's drift over the run cancels), in wall-clock
time and in the process's CPU time (time.process_time over the same loops: it
leaves out the time the kernel or the hypervisor gives to anything else, which on
a shared VM moves two runs seconds apart by more than the 5 % measured),
the controller stack (K + 2 D + 2 S, their FMU calls through our master) / plant alone (target <= 5 %)
and ours Jacobi / libcosim (same trajectory; target <= 1).

--backend python runs the Python-backed controllers (fmu = "<Name>.python");
the default is the scenario's own FMUs, i.e. the native ones.

--loop chooses the master's stepping loop (orchestrator/master.py "The loop in C"):
native (C), python, or both (default), measured one after the other in this process,
each against its own plant-alone replay, and reported side by side.

Usage (from the repository root, project FMUs built):
    .venv/bin/python bench/cosim/bench_cosim.py [--stop-time 60] [--repeat 1] [--backend native|python]
        [--loop both|native|python]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def plant_alone(scenario, torques: np.ndarray, outputs: list[str],
                check: dict[str, np.ndarray]) -> tuple[float, float]:
    """Step the plant FMU alone with the recorded torques; return the stepping's wall
    time and the process's CPU time over it."""
    from cfmmr.orchestrator.master import step_fraction, tick_count
    from cfmmr.orchestrator.fmi2_slave import FmuSlave

    spec = scenario.instances["plant"]
    plant = FmuSlave("plant", spec.fmu, spec.parameters)
    inputs = [f"axle{i}.tau_{s}" for i in (1, 2) for s in ("left", "right")]
    in_buf = np.zeros(4)
    out_buf = np.zeros(len(outputs))
    plant.instantiate()
    plant.setup(scenario.start_time, scenario.stop_time)
    plant.enter_initialization()
    plant.exit_initialization()
    push, pull = plant.bind(inputs, in_buf, outputs, out_buf)
    step = plant.step_function()
    n = tick_count(scenario.start_time, scenario.stop_time, step_fraction(scenario.step_size))
    frac = step_fraction(scenario.step_size)
    B, C = frac.numerator, frac.denominator
    xr = np.empty(n + 1)
    ix = outputs.index("x_R")
    pull()
    xr[0] = out_buf[ix]
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(n):
        in_buf[:] = torques[k]
        push()
        t = (k * B) / C
        step(t, ((k + 1) * B) / C - t)
        pull()
        xr[k + 1] = out_buf[ix]
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    plant.terminate()
    plant.free()
    if not np.array_equal(xr, check["plant.x_R"]):
        raise SystemExit("the replayed plant does not reproduce the co-simulated trajectory: "
                         f"max |dx_R| = {np.abs(xr - check['plant.x_R']).max():g}")
    return wall, cpu


#: wall time spent in the recorder's Python code during a run: Recorder.record (the Python
#: loop's per-tick row) and Recorder.staged (the C loop's, every staging block of rows),
#: writing a full chunk to timeseries.parquet included; the C loop's copy of each row is not in it
RECORDING = {"seconds": 0.0}


#: the process's CPU time over Master.run, the stepping loop that run.json's step_time
#: times by the wall clock (the runner starts it right after recording row 0)
STEPPING_CPU = {"seconds": 0.0}


def _time_stepping_cpu() -> None:
    """Add the process's CPU time over every Master.run call to STEPPING_CPU."""
    from cfmmr.orchestrator.master import Master

    run = Master.run

    def timed(self, *args, **kwargs):
        c0 = time.process_time()
        try:
            return run(self, *args, **kwargs)
        finally:
            STEPPING_CPU["seconds"] += time.process_time() - c0

    Master.run = timed


def _listed(ratios: list[float]) -> str:
    return ", ".join(f"{x:.3f}" for x in ratios)


def _time_recording() -> None:
    """Count the time of every Recorder.record / Recorder.staged call (two perf_counter
    calls, ~0.1 us each)."""
    from cfmmr.orchestrator.recorder import Recorder

    pc = time.perf_counter

    def timed(method):
        def wrapper(self, *args):
            t0 = pc()
            try:
                return method(self, *args)
            finally:
                RECORDING["seconds"] += pc() - t0
        return wrapper
    Recorder.record = timed(Recorder.record)
    Recorder.staged = timed(Recorder.staged)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stop-time", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=1, help="repeat each measurement (alternated pairs), keep the best")
    ap.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    ap.add_argument("--backend", choices=("native", "python"), default="native",
                    help="controller FMUs: native (default) or the Python-backed ones")
    ap.add_argument("--loop", choices=("both", "native", "python"), default="both",
                    help="the master's stepping loop: C (native), Python, or both in this run (default)")
    args = ap.parse_args()

    from cfmmr.orchestrator.scenario import build_project_fmus, load_scenario
    from cfmmr.orchestrator.recorder import read_timeseries
    from cfmmr.orchestrator.master import LOOP_ENV
    from cfmmr.orchestrator.runner import run

    controllers = {"K": "KinematicController", "D1": "DynamicController", "D2": "DynamicController",
                   "S1": "SensorFusion", "S2": "SensorFusion"}
    overrides = [f'instances.{inst}.fmu="{name}.python"' for inst, name in controllers.items()] \
        if args.backend == "python" else []
    sc = load_scenario("builtin:default", stop_time=args.stop_time, overrides=overrides, build=build_project_fmus)
    sim = sc.stop_time - sc.start_time
    steps = int(round(sim / sc.step_size))
    plant_out = sorted({c.src_var for c in sc.connections if c.src == "plant"} | {"x_R"})
    tau_cols = [f"D{i}.tau_{s}" for i in (1, 2) for s in ("left", "right")]
    loops = ("native", "python") if args.loop == "both" else (args.loop,)
    _time_recording()
    _time_stepping_cpu()
    results: dict[str, dict] = {}
    ratios: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="cfmmr-bench-") as tmp:
        for loop in loops:
            os.environ[LOOP_ENV] = loop
            res_l: dict[str, dict] = {}
            for alg in ("gauss-seidel", "jacobi"):
                # alternated pairs (co-simulation, then the plant alone on its torques; the
                # order flips every repeat): this VM's speed drifts by several % over a
                # minute, so each ratio is taken from two runs seconds apart
                best, alone, pairs, cpu_pairs, taus = None, None, [], [], None
                best_cpu, alone_cpu = None, None
                for r in range(args.repeat):
                    RECORDING["seconds"] = STEPPING_CPU["seconds"] = 0.0
                    first_alone = taus is not None and r % 2 == 1
                    t_alone, c_alone = plant_alone(sc, taus, plant_out, cols) if first_alone else (None, None)
                    res = run(sc, out_dir=Path(tmp) / f"{loop}-{alg}-{r}", quiet=True, algorithm=alg)
                    info = json.loads((res.out_dir / "run.json").read_text())
                    info["recording_time"] = RECORDING["seconds"]
                    c_full = STEPPING_CPU["seconds"]
                    if res.status != "ok":
                        raise SystemExit(f"{alg} run failed: {res.message}")
                    if taus is None:
                        cols = read_timeseries(res.out_dir)
                        # the plant steps over [t_k, t_k+1] with D's torques published at t_k+1
                        # (GS: D before the plant) or at t_k (Jacobi)
                        taus = np.column_stack([cols[c] for c in tau_cols])
                        taus = taus[1:] if alg == "gauss-seidel" else taus[:-1]
                    if t_alone is None:
                        t_alone, c_alone = plant_alone(sc, taus, plant_out, cols)
                    pairs.append(info["step_time"] / t_alone)
                    cpu_pairs.append(c_full / c_alone)
                    alone = t_alone if alone is None else min(alone, t_alone)
                    alone_cpu = c_alone if alone_cpu is None else min(alone_cpu, c_alone)
                    best_cpu = c_full if best_cpu is None else min(best_cpu, c_full)
                    if best is None or info["step_time"] < best[1]["step_time"]:
                        best = (res, info)
                res, info = best
                res_l[f"ours-{alg}"] = {"step_time": info["step_time"], "rtf": sim / info["step_time"],
                                        "instance_time": info["instance_time"], "E": (res.summary or {}).get("E"),
                                        "recording_time": info["recording_time"],
                                        "run_json_step_over_plant": info["step_time"] / info["instance_time"]["plant"],
                                        "pair_ratios": pairs, "cpu_time": best_cpu, "cpu_pair_ratios": cpu_pairs}
                res_l[f"plant-alone-{alg}"] = {"step_time": alone, "rtf": sim / alone, "cpu_time": alone_cpu}
            results[loop] = res_l
        os.environ.pop(LOOP_ENV, None)
        best = None
        for r in range(args.repeat):
            res = run(sc, out_dir=Path(tmp) / f"lc-{r}", quiet=True, engine="libcosim")
            info = json.loads((res.out_dir / "run.json").read_text())
            if res.status != "ok":
                raise SystemExit(f"libcosim run failed: {res.message}")
            if best is None or info["step_time"] < best["step_time"]:
                best = info
        results["libcosim"] = {"step_time": best["step_time"], "rtf": sim / best["step_time"],
                               "load_time": best["init_time"]}
        b = read_timeseries(Path(tmp) / "lc-0")
        same = {}
        for loop in loops:
            a = read_timeseries(Path(tmp) / f"{loop}-jacobi-0")
            same[loop] = all(np.array_equal(a[k][1:], b[k][1:]) for k in a)

    print(f"test 1 (builtin:default), {sim:g} s simulated, h = {sc.step_size:g} s, {steps} steps, "
          f"{args.backend} controllers ({', '.join(sorted({sc.instances[i].fmu.name for i in controllers}))})")
    lc = results["libcosim"]["step_time"]
    print(f"{'libcosim':34s} {lc:9.3f} s  RTF {sim / lc:7.2f}")
    for loop in loops:
        res_l = results[loop]
        print(f"-- master loop: {loop}")
        print(f"{'configuration':34s} {'wall [s]':>9s} {'RTF':>7s}")
        for k, v in res_l.items():
            print(f"{k:34s} {v['step_time']:9.3f} {v['rtf']:7.2f}")
        gs, pg = res_l["ours-gauss-seidel"]["step_time"], res_l["plant-alone-gauss-seidel"]["step_time"]
        jc, pj = res_l["ours-jacobi"]["step_time"], res_l["plant-alone-jacobi"]["step_time"]
        r = {"full_gs_over_plant_alone": gs / pg, "full_jacobi_over_plant_alone": jc / pj,
             "ours_jacobi_over_libcosim": jc / lc, "ours_gs_over_libcosim": gs / lc,
             "run_json_step_over_plant_gs": res_l["ours-gauss-seidel"]["run_json_step_over_plant"],
             "run_json_step_over_plant_jacobi": res_l["ours-jacobi"]["run_json_step_over_plant"]}
        print(f"full co-simulation / plant alone, best over best: GS {r['full_gs_over_plant_alone']:.3f}, "
              f"Jacobi {r['full_jacobi_over_plant_alone']:.3f} (target <= 1.05)")
        for alg, short in (("gauss-seidel", "gs"), ("jacobi", "jacobi")):
            ours, alone = res_l[f"ours-{alg}"], res_l[f"plant-alone-{alg}"]
            r[f"full_{short}_over_plant_alone_pair_median"] = float(np.median(ours["pair_ratios"]))
            r[f"full_{short}_over_plant_alone_cpu_best"] = ours["cpu_time"] / alone["cpu_time"]
            r[f"full_{short}_over_plant_alone_cpu_pair_median"] = float(np.median(ours["cpu_pair_ratios"]))
        gs_l, jc_l = res_l["ours-gauss-seidel"], res_l["ours-jacobi"]
        print("full co-simulation / plant alone, median of the alternated pairs: "
              f"GS {r['full_gs_over_plant_alone_pair_median']:.3f} ({_listed(gs_l['pair_ratios'])}), "
              f"Jacobi {r['full_jacobi_over_plant_alone_pair_median']:.3f} ({_listed(jc_l['pair_ratios'])}) "
              "(target <= 1.05)")
        print("full co-simulation / plant alone in CPU time: best over best "
              f"GS {r['full_gs_over_plant_alone_cpu_best']:.3f}, Jacobi {r['full_jacobi_over_plant_alone_cpu_best']:.3f}; "
              f"median of the pairs GS {r['full_gs_over_plant_alone_cpu_pair_median']:.3f} "
              f"({_listed(gs_l['cpu_pair_ratios'])}), "
              f"Jacobi {r['full_jacobi_over_plant_alone_cpu_pair_median']:.3f} "
              f"({_listed(jc_l['cpu_pair_ratios'])}) (target <= 1.05)")
        print(f"run.json step_time / the plant's instance_time: GS {r['run_json_step_over_plant_gs']:.3f}, "
              f"Jacobi {r['run_json_step_over_plant_jacobi']:.3f} (target <= 1.05)")
        print(f"ours / libcosim: Jacobi {r['ours_jacobi_over_libcosim']:.2f} (same trajectory: "
              f"{'bit-identical' if same[loop] else 'DIFFERENT'}), GS {r['ours_gs_over_libcosim']:.2f} (target <= 1)")
        inst = res_l["ours-gauss-seidel"]["instance_time"]
        print("time per instance (ours, GS) [s]: " + ", ".join(f"{n} {t:.4f}" for n, t in inst.items()))
        stack = sum(t for n, t in inst.items() if n in controllers)
        r["controller_stack_over_plant_alone"] = stack / pg
        print(f"controller stack K + 2 D + 2 S through our master (GS): {stack:.4f} s = "
              f"{stack / pg * 100:.2f} % of the plant alone (target <= 5 %)")
        overhead = gs - sum(inst.values())
        r["master_overhead_s"] = overhead
        r["master_overhead_fraction"] = overhead / gs
        r["master_overhead_us_per_step"] = overhead / steps * 1e6
        rec = res_l["ours-gauss-seidel"]["recording_time"]
        r["recording_us_per_step"] = rec / steps * 1e6
        r["master_overhead_without_recording_us_per_step"] = (overhead - rec) / steps * 1e6
        print(f"master overhead outside the FMU calls (exchange, scheduling, NaN check, recording): "
              f"{overhead:.3f} s = {overhead / gs * 100:.1f} % of the co-simulation, "
              f"{overhead / steps * 1e6:.1f} us per step (target <= 10); of which the recorder's Python code "
              f"(Recorder.record / .staged, chunks written to timeseries.parquet included) {rec / steps * 1e6:.1f} us, "
              f"the rest {(overhead - rec) / steps * 1e6:.1f} us")
        ratios[loop] = r
    if args.json:
        args.json.write_text(json.dumps({"results": results, "ratios": ratios, "jacobi_equals_libcosim": same},
                                        indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
