"""Every `cfmmr` command line of README.md, run as written, in README order, from an empty
folder: each exits 0 and ends with the verdict its line promises. The long ones get a
shorter `--stop-time` (LONG below); the Dask cluster line runs against a local scheduler
started for it (its address replaces the README's tcp://scheduler:8786); the emulated HIL
line runs with `--lockstep`, its manual-clock twin, because a real-time loop on a shared
machine can miss its drives' watchdog (a verdict of the machine's load, not of the
line). Those are the only changes made to a line. The two install lines of "Quick start" are what .ci/run itself does
and tests/test_wheel_install.py covers; they are checked to be exactly those.

What a line claims is checked against what its comment says: the libcosim run equals the
`--algorithm jacobi` run bit for bit, the rigid-contact run on sand succeeds with E about 1.4 cm
(run to its full 60 s here), and nothing
is written into the folder except what the lines name (runs/, dist/, test1.ssp).
"""
from __future__ import annotations

import contextlib
import math
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import distributed
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CFMMR = [sys.executable, "-m", "cfmmr.orchestrator.cli"]

INSTALL = [
    'python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/cfmmr run',
    'python3 -m venv .venv && .venv/bin/pip install -e ".[test]" && .venv/bin/python -m pytest -q',
]
#: command -> the shorter stop time it runs with here [s]
LONG = {
    "cfmmr run": 1.0,
    "cfmmr run builtin:table1/test7 --out runs/t7 --set plant.seed=3": 2.0,
    "cfmmr run builtin:table1/test1 --engine libcosim": 2.0,
    "cfmmr run builtin:table1/test1 --algorithm jacobi": 2.0,
    "cfmmr run test1.ssp": 1.0,
    "cfmmr campaign table1 --trials 5 --out runs/table1": 0.05,
    "cfmmr campaign builtin:table1/test5 --sweep D1.K2=1.0,1.5 --sweep D2.K2=1.0,1.5 --trials 3": 0.05,
    "cfmmr campaign builtin:table1/test1 --sweep K.k1=0.15,0.2,0.25 --trials 4 --dask local:2": 0.05,
    "cfmmr campaign table1 --dask tcp://scheduler:8786": 0.05,
    "cfmmr hil builtin:default --gateway builtin:hil/odrive_virtual --emulate": 2.0,
}
#: command -> arguments added besides the stop time
MORE = {"cfmmr hil builtin:default --gateway builtin:hil/odrive_virtual --emulate": ["--lockstep"]}
DASK_ADDRESS = "tcp://scheduler:8786"
#: run as written, at their own length
AS_IS = [
    "cfmmr run builtin:table1/test5 --set plant.contact=pybullet",
    "cfmmr validate builtin:table1/test3",
    "cfmmr plot runs/t7",
    "cfmmr export-csv runs/t7",
    "cfmmr info SensorFusion",
    "cfmmr build --out dist/fmus",
    "cfmmr build --fmi 3",
    "cfmmr build --axles 4",
    "cfmmr export-ssp builtin:table1/test1 -o test1.ssp",
]


def readme_lines() -> tuple[list[str], list[str]]:
    """(install lines, cfmmr commands) of the README's sh blocks, comments dropped,
    `a && b` split into its commands."""
    blocks = re.findall(r"^```sh\n(.*?)^```", README.read_text(), flags=re.M | re.S)
    install, commands = [], []
    for block in blocks:
        for line in block.splitlines():
            line = re.sub(r"\s+#.*$", "", line).strip()
            if not line:
                continue
            if line.startswith("python3 -m venv"):
                install.append(line)
                continue
            commands += [part.strip() for part in line.split("&&")]
    return install, commands


def test_every_readme_line_is_one_this_test_runs():
    install, commands = readme_lines()
    assert install == INSTALL
    assert all(c.startswith("cfmmr ") for c in commands), commands
    assert sorted(commands) == sorted([*LONG, *AS_IS])


def _verdict(stdout: str) -> str:
    return stdout.strip().splitlines()[-1]


def _folder(verdict: str) -> Path:
    """The folder of a verdict line "COMMAND VERDICT: FOLDER (DETAIL)" (DETAIL has no parentheses)."""
    return Path(re.search(r": (\S+) \([^()]*\)$", verdict).group(1))


def _scheduler():
    return distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                    dashboard_address=":0")


