"""``[[for]]`` blocks generate instances and connections from an index range
(orchestrator/scenario/loops.py, docs/scenario-format.md "Generated instances"):
the generated sets for N = 2, 3, 5 equal hand-written lists, ``--set axles=N``
re-generates, a more derived file still wins over a generated value, and every
error names the template's file:line. Resolution only: no FMU is read."""
from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from cfmmr.orchestrator import cli
from cfmmr.orchestrator.scenario import ScenarioError, load_scenario


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)        # problems name files relative to the working directory


# a chain: K, one D per axle (role by position), each D fed by K and by its front
# neighbour, a plant written after the blocks
CHAIN = '''\
step_size = 0.1
stop_time = 1.0
axles = 3

[instances.K]
fmu = "K.fmu"

[[for]]
index = "j"
last = { expr = "axles" }

[for.instances."D{j}"]
fmu = "D.fmu"
parameters = { role = { expr = "'front' if j == 1 else ('rear' if j == axles else 'inner')" }, k = { expr = "10 * j" } }

[for.instances.K.parameters]
"axle{j}.v_s" = 0.0

[[for.connections]]
from = "K.axle{j}"
to = "D{j}"
vars = ["x_r", "y_r"]

[[for]]
first = 2
last = { expr = "axles" }

[[for.connections]]
from = "D{j - 1}"
to = "D{j}"
map = { x = "front_x" }

[[for.connections]]
from = "D{j}.x"
to = "plant.axle{j}.u"

[instances.plant]
fmu = "P.fmu"
'''


