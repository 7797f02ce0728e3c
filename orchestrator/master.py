"""Fixed-step co-simulation master over `Slave`s (FMI 2.0 / 3.0 CS FMUs, the HIL gateway).

Time
    The master counts integer base ticks; the time of tick k is
    ``t_k = (A + k B) / C`` with integers A/C = start_time and B/C = the base
    step written as fractions (``Fraction(x).limit_denominator``). The one
    division is correctly rounded, so t_k is the double nearest to the exact
    start + k h and never drifts (docs/architecture.md principle 5): 1e6 steps of
    1e-3 s end at exactly 1000.0. Nothing is accumulated with ``+=``.
    An instance stepping from tick j over n ticks gets
    ``fmi2DoStep(t_j, t_{j+n} - t_j)``: the step ends exactly on the next
    communication point (t + h == t_{j+n} in floating point), so the FMU's
    clock never drifts from the master's; the step size equals n h to within an
    ulp of t (libcosim passes step sizes the same way, which gives bit-level
    parity with it in Jacobi mode).

Decimation
    An instance with decimation n steps at the ticks that are multiples of n,
    with h_i = n h, sampling its inputs at that tick; its outputs (computed at
    the end of its step, t_{k+n}) are published at t_{k+n}: under Jacobi a
    consumer sees them from tick k + n on, never earlier (libcosim's rule);
    under Gauss-Seidel, like any source placed earlier in the order, they are
    also used by consumers placed after it stepping over [t_{k+n-1}, t_{k+n}].
    If the stop time is not a multiple of n h, the last
    step of that instance is shortened so that every instance ends exactly at
    the stop time.

Jacobi (``algorithm="jacobi"``)
    Every due instance sets its inputs from the outputs published at the
    current communication point t_k, then all step, then all publish their
    outputs at t_{k+1}. Every connection therefore carries the previous point's
    value (one step of delay per connection, also through a direct-feedthrough
    FMU, whose output after the step is computed from the input held over the
    step). This is libcosim's fixed-step algorithm; algebraic loops are
    allowed (the delay breaks them). The stepping order is irrelevant.

Delayed connections (``delay = true`` in the scenario)
    read the value the source published at t_k, the start of the tick, in
    either algorithm and whatever the order (a one-step transport delay, e.g.
    a network exchange between two axle computers). They put no constraint on
    the Gauss-Seidel order and break algebraic loops.

Gauss-Seidel (``algorithm="gauss-seidel"``, default)
    Instances step one after the other in `order`; each sets its inputs from
    the latest published outputs, so an instance placed after its source uses
    the source's value at t_{k+1} (no delay), one placed before it uses t_k.

    The order: a connection src -> dst is *hard* when the dst input feeds
    through (FMI ModelStructure ``dependencies``; absent = all inputs) to an
    output of dst that is itself connected; src must then step before dst
    within the tick, or dst would publish an output computed from a stale
    input. All other connections are *soft*. The order is Kahn's algorithm over
    all connections, ties broken by scenario (file) order; when every remaining
    instance waits on another (a cycle of soft connections), the cycle is
    broken at the first instance, in scenario order, whose hard predecessors
    are all placed: its soft inputs from the cycle then carry t_k values.
    A cycle of hard connections is an algebraic loop: Gauss-Seidel refuses it
    (`AlgebraicLoopError`, naming the variables); use Jacobi or fix the FMU's
    ModelStructure. For the CFMMR wiring (no feedthrough anywhere) this gives
    K, D1, D2, plant, S1, S2: the controllers use the estimates at t_k, the
    plant applies the torques just computed over [t_k, t_k+1] (zero-order
    hold) and the estimators read the sensors at t_{k+1}.

Initialization (FMI 2.0 sec. 4.2.4)
    instantiate (parameters set) -> setup -> enter initialization -> read
    every output (the values implied by the start values) -> up to N sweeps
    (N = number of instances) of "set inputs from the published values, read
    the outputs" in `order`, stopping when nothing changes -> exit
    initialization -> read all outputs (the values at t_0). Without algebraic
    loops this reaches the consistent initial values (N sweeps cover the
    longest chain); inside a loop (Jacobi only) it is N fixed-point sweeps,
    like libcosim's initialization.

End of simulation by an FMU (FMI 2.0 sec. 4.2.3)
    An fmi2Discard from fmi2DoStep with fmi2GetBooleanStatus(fmi2Terminated)
    true means the FMU has ended the simulation at fmi2LastSuccessfulTime
    (Reference-FMUs' Stair does so at t = 9 s). The tick in progress is
    completed by the other instances, the run goes on to the last communication
    point t_m <= fmi2LastSuccessfulTime (never beyond the terminating instance's
    own step), publishes the terminating instance's outputs there (FMI allows
    fmi2Get* after a Discard: they are its values at the last successful time)
    and ends normally; `terminated_by` says who and when, and the terminated
    instance is never stepped again. If the last successful time falls strictly
    between two communication points, the run ends at the earlier one (there is
    no communication point to record the FMU's values at). Same as FMPy's
    simulate_fmu, which records a sample at fmi2LastSuccessfulTime and stops.

Stop requests
    `request_stop(reason)` (e.g. from a SIGINT handler) ends `run` at the next
    tick boundary: the tick in progress completes and is recorded, nothing is
    interrupted inside an FMU call; `stop_reason` keeps the reason.

Failures
    fmi2Discard (without fmi2Terminated)/Error/Fatal from any call raises
    `SlaveError` (instance, time, call). After every tick the published
    outputs are checked for NaN/Inf with one isfinite and one count (no FP flags,
    so no errstate to switch per tick); a non-finite value
    raises `SlaveError` naming the instance, the variable and the time. Either
    way the master stops at the last complete communication point and the
    recorder keeps everything before it.

The loop in C
    `run` steps through orchestrator/_hotloop.c when every slave is C-bindable
    (`Slave.bind_native`) and the time grid's integers A + k B and C are below 2^53
    (so the C double division rounds like the exact Python one): the same schedule
    (`_plan_for`, the one description both loops are built from), the same calls,
    the same bits. What needs Python (a failure, an FMU's end, a non-finite output, a
    halt) is handed back with the tick and the operation and finished by
    `_native_event` / `_tick_done` exactly as the Python loop does; `step()` is one tick
    of it, and the shortened last steps run in Python. `loop` ("auto", "native", "python"; default the
    environment variable CFMMR_MASTER_LOOP, else "auto") chooses; docs/architecture.md
    "The master's loop in C".

Per-tick overhead is kept small: every exchange is bound once to
preallocated numpy buffers (`Slave.bind`: the C get/set functions bound in
orchestrator/fmi2c.py and orchestrator/fmi3/binding.py for FMUs), every doStep
is the slave's `step_function()`, the tick's operations are precomputed per residue of the decimation
pattern, and the loop does no name lookups or allocations.
"""
from __future__ import annotations

