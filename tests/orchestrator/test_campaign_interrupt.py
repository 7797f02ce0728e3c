"""An interrupted `cfmmr campaign`: Ctrl-C (SIGINT to the whole process
group, as a terminal sends it) or SIGTERM (to the campaign process only, as
`kill` does) stops the campaign with one line on stderr, no traceback, exit 130
or 143, the worker processes stopped and the finished trials kept; the same
command then resumes, running only the unfinished trials; through the process
pool and through a local Dask cluster (`--dask local:2`). Two trials hold in a
Gate FMU until the test opens it, so the campaign is certainly mid-way when the
signal arrives."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import campaign_fmus
import pytest

from cfmmr.orchestrator.campaign_table import TABLE, read_trials
from cfmmr.orchestrator.table1 import scenario_dir

ROOT = Path(__file__).resolve().parents[2]
TEST1 = scenario_dir() / "test1.toml"
STOP = 0.3
#: generous bounds for a loaded 2-core machine; the test waits on events, these only stop a hang
DEADLINE = 120.0


@pytest.fixture(scope="module")
def gate_scenario(tmp_path_factory) -> Path:
    from cfmmr.fmus.cmd_build import ensure_built

    ensure_built()   # ./build/fmus, where the campaign command looks
    folder = tmp_path_factory.mktemp("gate")
    campaign_fmus.build(folder, "Gate", campaign_fmus.GATE)
    return campaign_fmus.scenario_with(folder, TEST1, "gate", "Gate", "hold = 0")


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rpartition(")")[2].split()[1]) == pid:
                out.append(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_for(predicate, what: str) -> None:
    deadline = time.monotonic() + DEADLINE
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def _rows(out: Path) -> int:
    try:
        return len(read_trials(out)[0])
    except (OSError, StopIteration):
        return 0


@pytest.mark.parametrize("signum, code, to_group, backend", [
    (signal.SIGINT, 130, True, ["--workers", "2"]),
    (signal.SIGTERM, 143, False, ["--workers", "2"]),
    (signal.SIGINT, 130, True, ["--dask", "local:2"]),   # the cluster's workers get the Ctrl-C too
])
def test_interrupted_campaign_keeps_finished_trials_and_resumes(tmp_path, gate_scenario, signum, code,
                                                                to_group, backend):
    out = tmp_path / "c"
    gate = tmp_path / "gate-open"
    env = dict(os.environ, CFMMR_TEST_GATE=str(gate))
    base = [sys.executable, "-m", "cfmmr", "campaign", str(gate_scenario), "--sweep", "gate.hold=0,1",
            "--trials", "2", "--stop-time", str(STOP), "--out", str(out), "-q"]
    cmd = base + backend
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        # p1 (hold = 0) finishes; p2 (hold = 1) waits at the gate
        _wait_for(lambda: _rows(out) == 2, "the two free trials to finish")
        workers = _children(proc.pid)
        assert workers, "the campaign has worker processes"
        if to_group:
            os.killpg(proc.pid, signum)
        else:
            os.kill(proc.pid, signum)
        stdout, stderr = proc.communicate(timeout=DEADLINE)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr and "Traceback" not in stdout
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"cfmmr campaign: interrupted ({signal.Signals(signum).name}): "
                               f"2 finished trials kept in {out}")
    _wait_for(lambda: not any(_alive(p) for p in workers), "the workers to be stopped")
    finished = {r["key"]: r for r in read_trials(out)[0]}
    assert sorted(finished) == ["p1-trial1", "p1-trial2"]
    stamps = {k: (out / k / "trial.json").stat().st_mtime_ns for k in finished}
    assert not (out / "p2-trial1" / "trial.json").exists()

    # Resume with the gate open: only p2 runs; p1 is not touched. (Through the
    # process pool in every case: the campaign folder does not depend on the backend.)
    gate.write_text("")
    again = subprocess.run(base + ["--workers", "2"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=DEADLINE)
    assert again.returncode == 0, again.stderr
    assert "4 trials, 0 failed" in again.stdout
    assert {k: (out / k / "trial.json").stat().st_mtime_ns for k in finished} == stamps
    rows = read_trials(out)[0]
    assert sorted(r["key"] for r in rows) == ["p1-trial1", "p1-trial2", "p2-trial1", "p2-trial2"]
    for r in rows:
        assert r["status"] == "ok"
        s = json.loads((out / r["key"] / "summary.json").read_text())
        assert r["E"] == s["E"] and r["t_final"] == s["t_final"] == pytest.approx(STOP)
    assert (out / TABLE).read_text().count("\n") == 1 + 4
