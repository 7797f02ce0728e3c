"""Cost of the FMU layer: per-step time through FMPy's FMU2Slave (set all Real
inputs, fmi2DoStep, get all Real outputs) for each FMU type and backend, against

- the floor: a minimal C FMU (bench/floor_fmu/floor.c, Reference-FMUs style) with
  the same number of Real inputs and outputs, whose step is a sum: what FMPy's
  ctypes calls cost for that many values, whatever the FMU;
- the core's step() called directly (Python), for the Python backend's overhead.

Targets of the native FMUs (bench/RESULTS.md, "Native controller FMUs"): native
<= 1.5x the floor, and >= 10x cheaper than the Python-backed FMU of the same tier. Inputs are the contract's start values with
a small per-step change, so no cache short-circuits a step.

Run: .venv/bin/python bench/bench_fmu.py [--steps 2000] [--repeats 5] [NAME ...]
Prints, per FMU type, the best-of-repeats us per step of the floor, the native
FMU, the Python-backed FMU and the Python core, and the ratios.
"""
from __future__ import annotations

import argparse
import importlib
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cfmmr.fmus.cmd_build import ensure_built
from cfmmr.fmus.contract import FMU_NAMES, NATIVE_NAMES, spec as contract_spec
from cfmmr.fmus.native import fmi_headers

H = 0.01
FLOOR_SOURCE = Path(__file__).parent / "floor_fmu" / "floor.c"


def _inputs(spec: Any, k: int) -> dict[str, float]:
    return {v.name: v.start + 1e-6 * ((k % 7) - 3) for v in spec.by_causality("input")}


def bench_core(spec: Any, steps: int) -> float:
    module, _, cls = spec.core.partition(":")
    core = getattr(importlib.import_module(f"cfmmr.{module}"), cls)()
    keys = {v.name: v.key for v in spec.by_causality("input")}
    seq = [{keys[n]: x for n, x in _inputs(spec, k).items()} for k in range(steps)]
    step = core.step
    t = time.perf_counter()
    for u in seq:
        step(H, u)
    dt = time.perf_counter() - t
    close = getattr(core, "close", None)
    if close:
        close()
    return dt / steps


def _loop(s: FMU2Slave, in_vr: list[int], out_vr: list[int], seq: list[list[float]]) -> float:
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    set_real, do_step, get_real = s.setReal, s.doStep, s.getReal
    t = time.perf_counter()
    for k, u in enumerate(seq):
        set_real(in_vr, u)
        do_step(k * H, H)
        get_real(out_vr)
    dt = time.perf_counter() - t
    s.terminate()
    s.freeInstance()
    return dt / len(seq)


def bench_fmu(fmu: Path, unzip: str, spec: Any, steps: int) -> float:
    md = read_model_description(str(fmu))
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=spec.name, instanceName="bench")
    in_vr = [spec.value_reference(v.name) for v in spec.by_causality("input")]
    out_vr = [spec.value_reference(v.name) for v in spec.by_causality("output") if v.type == "Real"]
    return _loop(s, in_vr, out_vr, [list(_inputs(spec, k).values()) for k in range(steps)])


def floor_dir(n_in: int, n_out: int, root: Path) -> Path:
    """An extracted floor FMU with n_in inputs and n_out outputs (compiled with cc -O2)."""
    d = root / f"floor_{n_in}_{n_out}"
    so = d / "binaries" / "linux64" / "Floor.so"
    so.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run(["cc", "-std=c99", "-O2", "-shared", "-fPIC", f"-DN_IN={n_in}", f"-DN_OUT={n_out}",
                    f"-I{fmi_headers()}", str(FLOOR_SOURCE), "-o", str(so)], check=True)
    return d


def bench_floor(d: Path, n_in: int, n_out: int, steps: int) -> float:
    s = FMU2Slave(guid="floor", unzipDirectory=str(d), modelIdentifier="Floor", instanceName="floor")
    seq = [[1e-6 * ((k % 7) - 3)] * n_in for k in range(steps)]
    return _loop(s, list(range(n_in)), list(range(n_in, n_in + n_out)), seq)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=list(FMU_NAMES))
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "fmus"
        print(f"us per step, best of {args.repeats} x {args.steps} steps (set inputs, doStep, get outputs)")
        print(f"{'FMU':20s} {'in/out':>7s} {'floor':>7s} {'native':>7s} {'python':>7s} {'core':>7s} "
              f"{'native/floor':>12s} {'python/native':>13s}")
        for name in args.names:
            spec = contract_spec(name)
            steps = args.steps if name != "CfmmrPlant" else max(50, args.steps // 10)
            n_in = len(spec.by_causality("input"))
            n_out = sum(v.type == "Real" for v in spec.by_causality("output"))
            floor = min(bench_floor(floor_dir(n_in, n_out, Path(tmp)), n_in, n_out, steps)
                        for _ in range(args.repeats))
            times = {}
            for backend in (("native", "python") if name in NATIVE_NAMES else ("python",)):
                fmu = ensure_built(out, [name], backend=backend)[name]
                unzip = extract(str(fmu), unzipdir=str(Path(tmp) / f"x_{name}_{backend}"))
                times[backend] = min(bench_fmu(fmu, unzip, spec, steps) for _ in range(args.repeats))
            core = min(bench_core(spec, steps) for _ in range(args.repeats))
            nat = times.get("native")
            print(f"{name:20s} {n_in:3d}/{n_out:<3d} {floor * 1e6:7.2f} "
                  f"{(nat or 0) * 1e6:7.2f} {times['python'] * 1e6:7.1f} {core * 1e6:7.1f} "
                  + (f"{nat / floor:12.2f} {times['python'] / nat:13.1f}" if nat else f"{'-':>12s} {'-':>13s}"))


if __name__ == "__main__":
    main()
