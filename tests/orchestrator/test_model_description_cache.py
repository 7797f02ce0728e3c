"""One modelDescription parse per FMU file and process (orchestrator/model_description.py):
a campaign worker's trials, the scenario's validation and every instance's slave read
through the one cache, so two trials of Table I test 1 (six instances of four FMUs)
parse each of the four files once; a rebuilt file (new mtime) is parsed again.

Runs in a fresh interpreter: the cache is per process, and other tests fill it."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cfmmr.orchestrator.table1 import scenario_dir

_CHILD = r"""
import collections, json, os, sys
from pathlib import Path
import fmpy
counts = collections.Counter()
real = fmpy.read_model_description
def counting(filename, *args, **kwargs):
    counts[os.path.basename(str(filename))] += 1
    return real(filename, *args, **kwargs)
fmpy.read_model_description = counting
from cfmmr.orchestrator.trial import Trial, run_trial
scenario, fmu_dir, out = sys.argv[1], sys.argv[2], sys.argv[3]
statuses = []
for k in (1, 2):
    statuses.append(run_trial(Trial(f"t{k}", scenario, seed=k, group="g", stop_time=0.05), out, fmu_dir)["status"])
first = dict(counts)
plant = Path(fmu_dir) / "CfmmrPlant.fmu"
st = plant.stat()
os.utime(plant, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))   # "rebuilt": a new mtime
statuses.append(run_trial(Trial("t3", scenario, seed=3, group="g", stop_time=0.05), out, fmu_dir)["status"])
print(json.dumps({"statuses": statuses, "first": first, "after": dict(counts)}))
"""


@pytest.fixture(scope="module")
def fmu_copy(tmp_path_factory) -> Path:
    """The four FMUs in a folder of this module's own (the test changes a file's mtime)."""
    from cfmmr.fmus.cmd_build import ensure_built

    folder = tmp_path_factory.mktemp("fmus")
    for path in ensure_built().values():
        (folder / Path(path).name).write_bytes(Path(path).read_bytes())
    return folder


def test_each_fmu_file_is_parsed_once_per_process(fmu_copy, tmp_path):
    scenario = str(scenario_dir() / "test1.toml")
    res = subprocess.run([sys.executable, "-c", _CHILD, scenario, str(fmu_copy), str(tmp_path)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    got = json.loads(res.stdout.strip().splitlines()[-1])
    assert got["statuses"] == ["ok", "ok", "ok"]
    names = {"KinematicController.fmu", "DynamicController.fmu", "SensorFusion.fmu", "CfmmrPlant.fmu"}
    # two trials, six instances (D1, D2 and S1, S2 share a file), the validation: one parse each
    assert got["first"] == dict.fromkeys(names, 1)
    # after the plant's file changed, it alone is read again
    assert got["after"] == {**dict.fromkeys(names, 1), "CfmmrPlant.fmu": 2}
