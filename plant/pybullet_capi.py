"""PyBullet's C client API for the plant's physics steps in C (plant/_contact.c
steps_capi): binds it once per process and tells, per physics client, whether the C
path reads the same world as pybullet's Python functions.

pybullet's extension exports Bullet's C client API (b3SubmitClientCommandAndWaitStatus
and the rest of PhysicsClientC_API.h), but maps a Python physics client id to its C
handle in a function it does not export, getPhysicsClient. Its address comes from the
extension's ELF symbol table (.symtab, kept in the PyPI wheels) and the load address of
an exported function; `bind` returns False where any of that is missing (another
platform, a stripped build, no C extension), and the plant keeps the Python API loop.

`verified` then checks, per client and body, that one state request through the C
API gives exactly the base pose and twist, joint positions and rates and link states
that pybullet's getBasePositionAndOrientation, getBaseVelocity, getJointStates and
getLinkStates give, and returns the status type of a completed request (Bullet numbers its status
enum by position, so it is read, not assumed). A plant uses the C path only after
that check (tests/plant/test_plant_native_loop.py holds both paths to the same bits).
"""
from __future__ import annotations

import ctypes
import mmap
import struct
import sys
from pathlib import Path

import numpy as np
import pybullet as pb

try:
    from . import _contact
except ImportError:             # no compiler at install
    _contact = None

_HIDDEN = "getPhysicsClient"
_EXPORTED = "b3SubmitClientCommandAndWaitStatus"
_SHT_SYMTAB, _SHT_DYNSYM = 2, 11
_STT_FUNC = 2
# Elf64_Sym: st_name, st_info, st_other, st_shndx, st_value, st_size.
_SYMBOL = np.dtype([("name", "<u4"), ("info", "u1"), ("other", "u1"), ("shndx", "<u2"),
                    ("value", "<u8"), ("size", "<u8")])
_bound: bool | None = None


def elf_symbols(path: str | Path, names: set[str]) -> dict[str, int]:
    """The values (addresses relative to the load base) of the functions `names` defined
    in the ELF64 little-endian file at `path`, from its .symtab and .dynsym; {} for any other
    file. The file is mapped, not read: of pybullet's 140 MB extension only the
    section headers, the string tables searched and the symbol tables are touched."""
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
        if data[:6] != b"\x7fELF\x02\x01":
            return {}
        shoff, = struct.unpack_from("<Q", data, 0x28)
        shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
        sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
        found: dict[str, int] = {}
        for _, kind, _, _, offset, size, link, _, _, entsize in sections:
            if kind not in (_SHT_SYMTAB, _SHT_DYNSYM) or entsize != _SYMBOL.itemsize:
                continue
            str_offset, str_size = sections[link][4], sections[link][5]
            table = np.frombuffer(data, dtype=_SYMBOL, count=size // entsize, offset=offset).copy()
            for name in names - set(found):
                # every place the name ends a string: a linker may store it as the tail
                # of a longer name
                key = name.encode() + b"\0"
                at = data.find(key, str_offset, str_offset + str_size)
                while at >= 0:
                    hit = np.flatnonzero((table["name"] == at - str_offset) & (table["shndx"] != 0)
                                         & (table["value"] != 0) & ((table["info"] & 0xF) == _STT_FUNC))
                    if hit.size:
                        found[name] = int(table["value"][hit[0]])
                        break
                    at = data.find(key, at + 1, str_offset + str_size)
            del table
        return found


def bind() -> bool:
    """Bind plant/_contact.c to the loaded pybullet's C API, once per process; False
    where that is not possible (the plant then keeps the Python API loop)."""
    global _bound
    if _bound is None:
        _bound = _bind()
    return _bound


def _bind() -> bool:
    if _contact is None or not hasattr(_contact, "capi_bind") or not sys.platform.startswith("linux"):
        return False
    path = pb.__file__
    try:
        symbols = elf_symbols(path, {_HIDDEN, _EXPORTED})
        if set(symbols) != {_HIDDEN, _EXPORTED}:
            return False
        exported = ctypes.cast(getattr(ctypes.CDLL(path), _EXPORTED), ctypes.c_void_p).value
        _contact.capi_bind(path, exported - symbols[_EXPORTED] + symbols[_HIDDEN])
    except (OSError, ValueError, AttributeError, IndexError, struct.error):
        return False            # not an ELF file this reader understands, or not loadable
    return True


def verified(client: int, body: int) -> int | None:
    """The status type of a completed state request when the C API reads body's base
    pose and twist, every joint's position and rate and every link's state exactly
    as pybullet's Python functions do; None otherwise. pybullet reads first: where it
    refuses the body, the C API is not asked (a failed request's status must not be
    read)."""
    if not bind():
        return None
    try:
        joints = list(range(pb.getNumJoints(body, physicsClientId=client)))
        info = [pb.getJointInfo(body, j, physicsClientId=client) for j in joints]
        py = (*pb.getBasePositionAndOrientation(body, physicsClientId=client),
              *pb.getBaseVelocity(body, physicsClientId=client))
        py_joints = [tuple(s[:2]) for s in pb.getJointStates(body, joints, physicsClientId=client)] if joints else []
        py_links = [tuple(s[:6]) for s in pb.getLinkStates(body, joints, 0, 0, physicsClientId=client)] if joints else []
        status, *base, qs, us, links = _contact.capi_states(client, body, [i[3] for i in info], [i[4] for i in info],
                                                            joints)
    except (pb.error, RuntimeError):
        return None
    if tuple(base) != py or list(zip(qs, us)) != py_joints or links != py_links:
        return None
    return status
