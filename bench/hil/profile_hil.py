"""Profile of the `cfmmr hil --emulate` loop's per-cycle work, part by part.

Runs the same thing as bench/hil/bench_hil.py (hil.run.run_hil against the rig in
its own process, one rate, the [realtime] settings off or on) with
``time.perf_counter`` spans around the parts of a cycle: ``gateway.poll()``
(of it: the transport's receive, ``bus.recv`` or the bulk drain, and the decode
into the axes' state), ``master.step()`` (of it: each instance's step and the
publication of its outputs; the gateway's own step is ``gateway.write()``, of
it the one write to the transport, ``flush``; the gateway slave's push and pull of
its inputs and outputs), and the recorder. On the master's C loop (the default
where it is built; ``CFMMR_MASTER_LOOP=python`` for the Python loop) the
per-instance spans of the FMUs are not there (C calls them), master.step is the
one call of the C loop. The recorder's span includes, every 64th cycle, the
settling of a batch of rows (its columns picked out, its times computed), also
shown alone. Per part:
p50 / p99 / max over the run's cycles, in microseconds (a part called several
times in one cycle is summed per cycle). ``--cprofile N`` prints cProfile's top
N functions by own time instead (cProfile slows every Python call, so its
times are relative, the spans are the ones to quote).

    .venv/bin/python bench/hil/profile_hil.py --rate 100 --cycles 3000
    .venv/bin/python bench/hil/profile_hil.py --rate 1000 --cycles 5000 --rt on
    .venv/bin/python bench/hil/profile_hil.py --rate 100 --cycles 2000 --cprofile 40
"""
from __future__ import annotations

import argparse
import functools
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parents[1]))

from bench_hil import gateway_file  # noqa: E402 - the benchmark's own gateway files


class Spans:
    """Per-cycle sums of named spans, stored per cycle in preallocated arrays."""

    def __init__(self, cycles: int):
        self.n = cycles + 64
        self.rows: dict[str, np.ndarray] = {}
        self.acc: dict[str, float] = {}
        self.k = 0
        self.on = False

    def add(self, name: str, dt: float) -> None:
        if self.on:
            self.acc[name] = self.acc.get(name, 0.0) + dt

    def end_cycle(self) -> None:
        if not self.on:
            return
        if self.k < self.n:
            for name, v in self.acc.items():
                row = self.rows.get(name)
                if row is None:
                    row = self.rows[name] = np.zeros(self.n)
                row[self.k] = v
            self.k += 1
        self.acc.clear()

    def table(self) -> list[tuple[str, float, float, float]]:
        out = []
        for name, row in self.rows.items():
            r = row[: self.k] * 1e6
            out.append((name, float(np.percentile(r, 50)), float(np.percentile(r, 99)), float(r.max())))
        return out


def timed(spans: Spans, name: str, fn):
    pc = time.perf_counter

    @functools.wraps(fn)
    def wrapper(*a, **kw):
        t0 = pc()
        try:
            return fn(*a, **kw)
        finally:
            spans.add(name, pc() - t0)
    return wrapper


