"""What a loop's idle time costs its next cycle on this machine: the same small pieces
of work timed right after waiting 0 to 10 ms, by sleeping and by spinning.

A loop at 100 Hz sleeps about 9.6 ms of every 10; at 1 kHz about 0.8 ms. Where the
cycle costs more per cycle at the lower rate (bench/RESULTS.md: compute p50 of the
`cfmmr hil` loop about 2.5 times that at 1 kHz), the work is the same, and what differs
is the state the core is in when the cycle starts. This benchmark measures that, free
of the gateway: after each wait it times

- ``call``: one Python call of a function that does nothing;
- ``take``: ``numpy.take`` of 150 of a 200-double row into a preallocated row (the
  recorder's per-batch work, orchestrator/recorder.py);
- ``walk``: reading 256 KiB (half of this VM's L2) with ``numpy.sum``: the cost of
  refilling a working set of that size.

Each wait is either ``sleep`` (time.sleep: the thread blocks, the CPU may idle, and
on a VM the virtual CPU may be descheduled) or ``spin`` (a busy loop on
time.perf_counter for the same time: the CPU stays with this thread). If only sleeping
makes the work slower, the cost is the core's idle state, and spinning through the wait
(the gateway file's ``[realtime] spin_us``) keeps it off; if spinning makes it slower as
well, what runs beside the loop evicts its caches.

    .venv/bin/python bench/hil/bench_wake.py                      # 300 samples per cell
    .venv/bin/python bench/hil/bench_wake.py --samples 1000 --json wake.json
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

WAITS_MS = (0.0, 0.1, 1.0, 2.0, 5.0, 10.0)


def _spin(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def _work() -> dict:
    row = np.random.default_rng(1).random(200)
    idx = np.arange(0, 200, 4, dtype=np.intp).repeat(3)[:150]
    out = np.empty(150)
    big = np.ones(256 * 1024 // 8)

    def call() -> None:
        pass

    return {"call": call,
            "take": lambda: np.take(row, idx, out=out),
            "walk": lambda: big.sum()}


def measure(samples: int, waits_ms=WAITS_MS) -> dict:
    work = _work()
    pc = time.perf_counter
    out: dict = {}
    for name, fn in work.items():
        for _ in range(50):              # warm: imports, first calls
            fn()
        for mode, wait in (("sleep", time.sleep), ("spin", _spin)):
            for w in waits_ms:
                d = np.empty(samples)
                for k in range(samples):
                    if w:
                        wait(w * 1e-3)
                    t0 = pc()
                    fn()
                    d[k] = pc() - t0
                d *= 1e6
                out[f"{name} {mode} {w:g}"] = {"work": name, "wait": mode, "wait_ms": w,
                                                "p50_us": float(np.percentile(d, 50)),
                                                "p99_us": float(np.percentile(d, 99))}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=300, help="timings per work, wait and time (default 300)")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args(argv)
    res = measure(args.samples)
    print(f"{'work':5s} {'wait':5s} " + " ".join(f"{w:>13g}" for w in WAITS_MS) + "   [ms waited before it]")
    for name in ("call", "take", "walk"):
        for mode in ("sleep", "spin"):
            cells = [res[f"{name} {mode} {w:g}"] for w in WAITS_MS]
            print(f"{name:5s} {mode:5s} " + " ".join(f"{c['p50_us']:6.1f}/{c['p99_us']:6.1f}" for c in cells))
    base = {n: res[f"{n} sleep 0"]["p50_us"] for n in ("call", "take", "walk")}
    print("p50 / p99 in us. After a 10 ms sleep, p50 over no wait: "
          + ", ".join(f"{n} {res[f'{n} sleep 10']['p50_us'] / base[n]:.1f}x" for n in base)
          + "; after 10 ms of spinning: "
          + ", ".join(f"{n} {res[f'{n} spin 10']['p50_us'] / base[n]:.1f}x" for n in base))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"samples": args.samples, "cells": res}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
