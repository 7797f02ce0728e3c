"""The HIL loop's master step in C (GatewaySlave.bind_native, Master.step on the C loop):

- a lockstep emulated run records the same bits in every column on the master's C
  loop as on its Python loop (the Python loop is the reference: the same schedule,
  the same values; lockstep is deterministic), and run.json says which loop ran;
- a failure inside the gateway's callbacks (its push, step, pull of the outputs) is
  the same ``SlaveError``, with the same message, on both loops, and an exception
  that is not an Exception (KeyboardInterrupt) goes through as it does in Python.
"""
from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

STOP = 1.5


def _run(tmp_path, loop: str, monkeypatch, name: str):
    from cfmmr.hil.config import load_gateway_config
    from cfmmr.hil.run import run_hil
    from cfmmr.orchestrator.scenario import load_scenario
    from tests.hil.conftest import config_text

    monkeypatch.setenv("CFMMR_MASTER_LOOP", loop)
    path = tmp_path / f"gw-{name}.toml"
    path.write_text(config_text("odrive", channel=f"native-{name}"))
    cfg = load_gateway_config(path)
    scenario = load_scenario("builtin:default", stop_time=STOP, build=True)
    res = run_hil(scenario, cfg, out_dir=tmp_path / name, emulate=True, lockstep=True)
    assert res.status == "ok", res.message
    info = json.loads((tmp_path / name / "run.json").read_text())
    return pq.read_table(tmp_path / name / "timeseries.parquet"), info


def test_the_c_loop_records_the_python_loop_s_bits(tmp_path, monkeypatch):
    py, info_py = _run(tmp_path, "python", monkeypatch, "py")
    c, info_c = _run(tmp_path, "auto", monkeypatch, "c")
    assert info_py["loop"]["master_loop"] == "python" and info_c["loop"]["master_loop"] == "native"
    assert py.column_names == c.column_names and py.num_rows == c.num_rows == round(STOP / 0.01) + 1
    x = py.column("plant.x_R").to_numpy()
    assert abs(x[-1] - x[0]) > 0.01          # the closed loop moved (the comparison is not of constants)
    for col in py.column_names:
        a, b = py.column(col).to_numpy(), c.column(col).to_numpy()
        assert a.dtype == b.dtype and np.array_equal(a.view(np.uint8), b.view(np.uint8)), col


def _master(loop: str, tmp_path, name: str):
    """A master over the default scenario with a gateway slave on emulated lockstep
    drives (not armed: the failure paths need no motion)."""
    from cfmmr.hil.config import check_ports, load_gateway_config
    from cfmmr.hil.emulator.harness import Harness
    from cfmmr.hil.emulator.plant import CfmmrPlantAdapter
    from cfmmr.hil.run import _plant_parameters
    from cfmmr.hil.slave import GatewaySlave
    from cfmmr.orchestrator.master import Master
    from cfmmr.orchestrator.scenario import load_scenario
    from tests.hil.conftest import config_text

    path = tmp_path / f"gw-{name}.toml"
    path.write_text(config_text("odrive", channel=f"native-fail-{name}"))
    cfg = load_gateway_config(path)
    scenario = load_scenario("builtin:default", stop_time=1.0, build=True)
    bindings = check_ports(cfg, scenario)
    ports = {b.axis: (b.torque_input, b.position_output) for b in bindings}
    plant = CfmmrPlantAdapter(None, ports=ports, **_plant_parameters(scenario, cfg.replaces))
    harness = Harness(cfg, plant, lockstep=True, plant_dt=scenario.step_size)
    slave = GatewaySlave(harness.gateway, scenario, bindings, ground_truth=lambda: plant.extra,
                         start_values={k: float(v) for k, v in plant.extra.items() if isinstance(v, (int, float))})
    return harness, slave, Master(scenario, slaves={cfg.replaces: slave}, loop=loop)


def _failure(loop: str, where: str, exc: BaseException, tmp_path) -> tuple[str, BaseException]:
    """The exception of the gateway's second step ("write"), of its push of the torques
    before it ("push") or of its pull of the outputs after it ("pull"), raised by
    ``Master.step()``; and the loop that ran."""
    harness, slave, master = _master(loop, tmp_path, f"{loop}-{where}-{type(exc).__name__}")
    calls, fail_at = [0], [2 if where == "write" else None]

    def failing(fn):
        def call() -> None:
            calls[0] += 1
            if calls[0] == fail_at[0]:
                raise exc
            fn()
        return call
    try:
        if where == "write":
            harness.gateway.write = failing(harness.gateway.write)
        else:
            orig = slave.bind

            def bind(*a):
                push, pull = orig(*a)
                return (failing(push), pull) if where == "push" else (push, failing(pull))
            slave.bind = bind
        master.initialize()
        if where != "write":
            fail_at[0] = calls[0] + 2      # the pushes / pulls of initialize are the same on both loops
        with pytest.raises(BaseException) as info:
            for _ in range(3):
                master.step()
        assert master.tick == 1, "the second step failed"
        return master.loop_used, info.value
    finally:
        master.terminate()
        harness.close()


@pytest.mark.parametrize("where, message", [
    ("write", "instance plant at t = 0.01 s: do_step(t=0.01, h=0.01): RuntimeError: the bus went away"),
    ("push", "instance plant at t = 0.01 s: do_step(t=0.01, h=0.01): RuntimeError: the bus went away"),
    ("pull", "instance plant at t = 0.02 s: get outputs: RuntimeError: the bus went away")])
def test_a_failing_gateway_callback_is_the_same_error_on_both_loops(where, message, tmp_path):
    from cfmmr.orchestrator.slave import SlaveError
    used_py, e_py = _failure("python", where, RuntimeError("the bus went away"), tmp_path)
    used_c, e_c = _failure("auto", where, RuntimeError("the bus went away"), tmp_path)
    assert (used_py, used_c) == ("python", "native")
    assert isinstance(e_py, SlaveError) and isinstance(e_c, SlaveError)
    assert str(e_py) == str(e_c) == message


@pytest.mark.parametrize("where", ["write", "push", "pull"])
def test_a_keyboard_interrupt_in_a_gateway_callback_goes_through_on_the_c_loop(where, tmp_path):
    exc = KeyboardInterrupt()
    used, e = _failure("auto", where, exc, tmp_path)
    assert used == "native" and e is exc
