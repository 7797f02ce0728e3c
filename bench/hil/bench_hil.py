"""Benchmark: the whole `cfmmr hil` loop at 100 Hz, 500 Hz and 1 kHz, as a rig runs it.

The gateway process runs the production loop (hil.run.run_hil: pacing, drain RX,
health, the native K/D/S FMUs through the project's FMI binding, safety chain, TX)
against the emulated rig in its own process (four ODrives, the strain board and
the scenario's PyBullet plant behind the SLCAN adapter on a Unix-domain socket), with every
feedback message at the loop rate (builtin:hil/odrive_virtual, _500hz, _1khz).
Each run in a new interpreter, as `cfmmr hil` runs (`run`). Per run, one row of one table: compute time per cycle (wake to end of TX)
p50/p99/max, wake lateness p99, deadline misses ("overruns"), with the [realtime]
settings off, on (SCHED_FIFO 50 + mlockall + the loop pinned to CPU 1) or one of
them (``--rt fifo``, ``--rt affinity``), and what the kernel reports took effect
(hil.rt.effective_rt: policy, CPUs, locked memory), on the machine as it is and
beside two CPU-bound processes (``--load 2``).

    .venv/bin/python bench/hil/bench_hil.py --rate 100 500 1000 --cycles 60000
    .venv/bin/python bench/hil/bench_hil.py --rate 100 --seconds 30 --rt off on --load 0 2 --json out.json
    .venv/bin/python bench/hil/bench_hil.py --rate 1000 --cycles 10000 --rt off fifo affinity on --load 0
    .venv/bin/python bench/hil/bench_hil.py --rate 100 --cycles 3000 --rt on --load 0 --loop python auto --repeat 2
    .venv/bin/python bench/hil/bench_hil.py --rate 100 --cycles 3000 --rt on --load 0 --feedback python c --repeat 2

The gateway's own monitors are widened for the measurement (lag and overrun-streak
faults, feedback and heartbeat timeouts): a fault would end the run and the
measurement; the benchmark counts instead (overruns, max lag). Targets (bench/RESULTS.md,
"HIL loop"): compute p99 <= 150 us at 100 Hz; 0 overruns in 6 x 10^4
cycles at 500 Hz and 1 kHz on an idle machine.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

EXAMPLE = {100: "odrive_virtual", 500: "odrive_virtual_500hz", 1000: "odrive_virtual_1khz"}
WIDE = {"lag_fault_s = 0.02": "lag_fault_s = 10.0", "max_consecutive_overruns = 3": "max_consecutive_overruns = 1000000",
        "feedback_timeout_s = 0.03": "feedback_timeout_s = 0.5", "heartbeat_timeout_s = 0.3": "heartbeat_timeout_s = 1.0",
        "odrive.watchdog_timeout_s = 0.1": "odrive.watchdog_timeout_s = 1.0", "frozen_timeout_s = 0.2": "frozen_timeout_s = 5.0",
        "timeout_s = 0.05": "timeout_s = 0.5"}


RT_MODES = {"off": "", "fifo": "sched_fifo_priority = 50\n", "affinity": "sched_fifo_priority = 0\ncpu_affinity = [1]\n",
            "on": "sched_fifo_priority = 50\ncpu_affinity = [1]\n"}
"""``--rt``: nothing; SCHED_FIFO 50 (with mlockall, which hil/rt.py applies with it); the
loop pinned to CPU 1 only; both."""


def gateway_file(rate: int, rt: str | bool, d: Path, spin_us: float | None = None,
                 prepoll_us: float | None = None) -> Path:
    """The example for ``rate`` with the monitors widened and the ``[realtime]`` settings
    of ``rt`` (a key of RT_MODES; True/False: "on"/"off"); ``spin_us``, ``prepoll_us``:
    those ``[realtime]`` keys instead of the example's."""
    rt = {True: "on", False: "off"}.get(rt, rt)
    text = (ROOT / "hil" / "examples" / f"{EXAMPLE[rate]}.toml").read_text()
    for old, new in WIDE.items():
        if old not in text:
            raise SystemExit(f"{old!r} not in the {EXAMPLE[rate]} example")
        text = text.replace(old, new)
    if RT_MODES[rt]:
        text = text.replace("sched_fifo_priority = 0 ", RT_MODES[rt])
    if spin_us is not None or prepoll_us is not None:
        if "spin_us = 200\n" not in text:
            raise SystemExit(f"'spin_us = 200' not in the {EXAMPLE[rate]} example")
        text = text.replace("spin_us = 200\n", f"spin_us = {200 if spin_us is None else spin_us:g}\n"
                            + ("" if prepoll_us is None else f"prepoll_us = {prepoll_us:g}\n"))
    p = d / f"gw-{rate}-{rt}-{spin_us}-{prepoll_us}.toml"
    p.write_text(text)
    return p


