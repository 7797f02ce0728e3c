"""Preallocated per-axis feedback arrays that the C frame path (hil/_slcan.c
``dispatch`` / ``feed`` with ``fast``, ``health``, ``pull``) and the Python one share.

An axis whose profile decodes its cyclic feedback in C (the ODrive profile:
Encoder_Estimates and Heartbeat) keeps the numbers of its :class:`AxisState` in one
slot of a :class:`FeedbackBlock`: three ``array.array`` objects (doubles, integers,
the axis' parameters), allocated once per gateway. :class:`BlockAxisState` is that
slot seen as an ``AxisState``: every field the C path writes is a property over
the arrays, so the Python decoders (the reference, and the path for rare frames:
a remote or short frame, a refused reading, Get_Error, TxSdo) and every reader of
``p.state`` (health, start-up, the gateway slave, status) see the one copy. A
cycle's decode then writes a few doubles in place instead of running a Python
handler per frame (bench/RESULTS.md "HIL loop: feedback decode and health in C";
tests/hil/test_feedback_block.py compares it bit for bit, on hand-checked and random
frames, with gateways whose axes keep a plain AxisState and decode every frame in
Python: what every axis does without hil/_slcan.c or with ``CFMMR_HIL_FEEDBACK=python``,
:func:`in_use`).

The layout constants below are hil/_slcan.c's enums; change both together.
"""
from __future__ import annotations

import os
from array import array
from typing import Any

from . import can_compat
from .profiles.base import AxisState

# doubles per slot
D_Q, D_QD, D_POS_TIME, D_PCT, D_R0, D_R1, D_HB_TIME, ND = range(8)
# integers per slot
(I_FB_COUNT, I_HB_COUNT, I_JUMP, I_REJ, I_HAS_RAW, I_RESETS, I_DRIVE_ERRORS, I_DRIVE_READY,
 I_HB_ERR, I_HB_STATE, I_HB_PROC, I_HB_RX, NI) = range(13)
# parameters per slot
P_K, P_MAX_SPEED, P_MAX_POS, P_JUMP_RAD, P_FB_TIMEOUT, P_HB_TIMEOUT, NP = range(7)

#: kinds in the id table (hil/_slcan.c fast_frame)
KIND_ENCODER, KIND_HEARTBEAT, KIND_READER = 1, 2, 3
FAST_IDS = 2048          # the 11-bit id space


def in_use() -> bool:
    """Whether a gateway built now keeps its ODrive axes in a block: hil/_slcan.c is in use
    and ``CFMMR_HIL_FEEDBACK`` is not ``python`` (then every axis keeps a plain
    AxisState and every frame goes through the Python decoders, as before the block)."""
    return can_compat.native() is not None and os.environ.get("CFMMR_HIL_FEEDBACK", "c") != "python"


class FeedbackBlock:
    """The slots of one gateway's block-backed axes (grown at construction only: the
    C path holds no pointer between calls, and nothing grows while the loop runs)."""

    def __init__(self) -> None:
        self.d = array("d")
        self.i = array("q")
        self.p = array("d")
        self.states: tuple[AxisState, ...] = ()
        self.max_age = array("d", [0.0])      # health()'s out[0]

    def allocate(self, params: dict[int, float]) -> int:
        """A new slot with its parameters (P_* -> value); returns its index."""
        k = len(self.states)
        self.d.extend([0.0] * ND)
        self.i.extend([0] * NI)
        row = [0.0] * NP
        for key, v in params.items():
            row[key] = float(v)
        self.p.extend(row)
        return k

    def attach(self, state: "BlockAxisState") -> None:
        self.states = self.states + (state,)

    def set_param(self, k: int, key: int, value: float) -> None:
        self.p[k * NP + key] = float(value)

    def id_table(self, entries: dict[int, int]) -> array:
        """The int16 table of 2048 entries ``dispatch`` looks frames up in: {11-bit id:
        slot * 4 + kind}, -1 elsewhere."""
        t = array("h", [-1] * FAST_IDS)
        for cid, v in entries.items():
            if not 0 <= cid < FAST_IDS:
                raise ValueError(f"fast feedback id 0x{cid:X} is not an 11-bit id")
            t[cid] = v
        return t

    def fast_args(self, ids: array, names: dict[int, str], readers: tuple = ()) -> tuple:
        """The ``fast`` argument of hil/_slcan.c ``dispatch`` for one bus; ``readers``
        the specs of its signal readers (:func:`reader_spec`)."""
        return (ids, self.d, self.i, self.p, names, self.states, readers)