import math
import os
import time as _time
from dataclasses import dataclass, replace
from fractions import Fraction
from typing import TYPE_CHECKING, Callable, Mapping, Sequence

import numpy as np

from .model_view import expand_arrays
from .master_rules import ALGORITHMS, MAX_PATTERN, AlgebraicLoopError, MasterError, step_fraction, tick_count
from .open_slave import open_slave
from .slave import NativeExchange, NativeTransfer, Slave, SlaveError, SlaveTerminated

if TYPE_CHECKING:
    from .recorder import Recorder
    from .scenario import Scenario


#: operation kinds of a tick (`Master._plan_for`; the same numbers in orchestrator/_hotloop.c)
STEP, STEP_PUBLISH, PUBLISH = 0, 1, 2
#: which stepping loop `Master.run` uses: "auto" (the C loop when every slave is C-bindable),
#: "native" (the C loop, or a MasterError saying why not) or "python"
LOOPS = ("auto", "native", "python")
#: environment variable giving the loop when `Master(loop=...)` does not
LOOP_ENV = "CFMMR_MASTER_LOOP"


def _transfer_row(t: NativeTransfer) -> tuple:
    """A `NativeTransfer` as orchestrator/_hotloop.c parses it (addresses as ints)."""
    paired = t.pos is not None
    return (t.function, int(t.fmi3), t.vrs, t.nvr, t.values, t.nval, t.vtype,
            int(t.pos.ctypes.data) if paired else None, len(t.pos) if paired else 0,
            int(t.bus.ctypes.data) if paired else None, int(t.buffer.ctypes.data), int(t.wide))


def _open_fmu(name: str, spec) -> Slave:
    """The slave of instance `name` (`open_slave`: by fmiVersion); any problem reading the
    FMU (missing file, invalid modelDescription, undefined unit, bad parameter) becomes a
    MasterError naming the instance and the file."""
    try:
        return open_slave(name, spec)
    except (ValueError, FileNotFoundError) as e:
        msg = str(e)
        if msg.startswith(f"instance {name}"):
            raise MasterError(msg) from None
        raise MasterError(f"instance {name}: {spec.fmu}: {msg}") from None
    except Exception as e:   # fmpy's ValidationError, a broken zip, malformed XML, ...
        raise MasterError(f"instance {name}: {spec.fmu}: invalid FMU ({type(e).__name__}: {e})") from None


@dataclass
class _Inst:
    name: str
    slave: Slave
    decimation: int
    inputs: list[str]          # connected inputs, in connection order
    in_src: np.ndarray         # bus index of each input's source
    in_buf: np.ndarray
    pub: list[str]             # published variables: connected outputs first, then recorded extras
    n_out: int                 # how many of `pub` are outputs checked for NaN/Inf
    bus_lo: int                # pub occupies bus[bus_lo: bus_lo + len(pub)]
    push: Callable[[], None] = None  # type: ignore[assignment]
    pull: Callable[[], None] = None  # type: ignore[assignment]
    pull_extra: Callable[[], None] | None = None
    #: fills in_buf from the store (None: in_buf is a view of it, nothing to copy)
    gather: Callable[[], None] | None = None
    seconds: float = 0.0
    steps: int = 0


