"""Plant cost: 60 s of simulated time at 100 Hz control, 1 kHz physics, N = 2, per
terrain, for three configurations measured in the same run:

  old   the plant before the contact law and the geometric collision test: rigid
        Coulomb contact, PyBullet self-collision, the frame springs in PyBullet's PD plugin;
  rigid the default plant before the drive train, the gauge-chain errors and the
        soil law by default: PyBullet's rigid contact on every terrain, an ideal
        drive (no motor line), geometric collision detection, Python springs;
  new   the default plant now: the soil law on sand and sand_rock (contact = auto),
        rigid on carpet and rough, the gearmotor line (plant/motor.py) and the
        gauge-chain errors (plant/gauge_errors.py);
  soil  the wheel-terrain law (plant/soil.py) with its normal force, applied by
        plant/contact.py in C (plant/_contact.c): no wheel-ground contact in PyBullet;
  small the default plant with the diameter-dependent pressure-sinkage law
        (plant/soil.py DiameterSinkage, p = k_hat D^m z^n) instead of Bekker's on sand
        and sand_rock (not in the default list; on carpet and rough it is "new").

Run from the repository root:
    .venv/bin/python bench/bench_plant.py [--seconds 60] [--repeat 2] [--configs old,new,soil,small]
                                          [--baseline old] [--breakdown]
    .venv/bin/python bench/bench_plant.py --axles 2,3,4,5,6 [--seconds 10] [--terrains carpet,sand]

--loops times the default plant's CPU per physics step with its physics steps in C
through PyBullet's C API (plant/_contact.c steps_capi, the default on Linux), in C
through pybullet's Python functions (steps) and in the Python loop they replace, per
terrain, interleaved, best of --repeat.

--queries times, on a sand plant, the state queries a physics step could use (the
four wheels' link states, against the axles' states: the front link, the base pose
and velocity) and the per-physics-step torques in C against their Python reference
(plant/_contact.c joint_torques, plant/motor.py joint_torques), in us per call.

--axles measures the default plant ("new") against the number of axle modules N
(CfmmrPlant(n_axles=N), docs/plant.md "N modules") instead: us per physics step per
terrain and N, and its ratio to the first N of the list, best of --repeat, the N
interleaved. Each axle j runs the S-turn's wheel-speed loop with its left-right
difference scaled by sigma_j / sigma_1 (front +1 .. rear -1: the two-axle
counter-steer for N = 2).

--breakdown adds one more drive per terrain and configuration with timers around
PyBullet's stepSimulation, the contact law's call (WheelTerrainContact.apply: one
getLinkStates, the law, four force/torque calls) and the per-control-step sensing
(CfmmrPlant._measure), as us per physics step (each timer adds about 0.2 us).

The torques come from a wheel-speed P loop on the encoders (0.2 m/s S-turns), so the
robot stays in the rock field and in the working regime. Prints microseconds per
physics step (everything included: contact law, springs, torques, stepSimulation,
sensing) and the real-time factor; best of --repeat runs, the configurations
interleaved so that a change of the machine's load hits all of them (this VM's
timings vary by ~15 %). The ratios are against --baseline ("old") of the same run.
"""
from __future__ import annotations

import argparse
import math
import time

from cfmmr.components.parameters import DEFAULT
from cfmmr.plant import INPUTS, CfmmrPlant, PlantModel
from cfmmr.plant.soil import SMALL_WHEEL_SAND, DiameterSinkage

WHEELS = ("axle1.theta_left", "axle1.theta_right", "axle2.theta_left", "axle2.theta_right")
SLIPS = ("axle1.slip_left", "axle1.slip_right", "axle2.slip_left", "axle2.slip_right")
TERRAINS = ("carpet", "sand", "sand_rock", "rough")
CONFIGS = {"old": dict(contact="pybullet", self_collision=True, springs="pd_plugin"),
           "rigid": dict(contact="pybullet", motor="ideal"),
           "new": {}, "soil": dict(contact="soil"),
           # The soil law's Python reference instead of plant/_contact.c (not in the default list).
           "soil-py": dict(contact="soil"), "small": {}}
PYTHON_LAW = {"soil-py"}
# The diameter law of "small": sand's Bekker modulus k_c / b + k_phi at the 3 cm width and
# n, with m = 0.4 (a value for the cost, which does not depend on it; no published one).
SMALL_WHEEL_LAW = DiameterSinkage(
    k_hat=SMALL_WHEEL_SAND.k_c / DEFAULT.geometry.wheel_width + SMALL_WHEEL_SAND.k_phi,
    n=SMALL_WHEEL_SAND.n, m=0.4, source="bench value")