def _dfield(k: int) -> property:
    def get(s: "BlockAxisState") -> float:
        return s._d[s._od + k]

    def put(s: "BlockAxisState", v: float) -> None:
        s._d[s._od + k] = v
    return property(get, put)


def _ifield(k: int) -> property:
    def get(s: "BlockAxisState") -> int:
        return s._i[s._oi + k]

    def put(s: "BlockAxisState", v: int) -> None:
        s._i[s._oi + k] = v
    return property(get, put)


def _bfield(k: int) -> property:
    def get(s: "BlockAxisState") -> bool:
        return s._i[s._oi + k] != 0

    def put(s: "BlockAxisState", v: bool) -> None:
        s._i[s._oi + k] = 1 if v else 0
    return property(get, put)


class BlockAxisState(AxisState):
    """An :class:`AxisState` whose decoded numbers live in slot ``k`` of ``block``
    (module docstring); ``raw`` is the pair (pos, vel) of the ODrive's
    Encoder_Estimates, or () before the first reading. The fields only the Python
    path writes (detail, malformed, invalid_feedback, drive_status, ...) stay
    ordinary attributes. Also holds the ODrive heartbeat's fields for its profile."""

    __slots__ = ("_d", "_i", "_od", "_oi", "block", "slot")

    def __init__(self, name: str, block: FeedbackBlock, k: int):
        self.block, self.slot = block, k
        self._d, self._i = block.d, block.i
        self._od, self._oi = k * ND, k * NI
        super().__init__(name)
        self.hb_axis_state = self.hb_axis_error = self.procedure_result = self.hb_receptions = 0
        block.attach(self)

    q = _dfield(D_Q)
    qd = _dfield(D_QD)
    pos_time = _dfield(D_POS_TIME)
    payload_change_time = _dfield(D_PCT)
    hb_time = _dfield(D_HB_TIME)
    fb_count = _ifield(I_FB_COUNT)
    hb_count = _ifield(I_HB_COUNT)
    reset_events = _ifield(I_RESETS)
    drive_errors = _ifield(I_DRIVE_ERRORS)
    jump = _bfield(I_JUMP)
    rejected_now = _bfield(I_REJ)
    drive_ready = _bfield(I_DRIVE_READY)
    hb_axis_error = _ifield(I_HB_ERR)
    hb_axis_state = _ifield(I_HB_STATE)
    procedure_result = _ifield(I_HB_PROC)
    hb_receptions = _ifield(I_HB_RX)

    @property
    def raw(self) -> tuple:
        if not self._i[self._oi + I_HAS_RAW]:
            return ()
        return (self._d[self._od + D_R0], self._d[self._od + D_R1])

    @raw.setter
    def raw(self, v: tuple) -> None:
        if len(v) == 0:
            self._i[self._oi + I_HAS_RAW] = 0
            return
        if len(v) != 2:
            raise ValueError(f"{self.name}: a feedback block holds a (pos, vel) payload, got {v!r}")
        self._d[self._od + D_R0], self._d[self._od + D_R1] = v
        self._i[self._oi + I_HAS_RAW] = 1


def reader_spec(r: Any) -> tuple | None:
    """hil/_slcan.c reader_frame's view of a SignalReader (hil/profiles/dbc.py) whose
    message its LittleEndianDecoder decodes (8 bytes at most, an 11-bit id), else None:
    (reader, fields, decoded dict, length, counter signal or None, its bits, the port
    map, the values dict)."""
    dec = r._fast
    if dec is None or dec.length > 8 or r.msg.is_extended_frame or not 0 <= r.frame_id < FAST_IDS:
        return None
    return (r, dec._fields, dec.values, dec.length, r.counter_signal or None, r._bits, r._map, r.values)


def axis_params(axis: Any, k_pos: float, jump_rad: float) -> dict[int, float]:
    """The P_* parameters of an axis (what the reference reads from its AxisConfig)."""
    return {P_K: k_pos, P_MAX_SPEED: axis.feedback_max_speed_rad_s, P_MAX_POS: axis.feedback_max_position_rad,
            P_JUMP_RAD: jump_rad, P_FB_TIMEOUT: axis.feedback_timeout_s, P_HB_TIMEOUT: axis.heartbeat_timeout_s}


__all__ = ["FeedbackBlock", "BlockAxisState", "axis_params", "reader_spec", "in_use"]
