"""Reset and reuse of FMU instances (orchestrator/fmu_slave.py, slave_pool.py, trial.py).

The reference is a fresh instance: a run of a reset instance must give the same
recorded table (pyarrow ``equals``: every value, bit for bit) and the same
summary as the same run of a new one. Shown for the CFMMR scenario (Table I
test 1, shortened) with the FMI 2.0 Python plant FMU (pythonfmu) and the native
K, D, S as FMI 2.0 and as FMI 3.0, and on a small C FMU against closed forms.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "fmu_sources"))
import cfmu  # noqa: E402

from cfmmr.orchestrator.master import Master  # noqa: E402
from cfmmr.orchestrator.open_slave import new_slave  # noqa: E402
from cfmmr.orchestrator.slave import Slave, SlaveError  # noqa: E402
from cfmmr.orchestrator.slave_pool import SlavePool  # noqa: E402
from cfmmr.orchestrator.table1 import scenario_dir  # noqa: E402
from cfmmr.orchestrator.trial import WORKER_SLAVES, Trial, run_trial  # noqa: E402

STOP = 1.0
TEST1 = scenario_dir() / "test1.toml"
FMI3 = {"K": "KinematicController", "D1": "DynamicController", "D2": "DynamicController",
        "S1": "SensorFusion", "S2": "SensorFusion"}


@pytest.fixture(scope="module")
def fmu_dir() -> Path:
    from cfmmr.fmus.cmd_build import ensure_built

    paths = ensure_built()
    ensure_built(Path(next(iter(paths.values()))).parent, list(FMI3.values()), fmi=3)
    return Path(next(iter(paths.values()))).parent


def _fmi3_scenario(tmp_path: Path) -> str:
    path = tmp_path / "test1_fmi3.toml"
    lines = [f'extends = "{TEST1}"']
    for inst, name in FMI3.items():
        lines += [f"[instances.{inst}]", f'fmu = "{name}.fmi3"']
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.mark.parametrize("version", ["fmi2", "fmi3"])
def test_a_reset_instance_runs_bit_identical_to_a_fresh_one(version, tmp_path, fmu_dir):
    """Trial a (seed 1) on new instances, b (seed 2) and c (seed 1) on the same
    instances reset: c equals a exactly; b differs (the seeds reach the FMUs)."""
    scenario = str(TEST1) if version == "fmi2" else _fmi3_scenario(tmp_path)
    WORKER_SLAVES.release()
    reused0 = WORKER_SLAVES.reused
    out = tmp_path / "out"
    res = [run_trial(Trial(k, scenario, seed=s, group="g", stop_time=STOP), str(out), str(fmu_dir))
           for k, s in (("a", 1), ("b", 2), ("c", 1))]
    assert [r["status"] for r in res] == ["ok"] * 3, [r["message"] for r in res]
    assert WORKER_SLAVES.reused - reused0 == 2 * 6   # b and c: plant, K, D1, D2, S1, S2 reset
    if version == "fmi3":
        assert "KinematicController.fmi3.fmu" in (out / "c" / "run.json").read_text()
    a, b, c = (pq.read_table(out / k / "timeseries.parquet") for k in "abc")
    assert a.num_rows == int(STOP / 0.01) + 1
    assert a.equals(c)
    assert not a.equals(b)
    summary = [json.loads((out / k / "summary.json").read_text()) for k in "ac"]
    assert summary[0] == summary[1]
    WORKER_SLAVES.release()


def test_other_fmu_files_or_no_reuse_give_fresh_instances(tmp_path, fmu_dir):
    WORKER_SLAVES.release()
    out = str(tmp_path / "out")
    r0 = WORKER_SLAVES.reused
    run_trial(Trial("a", str(TEST1), seed=1, stop_time=0.05), out, str(fmu_dir))
    run_trial(Trial("b", _fmi3_scenario(tmp_path), seed=1, stop_time=0.05), out, str(fmu_dir))
    assert WORKER_SLAVES.reused == r0   # K, D, S are other files: all instances new
    run_trial(Trial("c", str(TEST1), seed=1, stop_time=0.05), out, str(fmu_dir), reuse_instances=False)
    assert WORKER_SLAVES.reused == r0
    WORKER_SLAVES.release()


def _integrator_run(master: Master, n: int) -> list[float]:
    master.initialize()
    ys = [master.values(["A.y"])[0]]
    for _ in range(n):
        master.step()
        ys.append(master.values(["A.y"])[0])
    master.terminate()
    return ys


def test_reset_reapplies_the_parameters_of_the_next_run():
    """Integrator y = y0 + u t: a kept instance reset with u = 2 then u = -1 gives
    each closed form; the pool hands out the same object."""
    pool = SlavePool()
    h, n = 0.25, 4   # exact binary fractions: y is exact
    got = []
    objects = []
    for u in (1.0, 2.0, -1.0):
        sc = cfmu.scenario({"A": ("Integrator", {"u": u})}, [], step_size=h, stop_time=n * h, outputs=["A.y"])
        with pool.reusing(sc):
            m = Master(sc, record=["A.y"])
            objects.append(m.slaves["A"])
            got.append(_integrator_run(m, n))
    assert got == [[u * k * h for k in range(n + 1)] for u in (1.0, 2.0, -1.0)]
    assert objects[0] is objects[1] is objects[2]
    assert (pool.created, pool.reused) == (1, 2)
    pool.release()
    assert objects[0]._fmu is None


def test_slave_reset_close_and_defaults():
    sc = cfmu.scenario({"A": ("Integrator", {"u": 3.0})}, [], step_size=0.5, stop_time=1.0)
    s = new_slave("A", sc.instances["A"])
    with pytest.raises(SlaveError, match="reset before instantiate"):
        s.reset()
    s.instantiate()
    s.setup(0.0, 1.0)
    s.enter_initialization()
    s.exit_initialization()
    s.step_function()(0.0, 0.5)
    assert s.get(["y"]) == [1.5]
    s.reset()                              # back to Instantiated with u = 3 set again
    s.setup(0.0, 1.0)
    s.enter_initialization()
    s.exit_initialization()
    assert s.get(["y"]) == [0.0]
    s.do_step(0.0, 0.5)
    assert s.get(["y"]) == [1.5]
    s.close()
    s.close()                              # idempotent
    assert s._fmu is None

    class Plain(Slave):
        name, variables, feedthrough = "P", {}, {}
        calls: list[str] = []

        def instantiate(self): ...
        def setup(self, start_time, stop_time=None): ...
        def enter_initialization(self): ...
        def exit_initialization(self): ...
        def set(self, values): ...
        def get(self, names): return []
        def do_step(self, t, h): self.calls.append("step")
        def terminate(self): self.calls.append("terminate")
        def free(self): self.calls.append("free")

    p = Plain()
    assert p.step_function() == p.do_step
    with pytest.raises(SlaveError, match="cannot be reset"):
        p.reset()
    p.close()
    p.close()
    assert p.calls == ["terminate", "free"]
