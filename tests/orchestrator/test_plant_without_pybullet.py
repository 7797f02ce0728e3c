"""A CfmmrPlant FMU in a host whose Python has no pybullet: fmi2Instantiate fails with its
one clear line, and every later call on the instance fails cleanly with one line too
(no "internal error", no traceback). The host is FMPy in a subprocess whose Python
path holds a `pybullet` module that raises what a missing one raises."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

from pythonfmu.enums import Fmi2Status

from cfmmr.fmus.cmd_build import ensure_built
from cfmmr.fmus.runtime.slave import CoreSlave

NO_PYBULLET = "No module named 'pybullet'"

HOST = textwrap.dedent("""
    import json, sys
    from fmpy import simulate_fmu
    messages = []
    def logger(env, instance, status, category, message):
        messages.append([status, message.decode() if isinstance(message, bytes) else message])
    try:
        simulate_fmu(sys.argv[1], stop_time=0.02, step_size=0.01, logger=logger)
        outcome = "simulated"
    except Exception as exc:
        outcome = f"{type(exc).__name__}: {exc}"
    print(json.dumps({"outcome": outcome, "messages": messages}))
""")


def test_the_plant_fmu_in_a_python_without_pybullet_says_so_once(tmp_path):
    plant = ensure_built(names=["CfmmrPlant"])["CfmmrPlant"]
    block = tmp_path / "no_pybullet"
    block.mkdir()
    (block / "pybullet.py").write_text(f"raise ModuleNotFoundError({NO_PYBULLET!r}, name='pybullet')\n")
    env = dict(os.environ, PYTHONPATH=str(block))
    done = subprocess.run([sys.executable, "-c", HOST, str(plant)], env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.splitlines()[-1])
    assert report["outcome"] == "Exception: Failed to instantiate model"
    texts = [m for _, m in report["messages"]]
    assert texts == [f"CfmmrPlant: cannot instantiate: {NO_PYBULLET}"], texts
    assert "Traceback" not in done.stderr


class _Broken(CoreSlave):
    """A generated slave whose spec cannot be read: its setup fails as the plant's does."""

    spec_file = "no_such_spec.json"


def test_every_call_after_a_failed_instantiate_is_one_line(tmp_path):
    s = _Broken(instance_name="plant", resources=str(tmp_path))
    first = [m.msg for m in s.log_queue]
    assert len(first) == 1 and first[0].startswith("plant: cannot instantiate: ")
    s.log_queue.clear()
    calls = [
        lambda: s.setup_experiment(0.0, 1.0),
        lambda: s.enter_initialization_mode(),
        lambda: s.exit_initialization_mode(),
        lambda: s.set_real([0], [1.0]),
        lambda: s.get_real([0]),
        lambda: s.get_integer([0]),
        lambda: s.get_boolean([0]),
        lambda: s.do_step(0.0, 0.01),
    ]
    for call in calls:
        call()
        lines = [(m.status, m.msg) for m in s.log_queue]
        s.log_queue.clear()
        assert len(lines) == 1, lines
        status, text = lines[0]
        assert status == Fmi2Status.error and "internal error" not in text
        assert text.startswith("plant: cannot instantiate: ") and text.endswith(
            "; only fmi2Reset, fmi2Terminate and fmi2FreeInstance are possible")
    # the shim's empty get (delivering the log queue) adds nothing
    assert s.get_real([]) == [] and s.log_queue == []
    s.terminate()
    assert [m.msg for m in s.log_queue if "internal error" in m.msg] == []
