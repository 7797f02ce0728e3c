"""builtin:naxle/posture and builtin:naxle/circle run (scenarios/naxle, docs/naxle.md 9):
two axles give builtin:default's run bit for bit, three axles regulate the posture
on carpet and succeed on sand, and three axles follow a circle; the generated
chain validates without a warning, and a forgotten connection still warns.

The Table I criterion (E <= 5 cm at t_f = 60 s, no collision) is judged by hand
over 60 s (docs/results.md, "N axles"); these runs are 10 s, where R's reference
is still on its way. E is then bounded by the triangle inequality of eq. (4),
E <= E_k + E_d + E_s: E_k(10 s) is K's reference error, computed here by the
Python K core for the run's N alone (R's reference depends on N only through the
start from the straight frame, docs/naxle.md 3a), and
E_d + E_s, the chain's tracking and sensing error, gets the 5 cm budget of the
criterion."""
from __future__ import annotations

import json
import math
import shutil
import sys
from pathlib import Path

import pytest

from cfmmr.components.kinematic import KinematicController
from cfmmr.components.parameters import DEFAULT
from cfmmr.fmus.contract import NAXLE_NAMES, kinematic_name, plant_name
from cfmmr.orchestrator import cli
from cfmmr.orchestrator.scenario import PROJECT_FMUS, build_project_fmus

sys.path.insert(0, str(Path(__file__).resolve().parent / "fmu_sources"))
import cfmu  # noqa: E402

T = 10.0                   # [s] the runs' stop time
BUDGET = 0.05              # [m] E_d + E_s: the Table I criterion's 5 cm


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory) -> Path:
    """The two-axle and the two- and three-axle FMUs, and the hand-written Integrator and Gain."""
    out = tmp_path_factory.mktemp("fmus")
    build_project_fmus([*PROJECT_FMUS, *NAXLE_NAMES, *(f(n) for n in (2, 3) for f in (kinematic_name, plant_name))],
                       out)
    for path in cfmu.fmus().values():
        shutil.copy(path, out / path.name)
    return out


def run(fmu_dir: Path, out: str, scenario: str, *overrides: str, stop_time: float = T) -> dict:
    argv = ["run", scenario, "--fmu-dir", str(fmu_dir), "--stop-time", str(stop_time), "--out", out, "-q"]
    for item in overrides:
        argv += ["--set", item]
    assert cli.main(argv) == 0
    assert json.loads((Path(out) / "run.json").read_text())["status"] == "ok"
    summary = Path(out) / "summary.json"           # only with the Table I metrics
    return json.loads(summary.read_text()) if summary.is_file() else {}


def reference_error(t: float, n_axles: int) -> float:
    """E_k(t) = |p_r(t) - p_d| of K's ideal reference integrator for n_axles, posture
    regulation of params.task."""
    task, dt = DEFAULT.task, 1.0 / DEFAULT.rates.control_rate
    k = KinematicController(n_axles=n_axles)
    k.reset(task.x0, task.y0, task.phi0)
    out = k.outputs()
    for _ in range(round(t / dt)):
        out = k.step(dt, {"x_d": task.x_d, "y_d": task.y_d, "phi_d": task.phi_d})
    return math.hypot(out["x_r"] - task.x_d, out["y_r"] - task.y_d)


def test_two_axles_are_builtin_default_bit_for_bit(fmu_dir, tmp_path, monkeypatch):
    from cfmmr.orchestrator.recorder import read_timeseries, timeseries_path

    monkeypatch.chdir(tmp_path)
    mine = run(fmu_dir, "naxle2", "builtin:naxle/posture", "axles=2", stop_time=3.0)
    theirs = run(fmu_dir, "default", "builtin:default", stop_time=3.0)
    assert abs(mine["E"] - theirs["E"]) <= 1e-9
    a, b = (read_timeseries(timeseries_path(tmp_path / f)) for f in ("naxle2", "default"))
    for column in ("plant.x_R", "plant.y_R", "plant.phi_R", "D1.tau_left", "D2.tau_right", "S2.x_s"):
        assert list(a[column]) == list(b[column]), column