def instrument(spans: Spans) -> None:
    """Wrap the parts of a cycle (class attributes: every instance run_hil builds)."""
    from cfmmr.hil import gateway as gwmod
    from cfmmr.hil import rt as rtmod
    from cfmmr.orchestrator import master as mmod
    from cfmmr.orchestrator import recorder as rmod

    G = gwmod.Gateway
    G.poll = timed(spans, "gateway.poll", G.poll)
    G.prepoll = timed(spans, "(gateway.prepoll, before the deadline)", G.prepoll)
    G._evaluate = timed(spans, "  poll: health (_evaluate)", G._evaluate)
    G.write = timed(spans, "  gateway.write", G.write)
    G._flush = timed(spans, "    write: flush (one transport write)", G._flush)
    orig_build = G._build

    def build(self, cfg):
        orig_build(self, cfg)
        for bus in self.buses.values():
            if hasattr(bus, "drain"):
                bus.drain = timed(spans, "  poll: transport drain + decode", bus.drain)
            else:
                bus.recv = timed(spans, "  poll: transport recv", bus.recv)
        for p in self.profiles:
            p.on_frame = timed(spans, "  poll: decode (profiles)", p.on_frame)
        # the dispatch tables again (in place), so that they call the wrapped decoders
        self._bind_decoders()
        for r in self.readers:
            r.on_frame = timed(spans, "  poll: decode (signal readers)", r.on_frame)
            self.dispatch[next(s.bus for s in cfg.signals)][r.frame_id] = r.on_frame
        self._bind_rx()
    G._build = build

    from cfmmr.hil import slave as smod
    S = smod.GatewaySlave
    orig_bind = S.bind

    def bind(self, *a, **kw):
        push, pull = orig_bind(self, *a, **kw)
        return timed(spans, "  gateway slave push", push), timed(spans, "  gateway slave pull", pull)
    S.bind = bind

    M = mmod.Master
    M.step = timed(spans, "master.step", M.step)
    orig_step_op, orig_pull_op = M._step_op, M._pull_op
    # any signature (the master's ops take keyword options, e.g. ``publish``: step and
    # publication in one op, timed as one span then)
    M._step_op = lambda self, it, *a, **kw: timed(spans, f"  step {it.name}", orig_step_op(self, it, *a, **kw))
    M._pull_op = lambda self, it, *a, **kw: timed(spans, f"  outputs {it.name}", orig_pull_op(self, it, *a, **kw))
    R = rmod.Recorder
    R.record = timed(spans, "recorder.record", R.record)
    R._settle = timed(spans, "  record: settle (a batch's columns and times)", R._settle)
    orig_end = rtmod.Pacer.end_cycle

    def end_cycle(self, wake):
        heavy = orig_end(self, wake)
        spans.add("compute (wake to end of cycle)", self.clock.now() - wake)
        spans.end_cycle()
        return heavy
    rtmod.Pacer.end_cycle = end_cycle


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=int, default=100, choices=[100, 500, 1000])
    ap.add_argument("--cycles", type=int, default=3000)
    ap.add_argument("--rt", choices=["off", "fifo", "affinity", "on"], default="off")
    ap.add_argument("--spin-us", type=float, default=None, help="[realtime] spin_us (default: the example's)")
    ap.add_argument("--prepoll-us", type=float, default=None, help="[realtime] prepoll_us (default: off)")
    ap.add_argument("--cprofile", type=int, default=0, help="print cProfile's top N functions instead of spans")
    args = ap.parse_args()
    from cfmmr.hil.config import load_gateway_config
    from cfmmr.hil.run import run_hil
    from cfmmr.hil.safety import Mode
    from cfmmr.orchestrator.scenario import load_scenario

    h = 1.0 / args.rate
    spans = Spans(args.cycles)
    if not args.cprofile:
        instrument(spans)

    def on_cycle(gw, k):
        spans.on = gw.mode == Mode.ACTIVE     # the run, not the start-up
    with tempfile.TemporaryDirectory() as d:
        cfg = load_gateway_config(gateway_file(args.rate, args.rt, Path(d), args.spin_us, args.prepoll_us))
        scenario = load_scenario("builtin:default", overrides=[f"step_size={h!r}"], stop_time=args.cycles * h,
                                 build=True)
        if args.cprofile:
            import cProfile
            import pstats
            pr = cProfile.Profile()
            pr.enable()
            res = run_hil(scenario, cfg, out_dir=Path(d) / "run", emulate=True)
            pr.disable()
            pstats.Stats(pr).sort_stats("tottime").print_stats(args.cprofile)
        else:
            res = run_hil(scenario, cfg, out_dir=Path(d) / "run", emulate=True, on_cycle=on_cycle)
    m = res.metrics
    print(f"{args.rate} Hz rt {args.rt} spin_us {args.spin_us} prepoll_us {args.prepoll_us}: {m['cycles']} cycles, status {res.status}, overruns {m['overruns']}; "
          f"run.json compute p50/p99/max {m['compute_s']['p50'] * 1e6:.0f} / {m['compute_s']['p99'] * 1e6:.0f} / "
          f"{m['compute_s']['max'] * 1e6:.0f} us")
    if not args.cprofile:
        print(f"{'part of the cycle':44s} {'p50':>8s} {'p99':>8s} {'max':>8s}  [us, {spans.k} cycles]")
        for name, p50, p99, mx in spans.table():
            print(f"{name:44s} {p50:8.1f} {p99:8.1f} {mx:8.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
