"""Campaigns on a real Dask cluster (distributed.LocalCluster, 2 worker
processes on loopback): a 3 x 2 sweep x 2 trials through `cfmmr campaign`, its
results table against the per-trial summaries, the sweep table against numpy,
the FMUs shipped to the workers; and a worker killed by its PID mid-trial, after
which the campaign completes with every trial exactly once. Short trials
(0.5 s of simulated time) of the Table I test-1 scenario over the real FMUs."""
from __future__ import annotations

import csv
import json
import math
import os
import signal
import threading
from pathlib import Path

import campaign_fmus
import dask
import distributed
import numpy as np
import pytest

from cfmmr.orchestrator import cli
from cfmmr.orchestrator.campaign import Trial, run_campaign
from cfmmr.orchestrator.campaign_dask import bundle_of, fmu_cache_dir
from cfmmr.orchestrator.campaign_table import TABLE, read_trials
from cfmmr.orchestrator.metrics import REQUIRED_SIGNALS, summary
from cfmmr.orchestrator.recorder import export_csv, read_csv, read_metadata, read_timeseries
from cfmmr.orchestrator.table1 import scenario_dir

STOP = 0.5
TEST1 = scenario_dir() / "test1.toml"
K1 = ("0.15", "0.2", "0.25")
V_MAX = ("0.25", "0.3")


@pytest.fixture(scope="module")
def fmu_dir() -> Path:
    from cfmmr.fmus.cmd_build import ensure_built

    paths = ensure_built()
    return Path(next(iter(paths.values()))).parent


def _cluster(**kw):
    return distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                    host="127.0.0.1", dashboard_address=":0", **kw)


def _metric_cell(v):
    """A summary value as trials.csv stores it (booleans 0/1, lists "; "-joined, text as is)."""
    if isinstance(v, list):
        return "; ".join(v) or None   # an empty cell reads back as None
    return int(v) if isinstance(v, bool) else v


def test_sweep_on_a_local_cluster_table_equals_the_summaries(tmp_path, fmu_dir, capsys):
    out = tmp_path / "sweep"
    argv = ["campaign", str(TEST1), "--sweep", f"K.k1={','.join(K1)}", "--sweep",
            f"K.v_max={','.join(V_MAX)}", "--trials", "2", "--stop-time", str(STOP), "-q",
            "--out", str(out)]
    with _cluster() as cluster:
        assert len(cluster.workers) == 2
        assert cli.main(argv + ["--dask", cluster.scheduler_address]) == 0
    printed = capsys.readouterr().out

    rows, units = read_trials(out)
    keys = [r["key"] for r in rows]
    assert sorted(keys) == sorted(f"p{p}-trial{k}" for p in range(1, 7) for k in (1, 2))  # each once
    assert units["E"] == "m" and units["Delta"] == "rad" and units["t_final"] == "s"
    assert units["K.k1"] == "m/s" and units["K.v_max"] == "m/s"   # from the modelDescription
    points = {(r["K.k1"], r["K.v_max"]) for r in rows}
    assert points == {(float(a), float(b)) for a in K1 for b in V_MAX}

    # The table equals each trial's summary.json and trial.json, value for value.
    for r in rows:
        folder = out / r["key"]
        s = json.loads((folder / "summary.json").read_text())
        t = json.loads((folder / "trial.json").read_text())
        assert r["status"] == t["status"] == "ok"
        for name, value in s.items():
            if name == "units":   # summary.json's units map is the table's header units
                assert all(units[k] == u for k, u in value.items() if k in units), r["key"]
                continue
            assert r[name] == _metric_cell(value), (r["key"], name)
        assert r["seed"] == t["seed"] and r["plant.seed"] == 1000 * t["seed"] + 1
        assert (r["S1.bias_seed"], r["S2.bias_seed"]) == (1000 * t["seed"] + 2, 1000 * t["seed"] + 3)
        # The default recording keeps exactly the metrics' signals at every step,
        # enough to recompute the summary from the file.
        cols = read_timeseries(folder)
        assert set(cols) == {"time", *REQUIRED_SIGNALS()}
        assert cols["time"].size == round(STOP / 0.01) + 1
        assert summary(cols) == s
        if r["key"] == "p1-trial1":   # the CSV export holds the recorded values bit for bit
            exported = read_csv(export_csv(folder, tmp_path / "p1-trial1.csv"))
            assert list(exported) == list(cols)
            for name, values in cols.items():
                assert np.array_equal(exported[name].view(np.uint64), values.view(np.uint64)), name
        # Built once, shipped: the worker ran the client's FMUs from its cache
        # folder (same bytes), and no build ever ran there.
        run = json.loads((folder / "run.json").read_text())
        _, digest = bundle_of(fmu_dir)
        for inst in ("K", "D1", "S2", "plant"):
            assert Path(run["fmus"][inst]["path"]).parent == fmu_cache_dir(digest)
            assert run["fmus"][inst]["sha256"] == read_metadata(folder)["cfmmr"]["fmus"][inst]["sha256"]
        assert not (fmu_cache_dir(digest) / ".cfmmr-build.lock").exists()

    # The sweep table: mean and sample sigma per point, against numpy on the table.
    with open(out / "sweep.csv", newline="") as f:
        sweep = list(csv.reader(f))
    header = sweep[0]
    assert "mean_E [m]" in header and "sigma_Delta [rad]" in header
    assert len(sweep) == 1 + 6
    for line in sweep[1:]:
        cells = dict(zip(header, line))
        group = [r for r in rows if r["group"] == cells["point"]]
        assert len(group) == 2 and cells["trials"] == "2" and cells["ok"] == "2"
        e = np.array([r["E"] for r in group])
        assert float(cells["mean_E [m]"]) == pytest.approx(np.mean(e), rel=1e-15)
        assert float(cells["sigma_E [m]"]) == pytest.approx(np.std(e, ddof=1), rel=1e-12)
        assert cells["point"] in printed
    assert "E [m]" in printed and "12 trials, 0 failed" in printed

    # Resume: everything finished, nothing runs, the table holds the same rows
    # (rebuilt from the trial.json files, in trial order).
    table = sorted((out / TABLE).read_text().splitlines())
    stamps = {k: (out / k / "trial.json").stat().st_mtime_ns for k in keys}
    assert cli.main(argv + ["--workers", "1"]) == 0
    assert sorted((out / TABLE).read_text().splitlines()) == table
    assert {k: (out / k / "trial.json").stat().st_mtime_ns for k in keys} == stamps


