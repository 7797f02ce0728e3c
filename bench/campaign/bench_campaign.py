"""Campaign storage and throughput (campaigns at scale, docs/campaigns.md).

    .venv/bin/python bench/campaign/bench_campaign.py storage
        bytes per 60 s Table I trial (test 1): default recording (the metrics'
        signals) and --record all, beside the CSV of the same series, and the
        Parquet encodings considered (why byte-stream-split + zstd).
    .venv/bin/python bench/campaign/bench_campaign.py sweep --trials 200 --stop-time 10 [--on pool|dask-cluster]
        a sweep of N trials on a Dask LocalCluster of 2 worker processes that the
        campaign starts (local:2; with --on dask-cluster, one started before the
        clock, as a shared scheduler is; or, with --on pool, the campaign's process
        pool of 2 workers): wall time, per-trial
        overhead beyond the stepping loop (scheduling, FMU load, writing,
        returning the files, the workers' start-up), and the time to print the
        sweep table from trials.csv; then the same table for 10,000 rows. With
        --dask-defaults the Dask workers keep dask's malloc trim threshold and
        timers (orchestrator/campaign_dask.py BASE_CONFIG instead of LOCAL_CONFIG).
    .venv/bin/python bench/campaign/bench_campaign.py gil [--seconds 3]
        the time a thread running pure Python loses per second (gaps above 50 us
        between two clock reads): in a spawned process, in a Dask worker of
        local:1 with dask's timers (BASE_CONFIG) and with the campaign's
        (LOCAL_CONFIG), alternated.
    .venv/bin/python bench/campaign/bench_campaign.py overhead --trials 5 [--no-reuse]
        where a warm worker's time goes per trial, FMU instances reset and
        reused between trials (default) or new for each (--no-reuse).
    .venv/bin/python bench/campaign/bench_campaign.py estimate --from RESULTS.json
        the paper estimate of a 10,000-trial sweep on 100 workers from the
        measured per-trial costs.

Each command prints its figures and writes them as JSON (--json PATH).
Run from the repository root (the FMUs are built into ./build/fmus).
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from unittest import mock

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bytecode import byte_compile  # noqa: E402  (bench/bytecode.py)

from cfmmr.orchestrator.campaign import Recording, Trial, run_campaign, run_trial, start_pool
from cfmmr.orchestrator.recorder import TIMESERIES, export_csv, read_timeseries
from cfmmr.orchestrator.table1 import scenario_dir

TEST1 = str(scenario_dir() / "test1.toml")


def _fmu_dir() -> Path:
    from cfmmr.fmus.cmd_build import ensure_built

    return Path(next(iter(ensure_built().values()))).parent


def _folder_bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def storage(args) -> dict:
    import pyarrow as pa
    import pyarrow.parquet as pq

    fmu = str(_fmu_dir())
    out: dict = {"stop_time": args.stop_time}
    with tempfile.TemporaryDirectory() as tmp:
        for label, record in (("default", "summary"), ("all", "all")):
            res = run_trial(Trial(label, TEST1, seed=1, group="test1", stop_time=args.stop_time), tmp, fmu,
                            Recording(record))
            folder = Path(tmp) / label
            (folder / "trial.json").write_text(json.dumps(res))   # as the campaign writes it
            cols = read_timeseries(folder)
            csv_path = export_csv(folder, Path(tmp) / f"{label}.csv")
            out[label] = {"columns": len(cols) - 1, "rows": int(cols["time"].size),
                          "timeseries_bytes": (folder / TIMESERIES).stat().st_size,
                          "folder_bytes": _folder_bytes(folder),
                          "csv_bytes": csv_path.stat().st_size,
                          "trial_wall_s": res["wall_time"], "step_time_s": res["step_time"]}
        # encodings of the --record all series
        table = pq.read_table(Path(tmp) / "all" / TIMESERIES)
        table = table.replace_schema_metadata(None)
        variants = {"zstd-3, plain": dict(compression="zstd", compression_level=3, use_dictionary=False),
                    "zstd-3, byte-stream-split (ours)": dict(compression="zstd", compression_level=3,
                                                             use_dictionary=False,
                                                             use_byte_stream_split=True),
                    "zstd-9, byte-stream-split": dict(compression="zstd", compression_level=9,
                                                      use_dictionary=False, use_byte_stream_split=True),
                    "snappy, plain": dict(compression="snappy", use_dictionary=False),
                    "none": dict(compression="none", use_dictionary=False)}
        enc = {}
        for name, kw in variants.items():
            path = Path(tmp) / "v.parquet"
            t0 = time.perf_counter()
            pq.write_table(table, path, **kw)
            enc[name] = {"bytes": path.stat().st_size, "write_s": time.perf_counter() - t0}
        out["encodings_all"] = enc
        out["pyarrow"] = pa.__version__
    for label in ("default", "all"):
        d = out[label]
        print(f"{label:8s}: {d['columns']} columns x {d['rows']} rows: timeseries.parquet "
              f"{d['timeseries_bytes'] / 1e6:.3f} MB, folder {d['folder_bytes'] / 1e6:.3f} MB, "
              f"the same as CSV {d['csv_bytes'] / 1e6:.3f} MB")
    for name, e in out["encodings_all"].items():
        print(f"  all, {name:34s} {e['bytes'] / 1e6:.3f} MB  write {e['write_s'] * 1e3:.0f} ms")
    return out


ON_LABEL = {"dask": "Dask LocalCluster started by the campaign",
            "dask-cluster": "Dask LocalCluster running before it", "pool": "process pool"}


def sweep(args) -> dict:
    fmu = _fmu_dir()
    root = Path(tempfile.mkdtemp(prefix="cfmmr-bench-sweep-"))
    try:
        k1 = ["0.15", "0.2", "0.25", "0.3"]
        per_point = -(-args.trials // len(k1))
        trials = [Trial(f"p{p + 1}-trial{k + 1}", TEST1, overrides=(f"K.k1={v}",), seed=k + 1,
                        group=f"K.k1={v}", stop_time=args.stop_time)
                  for p, v in enumerate(k1) for k in range(per_point)][: args.trials]
        byte_compile()
        with contextlib.ExitStack() as stack:
            if args.on == "dask-cluster":
                # a cluster that is running before the campaign (a shared scheduler's
                # case): its start-up is not the campaign's; the workers are new
                import dask
                from distributed import LocalCluster

                from cfmmr.orchestrator import campaign_dask

                config = campaign_dask.BASE_CONFIG if args.dask_defaults else campaign_dask.LOCAL_CONFIG
                stack.enter_context(dask.config.set(config))
                cluster = stack.enter_context(LocalCluster(
                    n_workers=args.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                    dashboard_address=":0", preload=[campaign_dask.LOCAL_WORKER_SETUP]))
            t0 = time.perf_counter()
            arrivals: list[float] = []
            if args.on == "pool":
                # as `cfmmr campaign` does: the pool's workers start before the campaign is planned
                where = {"workers": args.workers, "pool": start_pool(min(args.workers, len(trials)))}
            elif args.on == "dask":
                # on the clock: `cfmmr campaign --dask` imports the Dask modules after it starts
                from cfmmr.orchestrator import campaign_dask

                if args.dask_defaults:
                    stack.enter_context(mock.patch.object(campaign_dask, "LOCAL_CONFIG", campaign_dask.BASE_CONFIG))
                where = {"dask_address": f"local:{args.workers}"}
            else:   # the same machine: the workers write the trial folders themselves
                where = {"dask_address": cluster.scheduler_address, "dask_results": "shared"}
            results = run_campaign(trials, root / "c", fmu_dir=fmu, quiet=True,
                                   on_result=lambda r: arrivals.append(time.perf_counter() - t0), **where)
            wall = time.perf_counter() - t0
        ok = [r for r in results if r["status"] == "ok"]
        step = [r["step_time"] for r in ok]
        trial_wall = [r["wall_time"] for r in ok]
        from cfmmr.orchestrator.cmd_campaign import sweep_table

        t1 = time.perf_counter()
        text = sweep_table(root / "c")
        table_s = time.perf_counter() - t1
        big_s = _big_table(root / "c", 10_000)
        per_trial_slot = wall * args.workers / len(results)
        out = {
            "on": args.on, "dask_defaults": args.dask_defaults, "trials": len(results),
            "failed": len(results) - len(ok), "workers": args.workers,
            "stop_time": args.stop_time, "wall_s": wall,
            "mean_step_s": statistics.fmean(step), "mean_trial_wall_s": statistics.fmean(trial_wall),
            "worker_slot_per_trial_s": per_trial_slot,
            # beyond the stepping loop: in the worker (load, FMU instantiate, write) ...
            "in_worker_overhead_s": statistics.fmean(w - s for w, s in zip(trial_wall, step)),
            # ... and outside it (scheduling, shipping the result files, client writes, the
            # workers' start-up: cluster or pool, imports, each worker's first FMU instances)
            "outside_worker_s": per_trial_slot - statistics.fmean(trial_wall),
            "overhead_fraction": (per_trial_slot - statistics.fmean(step)) / statistics.fmean(step),
            "first_result_s": arrivals[0] if arrivals else None,
            # the same without the start-up: the workers' time per trial between the first
            # result and the last (N - 1 trials in (last - first) on every worker)
            "steady_overhead_fraction": (((arrivals[-1] - arrivals[0]) * args.workers / (len(arrivals) - 1)
                                          - statistics.fmean(step)) / statistics.fmean(step)
                                         if len(arrivals) > 1 else None),
            "sweep_table_s": table_s, "sweep_table_10000_rows_s": big_s,
            "bytes_per_trial": statistics.fmean(_folder_bytes(root / "c" / r["key"]) for r in results),
        }
        print(text)
        print(f"{out['trials']} trials of {args.stop_time:g} s on {args.workers} workers "
              f"({ON_LABEL[args.on]}{', dask defaults' if args.dask_defaults and args.on != 'pool' else ''}): wall {wall:.1f} s; "
              f"per trial: stepping {out['mean_step_s']:.3f} s, whole trial in its worker "
              f"{out['mean_trial_wall_s']:.3f} s, worker time per trial {per_trial_slot:.3f} s -> overhead "
              f"{100 * out['overhead_fraction']:.1f} % of the stepping (in the worker "
              f"{out['in_worker_overhead_s'] * 1e3:.0f} ms, outside {out['outside_worker_s'] * 1e3:.0f} ms); "
              f"first result after {out['first_result_s']:.1f} s")
        if out["steady_overhead_fraction"] is not None:
            print(f"after the first result (no start-up): overhead {100 * out['steady_overhead_fraction']:.1f} % "
                  "of the stepping")
        print(f"sweep table: {table_s * 1e3:.1f} ms for {out['trials']} rows, {big_s * 1e3:.1f} ms for 10,000 rows")
        return out
    finally:
        shutil.rmtree(root, ignore_errors=True)


def lost_time(seconds: float) -> dict:
    """Time per second that this thread, running pure Python, does not run: the
    gaps above 50 us between two reads of the clock (another thread holding the GIL,
    the kernel running something else)."""
    end = time.perf_counter() + seconds
    last = time.perf_counter()
    lost, gaps = 0.0, 0
    while last < end:
        now = time.perf_counter()
        if now - last > 50e-6:
            lost += now - last
            gaps += 1
        last = now
    return {"lost_ms_per_s": 1e3 * lost / seconds, "gaps_per_s": gaps / seconds}


def gil(args) -> dict:
    """lost_time in a spawned process and in a local:1 Dask worker with dask's
    settings (BASE_CONFIG) and with the campaign's (LOCAL_CONFIG), the three
    alternated --repeat times."""
    import multiprocessing

    from cfmmr.orchestrator import campaign_dask

    arms = {"process": [], "dask worker, dask's timers": [], "dask worker, campaign's timers": []}
    for _ in range(args.repeat):
        with multiprocessing.get_context("spawn").Pool(1) as pool:
            arms["process"].append(pool.apply(lost_time, (args.seconds,)))
        for name, config in (("dask worker, dask's timers", campaign_dask.BASE_CONFIG),
                             ("dask worker, campaign's timers", campaign_dask.LOCAL_CONFIG)):
            with mock.patch.object(campaign_dask, "LOCAL_CONFIG", config), campaign_dask.connect("local:1") as client:
                arms[name].append(client.submit(lost_time, args.seconds, pure=False).result())
    out = {}
    for name, runs in arms.items():
        lost = [r["lost_ms_per_s"] for r in runs]
        gaps = [r["gaps_per_s"] for r in runs]
        out[name] = {"lost_ms_per_s": lost, "gaps_per_s": gaps}
        print(f"{name:32s} lost {statistics.median(lost):6.1f} ms/s (runs {', '.join(f'{v:.1f}' for v in lost)}), "
              f"{statistics.median(gaps):6.1f} gaps/s")
    return out


def _big_table(folder: Path, n: int) -> float:
    """Time to aggregate and print a trials.csv of n rows (the rows of `folder` repeated)."""
    from cfmmr.orchestrator.cmd_campaign import sweep_table

    big = folder.parent / "big"
    big.mkdir()
    with open(folder / "trials.csv", newline="") as f:
        rows = list(csv.reader(f))
    with open(big / "trials.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(rows[0])
        for k in range(n):
            w.writerow(rows[1 + k % (len(rows) - 1)])
    t0 = time.perf_counter()
    sweep_table(big)
    return time.perf_counter() - t0


def overhead(args) -> dict:
    """Where a warm worker's time goes per trial: N trials in this process after
    one warm-up (imports), from each trial's result and run.json; with the FMU
    instances reset and reused between trials (the default), or, with --no-reuse,
    new ones for every trial."""
    fmu = str(_fmu_dir())
    # run.json's wall_time ends when the stepping does: loading the scenario
    # before run() and finishing the files after it are the rest of the trial
    parts = {"scenario load, seeds, finishing the files": [], "FMU instantiate + initialize": [],
             "stepping": [], "whole trial": []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.trials + 1):
            res = run_trial(Trial(f"t{k}", TEST1, seed=k + 1, group="g", stop_time=args.stop_time), tmp, fmu,
                            reuse_instances=not args.no_reuse)
            run = json.loads((Path(tmp) / f"t{k}" / "run.json").read_text())
            if k == 0:
                continue
            parts["scenario load, seeds, finishing the files"].append(res["wall_time"] - run["wall_time"])
            parts["FMU instantiate + initialize"].append(run["init_time"])
            parts["stepping"].append(run["step_time"])
            parts["whole trial"].append(res["wall_time"])
    out = {k: statistics.fmean(v) for k, v in parts.items()}
    step = out["stepping"]
    for k, v in out.items():
        print(f"{k:40s} {v * 1e3:8.1f} ms  {100 * v / step:6.1f} % of the stepping")
    overhead_fraction = (out["whole trial"] - step) / step
    print(f"per-trial overhead beyond the stepping: {100 * overhead_fraction:.1f} % "
          f"({'new instances' if args.no_reuse else 'instances reset and reused'})")
    return {"trials": args.trials, "stop_time": args.stop_time, "reuse": not args.no_reuse, "mean_s": out,
            "overhead_fraction": overhead_fraction}


def table(args) -> dict:
    """Time to print the sweep table of a trials.csv of N rows (synthetic values,
    the layout of a 2-variable sweep of Table I trials)."""
    import random

    from cfmmr.orchestrator.campaign_table import METRIC_UNITS, TrialTable
    from cfmmr.orchestrator.cmd_campaign import sweep_table

    rnd = random.Random(1)
    with tempfile.TemporaryDirectory() as tmp:
        t = TrialTable(Path(tmp), swept=["K.k1", "K.v_max"], swept_units={"K.k1": "m/s", "K.v_max": "m/s"},
                       seed_variables=["plant.seed", "S1.bias_seed", "S2.bias_seed"])
        results = []
        for k in range(args.rows):
            p = k % 40
            summary = {m: rnd.random() for m, u in METRIC_UNITS.items() if u}
            summary.update(collision=False, complete=True, success=rnd.random() < 0.9, failure=None)
            results.append({"key": f"p{p + 1}-trial{k // 40 + 1}", "group": f"K.k1={p % 8},K.v_max={p // 8}",
                            "status": "ok", "message": None, "seed": k // 40 + 1,
                            "overrides": [f"K.k1={p % 8}", f"K.v_max={p // 8}"],
                            "seeds": {"plant.seed": 1, "S1.bias_seed": 2, "S2.bias_seed": 3},
                            "wall_time": rnd.random(), "step_time": rnd.random(), "summary": summary})
        t.rewrite(results)
        t0 = time.perf_counter()
        sweep_table(Path(tmp))
        dt = time.perf_counter() - t0
        size = t.path.stat().st_size
    print(f"sweep table of {args.rows} trials ({size / 1e6:.2f} MB trials.csv, 40 points): {dt * 1e3:.0f} ms")
    return {"rows": args.rows, "bytes": size, "seconds": dt}


def estimate(args) -> dict:
    """10,000 trials on 100 workers from the measured figures."""
    m = json.loads(Path(args.source).read_text())
    st, sw = m["storage"], m["sweep"]
    n, workers = 10_000, 100
    # a 60 s Table I trial: its whole time in a worker (load, FMU instantiation,
    # stepping, writing) from the storage run, plus what the sweep measured
    # outside the worker per trial (scheduling, returning the files, the client)
    per_trial = st["default"]["trial_wall_s"] + sw["outside_worker_s"]
    wall = n * per_trial / workers
    default_bytes = st["default"]["folder_bytes"]
    all_bytes = st["all"]["folder_bytes"]
    results_rate = workers / per_trial          # trials finishing per second
    out = {"trials": n, "workers": workers, "per_trial_s": per_trial, "wall_s": wall,
           "storage_default_GB": n * default_bytes / 1e9, "storage_all_GB": n * all_bytes / 1e9,
           "storage_csv_GB": n * st["all"]["csv_bytes"] / 1e9,
           "client_results_per_s": results_rate, "client_MB_per_s": results_rate * default_bytes / 1e6,
           "sweep_table_s": m.get("table", {}).get("seconds", sw["sweep_table_10000_rows_s"])}
    print(f"10,000 trials of 60 s on 100 workers: {per_trial:.2f} s per trial -> {wall / 60:.1f} min; "
          f"storage {out['storage_default_GB']:.1f} GB default, {out['storage_all_GB']:.1f} GB --record all "
          f"(CSV of all signals: {out['storage_csv_GB']:.0f} GB); the client receives "
          f"{results_rate:.1f} trials/s = {out['client_MB_per_s']:.1f} MB/s; "
          f"sweep table of 10,000 rows {out['sweep_table_s']:.2f} s")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    s = sub.add_parser("storage")
    s.add_argument("--stop-time", type=float, default=60.0)
    w = sub.add_parser("sweep")
    w.add_argument("--trials", type=int, default=200)
    w.add_argument("--stop-time", type=float, default=10.0)
    w.add_argument("--workers", type=int, default=2)
    w.add_argument("--on", choices=("dask", "dask-cluster", "pool"), default="dask",
                   help="a Dask LocalCluster the campaign starts (local:N, default), one running "
                        "before the campaign starts (dask-cluster), or the campaign's process pool")
    w.add_argument("--dask-defaults", action="store_true",
                   help="Dask workers with dask's malloc trim threshold and timers (BASE_CONFIG)")
    g = sub.add_parser("gil")
    g.add_argument("--seconds", type=float, default=3.0)
    g.add_argument("--repeat", type=int, default=3)
    o = sub.add_parser("overhead")
    o.add_argument("--trials", type=int, default=5)
    o.add_argument("--stop-time", type=float, default=10.0)
    o.add_argument("--no-reuse", action="store_true", help="new FMU instances for every trial")
    t = sub.add_parser("table")
    t.add_argument("--rows", type=int, default=10_000)
    e = sub.add_parser("estimate")
    e.add_argument("--from", dest="source", required=True, help="JSON with 'storage' and 'sweep' results")
    for p in (s, w, o, t, e, g):
        p.add_argument("--json", type=Path, default=None, help="merge the figures into this JSON file")
    args = ap.parse_args()
    out = {"storage": storage, "sweep": sweep, "overhead": overhead, "table": table, "estimate": estimate,
           "gil": gil}[args.what](args)
    if args.json:
        data = json.loads(args.json.read_text()) if args.json.is_file() else {}
        data[args.what] = out
        args.json.write_text(json.dumps(data, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
