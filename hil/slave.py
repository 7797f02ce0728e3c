"""The gateway as an orchestrator ``Slave``: it takes the replaced instance's
place (``Master(scenario, slaves={"plant": GatewaySlave(...)})``).

Variables:
* inputs: the plant torque inputs the scenario connects (``axle1.tau_left`` ...),
  bound to the axes by their ``torque_port`` (``D1.tau_left`` -> its connection);
* outputs: the encoder angles bound by ``position_port`` (``axle1.theta_left`` ...)
  = the last valid decoded feedback, held when invalid (never zeroed);
  ``strain1..N`` (``seg<k>.strain1..N`` on an N-axle plant): from ``[[signal]]`` entries when ``gateway.strain = "signals"``,
  otherwise held at their start values (the scenario still runs; S then sees a
  straight frame -- documented in docs/hardware.md);
* diagnostics: ``<axis>.tau_applied``, ``<axis>.saturated``, ``<axis>.valid``,
  ``<axis>.age``, ``gw_mode``;
* emulation only: ``ground_truth`` outputs (x_R, ... of the emulated plant) so a
  run against emulated drives can be scored like a co-simulation.

Step semantics: the loop calls ``gateway.poll()`` before ``master.step()``; in
``do_step`` the torques set for this tick go through the safety chain and onto
the bus. Outputs do not depend on inputs within a step (no feedthrough): the
feedback is what arrived before the tick (one-cycle transport delay).

``bind`` (the master's per-cycle path) pre-binds every output to where its value
lives (an axis' state, a gateway list, a signal reader, the ground truth) in
typed groups: ``pull`` is one loop per group, with no closure call per variable,
and the ground truth is read once per cycle (a consistent snapshot of the rig
process' shared array), not once per variable.

``bind_native`` describes the same exchange for the master's loop in C
(orchestrator/_hotloop.c): the gateway's push, do_step and pull as C function
pointers (ctypes callbacks with the fmi2SetReal / fmi2DoStep / fmi2GetReal
signatures) over the master's own buffers, so that one ``Master.step()`` is one
call of the C loop for the five controller FMUs and the gateway between them
(docs/hardware.md "The loop's cost"). A callback never lets an exception escape
into C: it keeps it and returns fmi2Error, and the master raises it where the
Python loop would (the same ``SlaveError``).
"""
from __future__ import annotations

import ctypes
import math
import re
from array import array
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..orchestrator.slave import (NATIVE_TYPES, NativeExchange, NativeTransfer, Slave, SlaveError, VariableInfo,
                                  function_address)

from . import can_compat
from .config import GatewayConfig, GatewayConfigError, PortBinding
from .feedback_block import D_Q, ND, BlockAxisState
from .gateway import Gateway
from ..orchestrator.problems import Problem


#: the plant's strain outputs: strain<i> (two axles), seg<k>.strain<i> (N axles)
_STRAIN = re.compile(r"(seg\d+\.)?strain\d+$")


