"""A failing trial is reported and the other trials of the campaign complete:
a scenario variant with a bad parameter, and a trial whose worker process dies
hard (a tiny pythonfmu FMU that calls os._exit in doStep), through the process
pool and through a Dask LocalCluster (worker processes on loopback)."""
from __future__ import annotations

from pathlib import Path

import campaign_fmus
import dask
import distributed
import pytest

from cfmmr.orchestrator.campaign import Trial, run_campaign
from cfmmr.orchestrator.campaign_table import read_trials
from cfmmr.orchestrator.table1 import scenario_dir

STOP = 0.3
TEST1 = scenario_dir() / "test1.toml"


@pytest.fixture(scope="module")
def fmu_dir() -> Path:
    from cfmmr.fmus.cmd_build import ensure_built

    paths = ensure_built()
    return Path(next(iter(paths.values()))).parent


@pytest.fixture(scope="module")
def bomb_scenario(tmp_path_factory) -> Path:
    """Table I test 1 plus an unconnected Bomb instance (exit_code = 0: harmless)."""
    folder = tmp_path_factory.mktemp("bomb")
    campaign_fmus.build(folder, "Bomb", campaign_fmus.BOMB)
    return campaign_fmus.scenario_with(folder, TEST1, "bomb", "Bomb", "exit_code = 0")


def _by_key(results):
    return {r["key"]: r for r in results}


def test_a_bad_parameter_fails_its_trial_only(tmp_path, fmu_dir):
    trials = [
        Trial("good", str(TEST1), seed=1, group="test1", stop_time=STOP),
        # K1 must be positive (DynamicController raises ValueError naming it).
        Trial("bad", str(TEST1), overrides=("D1.K1=-1.0",), seed=2, group="test1",
              stop_time=STOP),
        Trial("good2", str(TEST1), seed=3, group="test1", stop_time=STOP),
    ]
    res = _by_key(run_campaign(trials, tmp_path, workers=2, fmu_dir=fmu_dir, quiet=True))
    assert res["bad"]["status"] == "failed"
    assert res["bad"]["summary"] is None
    assert "D1" in res["bad"]["message"]                      # names the instance
    assert (tmp_path / "bad" / "trial.json").is_file()        # recorded, so resume skips it
    # its row in the results table says so, with no metrics
    rows = {r["key"]: r for r in read_trials(tmp_path)[0]}
    assert rows["bad"]["status"] == "failed" and rows["bad"]["message"] == res["bad"]["message"]
    assert rows["bad"]["E"] is None and rows["bad"]["D1.K1"] == -1.0
    assert rows["good"]["E"] == res["good"]["summary"]["E"]
    for key in ("good", "good2"):
        assert res[key]["status"] == "ok", res[key]["message"]
        assert res[key]["summary"]["t_final"] == pytest.approx(STOP)


def test_a_dying_worker_process_fails_its_trial_only_pool(tmp_path, fmu_dir, bomb_scenario):
    trials = [Trial(f"ok{k}", str(bomb_scenario), seed=k, group="g", stop_time=STOP)
              for k in (1, 2)]
    trials.insert(1, Trial("dies", str(bomb_scenario), overrides=("bomb.exit_code=3",), seed=9,
                           group="g", stop_time=STOP))
    res = _by_key(run_campaign(trials, tmp_path, workers=2, fmu_dir=fmu_dir, quiet=True))
    assert res["dies"]["status"] == "failed"
    assert "worker process died" in res["dies"]["message"]
    for key in ("ok1", "ok2"):
        assert res[key]["status"] == "ok", res[key]["message"]
        assert res[key]["summary"]["t_final"] == pytest.approx(STOP)
    # Resume: the dead trial is recorded as finished (failed) and not retried.
    seen: list[str] = []
    again = run_campaign(trials, tmp_path, workers=2, fmu_dir=fmu_dir, quiet=True,
                         on_result=lambda r: seen.append(r["key"]))
    assert seen == [] and [r["status"] for r in again] == ["ok", "failed", "ok"]


def test_a_dying_worker_process_fails_its_trial_only_dask(tmp_path, fmu_dir, bomb_scenario):

    trials = [Trial("ok1", str(bomb_scenario), seed=1, group="g", stop_time=STOP),
              Trial("dies", str(bomb_scenario), overrides=("bomb.exit_code=3",), seed=9,
                    group="g", stop_time=STOP)]
    # One lost worker is enough to give up on a task (the default retries it on
    # three more workers, each of which dies the same way).
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      host="127.0.0.1", dashboard_address=None) as cluster:
            res = _by_key(run_campaign(trials, tmp_path, dask_address=cluster.scheduler_address,
                                       fmu_dir=fmu_dir, quiet=True))
    assert res["dies"]["status"] == "failed"
    assert res["dies"]["message"].startswith("dask: ")
    assert res["ok1"]["status"] == "ok", res["ok1"]["message"]
    assert res["ok1"]["summary"]["t_final"] == pytest.approx(STOP)


def test_a_bad_parameter_failure_names_the_parameter(tmp_path, fmu_dir):
    (res,) = run_campaign([Trial("bad", str(TEST1), overrides=("D1.K1=-1.0",), seed=2,
                                 group="test1", stop_time=STOP)],
                          tmp_path, workers=1, fmu_dir=fmu_dir, quiet=True)
    assert res["status"] == "failed"
    assert "K1" in res["message"]