class Master:
    """Fixed-step master; see the module docstring for the semantics.

    ``slaves`` replaces instances by name (e.g. the HIL gateway for "plant");
    the others are the scenario's FMUs (`open_slave`). ``record`` lists extra
    "inst.var" (any causality) to publish for recording; connected outputs are
    always published. ``loop`` chooses the stepping loop of `run` (`LOOPS`; default:
    the environment variable CFMMR_MASTER_LOOP, else "auto"; see "The loop in C"
    above); `loop_used` says which one runs after `initialize`.
    """

    def __init__(self, scenario: "Scenario", slaves: Mapping[str, Slave] | None = None,
                 algorithm: str | None = None, record: Sequence[str] = (), loop: str | None = None):
        self.scenario = scenario
        self.loop = loop or os.environ.get(LOOP_ENV) or "auto"
        if self.loop not in LOOPS:
            raise MasterError(f"the master loop must be one of {', '.join(LOOPS)} (Master(loop=...) or "
                              f"{LOOP_ENV}), got {self.loop!r}")
        self._loop = None
        self.loop_used: str | None = None
        self.loop_reason: str | None = None
        self.algorithm = algorithm or getattr(scenario, "algorithm", None) or "gauss-seidel"
        if self.algorithm not in ALGORITHMS:
            raise MasterError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {self.algorithm!r}")
        self.start_time = float(scenario.start_time)
        self.step_size = float(scenario.step_size)
        self._h = step_fraction(self.step_size)
        # t_k = (A + k B) / C exactly (integers; one correctly rounded division)
        start = Fraction(self.start_time).limit_denominator(10**12)
        if float(start) != self.start_time:
            start = Fraction(self.start_time)
        den = start.denominator * self._h.denominator // math.gcd(start.denominator, self._h.denominator)
        self._A = start.numerator * (den // start.denominator)
        self._B = self._h.numerator * (den // self._h.denominator)
        self._C = den
        self.n_ticks = tick_count(self.start_time, scenario.stop_time, self._h)
        self.stop_time = float(scenario.stop_time)
        self.tick = 0
        self._initialized = False
        self._terminated = False
        #: non-zero when run() must look at a stop request or an FMU's end of simulation
        self._halt = [0]
        self.stop_reason: str | None = None
        #: {"instance", "time" (fmi2LastSuccessfulTime), "message"} once an FMU ended the simulation
        self.terminated_by: dict | None = None
        self._end_tick: int | None = None
        self._ender: _Inst | None = None
        #: True once the run reached its end: the stop time, an FMU's end, or a stop request
        self.finished = False
        given = dict(slaves or {})
        unknown = sorted(set(given) - set(scenario.instances))
        if unknown:
            raise MasterError(f"slaves given for unknown instance(s): {', '.join(unknown)}")
        self.slaves: dict[str, Slave] = {}
        for name, spec in scenario.instances.items():
            dec = spec.decimation
            if isinstance(dec, bool) or not isinstance(dec, int) or dec < 1:
                raise MasterError(f"instance {name}: decimation must be an integer >= 1, got {dec!r}")
            self.slaves[name] = given[name] if name in given else _open_fmu(name, spec)
        # array connections/outputs -> element ones: one bus slot per element
        self.scenario = expand_arrays(scenario, self.slaves)
        self._check_connections()
        self.order = self._compute_order()
        self._layout(list(record))
        self._pattern_period()   # refuse an impossible decimation pattern before anything runs

    # -- structure ----------------------------------------------------------------------
    def _check_connections(self) -> None:
        problems = []
        fed: dict[tuple[str, str], str] = {}
        for c in self.scenario.connections:
            for inst, var, role in ((c.src, c.src_var, "output"), (c.dst, c.dst_var, "input")):
                s = self.slaves.get(inst)
                if s is None:
                    problems.append(f"connection {c.src}.{c.src_var} -> {c.dst}.{c.dst_var}: no instance {inst!r}")
                    continue
                v = s.variables.get(var)
                if v is None:
                    problems.append(f"connection {c.src}.{c.src_var} -> {c.dst}.{c.dst_var}: "
                                    f"{inst} has no variable {var!r}")
                elif v.causality != role:
                    problems.append(f"connection {c.src}.{c.src_var} -> {c.dst}.{c.dst_var}: "
                                    f"{inst}.{var} is a{'n' if v.causality[0] in 'aeiou' else ''} "
                                    f"{v.causality}, not an {role}")
            key = (c.dst, c.dst_var)
            if key in fed:
                problems.append(f"input {c.dst}.{c.dst_var} is fed twice (from {fed[key]} and {c.src}.{c.src_var})")
            fed[key] = f"{c.src}.{c.src_var}"
        if problems:
            raise MasterError("; ".join(problems))

    def _compute_order(self) -> list[str]:
        names = list(self.scenario.instances)
        connected_out: dict[str, set[str]] = {n: set() for n in names}
        for c in self.scenario.connections:
            connected_out[c.src].add(c.src_var)
        preds: dict[str, set[str]] = {n: set() for n in names}
        hard: dict[str, dict[str, tuple[str, str, str]]] = {n: {} for n in names}
        for c in self.scenario.connections:
            if c.delay:
                continue   # reads the t_k value whatever the order: no constraint
            dst = self.slaves[c.dst]
            through = [o for o in sorted(connected_out[c.dst]) if c.dst_var in dst.depends(o)]
            if through:
                # remember why, for the loop message
                hard[c.dst].setdefault(c.src, (c.src_var, c.dst_var, through[0]))
            if c.src != c.dst:
                preds[c.dst].add(c.src)
        if self.algorithm == "jacobi":
            return names  # every connection is delayed: any order, loops included
        for n in names:
            if n in hard[n]:
                sv, dv, o = hard[n][n]
                raise AlgebraicLoopError([f"{n}.{sv}", f"{n}.{dv}", f"{n}.{o}"])
        placed: list[str] = []
        done: set[str] = set()
        remaining = list(names)
        while remaining:
            pick = next((n for n in remaining if preds[n] <= done), None)
            if pick is None:
                pick = next((n for n in remaining if set(hard[n]) <= done), None)
            if pick is None:
                raise AlgebraicLoopError(self._hard_cycle(remaining, hard))
            placed.append(pick)
            done.add(pick)
            remaining.remove(pick)
        return placed

    @staticmethod
    def _hard_cycle(remaining: list[str], hard: dict[str, dict[str, tuple[str, str, str]]]) -> list[str]:
        # follow hard predecessors until an instance repeats
        seen: list[str] = []
        node = remaining[0]
        while node not in seen:
            seen.append(node)
            node = next(p for p in hard[node] if p in remaining)
        cycle_nodes = seen[seen.index(node):]
        cycle_nodes.reverse()  # now in data-flow direction: src before dst
        cycle_nodes.append(cycle_nodes[0])
        out: list[str] = []
        for a, b in zip(cycle_nodes, cycle_nodes[1:]):
            sv, dv, o = hard[b][a]
            if not out or out[-1] != f"{a}.{sv}":
                out.append(f"{a}.{sv}")
            out += [f"{b}.{dv}", f"{b}.{o}"]
        return out

    def _layout(self, record: list[str]) -> None:
        names = list(self.scenario.instances)
        pub_out: dict[str, list[str]] = {n: [] for n in names}
        for c in self.scenario.connections:
            if c.src_var not in pub_out[c.src]:
                pub_out[c.src].append(c.src_var)
        extras: dict[str, list[str]] = {n: [] for n in names}
        for full in record:
            inst, _, var = full.partition(".")
            s = self.slaves.get(inst)
            if s is None or var not in s.variables:
                raise MasterError(f"cannot record {full!r}: " + (f"no instance {inst!r}" if s is None
                                                                 else f"{inst} has no variable {var!r}"))
            if s.variables[var].causality == "output":
                if var not in pub_out[inst]:
                    pub_out[inst].append(var)
            elif var not in extras[inst]:
                extras[inst].append(var)
        # outputs of every instance first (checked for NaN/Inf), extras after
        lo = 0
        out_lo: dict[str, int] = {}
        for n in names:
            out_lo[n] = lo
            lo += len(pub_out[n])
        self._n_checked = lo
        extra_lo: dict[str, int] = {}
        for n in names:
            extra_lo[n] = lo
            lo += len(extras[n])
        # store = [bus | held]: `held` is the bus as it was at the start of the tick,
        # read by delayed connections (Connection.delay)
        size = max(lo, 1)
        self._store = np.zeros(2 * size)
        self.bus = self._store[:size]
        self._held = self._store[size:]
        self._any_delay = any(c.delay for c in self.scenario.connections)
        self._finite = np.zeros(self._n_checked, dtype=bool)   # isfinite's output, reused
        self._checked = self.bus[: self._n_checked]
        self.index: dict[str, int] = {}
        for n in names:
            for i, v in enumerate(pub_out[n]):
                self.index[f"{n}.{v}"] = out_lo[n] + i
            for i, v in enumerate(extras[n]):
                self.index[f"{n}.{v}"] = extra_lo[n] + i
        ins: dict[str, list[tuple[str, int]]] = {n: [] for n in names}
        for c in self.scenario.connections:
            ins[c.dst].append((c.dst_var, self.index[f"{c.src}.{c.src_var}"] + (size if c.delay else 0)))
        self._insts: dict[str, _Inst] = {}
        for n in names:
            self._insts[n] = _Inst(
                name=n, slave=self.slaves[n], decimation=self.scenario.instances[n].decimation,
                inputs=[v for v, _ in ins[n]], in_src=np.array([i for _, i in ins[n]], dtype=np.intp),
                in_buf=np.zeros(len(ins[n])), pub=pub_out[n] + extras[n], n_out=len(pub_out[n]),
                bus_lo=out_lo[n])
        self._extras = extras
        self._extra_lo = extra_lo
        self.published = list(self.index)

    def has_variable(self, full: str) -> bool:
        """Whether "inst.var" exists in this system."""
        inst, _, var = full.partition(".")
        s = self.slaves.get(inst)
        return s is not None and var in s.variables

    def set_recording(self, record: Sequence[str]) -> None:
        """Publish these "inst.var" too (before `initialize`), so they can be recorded."""
        if self._initialized:
            raise MasterError("set_recording() after initialize()")
        self._layout(list(record))

    # -- lifecycle ------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Time of the current communication point: start + tick * h (never accumulated)."""
        return self.time_of(self.tick)

    def time_of(self, tick: int) -> float:
        """t_k: the double nearest to start + k h (integer arithmetic, one rounding)."""
        return (self._A + tick * self._B) / self._C

    def _guard(self, inst: _Inst, fn: Callable[[], None], what: str, t: float | None) -> None:
        try:
            fn()
        except SlaveError:
            raise
        except Exception as e:  # a non-FMU slave (gateway, test double) failing
            raise SlaveError(inst.name, t, f"{what}: {type(e).__name__}: {e}") from e

    def initialize(self) -> None:
        """Instantiate, set parameters, initialize and propagate the initial values."""
        t0 = self.start_time
        insts = [self._insts[n] for n in self.order]
        for it in insts:
            s = it.slave
            self._guard(it, s.instantiate, "instantiate", t0)
            self._guard(it, lambda: s.setup(t0, self.stop_time), "setup", t0)
        self._native: dict[str, NativeExchange | None] = {}
        for it in insts:
            self._plan_gather(it)
            n_out = it.n_out
            out_view = self.bus[it.bus_lo: it.bus_lo + n_out]
            it.push, it.pull = it.slave.bind(it.inputs, it.in_buf, it.pub[:n_out], out_view)
            native = None if self.loop == "python" else \
                it.slave.bind_native(it.inputs, it.in_buf, it.pub[:n_out], out_view)
            ex = self._extras[it.name]
            if ex:
                lo = self._extra_lo[it.name]
                extra_view = self.bus[lo: lo + len(ex)]
                _, it.pull_extra = it.slave.bind([], np.zeros(0), ex, extra_view)
                more = None if native is None else it.slave.bind_native([], np.zeros(0), ex, extra_view)
                native = None if more is None else replace(native, gets=native.gets + more.gets)
            self._native[it.name] = native
        for it in insts:
            self._guard(it, it.slave.enter_initialization, "enter initialization", t0)
        # the outputs implied by the start values first, so that no input is ever set
        # from a not-yet-read (zero) slot; then propagate along the connections
        for it in insts:
            self._guard(it, it.pull, "get outputs (initialization)", t0)
        for _ in range(max(1, len(insts))):
            before = self.bus.copy()
            for it in insts:
                self._exchange_in(it)
                self._guard(it, it.pull, "get outputs (initialization)", t0)
            if np.array_equal(before, self.bus, equal_nan=True):
                break
        for it in insts:
            self._guard(it, it.slave.exit_initialization, "exit initialization", t0)
        for it in insts:
            self._guard(it, it.pull, "get outputs", t0)
            if it.pull_extra:
                self._guard(it, it.pull_extra, "get recorded variables", t0)
        self._check_finite(t0)
        self._build_schedule()
        self._initialized = True

    def _plan_gather(self, it: _Inst) -> None:
        """How `it`'s inputs get from the store into in_buf, the cheapest way: when they
        sit in consecutive store slots, in_buf becomes a view of those slots (the slave
        reads the store itself: no copy); a few runs of consecutive slots are one
        ctypes memmove each; otherwise one np.take."""
        src = it.in_src
        n = len(src)
        if n == 0:
            return
        runs: list[tuple[int, int, int]] = []    # (in_buf position, store position, length)
        for k, i in enumerate(src.tolist()):
            if runs and runs[-1][1] + runs[-1][2] == i:
                runs[-1] = (runs[-1][0], runs[-1][1], runs[-1][2] + 1)
            else:
                runs.append((k, i, 1))
        if len(runs) == 1:
            lo = runs[0][1]
            it.in_buf = self._store[lo: lo + n]
            return
        store, buf = self._store, it.in_buf
        if len(runs) > 3:
            take = np.take

            def gather_take() -> None:
                take(store, src, out=buf)
            it.gather = gather_take
            return
        import ctypes

        move = ctypes.memmove
        s0, b0 = store.ctypes.data, buf.ctypes.data
        plan = [(b0 + 8 * k, s0 + 8 * i, 8 * m) for k, i, m in runs]

        def gather_runs() -> None:
            for dst, from_, size in plan:
                move(dst, from_, size)
        it.gather = gather_runs

    def _exchange_in(self, it: _Inst) -> None:
        if len(it.inputs):
            if self._any_delay:   # initialization: no earlier point, delayed inputs see the current values
                self._held[:] = self.bus
            if it.gather is not None:
                it.gather()
            self._guard(it, it.push, "set inputs", self.time)

    # -- the tick ---------------------------------------------------------------------------
    def _step_op(self, it: _Inst, ticks: int, publish: bool = False) -> Callable[[int], None]:
        """Step `it` over `ticks` base ticks from tick j: doStep(t_j, t_{j+ticks} - t_j);
        with `publish`, also publish its outputs at t_{j+ticks} (`_pull_op` in the same op:
        Gauss-Seidel steps and publishes each instance in turn).

        Any slave's failure other than a `SlaveError` (the gateway's, a test double's)
        becomes one naming the instance and the call; a try costs nothing unless it
        raises (Python >= 3.11), so every slave takes this one path."""
        gather, push = it.gather, it.push
        publish_now = self._publisher(it) if publish else None
        step = it.slave.step_function()
        pc = _time.perf_counter
        has_in = len(it.inputs) > 0
        A, B, C = self._A, self._B, self._C
        h_nominal = ticks * self.step_size

        def op(j: int) -> None:
            t0 = pc()
            try:
                if has_in:
                    if gather is not None:
                        gather()
                    push()
                t = (A + j * B) / C
                # the step ends exactly on the next communication point: t + h == t_{j+ticks}
                step(t, (A + (j + ticks) * B) / C - t)
            except SlaveTerminated as e:
                self._on_terminated(it, e, j, ticks)
            except SlaveError:
                raise
            except Exception as e:
                t = (A + j * B) / C
                raise SlaveError(it.name, t, f"do_step(t={t:.9g}, h={h_nominal:.9g}): "
                                 f"{type(e).__name__}: {e}") from e
            if publish_now is not None:
                publish_now(j + ticks)
            it.seconds += pc() - t0
            it.steps += 1
        return op

    def _on_terminated(self, it: _Inst, e: SlaveTerminated, j: int, ticks: int) -> None:
        """`it` ended the simulation during its step from tick j over `ticks` ticks."""
        h = float(self._h)
        t_last = e.last_successful_time
        if t_last is None or not math.isfinite(t_last):
            m = j   # no known successful time: the last point known good is t_j
        else:
            m = round((Fraction(t_last) - Fraction(self._A, self._C)) / self._h)
            if self.time_of(m) > t_last + 1e-9 * h:
                m -= 1
            m = max(j, min(m, j + ticks))
        if self._end_tick is None or m < self._end_tick:
            self._end_tick, self._ender = m, it
            self.terminated_by = {"instance": it.name, "time": t_last, "message": e.message}
        # it is never stepped again: its next step would start at tick j + ticks >= m
        self._halt[0] = 1

    def request_stop(self, reason: str) -> None:
        """End `run` at the next tick boundary (safe from a signal handler)."""
        if self.stop_reason is None:
            self.stop_reason = reason
        self._halt[0] = 1

    def _halted(self, j: int) -> bool | None:
        """After tick j - 1 (bus at t_j): None to go on; True to record t_j and stop;
        False to stop without recording t_j."""
        if self._end_tick is not None and j >= self._end_tick:
            self.finished = True
            if j > self._end_tick:   # the FMU ended before t_j: t_{j-1} was the last point
                self.tick = self._end_tick
                return False
            it = self._ender
            # its outputs at the last successful time, published at t_m
            self._guard(it, it.pull, "get outputs (after the FMU ended the simulation)", self.time_of(j))
            if it.pull_extra:
                self._guard(it, it.pull_extra, "get recorded variables", self.time_of(j))
            self._check_finite(self.time_of(j))
            return True
        if self.stop_reason is not None:
            self.finished = True
            return True
        return None

    def _publisher(self, it: _Inst) -> Callable[[int], None]:
        """publish(k): read `it`'s outputs (and recorded variables) onto the bus as of t_k;
        a failure other than a `SlaveError` becomes one naming the instance."""
        pull, extra = it.pull, it.pull_extra

        def publish(k: int) -> None:
            try:
                pull()
                if extra is not None:
                    extra()
            except SlaveError:
                raise
            except Exception as e:
                raise SlaveError(it.name, self.time_of(k), f"get outputs: {type(e).__name__}: {e}") from e
        return publish

    def _pull_op(self, it: _Inst) -> Callable[[int], None]:
        """Publish `it`'s outputs at the end of tick j (time t_{j+1})."""
        publish, pc = self._publisher(it), _time.perf_counter

        def op(j: int) -> None:
            t0 = pc()
            publish(j + 1)
            it.seconds += pc() - t0
        return op

    def _plan_for(self, j: int, end: int | None) -> list[tuple[str, int, int]]:
        """Operations of tick j, in execution order: (instance, STEP / STEP_PUBLISH /
        PUBLISH, ticks stepped). `end`: the stop tick when the last steps are shortened."""
        steps, pulls = [], []
        for n in self.order:
            d = self._insts[n].decimation
            s = p = None
            if j % d == 0:
                ticks = d if end is None else min(d, end - j)
                s = (n, STEP, ticks)
                last = j + ticks - 1
            else:
                last = j - j % d + (d if end is None else min(d, end - (j - j % d))) - 1
            if j == last:
                p = (n, PUBLISH, 1)
            if self.algorithm == "gauss-seidel":
                if s and p:   # step and publish in one op
                    s, p = (n, STEP_PUBLISH, ticks), None
                steps += [x for x in (s, p) if x]
            else:
                if s:
                    steps.append(s)
                if p:
                    pulls.append(p)
        return steps + pulls

    def _op(self, n: str, kind: int, ticks: int) -> Callable[[int], None]:
        """The Python operation of one `_plan_for` entry, called with the tick."""
        it = self._insts[n]
        if kind == PUBLISH:
            return self._std_pull[n]
        if ticks != it.decimation:
            return self._step_op(it, ticks, publish=kind == STEP_PUBLISH)
        return self._std_step_pull[n] if kind == STEP_PUBLISH else self._std_step[n]

    def _ops_for(self, j: int, end: int | None) -> list[Callable[[int], None]]:
        """Operations of tick j, in execution order, each called with j."""
        return [self._op(*entry) for entry in self._plan_for(j, end)]

    def _build_schedule(self) -> None:
        self._std_step = {n: self._step_op(it, it.decimation) for n, it in self._insts.items()}
        self._std_step_pull = {n: self._step_op(it, it.decimation, publish=True) for n, it in self._insts.items()}
        self._std_pull = {n: self._pull_op(it) for n, it in self._insts.items()}
        period = self._pattern_period()
        self._period = period
        self._plans = [self._plan_for(j, None) for j in range(period)]
        self._pattern = [[self._op(*entry) for entry in plan] for plan in self._plans]
        # ticks from here on may need a shortened last step to end exactly at the stop time
        self._regular_end = min(self.n_ticks - self.n_ticks % it.decimation for it in self._insts.values())
        self._loop, self.loop_reason = self._native_loop()
        self.loop_used = "native" if self._loop is not None else "python"
        if self.loop == "native" and self._loop is None:
            raise MasterError(f"the native master loop was asked for ({LOOP_ENV} or loop=\"native\") but "
                              f"cannot run this system: {self.loop_reason}")

    def _native_loop(self):
        """The C loop over this schedule (orchestrator/_hotloop.c), or None and why not."""
        if self.loop == "python":
            return None, "the Python loop was asked for"
        try:
            from . import _hotloop
        except ImportError as e:
            return None, f"the C extension cfmmr.orchestrator._hotloop is not built ({e})"
        # t_k = (A + k B) / C in doubles rounds like Python's exact int / int only when
        # A + k B and C are exact doubles
        top = self.n_ticks + max(it.decimation for it in self._insts.values())
        if max(abs(self._A), abs(self._A + top * self._B), self._C) >= 2 ** 53:
            return None, "the time grid's integers exceed 2^53"
        names = list(self._insts)
        rows, keep = [], []
        for n in names:
            x = self._native.get(n)
            if x is None:
                return None, f"instance {n} ({type(self.slaves[n]).__name__}) is not C-bindable"
            it = self._insts[n]
            gather = it.gather is not None
            keep += [x, it.in_src, it.in_buf]
            ev, term, early, last = x.out_args or (None, None, None, None)
            rows.append((x.component, int(x.fmi3), x.do_step, ev, term, early, last,
                         len(it.in_src) if gather else 0,
                         int(it.in_src.ctypes.data) if gather else None,
                         int(it.in_buf.ctypes.data) if gather else None,
                         tuple(_transfer_row(t) for t in x.sets), tuple(_transfer_row(t) for t in x.gets)))
        pos = {n: i for i, n in enumerate(names)}
        pattern = tuple(tuple((pos[n], kind, ticks) for n, kind, ticks in plan) for plan in self._plans)
        size = len(self.bus)
        loop = _hotloop.Loop(tuple(rows), pattern, self._A, self._B, self._C, int(self._store.ctypes.data),
                             size, self._n_checked, int(self._any_delay), self._halt, (keep, self._store))
        self._loop_names = names
        return loop, None

    def _pattern_period(self) -> int:
        """Least common multiple of the decimations; refused beyond MAX_PATTERN ticks."""
        period = 1
        for it in self._insts.values():
            period = period * it.decimation // math.gcd(period, it.decimation)
            if period > MAX_PATTERN:
                decs = ", ".join(f"{n}: {i.decimation}" for n, i in self._insts.items() if i.decimation > 1)
                raise MasterError(f"the decimations ({decs}) have a least common multiple above {MAX_PATTERN} "
                                  f"ticks, the most supported (choose decimations with common factors)")
        return period

    def _ops(self, j: int) -> list[Callable[[int], None]]:
        if self._regular_end <= j < self.n_ticks:
            return self._ops_for(j, self.n_ticks)
        return self._pattern[j % self._period]

    def step(self) -> None:
        """One base tick: every instance due at this tick steps (GS order or Jacobi); in
        the C loop when it runs this system (`loop_used`), except the shortened last steps."""
        if not self._initialized:
            raise MasterError("Master.step() before initialize()")
        if self.terminated_by is not None and self._end_tick is not None and self.tick >= self._end_tick:
            # an FMU ended the simulation: a caller stepping on (the HIL loop) gets the end as a
            # SlaveError it already handles (there: a safe stop)
            tb = self.terminated_by
            raise SlaveTerminated(tb["instance"], self.time, tb["time"], tb["message"])
        j = self.tick
        if self._loop is not None and j < self._regular_end:
            # the tick in the C loop (the HIL loop's cycle: one call for every instance)
            self._run_native(j + 1, None, None, 1, None)
            return
        if self._any_delay:
            self._held[:] = self.bus
        for op in self._ops(j):
            op(j)
        self.tick = j + 1
        if not self._all_finite():
            self._check_finite(self.time_of(j + 1))
        if self._halt[0] and self._end_tick is not None:
            self._halted(j + 1)

    def run(self, until_tick: int | None = None, on_tick: Callable[[int], None] | None = None,
            poll: Callable[[int], None] | None = None, poll_every: int = 256,
            recorder: "Recorder | None" = None) -> None:
        """Step up to `until_tick` (default: the stop time).

        on_tick(tick) is called after every tick (recording); poll(tick) every
        `poll_every` ticks (progress, wall-clock checks). The hot loop of a run.
        `recorder` (orchestrator/recorder.py, over this master's bus) records every
        tick instead of an on_tick: ``recorder.record`` on the Python loop, the rows
        copied into its staging block by the C loop (`Recorder.staged`).
        Returns early (with `finished` set) when an FMU ends the simulation or a
        stop is requested.
        """
        if not self._initialized:
            raise MasterError("Master.run() before initialize()")
        if recorder is not None:
            if on_tick is not None:
                raise MasterError("Master.run(): give on_tick or recorder, not both")
            on_tick = recorder.record
        end = self.n_ticks if until_tick is None else until_tick
        checked, flags, n_checked = self._checked, self._finite, self._n_checked
        isfinite, count = np.isfinite, np.count_nonzero
        pattern, period, regular_end, n_ticks = self._pattern, self._period, self._regular_end, self.n_ticks
        j = self.tick
        bus, held, any_delay, halt = self.bus, self._held, self._any_delay, self._halt
        if halt[0] and self._halted(j) is not None:
            return
        if self._loop is not None and j < min(end, regular_end):
            if self._run_native(min(end, regular_end), on_tick, poll, poll_every, recorder):
                return
            j = self.tick   # the rest (shortened last steps) in Python
        while j < end:
            if any_delay:
                held[:] = bus
            ops = pattern[j % period] if j < regular_end or j >= n_ticks else self._ops_for(j, n_ticks)
            for op in ops:
                op(j)
            j += 1
            self.tick = j
            if count(isfinite(checked, out=flags)) != n_checked:
                self._check_finite(self.time_of(j))
            if halt[0]:
                record = self._halted(j)
                if record is not None:
                    if record and on_tick is not None:
                        on_tick(j)
                    return
            if on_tick is not None:
                on_tick(j)
            if poll is not None and j % poll_every == 0:
                poll(j)
        if j >= self.n_ticks:
            self.finished = True

    def _run_native(self, end: int, on_tick: Callable[[int], None] | None,
                    poll: Callable[[int], None] | None, poll_every: int, recorder: "Recorder | None") -> bool:
        """Ticks self.tick .. end - 1 in the C loop; what needs Python (an FMU's failure or
        end, a non-finite output, a halt) is done here exactly as `run`'s Python loop does
        it. True when the run must return (it ended, or stopped)."""
        from ._hotloop import DONE, HALT, NONFINITE

        loop = self._loop
        stage = recorder is not None and recorder.can_stage(self.bus)
        staged, every = (recorder.staged, recorder.every) if stage else (None, 1)
        j = self.tick
        while j < end:
            try:
                code, p, st, k = loop.run(j, end, on_tick, poll, poll_every, staged, every)
            finally:
                self.tick = j = loop.tick
            if code == DONE:
                return False
            if code not in (NONFINITE, HALT):   # operation p of tick j needs Python, then the rest of the tick
                self._native_event(j, p, code, st, k)
                for op in self._pattern[j % self._period][p + 1:]:
                    op(j)
                j += 1
                self.tick = j
            if self._tick_done(j, on_tick, poll, poll_every):
                return True
        return False

    def _native_event(self, j: int, p: int, code: int, st: int, k: int) -> None:
        """Finish operation p of tick j, which the C loop handed back (`code`, the FMI
        status `st`, transfer `k`), as the Python operation would have gone on."""
        from ._hotloop import GET, SET, STEP as C_STEP, WIDE

        name, kind, ticks = self._plans[j % self._period][p]
        it, x = self._insts[name], self._native[name]
        t0 = _time.perf_counter()
        if code == SET:
            raise x.sets[k].fail(st)
        if code == GET:
            raise x.gets[k].fail(st)
        end = j + (ticks if kind != PUBLISH else 1)
        if code == WIDE:   # the Python pull raises the message naming the variable and its value
            self._publisher(it)(end)
            raise SlaveError(name, self.time_of(end), f"{x.gets[k].call}: a value beyond 2^53")
        if code != C_STEP:
            raise MasterError(f"the native loop returned an unknown code {code}")
        t = self.time_of(j)
        try:
            x.after_step(st, t, self.time_of(j + ticks) - t)
        except SlaveTerminated as e:
            self._on_terminated(it, e, j, ticks)
        if kind == STEP_PUBLISH:
            self._publisher(it)(j + ticks)
        it.seconds += _time.perf_counter() - t0
        it.steps += 1

    def _tick_done(self, j: int, on_tick: Callable[[int], None] | None,
                   poll: Callable[[int], None] | None, poll_every: int) -> bool:
        """`run`'s end of a tick (the bus at t_j) for the native path: the non-finite
        check, a halt, on_tick, poll. True when the run must return."""
        if not self._all_finite():
            self._check_finite(self.time_of(j))
        if self._halt[0]:
            record = self._halted(j)
            if record is not None:
                if record and on_tick is not None:
                    on_tick(j)
                return True
        if on_tick is not None:
            on_tick(j)
        if poll is not None and j % poll_every == 0:
            poll(j)
        return False

    def _all_finite(self) -> bool:
        """Every published output is finite."""
        return np.count_nonzero(np.isfinite(self._checked, out=self._finite)) == self._n_checked

    def _check_finite(self, t: float) -> None:
        if self._all_finite():
            return
        for n in self.order:  # first in stepping order = where it appeared
            it = self._insts[n]
            vals = self.bus[it.bus_lo: it.bus_lo + it.n_out]
            bad = np.flatnonzero(~np.isfinite(vals))
            if bad.size:
                var = it.pub[int(bad[0])]
                raise SlaveError(n, t, f"output {var} is {float(vals[bad[0]])!r} (non-finite)")

    # -- values ----------------------------------------------------------------------------
    def values(self, names: Sequence[str]) -> list[float]:
        """Published values of "inst.var" at the current communication point."""
        try:
            return [float(self.bus[self.index[n]]) for n in names]
        except KeyError as e:
            raise MasterError(f"{e.args[0]!r} is not published (connected outputs and recorded "
                              "variables are)") from None

    def instance_seconds(self) -> dict[str, float]:
        """Wall time spent in each instance (set inputs, doStep, get outputs)."""
        out = {n: it.seconds for n, it in self._insts.items()}
        if self._loop is not None:
            for n, sec in zip(self._loop_names, self._loop.seconds()):
                out[n] += sec
        return out

    def instance_steps(self) -> dict[str, int]:
        out = {n: it.steps for n, it in self._insts.items()}
        if self._loop is not None:
            for n, k in zip(self._loop_names, self._loop.steps()):
                out[n] += k
        return out

    def __enter__(self) -> "Master":
        return self

    def __exit__(self, *exc: object) -> None:
        self.terminate()

    def terminate(self) -> None:
        """fmi2Terminate (if initialized) and free every instance; safe to call twice."""
        if self._terminated:
            return
        self._terminated = True
        errors = []
        for n in self.order:
            s = self.slaves[n]
            if self._initialized:
                try:
                    s.terminate()
                except Exception as e:  # keep freeing the others
                    errors.append(f"{n}: {e}")
            try:
                s.free()
            except Exception as e:
                errors.append(f"{n}: {e}")
        self.termination_errors = errors