class GatewaySlave(Slave):
    def __init__(self, gateway: Gateway, scenario: Any, bindings: Sequence[PortBinding],
                 ground_truth: Callable[[], Mapping[str, float]] | None = None,
                 start_values: Mapping[str, float] | None = None):
        cfg: GatewayConfig = gateway.cfg
        self.name = cfg.replaces
        self.gateway = gateway
        self._truth = ground_truth
        starts = dict(start_values or {})
        vr = 0
        self.variables: dict[str, VariableInfo] = {}
        self._in_axis: dict[str, int] = {}
        self._out_src: dict[str, Callable[[], float]] = {}
        # output name -> (group, *where): how bind()'s pull reads it without a call per variable
        self._where: dict[str, tuple] = {}

        def add(name: str, causality: str, typ: str, start: Any, src: Callable[[], float] | None = None,
                where: tuple | None = None) -> None:
            nonlocal vr
            self.variables[name] = VariableInfo(name, causality, typ, vr, start)
            vr += 1
            if src is not None:
                self._out_src[name] = src
                self._where[name] = where if where is not None else ("call", src)

        for b in bindings:
            i = gateway.axis_index(b.axis)
            if b.torque_input:
                add(b.torque_input, "input", "Real", 0.0)
                self._in_axis[b.torque_input] = i
            if b.position_output:
                p = gateway.profiles[i]
                start = float(starts.get(b.position_output, 0.0))
                add(b.position_output, "output", "Real", start, self._theta_source(p, start),
                    ("theta", p.state, start))
        connected = {c.src_var for c in scenario.connections if c.src == self.name}
        missing = []
        for var in sorted(connected - set(self.variables)):
            if _STRAIN.match(var):
                start = float(starts.get(var, 0.0))
                if cfg.strain == "signals":
                    add(var, "output", "Real", start, lambda v=var, s=start: gateway.strain_value(v, s),
                        self._strain_where(gateway, var, start))
                else:
                    add(var, "output", "Real", start, lambda s=start: s, ("const", start))
            elif ground_truth is not None:
                add(var, "output", "Real", float(starts.get(var, 0.0)), lambda v=var: float(ground_truth()[v]),
                    ("truth", var))
            else:
                missing.append(var)
        if missing:
            raise GatewayConfigError([Problem(
                "error", f"the scenario connects {self.name}.{v}, which the gateway cannot provide", cfg.source,
                None, "axis", "map it with an axis' position_port or drop the connection") for v in missing])
        for b in bindings:
            i = gateway.axis_index(b.axis)
            add(f"{b.axis}.tau_applied", "output", "Real", 0.0, lambda i=i: gateway.tau_applied[i],
                ("item", gateway.tau_applied, i))
            add(f"{b.axis}.saturated", "output", "Boolean", False, lambda i=i: float(gateway.saturated[i]),
                ("item", gateway.saturated, i))
            add(f"{b.axis}.valid", "output", "Boolean", False, lambda i=i: float(gateway.valid[i]),
                ("item", gateway.valid, i))
            add(f"{b.axis}.age", "output", "Real", 0.0,
                lambda i=i: gateway.age[i] if math.isfinite(gateway.age[i]) else -1.0, ("age", i))
        add("gw_mode", "output", "Integer", 0, lambda: float(gateway.mode), ("mode",))
        if ground_truth is not None:
            for var in ground_truth():
                if var not in self.variables and not _STRAIN.match(var):
                    add(var, "output", "Real", 0.0, lambda v=var: float(ground_truth()[v]), ("truth", var))
        self.feedthrough = {n: set() for n, v in self.variables.items() if v.causality == "output"}
        self._time = 0.0

    @staticmethod
    def _theta_source(p: Any, start: float) -> Callable[[], float]:
        def src() -> float:
            q = p.state.q
            return q if math.isfinite(q) else start
        return src

    @staticmethod
    def _strain_where(gateway: Gateway, port: str, start: float) -> tuple:
        """The signal reader that owns ``port`` (its ``values`` dict, read per cycle), or
        the start value held when no reader has it (as ``Gateway.strain_value``)."""
        for r in gateway.readers:
            if any(s.port == port for s in r.signals):
                return ("signal", r.values, port, start)
        return ("const", start)

    # -- Slave -----------------------------------------------------------------------
    def instantiate(self) -> None:
        pass

    def setup(self, start_time: float, stop_time: float | None = None) -> None:
        self._time = start_time

    def enter_initialization(self) -> None:
        pass

    def exit_initialization(self) -> None:
        pass

    def set(self, values: Mapping[str, Any]) -> None:
        for name, v in values.items():
            i = self._in_axis.get(name)
            if i is None:
                raise SlaveError(self.name, self._time, f"{name!r} is not a gateway input")
            self.gateway.tau_cmd[i] = float(v)

    def get(self, names: Sequence[str]) -> list:
        try:
            return [self._out_src[n]() for n in names]
        except KeyError as e:
            raise SlaveError(self.name, self._time, f"{e.args[0]!r} is not a gateway output") from None

    def bind(self, inputs: Sequence[str], in_buf: np.ndarray, outputs: Sequence[str], out_buf: np.ndarray):
        """(push, pull) over typed, pre-bound groups (module docstring); every value as
        :meth:`get` returns it (tests/hil/test_cli_slave.py compares the two)."""
        gw = self.gateway
        cmd = gw.tau_cmd
        pairs = [(k, self._in_axis[n]) for k, n in enumerate(inputs)]
        groups: dict[str, list] = {"theta": [], "signal": [], "const": [], "truth": [], "item": [], "age": [],
                                   "mode": [], "call": []}
        for k, n in enumerate(outputs):
            if n not in self._where:
                raise SlaveError(self.name, self._time, f"{n!r} is not a gateway output")
            kind, *where = self._where[n]
            groups[kind].append((k, *where))
        thetas, signals, consts = groups["theta"], groups["signal"], groups["const"]
        truths, items, ages, modes, calls = groups["truth"], groups["item"], groups["age"], groups["mode"], groups["call"]
        age = gw.age
        truth = self._truth
        isfinite = math.isfinite

        def push() -> None:
            row = in_buf.tolist()       # Python floats in one call, not a numpy scalar per item
            for k, i in pairs:
                cmd[i] = row[k]

        vals = [0.0] * len(outputs)      # one row, set item by item, into out_buf in one assignment
        snap0 = truth() if truths and truth is not None else None
        # a snapshot with positions (the rig process' shared array): read by position
        positions = getattr(snap0, "positions", None)
        truth_at = [(k, positions[key]) for k, key in truths] if positions is not None else None

        def pull_python() -> None:
            for k, st, start in thetas:
                q = st.q
                vals[k] = q if isfinite(q) else start
            for k, values, port, start in signals:
                vals[k] = values.get(port, start)
            for k, start in consts:
                vals[k] = start
            for k, lst, i in items:
                vals[k] = lst[i]
            for k, i in ages:
                a = age[i]
                vals[k] = a if isfinite(a) else -1.0
            for (k,) in modes:
                vals[k] = gw.mode
            if truth_at is not None:
                t = truth().row         # once per cycle: one consistent read of the plant's outputs
                for k, j in truth_at:
                    vals[k] = t[j]
            elif truths:
                snap = truth()
                for k, key in truths:
                    vals[k] = snap[key]
            for k, src in calls:
                vals[k] = src()
            out_buf[:] = vals

        # The same reads in one C call (hil/_slcan.c pull) over a plan of (k, kind, obj,
        # index, start); the loops above stay the reference (tests/hil/test_feedback_block.py)
        plan: list[tuple] | None = []
        for k, st, start in thetas:
            if isinstance(st, BlockAxisState) and st.block is gw.block:
                plan.append((k, 0, None, st.slot * ND + D_Q, float(start)))
            else:
                plan.append((k, 7, st, 0, float(start)))
        plan += [(k, 1, values, port, float(start)) for k, values, port, start in signals
                 if isinstance(values, dict)]
        plan += [(k, 2, None, 0, float(start)) for k, start in consts]
        plan += [(k, 3, lst, i, 0.0) for k, lst, i in items if isinstance(lst, list)]
        plan += [(k, 4, None, i, 0.0) for k, i in ages]
        plan += [(k, 5, gw, 0, 0.0) for (k,) in modes]
        plan += [(k, 6, None, j, 0.0) for k, j in (truth_at or ())]
        if calls or (truths and truth_at is None) or len(plan) != len(outputs) or not isinstance(age, array) \
                or not gw.native_feedback \
                or not (isinstance(out_buf, np.ndarray) and out_buf.dtype == np.float64 and out_buf.flags.c_contiguous
                        and out_buf.flags.writeable):
            plan = None                 # a source the C pull does not read: the Python loops only
        cplan = tuple(plan) if plan is not None else ()
        blk_d = gw.block.d if gw.block is not None else array("d", [0.0])
        no_row = ()

        def pull() -> None:
            c = can_compat._native
            if c is None or plan is None:
                pull_python()
                return
            c.pull(out_buf, cplan, blk_d, age, truth().row if truth_at is not None else no_row)

        return push, pull

    def bind_native(self, inputs: Sequence[str], in_buf: np.ndarray, outputs: Sequence[str],
                    out_buf: np.ndarray) -> NativeExchange:
        """`bind`'s push and pull and `do_step` as C callbacks for the master's C loop
        (module docstring). The value arrays are the master's float64 buffers themselves
        (``pos`` None: the C loop converts nothing), so push reads ``in_buf`` after the
        C loop gathered it, and pull writes ``out_buf`` (the bus) in place."""
        push, pull = self.bind(inputs, in_buf, outputs, out_buf)
        caught: list[BaseException | None] = [None]
        end = [self._time]               # the time the pulled outputs are published at (t + h)
        write = self.gateway.write

        def guarded(fn: Callable[[], None]) -> int:
            try:
                fn()
                return 0
            except BaseException as e:   # KeyboardInterrupt too: never into C, raised by the master
                caught[0] = e
                return 3                 # fmi2Error

        def c_push(_c: Any, _vr: Any, _n: int, _v: Any) -> int:
            # a failure is the step's, as in the Python loop's one try around push and step:
            # kept here, returned by c_step (which then does not write)
            guarded(push)
            return 0

        def c_pull(_c: Any, _vr: Any, _n: int, _v: Any) -> int:
            return guarded(pull)

        def c_step(_c: Any, t: float, h: float, _new: int) -> int:
            self._time = t
            end[0] = t + h
            return 3 if caught[0] is not None else guarded(write)

        def taken() -> BaseException:
            e, caught[0] = caught[0], None
            return e if e is not None else RuntimeError("a gateway callback failed without an exception")

        def pull_failed(_st: int) -> SlaveError:
            e = taken()
            if isinstance(e, SlaveError):
                return e
            if not isinstance(e, Exception):
                raise e                 # KeyboardInterrupt, SystemExit: as the Python loop lets them through
            err = SlaveError(self.name, end[0], f"get outputs: {type(e).__name__}: {e}")
            err.__cause__ = e
            return err

        def after_step(st: int, t: float, h: float) -> None:
            if st > 1:
                e = taken()
                if isinstance(e, SlaveError) or not isinstance(e, Exception):
                    raise e
                raise SlaveError(self.name, t, f"do_step(t={t:.9g}, h={h:.9g}): {type(e).__name__}: {e}") from e

        step_cb, push_cb, pull_cb = _STEP_FN(c_step), _XFER_FN(c_push), _XFER_FN(c_pull)
        f64 = NATIVE_TYPES.index("Float64")

        def transfer(call: str, cb: Any, buf: np.ndarray, f: Callable[[int], SlaveError]) -> NativeTransfer:
            # a one-element array stands in for an empty buffer: the C loop wants a value array
            arr = buf if len(buf) else np.zeros(1)
            return NativeTransfer(call, function_address(cb), False, 0, len(buf), int(arr.ctypes.data), len(buf),
                                  f64, None, None, arr, False, (cb, arr), f)

        never = lambda _st: SlaveError(self.name, self._time, "set inputs: failed")  # noqa: E731 - c_push returns 0
        sets = [transfer("push", push_cb, in_buf, never)] if len(inputs) else []
        gets = [transfer("pull", pull_cb, out_buf, pull_failed)] if len(outputs) else []
        self._native_keep = getattr(self, "_native_keep", []) + [step_cb, push_cb, pull_cb]
        return NativeExchange(component=0, fmi3=False, do_step=function_address(step_cb), out_args=None,
                              after_step=after_step, sets=sets, gets=gets)

    def do_step(self, t: float, h: float) -> None:
        self._time = t
        self.gateway.write()

    def terminate(self) -> None:
        pass

    def free(self) -> None:
        pass


#: the C signatures of the callbacks bind_native hands the master's C loop (fmi2DoStep,
#: fmi2SetReal / fmi2GetReal; pointers as void *, which the x86-64 and AArch64 ABIs pass alike)
_STEP_FN = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
_XFER_FN = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)