def write(tmp_path: Path, text: str, name: str = "chain.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def expected(n: int) -> tuple[list[str], dict, list[str]]:
    """The chain for n axles, written out by hand."""
    names = ["K", *(f"D{j}" for j in range(1, n + 1)), "plant"]
    roles = {1: "front", n: "rear"}
    params = {"K": {f"axle{j}.v_s": 0.0 for j in range(1, n + 1)}, "plant": {}}
    params.update({f"D{j}": {"role": roles.get(j, "inner"), "k": 10 * j} for j in range(1, n + 1)})
    conns = [c for j in range(1, n + 1) for c in (f"K.axle{j}.x_r -> D{j}.x_r", f"K.axle{j}.y_r -> D{j}.y_r")]
    for j in range(2, n + 1):
        conns += [f"D{j - 1}.x -> D{j}.front_x", f"D{j}.x -> plant.axle{j}.u"]
    return names, params, conns


@pytest.mark.parametrize("n", [2, 3, 5])
def test_the_generated_instances_and_connections_are_the_hand_written_chain(tmp_path, n):
    s = load_scenario(write(tmp_path, CHAIN), overrides=[f"axles={n}"], validate=False)
    names, params, conns = expected(n)
    assert list(s.instances) == names          # generated ones at their block's place, plant after
    assert {k: v.parameters for k, v in s.instances.items()} == params
    assert [f"{c.src}.{c.src_var} -> {c.dst}.{c.dst_var}" for c in s.connections] == conns


def test_the_file_s_own_axles_is_the_default(tmp_path):
    s = load_scenario(write(tmp_path, CHAIN), validate=False)
    assert list(s.instances) == expected(3)[0]


def test_generated_values_carry_the_template_s_line(tmp_path):
    s = load_scenario(write(tmp_path, CHAIN), overrides=["axles=5"], validate=False)
    lines = CHAIN.splitlines()
    line = {text: n for n, text in enumerate(lines, start=1)}
    assert s.locations["instances.D4.fmu"].line == line['fmu = "D.fmu"']
    assert s.locations["instances.D4.parameters.k"].line == line[lines[13]] == 14
    neighbour = [i for i, c in enumerate(s.connections) if c.dst == "D4" and c.dst_var == "front_x"]
    assert s.locations[f"connections[{neighbour[0]}]"].line == line['map = { x = "front_x" }']


def test_a_more_derived_file_wins_over_a_generated_value_and_may_add_its_own_block(tmp_path):
    write(tmp_path, CHAIN)
    child = write(tmp_path, '''\
        extends = "chain.toml"
        instances.D2.parameters.k = 0.5

        [[for]]
        last = { expr = "axles" }
        [for.instances."D{j}".parameters]
        robust = false
        ''', "child.toml")
    s = load_scenario(child, overrides=["axles=4"], validate=False)
    assert s.instances["D2"].parameters["k"] == 0.5            # the child's, over its base's template
    assert s.instances["D3"].parameters["k"] == 30
    assert all(s.instances[f"D{j}"].parameters["robust"] is False for j in range(1, 5))
    s = load_scenario(child, overrides=["axles=4", "D3.k=7"], validate=False)
    assert s.instances["D3"].parameters["k"] == 7                # --set over both


def test_an_empty_range_generates_nothing(tmp_path):
    s = load_scenario(write(tmp_path, CHAIN.replace('first = 2', 'first = { expr = "axles + 1" }')),
                      validate=False)
    assert not [c for c in s.connections if c.dst_var == "front_x"]


def test_literal_braces_and_f_string_fmu_names(tmp_path):
    s = load_scenario(write(tmp_path, '''\
        step_size = 0.1
        stop_time = 1.0
        axles = 4
        [instances.K]
        fmu = { expr = "f'K_{axles}axles.fmu'" }
        [[for]]
        index = "m"
        first = 0
        last = 1
        [for.instances."A{m}"]
        fmu = "A.fmu"
        parameters = { label = "{{m}} = {m}", half = { expr = "m / 2" } }
        '''), validate=False)
    assert s.instances["K"].fmu.name == "K_4axles.fmu"
    assert s.instances["A1"].parameters == {"label": "{m} = 1", "half": 0.5}


@pytest.mark.parametrize("value, where", [("9", "--set"), ("1", "--set"), ("2.5", "--set")])
def test_axles_outside_2_to_8_is_an_error_naming_the_file_s_line(tmp_path, value, where):
    path = write(tmp_path, CHAIN)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides=[f"axles={value}"], validate=False)
    errors = [str(p) for p in info.value.errors]
    assert len(errors) == 1, errors          # nothing generated from it is reported again
    if value == "2.5":
        assert errors[0] == "--set: axles: axles must be an integer, got 2.5 (hint: write e.g. 2)"
    else:
        assert errors[0] == (f"--set: axles: axles = {value} is outside 2..8 (hint: the N-axle architecture has "
                             "2 to 8 axles (components/kinematic/arc.py MAX_AXLES); the scenario's own axles = 3 "
                             "is at chain.toml:3)")


@pytest.mark.parametrize("value", [9, 1])
def test_axles_9_or_1_in_a_file_is_exit_2_at_its_line(tmp_path, capsys, value):
    write(tmp_path, CHAIN.replace("axles = 3", f"axles = {value}"))
    assert cli.main(["validate", "chain.toml", "--no-build"]) == 2
    err = capsys.readouterr()
    text = err.out + err.err
    assert f"chain.toml:3: axles: axles = {value} is outside 2..8" in text
    assert "Traceback" not in text


def errors_of(tmp_path: Path, text: str) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, text), validate=False)
    return [str(p) for p in info.value.errors]


