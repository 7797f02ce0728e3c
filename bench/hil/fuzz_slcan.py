"""A seeded fuzzer for hil/_slcan.c under AddressSanitizer and UBSan: random SLCAN-like
bytes into ``dispatch`` (also with a feedback block's ``fast`` tables of random slots,
ODrive feedback lines among them), random positions, ids, DLCs and payloads into
``put_frame`` and ``put_torques``, random payloads and field specifications into
``le_decode``, random plans (axes, slots, indices, kinds) into ``health`` and ``pull``,
random can.Message objects into ``feed``. Every call returns or
raises ValueError/OverflowError; the sanitizers report any read or write outside a
buffer and any undefined behaviour.

    gcc -std=c99 -O1 -g -fsanitize=address,undefined -fno-omit-frame-pointer -ffp-contract=off \\
        -shared -fPIC -I$(python3 -c "import sysconfig; print(sysconfig.get_paths()['include'])") \\
        hil/_slcan.c -o /tmp/asan/_slcan.cpython-311-x86_64-linux-gnu.so
    ASAN_OPTIONS=detect_leaks=0 LD_PRELOAD=$(gcc -print-file-name=libasan.so):$(gcc -print-file-name=libubsan.so) \\
        .venv/bin/python bench/hil/fuzz_slcan.py /tmp/asan/_slcan.cpython-311-x86_64-linux-gnu.so --iterations 200000
"""
from __future__ import annotations

import argparse
import importlib.util
import math
import random
import struct
import sys
from array import array

import can


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("module", help="the sanitized build of hil/_slcan.c")
    ap.add_argument("--iterations", type=int, default=200000)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    spec = importlib.util.spec_from_file_location("_slcan", args.module)
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    rng = random.Random(args.seed)
    alphabet = b"tTrRzZ0123456789ABCDEFabcdefG\r\a \x00\xff"
    msg = can.Message()
    frames = 0
    table = {k: (lambda mm, now: None) for k in range(2048)}
    for _ in range(args.iterations):
        buf = bytearray(rng.choice(alphabet) for _ in range(rng.randrange(80)))
        try:
            frames += m.dispatch(buf, rng.randrange(1, 9), table, msg, 0.0)[0]
        except ValueError:
            pass
        out = bytearray(rng.randrange(40))
        try:
            m.put_frame(out, rng.randrange(-2, 40), rng.randrange(1 << 30), rng.randrange(-1, 10), rng.random() < .5,
                        bytes(rng.randrange(256) for _ in range(rng.randrange(10))))
        except ValueError:
            pass
        d = bytes(rng.randrange(256) for _ in range(rng.randrange(10)))
        # (name, shift, mask, sign bit, span, kind, scale, offset, convert), as signal_codec builds them
        f = tuple((f"s{j}", rng.randrange(64), (1 << rng.randrange(1, 65)) - 1, 1 << rng.randrange(64),
                   1 << rng.randrange(1, 65), rng.randrange(3), rng.choice([1, 0.5, 2]), rng.choice([0, 0.25]),
                   lambda v, c: v) for j in range(rng.randrange(4)))
        try:
            m.le_decode(d, rng.randrange(0, 9), f, {})
        except (ValueError, OverflowError):
            pass
        frames += _fuzz_block(m, rng, table, msg)
    print(f"ok: {args.iterations} iterations of each function, {frames} frames dispatched")
    return 0


class _Reader:
    _counter = -1
    time = 0.0


class _State:
    drive_status = "unknown"
    q = 0.0
    mode = 3
    saturated_cycles = 0


