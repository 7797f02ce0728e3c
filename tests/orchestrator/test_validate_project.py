"""The built-in scenarios and the paper's seven tests against the project's
four FMUs: from the contract's modelDescription writer (fast, no build), and
against built FMUs (fmus.cmd_build.ensure_built). Building needs only this
package (the Python FMUs carry it): a failure there is a failure, not a skip."""
from __future__ import annotations

from pathlib import Path

import pytest

from cfmmr.orchestrator import cli
from cfmmr.orchestrator.scenario import PROJECT_FMUS, ScenarioError, load_scenario

DATA = Path(__file__).resolve().parent / "data"
SCENARIOS = ["builtin:default", "builtin:cfmmr_base", *sorted(str(p) for p in (DATA / "table1").glob("*.toml")),
             *(f"builtin:table1/test{n}" for n in range(1, 8))]


@pytest.fixture(scope="module")
def contract_mds(tmp_path_factory):
    from fmpy import read_model_description

    from cfmmr.fmus.contract import spec
    from cfmmr.fmus.modeldescription import model_description

    specs = {name: spec(name) for name in PROJECT_FMUS}
    out = tmp_path_factory.mktemp("contract")
    mds = {}
    for name, s in specs.items():
        xml = out / f"{name}.xml"
        xml.write_bytes(model_description(s, "{00000000-0000-0000-0000-000000000000}", "test"))
        mds[name] = read_model_description(str(xml), validate=True)
    return mds


@pytest.mark.parametrize("source", SCENARIOS)
def test_scenarios_are_valid_against_the_contract(contract_mds, source):
    s = load_scenario(source, model_descriptions=contract_mds)
    assert s.warnings == []                  # every input is connected or set
    assert "plant.x_R" in s.outputs and "D1.tau_left" in s.outputs and "K.x_r" in s.outputs
    assert not any("*" in o for o in s.outputs)


def test_a_miswired_project_scenario_names_the_problems(contract_mds, tmp_path):
    (tmp_path / "bad.toml").write_text(
        'extends = "builtin:default"\n'
        '[instances.K.parameters]\n'
        'k11 = 0.1\n'
        '[[connections]]\n'
        'from = "S1.x_s"\n'
        'to = "plant.axle1.tau_left"\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "bad.toml", model_descriptions=contract_mds)
    text = [str(p) for p in info.value.errors]
    assert text[0].endswith("bad.toml:3: instances.K.parameters.k11: KinematicController (K) has no variable "
                            "'k11' (hint: did you mean 'k1'?)")
    assert text[1].endswith("bad.toml:6: connections[65]: unit mismatch: S1.x_s is in m, "
                            "plant.axle1.tau_left is in N.m (hint: connect variables of the same unit "
                            "(or convert in an FMU))")
    assert len(text) == 2      # the new feed replaced D1.tau_left -> plant.axle1.tau_left: not fed twice


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    from cfmmr.fmus.cache import default_fmu_dir

    existing = default_fmu_dir()   # the per-user cache `cfmmr run` uses, if already built
    if all((existing / f"{n}.fmu").is_file() for n in PROJECT_FMUS):
        return existing
    from cfmmr.fmus.cmd_build import ensure_built

    out = tmp_path_factory.mktemp("fmus")
    ensure_built(out, list(PROJECT_FMUS))
    return out


def test_builtin_default_validates_with_the_built_fmus(fmu_dir, capsys):
    code = cli.main(["validate", "builtin:default", "--fmu-dir", str(fmu_dir), "--no-build"])
    out, err = capsys.readouterr()
    assert code == 0, out + err
    assert out.strip() == ("builtin:default: valid: 'default', 6 instances, 66 connections, h = 0.01 s, "
                           "stop = 60 s, gauss-seidel, 0 warning(s)")


def test_info_on_a_project_fmu(fmu_dir, capsys):
    code = cli.main(["info", "KinematicController", "--fmu-dir", str(fmu_dir), "--causality", "input"])
    out, _ = capsys.readouterr()
    assert code == 0
    row = next(l for l in out.splitlines() if l.startswith("kappa_d "))
    assert row.split()[:6] == ["kappa_d", "input", "continuous", "Real", "1/m", "0.0"]
