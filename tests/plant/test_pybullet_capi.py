"""plant/pybullet_capi.py: the ELF symbol lookup against a library compiled here
(its hidden function's address as the library itself reports it; functions only), the verification
that refuses a body the C API cannot read, and plant/_contact.c steps_capi's errors
for a disconnected client and for arguments that disagree (an exception, no crash)."""
from __future__ import annotations

import ctypes
import subprocess
import sys
from pathlib import Path

import pybullet as pb
import pytest
from external import need

from cfmmr.plant import pybullet_capi

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the C API loop is built for Linux only")

LIBRARY = r"""
__attribute__((visibility("hidden"))) int hidden_increment(int x) { return x + 1; }
__attribute__((visibility("hidden"))) int long_name_hidden_increment(int x) { return x + 2; }
void *hidden_address(void) { return (void *)&hidden_increment; }
int call_both(int x) { return hidden_increment(x) + long_name_hidden_increment(x); }
int exported_counter = 3;
"""


@pytest.fixture(scope="module")
def library(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cc = need("cc", "compiles the ELF library the symbol lookup reads")
    d = tmp_path_factory.mktemp("elf")
    (d / "lib.c").write_text(LIBRARY)
    subprocess.run([cc, "-shared", "-fPIC", "-O0", "-o", str(d / "lib.so"), str(d / "lib.c")], check=True,
                   capture_output=True, text=True)
    return d / "lib.so"


def test_a_hidden_functions_address_is_found_as_the_library_reports_it(library: Path) -> None:
    names = {"hidden_increment", "long_name_hidden_increment", "hidden_address"}
    found = pybullet_capi.elf_symbols(library, names | {"no_such_symbol", "exported_counter"})
    assert set(found) == names          # an absent name and a variable are left out
    lib = ctypes.CDLL(str(library))
    lib.hidden_address.restype = ctypes.c_void_p
    bias = ctypes.cast(lib.hidden_address, ctypes.c_void_p).value - found["hidden_address"]
    assert bias + found["hidden_increment"] == lib.hidden_address()
    # the name that is also the tail of a longer one resolves to its own function
    assert found["long_name_hidden_increment"] != found["hidden_increment"]
    increment = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int)(bias + found["long_name_hidden_increment"])
    assert increment(40) == 42


def test_a_file_that_is_not_elf64_has_no_symbols(tmp_path: Path) -> None:
    (tmp_path / "x.so").write_bytes(b"MZ" + bytes(100))
    assert pybullet_capi.elf_symbols(tmp_path / "x.so", {"getPhysicsClient"}) == {}


@pytest.fixture
def bound() -> None:
    if not pybullet_capi.bind():
        pytest.skip("this pybullet has no symbol table (test_plant_native_loop.py reports it)")


def test_verification_accepts_a_body_and_refuses_one_that_is_not_there(bound) -> None:
    c = pb.connect(pb.DIRECT)
    try:
        body = pb.createMultiBody(
            baseMass=1.0, baseCollisionShapeIndex=pb.createCollisionShape(pb.GEOM_SPHERE, radius=0.1, physicsClientId=c),
            linkMasses=[0.5], linkCollisionShapeIndices=[-1], linkVisualShapeIndices=[-1],
            linkPositions=[(0, 0, 0.3)], linkOrientations=[(0, 0, 0, 1)], linkInertialFramePositions=[(0, 0, 0)],
            linkInertialFrameOrientations=[(0, 0, 0, 1)], linkParentIndices=[0], linkJointTypes=[pb.JOINT_REVOLUTE],
            linkJointAxis=[(0, 1, 0)], physicsClientId=c)
        assert pybullet_capi.verified(c, body) is not None
        assert pybullet_capi.verified(c, body + 7) is None
    finally:
        pb.disconnect(c)


def test_steps_capi_raises_for_a_disconnected_client_and_for_disagreeing_arguments(bound) -> None:
    from cfmmr.plant import _contact

    c = pb.connect(pb.DIRECT)
    pb.disconnect(c)
    with pytest.raises(RuntimeError, match="not connected"):
        _contact.measure_capi(c, 0, [0], [], [], 0)
    with pytest.raises(RuntimeError, match="not connected"):
        _contact.steps_capi(1, c, 0, [], [], [], pb.TORQUE_CONTROL, pb.WORLD_FRAME, [], [], [], None, None, {}, 0)
    with pytest.raises(ValueError, match="disagree"):   # two controlled dofs, one torque
        _contact.steps_capi(1, c, 0, [], [], [6, 7], pb.TORQUE_CONTROL, pb.WORLD_FRAME, [0.1], [], [], None, None, {},
                            0)
    with pytest.raises(ValueError, match="at most"):
        _contact.steps_capi(1, c, 0, list(range(65)), [], [], pb.TORQUE_CONTROL, pb.WORLD_FRAME, [], [], [], None,
                            None, {}, 0)