def test_errors_in_blocks_name_the_template_s_file_and_line(tmp_path):
    errors = errors_of(tmp_path, '''\
        step_size = 0.1
        stop_time = 1.0
        axles = 3

        [[for]]
        last = { expr = "axels" }

        [[for]]
        last = { expr = "axles" }

        [for.instances."D{j + }"]
        fmu = "D.fmu"

        [[for]]
        last = 2
        fisrt = 1

        [for.instances."E{j}"]
        fmu = "E.fmu"
        parameters = { k = { expr = "j / (j - 2)" }, fmuu = 1 }
        description = 3

        [[for]]
        last = 1
        [for.instances."F{j}"]
        fmu = "F.fmu"
        fmuu = "x"
        ''')
    assert errors == [
        "chain.toml:6: for[0].last: unknown name 'axels' in expression (hint: did you mean 'axles'?)",
        "chain.toml:11: for[1]: syntax error in expression 'j +': invalid syntax (at j = 1)",
        "chain.toml:16: for[2].fisrt: unknown key 'fisrt' in a [[for]] block (hint: did you mean 'first'?)",
        "chain.toml:20: instances.E2.parameters.k: cannot evaluate '2 / (2 - 2)': division by zero",
        "chain.toml:27: instances.F1.fmuu: unknown key 'fmuu' in instance 'F1' (at j = 1) "
        "(hint: did you mean 'fmu'?)",
    ]


def test_bad_ranges_are_errors_at_their_line(tmp_path):
    errors = errors_of(tmp_path, '''\
        step_size = 0.1
        stop_time = 1.0
        [[for]]
        last = 1.5
        [[for]]
        first = 1
        last = 100000
        [[for]]
        index = "pi"
        last = 1
        [[for]]
        first = 1
        ''')
    assert errors == [
        "chain.toml:4: for[0].last: last of a [[for]] block must be an integer, got 1.5 "
        "(hint: e.g. first = 1, last = { expr = \"axles - 1\" })",
        "chain.toml:7: for[1].last: [[for]] from 1 to 100000 would generate 100000 copies; at most 1000",
        "chain.toml:9: for[2].index: invalid index name 'pi' (hint: an index is an identifier that is not a let "
        "name, a top-level key, params, pi or a function)",
        "chain.toml:11: for[3]: for[3] has no 'last' (hint: add last = ... (an integer or an expression, "
        "e.g. last = { expr = \"axles\" }))",
    ]


def test_a_generated_problem_is_reported_once_for_all_index_values(tmp_path):
    errors = errors_of(tmp_path, CHAIN.replace('vars = ["x_r", "y_r"]', 'vars = "x_r"'))
    assert len(errors) == 1 and errors[0].startswith("chain.toml:19: connections[0].vars: vars must be a list")


@pytest.mark.parametrize("expr, value", [
    ("1 < 2 <= 2", True), ("1 < 2 < 2", False), ("'a' == 'a' and 2 != 3", True), ("1 > 2 or 3 >= 4", False),
    ("'front' if 1 == 1 else 'rear'", "front"), ("f'S{1 + 1}'", "S2"), ("not (1 == 2)", True),
])
def test_comparisons_conditionals_and_f_strings(tmp_path, expr, value):
    s = load_scenario(write(tmp_path, f'step_size = 0.1\nstop_time = 1.0\n[instances.A]\nfmu = "A.fmu"\n'
                                      f'parameters = {{ v = {{ expr = "{expr}" }} }}\n'), validate=False)
    assert s.instances["A"].parameters["v"] == value


@pytest.mark.parametrize("expr, message", [
    ("1 < 'a'", "cannot compare in \\\"1 < 'a'\\\": int Lt str"),
    ("1 if 2 else 3", "the condition of '1 if 2 else 3' must be true or false, got 2"),
    ("1 and 2", "and/or take true or false in '1 and 2', got 1"),
    ("f'{1!r}'", "an f-string in \\\"f'{1!r}'\\\" takes plain {name} fields, no !r or :format"),
])
def test_ill_typed_comparisons_and_conditions_are_errors(tmp_path, expr, message):
    errors = errors_of(tmp_path, f'step_size = 0.1\nstop_time = 1.0\n[instances.A]\nfmu = "A.fmu"\n'
                                 f'parameters = {{ v = {{ expr = "{expr}" }} }}\n')
    assert len(errors) == 1 and errors[0].startswith("chain.toml:5: instances.A.parameters.v: "), errors
    assert message.replace('\\"', '"') in errors[0]