PLANT_KWARGS = {"small": {"terrains": ("sand", "sand_rock"), "pressure_sinkage": SMALL_WHEEL_LAW}}


def plant_kwargs(name: str, terrain: str) -> dict:
    """CfmmrPlant's keyword arguments of configuration `name` beyond its PlantModel."""
    extra = dict(PLANT_KWARGS.get(name, {}))
    return extra if terrain in extra.pop("terrains", (terrain,)) else {}


def run(terrain: str, seconds: float, n_segments: int, physics_rate: float,
        model: PlantModel, python_law: bool = False, n_axles: int = 2, native_loop: bool = True,
        clock=time.perf_counter, **plant_kwargs) -> tuple[float, int, float]:
    """(time [s] by `clock`, wall by default, rock-strike steps, mean |slip|) of one
    60 s drive; native_loop False runs the physics steps' Python loop."""
    dt = DEFAULT.rates.dt
    r_w = DEFAULT.geometry.wheel_radius
    with CfmmrPlant(terrain=terrain, seed=1, x0=-1.0, y0=-1.0, n_segments=n_segments,
                    physics_rate=physics_rate, model=model, n_axles=n_axles, **plant_kwargs) as plant:
        if python_law and plant._contact is not None:
            plant._contact.native = False
        plant.native_loop = native_loop
        if n_axles == 2:
            inputs, wheels, slips, turn = INPUTS, WHEELS, SLIPS, (1.0, -1.0)
        else:
            axles = range(1, n_axles + 1)
            inputs = plant.input_names
            wheels = tuple(f"axle{j}.theta_{s}" for j in axles for s in ("left", "right"))
            slips = tuple(f"axle{j}.slip_{s}" for j in axles for s in ("left", "right"))
            turn = tuple(1.0 - 2.0 * (j - 1) / (n_axles - 1) for j in axles)   # sigma_j / sigma_1
        out = plant.outputs()
        prev = [out[w] for w in wheels]
        steps = int(round(seconds / dt))
        slip = 0.0
        t0 = clock()
        for k in range(steps):
            dw = 2.0 * math.sin(2.0 * math.pi * k * dt / 7.0)
            v = 0.2 if (k // 1500) % 2 == 0 else -0.2
            cmd = [c for f in turn for c in (v / r_w - f * dw, v / r_w + f * dw)]
            rate = [(out[w] - p) / dt for w, p in zip(wheels, prev)]
            prev = [out[w] for w in wheels]
            tau = [max(-0.3, min(0.3, 0.1 * (c - r))) for c, r in zip(cmd, rate)]
            out = plant.step(dt, dict(zip(inputs, tau)))
            slip += sum(abs(out[s]) for s in slips)
        wall = clock() - t0
        return wall, int(out["rock_strike_steps"]), slip / (2 * n_axles * steps)


def loops(terrains: list[str], seconds: float, repeat: int, n_segments: int, physics_rate: float) -> None:
    """CPU time per physics step of the default plant with its physics steps in C
    through PyBullet's C API (plant/_contact.c steps_capi, the default on Linux), in C
    through pybullet's Python functions (steps) and in the Python loop they replace
    (CfmmrPlant._steps_python), interleaved, best of `repeat`, and the ratios."""
    print(f"{'terrain':10} {'C API':>8} {'C loop':>8} {'Python':>8}  C API / C loop  C loop / Python"
          "   [us CPU per physics step]")
    arms = {"capi": (True, True), "c": (True, False), "python": (False, False)}
    for terrain in terrains:
        best = dict.fromkeys(arms, math.inf)
        for _ in range(repeat):
            for arm, (native, capi) in arms.items():
                CfmmrPlant.c_api = capi
                try:
                    cpu, _, _ = run(terrain, seconds, n_segments, physics_rate, PlantModel(),
                                    native_loop=native, clock=time.process_time)
                finally:
                    CfmmrPlant.c_api = True
                best[arm] = min(best[arm], cpu)
        per = {k: v / (seconds * physics_rate) * 1e6 for k, v in best.items()}
        print(f"{terrain:10} {per['capi']:8.1f} {per['c']:8.1f} {per['python']:8.1f}  "
              f"{per['capi'] / per['c']:14.3f}  {per['c'] / per['python']:15.3f}")


def queries(repeat: int) -> None:
    """us per call of the state queries and of the joint torques (C, Python)."""
    import timeit

    from cfmmr.plant._pybullet import pb
    from cfmmr.plant.motor import POLOLU_37D_50_7V2, joint_torques

    try:
        from cfmmr.plant._contact import joint_torques as native
    except ImportError:
        native = None
    with CfmmrPlant(terrain="sand") as plant:
        for _ in range(20):
            plant.step(DEFAULT.rates.dt, {"axle1.tau_left": 0.3})
        c, b, wheels, front = plant._client, plant._body, plant._wheel_links, plant._front
        states = pb.getJointStates(b, plant._wheel_idx + plant._frame_idx, c)
        args = (states, [0.3, 0.2, -0.1, 0.5], (0.01, 0.02, 0.03, 0.04), plant._k, plant._c,
                POLOLU_37D_50_7V2.line())
        calls = {"getLinkStates, 4 wheels": lambda: pb.getLinkStates(b, wheels, 1, 1, c),
                 "getLinkStates, front axle": lambda: pb.getLinkStates(b, [front], 1, 1, c),
                 "axles: front link + base pose + base velocity": lambda: (
                     pb.getLinkState(b, front, 1, 1, c), pb.getBasePositionAndOrientation(b, c),
                     pb.getBaseVelocity(b, c)),
                 "joint_torques, Python": lambda: joint_torques(*args)}
        if native is not None:
            calls["joint_torques, C"] = lambda: native(*args)
        n = 20000
        for label, call in calls.items():
            best = min(timeit.repeat(call, number=n, repeat=repeat)) / n * 1e6
            print(f"{label:<48} {best:6.2f} us")


def axle_sweep(axles: list[int], terrains: list[str], seconds: float, repeat: int, n_segments: int,
               physics_rate: float) -> None:
    """The default plant's cost per physics step against the number of axles."""
    best: dict[tuple[str, int], float] = {}
    for _ in range(repeat):
        for terrain in terrains:
            for n in axles:
                wall = run(terrain, seconds, n_segments, physics_rate, PlantModel(n_segments=n_segments),
                           n_axles=n)[0]
                best[(terrain, n)] = min(wall, best.get((terrain, n), wall))
    physics_steps = seconds * physics_rate
    print(f"{'terrain':<10} {'N':>2} {'us/physics step':>16} {'RTF':>6} {f'vs N = {axles[0]}':>9} "
          f"{'per module':>11}")
    for terrain in terrains:
        for n in axles:
            wall = best[(terrain, n)]
            per = wall / physics_steps * 1e6
            print(f"{terrain:<10} {n:2d} {per:16.1f} {seconds / wall:6.1f} "
                  f"{wall / best[(terrain, axles[0])]:8.2f}x {per / n:11.1f}")


class _Timers:
    """Wall time spent inside a few functions, by patching them for one drive."""

    def __init__(self) -> None:
        from cfmmr.plant import contact as contact_module
        from cfmmr.plant import cfmmr_plant
        from cfmmr.plant._pybullet import pb

        self.targets = {"stepSimulation": (pb, "stepSimulation"),
                        "contact law call": (contact_module.WheelTerrainContact, "apply"),
                        "sensing": (cfmmr_plant.CfmmrPlant, "_measure")}
        self.spent = dict.fromkeys(self.targets, 0.0)

    def __enter__(self) -> "_Timers":
        self._saved = {}
        for label, (owner, name) in self.targets.items():
            original = getattr(owner, name)
            self._saved[label] = original

            def timed(*args, _f=original, _label=label, **kwargs):
                t = time.perf_counter()
                try:
                    return _f(*args, **kwargs)
                finally:
                    self.spent[_label] += time.perf_counter() - t
            setattr(owner, name, timed)
        return self

    def __exit__(self, *exc) -> None:
        for label, (owner, name) in self.targets.items():
            setattr(owner, name, self._saved[label])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--n-segments", type=int, default=2)
    ap.add_argument("--physics-rate", type=float, default=DEFAULT.rates.physics_rate)
    ap.add_argument("--configs", default="old,new,soil",
                    help="comma-separated subset of: " + ", ".join(CONFIGS))
    ap.add_argument("--terrains", default=",".join(TERRAINS))
    ap.add_argument("--baseline", default="old", help="the configuration the ratios are against")
    ap.add_argument("--breakdown", action="store_true",
                    help="also time stepSimulation, the contact law's call and the sensing")
    ap.add_argument("--axles", default="",
                    help="comma-separated axle counts (2..8): the default plant's cost against N instead")
    ap.add_argument("--queries", action="store_true",
                    help="time the state queries and the joint torques instead (us per call)")
    ap.add_argument("--loops", action="store_true",
                    help="CPU time of the physics steps' loop in C against the Python loop instead")
    args = ap.parse_args()
    if args.queries:
        queries(max(args.repeat, 3))
        return
    if args.loops:
        loops([t.strip() for t in args.terrains.split(",") if t.strip() and t.strip() != "rough"], args.seconds,
              args.repeat, args.n_segments, args.physics_rate)
        return
    if args.axles:
        axles = [int(a) for a in args.axles.split(",") if a.strip()]
        if any(not 2 <= a <= 8 for a in axles):
            ap.error(f"--axles must list axle counts from 2 to 8, got {args.axles!r}")
        print(f"default plant, n_segments {args.n_segments} per frame, physics {args.physics_rate:g} Hz, "
              f"{args.seconds:g} s simulated, best of {args.repeat}")
        axle_sweep(axles, [t.strip() for t in args.terrains.split(",") if t.strip()], args.seconds,
                   args.repeat, args.n_segments, args.physics_rate)
        return
    configs = [c.strip() for c in args.configs.split(",") if c.strip()]
    terrains = [t.strip() for t in args.terrains.split(",") if t.strip()]
    bad = [c for c in configs + [args.baseline] if c not in CONFIGS]
    if bad:
        ap.error(f"unknown configuration(s) {bad}; choose from {sorted(CONFIGS)}")
    print(f"N = {args.n_segments}, physics {args.physics_rate:g} Hz, control "
          f"{DEFAULT.rates.control_rate:g} Hz, {args.seconds:g} s simulated, best of {args.repeat}")
    best: dict[tuple[str, str], tuple[float, int, float]] = {}
    for _ in range(args.repeat):
        for terrain in terrains:
            for name in configs:
                model = PlantModel(n_segments=args.n_segments, **CONFIGS[name])
                result = run(terrain, args.seconds, args.n_segments, args.physics_rate, model,
                             name in PYTHON_LAW, **plant_kwargs(name, terrain))
                key = (terrain, name)
                if key not in best or result[0] < best[key][0]:
                    best[key] = result
    physics_steps = args.seconds * args.physics_rate
    print(f"{'terrain':<10} {'config':<6} {'us/physics step':>16} {'RTF':>6} {'rock steps':>11} "
          f"{'mean |slip|':>12} {'vs carpet':>10} {args.baseline + ' / this':>12}")
    for name in configs:
        for terrain in terrains:
            wall, rocks, slip = best[(terrain, name)]
            per = wall / physics_steps * 1e6
            carpet = best.get(("carpet", name), (wall,))[0] / physics_steps * 1e6
            ratio = ""
            if name != args.baseline and (terrain, args.baseline) in best:
                ratio = f"{best[(terrain, args.baseline)][0] / wall:.2f}x"
            print(f"{terrain:<10} {name:<6} {per:16.1f} {args.seconds / wall:6.1f} {rocks:11d} "
                  f"{slip:12.4f} {100 * (per / carpet - 1):+9.0f}% {ratio:>12}")

    if args.breakdown:
        print(f"\nbreakdown, one {args.seconds:g} s drive each [us per physics step]")
        print(f"{'terrain':<10} {'config':<6} {'total':>7} {'stepSimulation':>15} {'contact law call':>17} "
              f"{'sensing':>8} {'rest':>6}")
        for name in configs:
            for terrain in terrains:
                model = PlantModel(n_segments=args.n_segments, **CONFIGS[name])
                with _Timers() as timers:
                    wall = run(terrain, args.seconds, args.n_segments, args.physics_rate, model,
                               name in PYTHON_LAW, **plant_kwargs(name, terrain))[0]
                per = {k: v / physics_steps * 1e6 for k, v in timers.spent.items()}
                total = wall / physics_steps * 1e6
                print(f"{terrain:<10} {name:<6} {total:7.1f} {per['stepSimulation']:15.1f} "
                      f"{per['contact law call']:17.1f} {per['sensing']:8.1f} "
                      f"{total - sum(per.values()):6.1f}")


if __name__ == "__main__":
    main()