@pytest.mark.timeout(2700)
def test_every_readme_command_runs_from_an_empty_folder(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "CFMMR_FMU_DIR"}   # the per-user cache, as a user has
    _, commands = readme_lines()
    results: dict[str, tuple[int, str, str]] = {}
    for command in commands:
        argv = shlex.split(command)[1:] + MORE.get(command, [])
        if command in LONG:
            argv += ["--stop-time", f"{LONG[command]:g}"]
        with contextlib.ExitStack() as stack:
            if DASK_ADDRESS in argv:   # only while this line runs: its workers load the machine
                cluster = stack.enter_context(_scheduler())
                argv = [a.replace(DASK_ADDRESS, cluster.scheduler_address) for a in argv]
            done = subprocess.run(CFMMR + argv, cwd=tmp_path, env=env, capture_output=True, text=True,
                                  timeout=1800)
        assert done.returncode == 0, f"{command}: exit {done.returncode}\n{done.stdout}\n{done.stderr}"
        assert "Traceback" not in done.stderr, done.stderr
        results[command] = (done.returncode, done.stdout, done.stderr)

    def verdict(command: str) -> str:
        return _verdict(results[command][1])

    # a shortened run is not judged by the 60 s trial criterion, and says so
    assert verdict("cfmmr run").startswith("run ok (trial criterion not judged: it applies at the scenario's "
                                           "stop time 60 s, this run ended at 1 s): runs/default-")
    assert verdict("cfmmr run builtin:table1/test7 --out runs/t7 --set plant.seed=3").startswith(
        "run ok (trial criterion not judged")
    # libcosim steps Jacobi: our master stepping Jacobi gives its numbers bit for bit
    from cfmmr.orchestrator.recorder import read_timeseries

    lc = read_timeseries(tmp_path / _folder(verdict("cfmmr run builtin:table1/test1 --engine libcosim")))
    jac = read_timeseries(tmp_path / _folder(verdict("cfmmr run builtin:table1/test1 --algorithm jacobi")))
    assert sorted(lc) == sorted(jac) and len(lc["time"]) == 201
    for k in lc:
        if k == "plant.collision":   # a Boolean: libcosim cannot observe it at t0 (docs/run-folder.md)
            assert math.isnan(lc[k][0])
            np.testing.assert_array_equal(lc[k][1:], jac[k][1:], err_msg=k)
            continue
        np.testing.assert_array_equal(lc[k], jac[k], err_msg=k)
    # the rigid-contact line: at its full 60 s a trial that succeeds, E about 1.4 cm
    rigid = verdict("cfmmr run builtin:table1/test5 --set plant.contact=pybullet")
    assert rigid.startswith("run ok: "), rigid
    summary = results["cfmmr run builtin:table1/test5 --set plant.contact=pybullet"][1]
    m = re.search(r"summary: E = ([0-9.]+) m", summary)
    assert m and 0.005 < float(m.group(1)) < 0.03, summary
    assert verdict("cfmmr validate builtin:table1/test3").startswith("builtin:table1/test3: valid: ")
    assert sorted(Path(p).name for p in results["cfmmr plot runs/t7"][1].split()) == \
        ["bend.png", "errors.png", "path.png", "torques.png"]
    assert re.fullmatch(r"wrote runs/t7/timeseries.csv \([0-9.]+ MB\)", verdict("cfmmr export-csv runs/t7"))
    assert sorted(p.name for p in (tmp_path / "dist" / "fmus").iterdir()) == [
        "CfmmrPlant.fmu", "DynamicController.fmu", "KinematicController.fmu", "SensorFusion.fmu"]
    assert verdict("cfmmr run test1.ssp").startswith("run ok")
    # Table I: 7 tests x 5 trials; the sweeps: 2 x 2 points x 3 trials, 3 points x 4 trials
    for command, trials in (("cfmmr campaign table1 --trials 5 --out runs/table1", 35),
                            ("cfmmr campaign builtin:table1/test5 --sweep D1.K2=1.0,1.5 --sweep D2.K2=1.0,1.5 "
                             "--trials 3", 12),
                            ("cfmmr campaign builtin:table1/test1 --sweep K.k1=0.15,0.2,0.25 --trials 4 "
                             "--dask local:2", 12),
                            ("cfmmr campaign table1 --dask tcp://scheduler:8786", 35)):
        assert re.match(rf"campaign ok: \S+ \({trials} trials, 0 failed, {trials} run, ", verdict(command)), \
            verdict(command)
    assert verdict("cfmmr hil builtin:default --gateway builtin:hil/odrive_virtual --emulate").startswith(
        "hil ok (trial criterion not judged")
    # nothing but what the lines name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dist", "runs", "test1.ssp"]