@pytest.fixture(scope="module")
def gate_scenario(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("gate")
    campaign_fmus.build(folder, "Gate", campaign_fmus.GATE)
    return campaign_fmus.scenario_with(folder, TEST1, "gate", "Gate", "hold = 0")


@pytest.mark.parametrize("results", ["client", "shared"])
def test_a_worker_killed_mid_trial_its_trial_is_rerun_once_and_counted_once(
        tmp_path, fmu_dir, gate_scenario, monkeypatch, results):
    """The victim trial holds in its Gate FMU; when it starts, its worker is
    SIGKILLed by PID; the scheduler reruns it on a live worker (allowed-failures
    = 1), and when that second attempt starts the gate opens."""
    gate = tmp_path / "gate-open"
    monkeypatch.setenv("CFMMR_TEST_GATE", str(gate))     # inherited by the worker processes
    trials = [Trial(f"t{k}", str(gate_scenario), seed=k, group="g", stop_time=STOP) for k in (1, 2, 3)]
    trials.insert(1, Trial("victim", str(gate_scenario), overrides=("gate.hold=1",), seed=9,
                           group="g", stop_time=STOP))
    starts: list[dict] = []
    killed: list[int] = []
    lock = threading.Lock()

    def on_started(event: dict) -> None:
        with lock:
            starts.append(event)
            if event["key"] != "victim":
                return
            if not killed:
                killed.append(event["pid"])
                os.kill(event["pid"], signal.SIGKILL)
            else:
                gate.write_text("")

    recorded: list[str] = []
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        with _cluster() as cluster:
            res = run_campaign(trials, tmp_path / "c", dask_address=cluster.scheduler_address,
                               fmu_dir=fmu_dir, quiet=True, on_started=on_started,
                               on_result=lambda r: recorded.append(r["key"]), dask_results=results)
    assert sorted(recorded) == ["t1", "t2", "t3", "victim"]          # each recorded once
    assert [r["status"] for r in res] == ["ok"] * 4, [r["message"] for r in res]
    victim_starts = [e for e in starts if e["key"] == "victim"]
    assert len(victim_starts) == 2                                   # rerun exactly once
    assert victim_starts[1]["pid"] != killed[0]
    assert res[1]["worker"].endswith(f":{victim_starts[1]['pid']}")  # the result is the rerun's
    assert res[1]["summary"]["t_final"] == pytest.approx(STOP)
    rows, _ = read_trials(tmp_path / "c")
    assert sorted(r["key"] for r in rows) == ["t1", "t2", "t3", "victim"]
    assert not (tmp_path / "c" / ".staging").exists()
    # the victim's numbers are those of the same trial without the Gate holding
    # it: the gate changes nothing but the wall time
    (free,) = run_campaign([Trial("free", str(gate_scenario), seed=9, group="g", stop_time=STOP)],
                           tmp_path / "free", workers=1, fmu_dir=fmu_dir, quiet=True)
    assert {k: v for k, v in free["summary"].items()} == res[1]["summary"]
    assert all(math.isfinite(v) for v in res[1]["summary"].values() if isinstance(v, float))


def test_a_dask_worker_keeps_its_fmu_instances_from_task_to_task(tmp_path, fmu_dir):
    """The warm instances of orchestrator/trial.py WORKER_SLAVES live in the worker
    process, so the second and third trial task of a worker reset them (6 each: plant,
    K, D1, D2, S1, S2) instead of making new ones, and each task returns its files."""
    from cfmmr.orchestrator.campaign_dask import PLUGIN_NAME, ShipFmus, connect, dask_trial
    from cfmmr.orchestrator.trial import Recording

    def counts():
        from cfmmr.orchestrator.trial import WORKER_SLAVES

        return WORKER_SLAVES.created, WORKER_SLAVES.reused

    with connect("local:1") as client:
        files, digest = bundle_of(fmu_dir)
        client.register_plugin(ShipFmus(files, digest), name=f"{PLUGIN_NAME}-{digest[:12]}")
        before = next(iter(client.run(counts).values()))
        results = [client.submit(dask_trial, Trial(f"t{k}", str(TEST1), seed=k + 1, stop_time=0.1),
                                 str(tmp_path), digest, Recording(), "client", pure=False).result()
                   for k in range(3)]
        after = next(iter(client.run(counts).values()))
    assert [r["status"] for r in results] == ["ok"] * 3, [r["message"] for r in results]
    assert all("timeseries.parquet" in r["files"] for r in results)
    assert (after[0] - before[0], after[1] - before[1]) == (6, 12)


def _worker_environment() -> dict:
    import os

    from distributed import get_worker

    timers = {name: get_worker().periodic_callbacks[name].callback_time
              for name in ("tick", "memory_monitor", "monitor")}
    return {"trim": os.environ.get("MALLOC_TRIM_THRESHOLD_"), "omp": os.environ.get("OMP_NUM_THREADS"),
            "timers": timers}


def test_a_local_cluster_worker_keeps_glibc_trimming_and_slow_timers(monkeypatch):
    """A "local:N" worker starts without dask's fixed malloc trim threshold but with
    dask's other pre-spawn settings, and its event-loop timers fire every 1 s (tick,
    memory monitor) and 2 s (system monitor) instead of every 20, 100 and 500 ms
    (orchestrator/campaign_dask.py NO_MALLOC_TRIM, WORKER_TIMERS)."""
    from cfmmr.orchestrator.campaign_dask import connect

    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    assert dask.config.get("distributed.nanny.pre-spawn-environ")["MALLOC_TRIM_THRESHOLD_"] == 65536
    with connect("local:1") as client:
        env = client.submit(_worker_environment, pure=False).result()
    assert env == {"trim": None, "omp": "1",
                   "timers": {"tick": 1000, "memory_monitor": 1000, "monitor": 2000}}


def test_auto_results_are_shared_on_a_local_cluster_only():
    from cfmmr.orchestrator.campaign_dask import resolve_results

    assert resolve_results("auto", "local:2") == "shared"            # this machine's processes
    assert resolve_results("auto", "tcp://10.0.0.5:8786") == "client"
    assert resolve_results("client", "local:2") == "client"          # an explicit choice stands
    assert resolve_results("shared", "tcp://10.0.0.5:8786") == "shared"
    with pytest.raises(ValueError, match="auto, client, shared"):
        resolve_results("nfs", "local:2")