def run(rate: int, cycles: int, rt: str, load: int, loop: str | None = None, spin_us: float | None = None,
        prepoll_us: float | None = None, feedback: str = "c") -> dict:
    """One run (`run_here`) in a new interpreter, as `cfmmr hil` runs once per process. A
    second run in one process is not the first again: the first run's Parquet file leaves
    pyarrow's allocator with a reservation of 1 GiB, which the next run's mlockall
    (SCHED_FIFO's) then commits and locks (VmLck 1.8 GB against 0.35 GB), together with
    the threads the first run left (bench/RESULTS.md, "One run per process")."""
    args = {"rate": rate, "cycles": cycles, "rt": rt, "load": load, "loop": loop, "spin_us": spin_us,
            "prepoll_us": prepoll_us, "feedback": feedback}
    proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--one", json.dumps(args)],
                          stdout=subprocess.PIPE, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"bench_hil: the run {args} exited with {proc.returncode}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_here(rate: int, cycles: int, rt: str, load: int, loop: str | None = None, spin_us: float | None = None,
             prepoll_us: float | None = None, feedback: str = "c") -> dict:
    """One run in this process; ``loop``: the master's stepping loop (CFMMR_MASTER_LOOP: "python" is the
    loop before the gateway was C-bindable), ``spin_us``, ``prepoll_us``: those [realtime] keys;
    ``feedback``: CFMMR_HIL_FEEDBACK ("python": the gateway's per-frame Python decoders,
    health, pull and frame-by-frame writes, as before the feedback block)."""
    from cfmmr.hil.config import load_gateway_config
    from cfmmr.hil.run import run_hil
    from cfmmr.orchestrator.scenario import load_scenario

    h = 1.0 / rate
    saved = os.environ.get("CFMMR_MASTER_LOOP")
    saved_fb = os.environ.get("CFMMR_HIL_FEEDBACK")
    os.environ["CFMMR_HIL_FEEDBACK"] = feedback
    if loop is not None:
        os.environ["CFMMR_MASTER_LOOP"] = loop
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(load)]
    try:
        with tempfile.TemporaryDirectory() as d:
            cfg = load_gateway_config(gateway_file(rate, rt, Path(d), spin_us, prepoll_us))
            scenario = load_scenario("builtin:default", overrides=[f"step_size={h!r}"], stop_time=cycles * h,
                                     build=True)
            load0 = os.getloadavg()
            t0 = time.perf_counter()
            res = run_hil(scenario, cfg, out_dir=Path(d) / "run", emulate=True, lockstep=False)
            wall = time.perf_counter() - t0
            info = json.loads((Path(d) / "run" / "run.json").read_text())
    finally:
        for p in burners:
            p.kill()
            p.wait()
        if saved is None:
            os.environ.pop("CFMMR_MASTER_LOOP", None)
        else:
            os.environ["CFMMR_MASTER_LOOP"] = saved
        if saved_fb is None:
            os.environ.pop("CFMMR_HIL_FEEDBACK", None)
        else:
            os.environ["CFMMR_HIL_FEEDBACK"] = saved_fb
    m = res.metrics
    return {"rate_hz": rate, "rt": rt, "load_processes": load, "loop": loop or "auto", "feedback": feedback,
            "spin_us": spin_us,
            "prepoll_us": prepoll_us, "prepoll_s": m["prepoll_s"],
            "loop_used": info["loop"].get("master_loop", "?"), "status": res.status, "message": res.message,
            "cycles": m["cycles"], "overruns": m["overruns"], "compute_overruns": m["compute_overruns"],
            "max_lag_s": m["max_lag_s"], "compute_s": m["compute_s"], "wake_lateness_s": m["wake_lateness_s"],
            "realtime": info["realtime"], "E": (res.summary or {}).get("E"), "wall_s": wall,
            "loadavg_before": load0, "loadavg_after": os.getloadavg()}


HEADER = ("| rate | rt | load | loop | spin_us | prepoll_us (its p50 / p99 [us]) | cycles | compute p50 / p99 / max [us] | lateness p99 [us] | overruns (compute) "
          "| max lag [ms] | in effect | loadavg before -> after | status |")