def test_fb_for_two_axles_is_table_i_test_2_bit_for_bit(fmu_dir, tmp_path, monkeypatch):
    """let.velocity_feedback = true: the generated S1 -> K.axle1, S2 -> K.axle2
    connections and K's FB integrator give builtin:table1/test2's run."""
    from cfmmr.orchestrator.recorder import read_timeseries, timeseries_path

    monkeypatch.chdir(tmp_path)
    mine = run(fmu_dir, "fb2", "builtin:naxle/posture", "axles=2", "let.velocity_feedback=true",
               stop_time=3.0)
    theirs = run(fmu_dir, "test2", "builtin:table1/test2", stop_time=3.0)
    assert mine["E"] == theirs["E"] and mine["E_k"] == theirs["E_k"]
    a, b = (read_timeseries(timeseries_path(tmp_path / f)) for f in ("fb2", "test2"))
    for column in ("K.x_r", "K.y_r", "plant.x_R", "plant.y_R", "D1.tau_left", "S2.x_s"):
        assert list(a[column]) == list(b[column]), column


def test_three_axles_regulate_the_posture_on_carpet_without_a_collision(fmu_dir, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    s = run(fmu_dir, "carpet", "builtin:naxle/posture", "axles=3")
    e_k = reference_error(T, 3)
    assert s["E_k"] == pytest.approx(e_k, abs=1e-6)        # the FMU's R reference is the core's
    assert s["collision"] is False
    assert s["E"] <= e_k + BUDGET, (s["E"], e_k)


def test_three_axles_succeed_on_sand(fmu_dir, tmp_path, monkeypatch):
    """Table I test 5 for three axles, 60 s: the trial succeeds by the criterion of
    orchestrator/metrics.py (E below FAILURE_DISTANCE, no collision), with K's
    reference unchanged by the soil. Before the inner axle was anchored on its rear
    neighbour (components/fusion/naxle.py) this run ended at E = 1.0 m
    (docs/results.md, "N = 3 on sand")."""
    from cfmmr.orchestrator.metrics import FAILURE_DISTANCE

    monkeypatch.chdir(tmp_path)
    s = run(fmu_dir, "sand", "builtin:naxle/posture", "axles=3", "plant.terrain=sand",
            stop_time=DEFAULT.task.stop_time)
    assert s["collision"] is False
    assert s["E_k"] == pytest.approx(reference_error(DEFAULT.task.stop_time, 3), abs=1e-6)
    assert s["E"] < FAILURE_DISTANCE and s["success"] is True, s


def _validate(fmu_dir: Path, scenario: str, capsys, *overrides: str) -> str:
    argv = ["validate", scenario, "--fmu-dir", str(fmu_dir)]
    for item in overrides:
        argv += ["--set", item]
    assert cli.main(argv) == 0
    captured = capsys.readouterr()
    return captured.out + captured.err


@pytest.mark.parametrize("n", [2, 3])
def test_the_generated_chain_validates_without_a_warning(fmu_dir, capsys, n):
    """The end roles' inputs of the side without a neighbour are constants
    (scenarios/naxle/posture.toml), so nothing an axle does not read warns."""
    text = _validate(fmu_dir, "builtin:naxle/posture", capsys, f"axles={n}")
    assert "warning" not in text.replace("0 warning(s)", ""), text
    assert text.rstrip().endswith("0 warning(s)")


def test_a_forgotten_connection_of_an_input_the_role_reads_still_warns(fmu_dir, tmp_path, capsys):
    """The file without its S_k -> D_k+1 block (the front neighbour's pose for the
    frame wrench): D2 and D3 read front_x, front_y, front_phi and warn; D1 (the
    front role, which does not read them) does not."""
    from cfmmr.orchestrator.scenario import builtin

    block = ('[[for.connections]]\nfrom = "S{k}"\nto = "D{k + 1}"\n'
             'map = { x_s = "front_x", y_s = "front_y", phi_s = "front_phi" }\n')
    text = builtin.path("naxle/posture").read_text()
    assert text.count(block) == 1
    (tmp_path / "forgot.toml").write_text(text.replace(block, ""))
    out = _validate(fmu_dir, str(tmp_path / "forgot.toml"), capsys, "axles=3")
    warned = [line for line in out.splitlines() if "unconnected input" in line]
    assert [line.split("instances.")[1].split(":")[0] for line in warned] == ["D2", "D3"], out
    for line in warned:
        assert "3 unconnected input(s)" in line and all(f"front_{q} = 0.0" in line for q in ("x", "y", "phi"))
    assert out.rstrip().endswith("2 warning(s)")


def test_three_axles_follow_a_circle(fmu_dir, tmp_path, monkeypatch):
    from cfmmr.orchestrator.recorder import read_timeseries, timeseries_path

    monkeypatch.chdir(tmp_path)
    # as for builtin:examples/curve: r_e = r_w, so that the test is about the tracking
    run(fmu_dir, "circle", "builtin:naxle/circle", "plant.carpet_rolling_radius_deficit=0")
    r_c, v_c = 2.0, 0.1                        # the file's let values
    w = v_c / r_c
    cols = read_timeseries(timeseries_path(tmp_path / "circle"))
    assert len(cols["time"]) == round(T * DEFAULT.rates.control_rate) + 1
    assert not any(cols["plant.collision"])
    for t, x, y in zip(cols["time"], cols["plant.x_R"], cols["plant.y_R"]):
        # R (ground truth, the midpoint of C1 and C3) stays on the circle and goes round
        # it with D: within 1.5 cm radially (1.0 cm measured; 0.55 cm while the inner
        # axle reported its EKF covariance, docs/results.md "N axles") and 0.01 rad
        assert abs(math.hypot(x, y) - r_c) < 0.015
        assert abs(math.atan2(y, x) - w * t) < 0.01


def test_a_sweep_of_axles_tables_every_point_s_seed_variables(fmu_dir):
    """trials.csv's seed columns come from every sweep point's scenario: S3's bias seed
    exists only at axles=3, and the trial seed sets it there (orchestrator/trial.py)."""
    from cfmmr.orchestrator.campaign import Trial, table_layout

    trials = [Trial(key=f"p{n}", scenario="builtin:naxle/posture", overrides=(f"axles={n}",), seed=1)
              for n in (2, 3)]
    layout = table_layout(trials, fmu_dir)
    assert layout["seed_variables"] == ["plant.seed", "S1.bias_seed", "S2.bias_seed", "S3.bias_seed"]
    assert layout["swept"] == ["axles"]


def test_the_s_chain_replayed_on_the_recorded_sensors_gives_the_recorded_estimates(fmu_dir, tmp_path,
                                                                                   monkeypatch):
    """bench/naxle_fusion_replay.py (docs/results.md, "N axles"): the Python cores
    NaxleSensorFusion, re-run on a 3-axle run's recorded encoders and strains in the
    run's order, give the native FMUs' recorded estimates S1..S3 to rounding: a
    closed-loop differential check of the C core with its inner axle anchored (the
    composed covariance included, since the end axles' fusions read it), and what
    makes the replay's diagnosis numbers those of the run."""
    import importlib.util

    import numpy as np

    from cfmmr.orchestrator.recorder import read_timeseries, timeseries_path

    monkeypatch.chdir(tmp_path)
    run(fmu_dir, "three", "builtin:naxle/posture", "axles=3", stop_time=3.0)
    path = Path(__file__).resolve().parents[2] / "bench" / "naxle_fusion_replay.py"
    spec = importlib.util.spec_from_file_location("naxle_fusion_replay", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    cols, est, _ = module.replay(tmp_path / "three")
    rec = read_timeseries(timeseries_path(tmp_path / "three"))
    assert est.shape == (len(rec["time"]), 3, 3)
    for j in range(3):
        for q, name in enumerate(("x_s", "y_s", "phi_s")):
            assert np.abs(est[:, j, q] - rec[f"S{j + 1}.{name}"]).max() < 1e-9, (j, name)
    # the fusion acts: without it (OD) the estimates differ from the recorded ones
    od = module.replay(tmp_path / "three", od=True)[1]
    assert np.abs(od - est).max() > 1e-3