def _fuzz_block(m, rng: random.Random, table: dict, msg) -> int:
    """The feedback block's functions (hil/feedback_block.py layout: 7 doubles, 12
    integers, 6 parameters per slot) on random sizes, tables, plans and lines."""
    slots = rng.randrange(0, 5)
    d = array("d", [rng.choice([0.0, math.nan, math.inf, -1.0]) for _ in range(7 * slots + rng.randrange(3))])
    i = array("q", [rng.randrange(-2, 3) for _ in range(12 * slots + rng.randrange(3))])
    p = array("d", [rng.choice([0.5, math.inf, 0.0, 1e3]) for _ in range(6 * slots + rng.randrange(3))])
    ids = array("h", [-1] * 2048)
    for _ in range(rng.randrange(8)):
        ids[rng.randrange(2048)] = rng.randrange(-1, 4 * (slots + 3))
    states = tuple(_State() for _ in range(rng.randrange(slots + 2)))
    # signal readers (hil/feedback_block.py reader_spec): three int16 fields and a 4-bit
    # counter, random lengths, bits and maps, a malformed spec among them
    fields = tuple((f"s{j}", 16 * j, 0xFFFF, 0x8000, 0x10000, 1, 1e-7, 0.0, None) for j in range(3)) + \
        (("Counter", 48, 0xF, 0, 0x10, 0, 1, 0, None),)
    readers = tuple((_Reader(), fields, {}, rng.randrange(-1, 10), rng.choice(["Counter", None, "s0", "x"]),
                     rng.randrange(-1, 64), tuple((f"p{j}", rng.choice(["s0", "s1", "x"]), rng.choice([1.0, 2]), 0.0)
                                                for j in range(rng.randrange(4))), {})
                    if rng.random() < 0.9 else ("bad",) for _ in range(rng.randrange(3)))
    fast = (ids, d, i, p, {8: "CLOSED_LOOP_CONTROL", 1: "IDLE"}, states, readers)
    hot = [k for k in range(2048) if ids[k] >= 0]
    lines = []
    for _ in range(rng.randrange(12)):
        cid = rng.choice(hot) if hot and rng.random() < 0.8 else rng.randrange(2048)
        dlc = rng.randrange(9)
        data = struct.pack("<ff", rng.uniform(-1e3, 1e3), rng.choice([0.0, math.nan, 1e38])) if rng.random() < 0.5 \
            else bytes(rng.randrange(256) for _ in range(8))
        lines.append(b"r%03X%d\r" % (cid, dlc) if rng.random() < 0.1 else b"t%03X%d" % (cid, dlc) + data[:dlc].hex().encode() + b"\r")
    n = 0
    try:
        n = m.dispatch(bytearray(b"".join(lines)), rng.randrange(1, 16), table, msg, rng.random(), fast)[0]
    except (ValueError, TypeError):
        pass
    for line in lines[:3]:                    # the same frames as can.Message objects (feed)
        fm = can.Message(arbitration_id=rng.choice(hot) if hot else 0, is_remote_frame=rng.random() < 0.1,
                         data=bytes(rng.randrange(256) for _ in range(rng.randrange(9))))
        if rng.random() < 0.05:
            fm.data = bytearray(rng.randrange(9, 65))
        try:
            n += bool(m.feed(fast, fm, rng.random()))
        except (ValueError, TypeError):
            pass
    naxes = rng.randrange(6)
    valid, high = [False] * naxes, [rng.choice([math.inf, 0.0, 1]) for _ in range(naxes)]
    age = array("d", [0.0] * rng.randrange(naxes + 2))
    plan = tuple((rng.randrange(-1, naxes + 2), rng.randrange(-1, slots + 2), _State()) for _ in range(rng.randrange(5)))
    try:
        m.health(d, i, p, plan, rng.random(), rng.random() < 0.5, 0.5, 0.01, 1.0, high, valid, age, array("d", [0.0]))
    except (IndexError, TypeError):
        pass
    out = array("d", [0.0] * rng.randrange(6))
    plan = tuple((rng.randrange(-1, 7), rng.randrange(-1, 9), rng.choice([None, {}, {"a": 1.0}, [0.5, True], _State()]),
                  rng.choice([rng.randrange(-1, 8 * slots + 2), "a"]), rng.random()) for _ in range(rng.randrange(6)))
    try:
        m.pull(out, plan, d, age, tuple(rng.random() for _ in range(rng.randrange(4))))
    except (IndexError, TypeError, ValueError, AttributeError):
        pass
    buf = bytearray(rng.randrange(100))
    k = rng.randrange(4)
    try:
        m.put_torques(buf, rng.randrange(-2, 100), tuple(rng.randrange(0x900) for _ in range(k)),
                      [rng.choice([0.5, math.nan, 1e39, -2.0]) for _ in range(k + (rng.random() < 0.1))])
    except (ValueError, OverflowError):
        pass
    return n


if __name__ == "__main__":
    sys.exit(main())