def fmt(r: dict) -> str:
    """One row of the table (markdown, as bench/RESULTS.md records it)."""
    c, w = r["compute_s"], r["wake_lateness_s"]
    eff = r["realtime"].get("effective") or {}
    cpus = eff.get("cpus")
    in_effect = (f"{eff.get('policy', '?')} {eff.get('priority', '')}".strip()
                 + (f", cpus {','.join(map(str, cpus))}" if cpus is not None else "")
                 + (f", {eff['locked_kb'] / 1024:.0f} MiB locked" if eff.get("locked_kb") else ", nothing locked"))
    why = f": {r['message'][:100]}" if r["message"] else ""
    spin = "example" if r.get("spin_us") is None else f"{r['spin_us']:g}"
    pre = r.get("prepoll_us") or 0
    pp = r.get("prepoll_s") or {}
    pre_txt = f"{pre:g} ({pp['p50'] * 1e6:.0f} / {pp['p99'] * 1e6:.0f})" if pre and pp.get("count") else f"{pre:g}"
    return (f"| {r['rate_hz']} Hz | {r['rt']} | +{r['load_processes']} | {r.get('loop', 'auto')} ({r.get('loop_used', '?')}), feedback {r.get('feedback', 'c')} "
            f"| {spin} | {pre_txt} "
            f"| {r['cycles']} "
            f"| {c['p50'] * 1e6:.0f} / {c['p99'] * 1e6:.0f} / {c['max'] * 1e6:.0f} | {w['p99'] * 1e6:.0f} "
            f"| {r['overruns']} ({r['compute_overruns']}) | {r['max_lag_s'] * 1e3:.1f} | {in_effect} "
            f"| {r['loadavg_before'][0]:.2f} -> {r['loadavg_after'][0]:.2f} | {r['status']}{why} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=int, nargs="+", default=[100, 500, 1000], choices=sorted(EXAMPLE))
    ap.add_argument("--cycles", type=int, default=60000, help="cycles per run (default 6 x 10^4)")
    ap.add_argument("--seconds", type=float, default=None, help="seconds per run instead of --cycles")
    ap.add_argument("--rt", nargs="+", choices=sorted(RT_MODES), default=["off", "on"],
                    help="[realtime] settings: off, fifo (SCHED_FIFO 50 + mlockall), affinity (CPU 1), on (both)")
    ap.add_argument("--load", type=int, nargs="+", default=[0, 2], help="CPU-bound processes beside the run")
    ap.add_argument("--loop", nargs="+", choices=["auto", "python"], default=["auto"],
                    help="the master's loop per run (auto: the C loop with the gateway's callbacks; python: "
                         "the Python loop, as before the gateway was C-bindable); several alternate")
    ap.add_argument("--spin-us", type=float, nargs="+", default=[None], help="[realtime] spin_us per run")
    ap.add_argument("--prepoll-us", type=float, nargs="+", default=[None],
                    help="[realtime] prepoll_us per run (the early poll before each deadline; 0: off)")
    ap.add_argument("--feedback", nargs="+", choices=["c", "python"], default=["c"],
                    help="the gateway's feedback paths per run (CFMMR_HIL_FEEDBACK; c: decode, health, pull and "
                         "the torque frames in C over the feedback block; python: as before it); several alternate")
    ap.add_argument("--repeat", type=int, default=1, help="repeat the alternation (before/after pairs)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--one", help=argparse.SUPPRESS)   # `run`'s child: one run, its result as JSON
    args = ap.parse_args()
    if args.one:
        print(json.dumps(run_here(**json.loads(args.one)), default=str))
        return 0
    print(f"machine: {os.cpu_count()} CPUs, Python {sys.version.split()[0]}, loadavg {os.getloadavg()}; "
          f"command: {' '.join(sys.argv)}", flush=True)
    print(HEADER, flush=True)
    print("|" + "---|" * (HEADER.count("|") - 1), flush=True)
    results = []
    for load in args.load:
        for rate in args.rate:
            for rt in args.rt:
                for _ in range(args.repeat):
                    for spin in args.spin_us:
                        for pre in args.prepoll_us:
                            for loop in args.loop:
                                for fb in args.feedback:
                                    cycles = round(args.seconds * rate) if args.seconds else args.cycles
                                    r = run(rate, cycles, rt, load, loop, spin, pre, fb)
                                    results.append(r)
                                    print(fmt(r), flush=True)
                                    if args.json:
                                        args.json.write_text(json.dumps(results, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
