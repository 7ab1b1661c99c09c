"""How lexstack's control tick scales with the number of skin cells and with the robot's degrees of freedom.

Points, each timed over ``--ticks`` (≥ 1,000) seeded random ticks:

* cells: the UR5 skin stack (``specs/ur5_skin.stack``: joint limits > velocity damper per skin cell >
  posture) with its ``proximity_ring`` declared with 8, 32, 128, 320 and 1000 cells (one ring; the
  language allows up to 10,000 cells on a ring), the rest of the spec unchanged;
* dof: the same stack on the UR5 (6 dof), a minimal equivalent velocity stack on the Panda (9 dof,
  7 arm joints + 2 fingers; no Panda spec is bundled: joint limits > velocity damper on an 8-cell ring
  around ``panda_link4`` > posture to the SRDF ``default`` state), and Talos in torque mode
  (``talos_balance.stack.yaml``, 38 velocity variables of which 32 actuated, no skin).

Ticks: velocity stacks — q uniform inside the joint limits (10 % margin), a joint reference q + N(0, 0.2 rad),
and one obstacle per tick at a random angle around the ring, 45–58 mm from it, seen by every cell within 60°
of it (distance d₀ / cos Δθ, inf beyond the 6 cm range), so about one cell in six has an active damper row
and some ask to move away (d < d_min); Talos — ``half_sitting`` with ±0.05 rad joint noise and random
velocities (±0.2 rad/s joints, ±0.05 base). Timed: ``Controller.step`` (everything but physics and
sensing), with its ``Step.timings`` split (pack: inputs and dynamics terms, evaluate: the compiled rows,
solve: the hierarchy), the QP backend's calls (problem preparation + solver) and the raw solver time
(the ``daqp.solve`` calls alone), each summed per tick, and the tick's CPU time (``tick_cpu``,
the thread's own: what a busy machine's other processes do not add). The points are
interleaved in batches (round robin, rotating start) so machine noise spreads over all of them.
Prints median/p10/p90 per point, a least-squares line tick = intercept + slope · cells, and per-robot dof.

    python benchmarks/scaling.py [--json] [--ticks 1000] [--batch 100] [--seed 0] [--codegen] [--plot OUT.png]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from _common import machine_info, stats  # noqa: E402 - this folder's shared helpers

ROOT = Path(__file__).resolve().parents[1]
CELLS = (8, 32, 128, 320, 1000)
SAMPLES = ("total", "cpu", "pack", "evaluate", "solve", "qp_backend", "raw_qp")
RING_SEE = math.radians(60)        # cells within this angle of the obstacle's direction see it
OBSTACLE_D = (0.045, 0.058)        # distance of the obstacle from the ring's nearest cell [m]

PANDA_SPEC = """\
# Panda (9 joints) with the UR5 skin stack's structure: joint limits > velocity damper on an 8-cell ring > posture
robot panda
control velocity, dt 10 ms

sensor skin = proximity_ring(link panda_link4, cells 8, radius 6 cm, at 0 cm, range 6 cm)

reference home = joint_posture(default)

level joint_limits(gain 0.2 /s)
level velocity_damper(skin, d_min 58 mm, gain 0.1 /s)
level posture(home, gain 1 /s)
"""


def ur5_spec(cells: int, along: str | None = None) -> str:
    """``specs/ur5_skin.stack`` with its ring declared with ``cells`` cells, and its damper's rows
    along ``along`` ("normal": one a cell; "rays": one per ray of each cell; None: as bundled)."""
    text = (ROOT / "specs" / "ur5_skin.stack").read_text()
    if "cells 8," not in text or ", along rays)" not in text:
        raise RuntimeError("specs/ur5_skin.stack no longer declares 'cells 8,' and 'along rays':"
                           " update benchmarks/scaling.py")
    if along == "normal":
        text = text.replace(", along rays)", ")", 1)
    return text.replace("cells 8,", f"cells {cells},", 1)





class _Timer:
    """Sums the time of the outermost of the calls it wraps (a wrapped call inside another is not counted twice)."""

    def __init__(self):
        self.elapsed = 0.0
        self._depth = 0

    def wrap(self, fn):
        def timed(*args, **kwargs):
            if self._depth:
                return fn(*args, **kwargs)
            self._depth += 1
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.elapsed += time.perf_counter() - t0
                self._depth -= 1
        return timed


class _ModuleShim:
    """Stands in for the ``daqp`` module inside one backend: its ``solve`` timed, the rest forwarded."""

    def __init__(self, module, timer: _Timer):
        self._module = module
        self.solve = timer.wrap(module.solve)

    def __getattr__(self, name):
        return getattr(self._module, name)


def instrument(controller) -> tuple[_Timer, _Timer, str]:
    """Timers on the controller's QP backend: its entry points (``solve``/``solve_bounded``: problem
    preparation and the solver), and the solver's own calls (``daqp.solve``) when the backend exposes
    them (``_daqp``), else the same entry points."""
    backend = controller.solver.backend
    calls = _Timer()
    for name in ("solve", "solve_bounded"):
        if hasattr(backend, name):
            setattr(backend, name, calls.wrap(getattr(backend, name)))
    module = getattr(backend, "_daqp", None)
    if module is None or not hasattr(module, "solve"):
        return calls, calls, "backend.solve calls (DAQP module not reachable)"
    raw = _Timer()
    backend._daqp = _ModuleShim(module, raw)
    return calls, raw, "daqp.solve calls (the C solver through its Python binding)"


@dataclass
class Point:
    """One benchmarked controller and its pre-generated ticks."""

    name: str
    controller: object
    states: list
    sensors: list
    references: list
    cells: int
    compile_s: float
    samples: dict = field(default_factory=lambda: {k: [] for k in SAMPLES})
    statuses: dict = field(default_factory=dict)
    qp_solves: list = field(default_factory=list)
    timers: tuple = ()

    def __post_init__(self):
        calls, raw, self.raw_what = instrument(self.controller)
        self.timers = (calls, raw)

    def run(self, ks) -> None:
        from lexstack.runtime.controller import RobotState
        c = self.controller
        calls, raw = self.timers
        for k in ks:
            q, v = self.states[k]
            calls.elapsed = raw.elapsed = 0.0
            c0, t0 = time.thread_time(), time.perf_counter()
            step = c.step(RobotState(q, v), self.sensors[k], self.references[k])
            t1, c1 = time.perf_counter(), time.thread_time()
            s = self.samples
            s["total"].append(t1 - t0)
            s["cpu"].append(c1 - c0)
            tm = step.timings
            s["pack"].append(tm.pack)
            s["evaluate"].append(tm.evaluate)
            s["solve"].append(tm.solve)
            s["qp_backend"].append(calls.elapsed)
            s["raw_qp"].append(raw.elapsed)
            self.statuses[step.status.value] = self.statuses.get(step.status.value, 0) + 1
            self.qp_solves.append(step.qp_solves)

    def report(self) -> dict:
        c = self.controller
        comp = c.compiled
        r = c.robot
        active = [int(np.sum(np.asarray(d) < cell_range(comp, g))) for s in self.sensors for g, d in (s or {}).items()]
        out = {"name": self.name, "robot": r.name, "mode": comp.mode, "dof": r.nv, "actuated": r.n_actuated,
               "codegen": bool(comp.codegen_library),
               "cells": self.cells, "variables": comp.n, "levels": len(comp.levels),
               "rows_per_level": {lv.name: lv.n_rows for lv in comp.levels}, "compile_s": round(self.compile_s, 2),
               "tick": stats(self.samples["total"]), "tick_cpu": stats(self.samples["cpu"]),
               "pack": stats(self.samples["pack"]), "evaluate": stats(self.samples["evaluate"]),
               "solve": stats(self.samples["solve"]), "qp_backend": stats(self.samples["qp_backend"]),
               "raw_qp": stats(self.samples["raw_qp"]), "raw_qp_timed": self.raw_what,
               "statuses": dict(sorted(self.statuses.items())),
               "qp_solves_per_tick_mean": round(float(np.mean(self.qp_solves)), 3),
               "qp_solves_per_tick_max": int(np.max(self.qp_solves))}
        if active:
            out["active_damper_rows_median"] = float(np.median(active))
            out["active_damper_rows_max"] = int(np.max(active))
        return out


def cell_range(compiled, group: str) -> float:
    cells = compiled.cells[group]
    return cells[0].range if cells else math.inf


def ring_readings(rng: np.random.Generator, n: int, rng_max: float) -> np.ndarray:
    """One obstacle at a random angle around an n-cell ring: d₀ / cos Δθ for the cells within 60°."""
    th0 = rng.uniform(0, 2 * math.pi)
    d0 = rng.uniform(*OBSTACLE_D)
    th = 2 * math.pi * np.arange(n) / n
    dth = np.abs((th - th0 + math.pi) % (2 * math.pi) - math.pi)
    d = np.full(n, math.inf)
    seen = dth < RING_SEE
    d[seen] = d0 / np.cos(dth[seen])
    d[d >= rng_max] = math.inf
    return d


def velocity_point(name: str, spec_text: str, ticks: int, seed: int, codegen: bool = False) -> Point:
    import lexstack
    from lexstack.runtime.controller import RobotState

    t0 = time.perf_counter()
    controller = lexstack.load(spec_text, codegen=codegen)
    compile_s = time.perf_counter() - t0
    robot = controller.robot
    rng = np.random.default_rng(seed)
    lo, hi = (np.asarray(x, dtype=float) for x in robot.position_limits())
    lo = np.where(np.isfinite(lo), lo, -math.pi)
    hi = np.where(np.isfinite(hi), hi, math.pi)
    margin = 0.1 * (hi - lo)
    (group, cells), = controller.compiled.cells.items()
    rmax = cells[0].range
    ref_name = next(iter(controller.compiled.references))
    states, sensors, refs = [], [], []
    for _ in range(ticks):
        qj = rng.uniform(lo + margin, hi - margin)
        states.append((robot.configuration(qj), np.zeros(robot.nv)))
        refs.append({ref_name: np.clip(qj + rng.normal(0, 0.2, qj.size), lo, hi)})
        sensors.append({group: ring_readings(rng, len(cells), rmax)})
    controller.reset(RobotState(*states[0]))
    return Point(name, controller, states, sensors, refs, len(cells), compile_s)


def talos_point(ticks: int, seed: int, codegen: bool = False) -> Point:
    import lexstack
    from lexstack.runtime.controller import RobotState

    t0 = time.perf_counter()
    controller = lexstack.load("talos_balance.stack.yaml", codegen=codegen)
    compile_s = time.perf_counter() - t0
    robot = controller.robot
    rng = np.random.default_rng(seed)
    q0 = robot.posture("half_sitting")
    lo, hi = (np.asarray(x, dtype=float) for x in robot.position_limits())
    qj0 = robot.joint_positions(q0)
    states = []
    for _ in range(ticks):
        qj = np.clip(qj0 + rng.uniform(-0.05, 0.05, qj0.size), lo, hi)
        q = q0.copy()
        q[robot.joint_iq] = qj
        v = np.concatenate([rng.uniform(-0.05, 0.05, 6), rng.uniform(-0.2, 0.2, robot.n_actuated)])
        states.append((q, v))
    controller.reset(RobotState(q0, np.zeros(robot.nv)))
    return Point("talos_balance", controller, states, [None] * ticks, [None] * ticks, 0, compile_s)


def fit(x, y) -> dict:
    """Least-squares line y = intercept + slope · x (µs, µs per cell) and its R²."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    slope, intercept = np.polyfit(x, y, 1)
    pred = intercept + slope * x
    ss = float(np.sum((y - y.mean()) ** 2))
    r2 = 1 - float(np.sum((y - pred) ** 2)) / ss if ss > 0 else 1.0
    return {"slope_us_per_cell": round(float(slope), 4), "intercept_us": round(float(intercept), 2),
            "r2": round(r2, 4)}


def plot(report: dict, out: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    pts = report["cells_points"]
    x = np.array([p["cells"] for p in pts])
    for key, label, style in (("tick", "tick (Controller.step)", "o-"), ("pack", "pack", "s--"),
                              ("evaluate", "evaluate rows", "^--"), ("solve", "solve (hierarchy)", "v--"),
                              ("qp_backend", "QP backend calls", "x:"), ("raw_qp", "raw QP (daqp.solve)", "d:")):
        med = np.array([p[key]["median_us"] for p in pts])
        if key == "tick":
            lo = med - np.array([p[key]["p10_us"] for p in pts])
            hi = np.array([p[key]["p90_us"] for p in pts]) - med
            a1.errorbar(x, med, yerr=[lo, hi], fmt=style, capsize=3, label=label + " median, p10–p90")
        else:
            a1.plot(x, med, style, label=label, alpha=0.8)
    f = report["cells_fit"]["tick"]
    xx = np.linspace(0, x.max(), 50)
    a1.plot(xx, f["intercept_us"] + f["slope_us_per_cell"] * xx, "k-", lw=0.8,
            label=f"fit {f['intercept_us']:.0f} + {f['slope_us_per_cell']:.3f}·cells µs")
    a1.set_xlabel("skin cells (UR5, one proximity ring)")
    a1.set_ylabel("µs per tick")
    a1.set_title("tick vs cells")
    a1.grid(alpha=0.3)
    a1.legend(fontsize=7)
    robots = report["robots"]
    d = np.array([r["dof"] for r in robots])
    for key, style, label in (("tick", "o-", "tick"), ("pack", "s--", "pack"), ("evaluate", "^--", "evaluate rows"),
                              ("solve", "v--", "solve (hierarchy)"), ("qp_backend", "x:", "QP backend calls"),
                              ("raw_qp", "d:", "raw QP (daqp.solve)")):
        med = np.array([r[key]["median_us"] for r in robots])
        if key == "tick":
            lo = med - np.array([r[key]["p10_us"] for r in robots])
            hi = np.array([r[key]["p90_us"] for r in robots]) - med
            a2.errorbar(d, med, yerr=[lo, hi], fmt=style, capsize=3, label="tick median, p10–p90")
        else:
            a2.plot(d, med, style, label=label)
    for i, r in enumerate(robots):
        a2.annotate(f"{r['robot']} ({r['mode']}, {r['variables']} vars)", (r["dof"], r["tick"]["median_us"]),
                    textcoords="offset points", xytext=(6, 12 if i % 2 else -14), fontsize=7)
    a2.set_xlabel("degrees of freedom (nv)")
    a2.set_ylabel("µs per tick")
    a2.set_title("tick vs dof (arms: 8-cell ring; Talos: torque mode)")
    a2.grid(alpha=0.3)
    a2.legend(fontsize=7)
    fig.suptitle(f"lexstack Controller.step, {report['ticks_per_point']} ticks per point — "
                 f"{report['machine']['cpu_model']}, {report['machine']['cores']} cores", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--json", action="store_true")
    p.add_argument("--ticks", type=int, default=1000, help="ticks per point (at least 1000)")
    p.add_argument("--batch", type=int, default=100, help="ticks per batch (the points take turns)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--warmup", type=int, default=20, help="untimed ticks per point first")
    p.add_argument("--codegen", action="store_true", help="use lexstack's generated C for the rows")
    p.add_argument("--along", choices=("normal", "rays"), default=None,
                   help="the ring's damper rows: along each cell's normal, or each of its rays (default: as "
                        "specs/ur5_skin.stack declares, rays)")
    p.add_argument("--plot", metavar="OUT.png", help="draw tick vs cells and tick vs dof (matplotlib)")
    args = p.parse_args(argv)
    from lexstack.runtime.threads import limit_blas_threads
    limit_blas_threads(1)       # as the CLI does: a tick's matrices are small (docs/api.md, Threads)
    if args.ticks < 1000:
        p.error("--ticks must be at least 1000")

    n = args.ticks + args.warmup
    cell_points = [velocity_point(f"ur5_skin_{c}", ur5_spec(c, args.along), n, args.seed + i, args.codegen)
                   for i, c in enumerate(CELLS)]
    panda = velocity_point("panda_skin_8", PANDA_SPEC, n, args.seed + 100, args.codegen)
    talos = talos_point(n, args.seed + 200, args.codegen)
    points = cell_points + [panda, talos]
    for pt in points:                                # warm-up, then drop what it recorded
        pt.run(range(args.warmup))
        pt.samples = {k: [] for k in SAMPLES}
        pt.statuses, pt.qp_solves = {}, []
    starts = list(range(args.warmup, n, args.batch))
    for b, s in enumerate(starts):
        ks = range(s, min(n, s + args.batch))
        shift = b % len(points)
        for pt in points[shift:] + points[:shift]:
            pt.run(ks)

    cells_rep = [pt.report() for pt in cell_points]
    report = {
        "benchmark": "lexstack Controller.step vs skin cells (UR5) and vs dof (UR5, Panda, Talos)",
        "machine": machine_info(), "ticks_per_point": args.ticks, "batch": args.batch, "seed": args.seed,
        "codegen": args.codegen, "damper_along": args.along or "as bundled (rays)",
        "timings_note": "tick: Controller.step wall time; pack/evaluate/solve: Step.timings; qp_backend: the "
                        "hierarchy's calls of its QP backend (problem preparation + solver), raw_qp: the solver's own "
                        "calls (daqp.solve), each summed over the tick",
        "cells_points": cells_rep,
        "cells_fit": {key: fit([r["cells"] for r in cells_rep], [r[key]["median_us"] for r in cells_rep])
                      for key in ("tick", "pack", "evaluate", "solve", "qp_backend", "raw_qp")},
        "robots": [cells_rep[0], panda.report(), talos.report()],
    }
    report["slope_us_per_cell"] = report["cells_fit"]["tick"]["slope_us_per_cell"]
    report["intercept_us"] = report["cells_fit"]["tick"]["intercept_us"]
    report["dof"] = {r["robot"]: r["dof"] for r in report["robots"]}
    if args.plot:
        plot(report, args.plot)
        report["plot"] = args.plot
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for r in cells_rep + report["robots"][1:]:
            t, cpu = r["tick"], r["tick_cpu"]
            print(f"{r['name']:16s} dof {r['dof']:2d} cells {r['cells']:4d}: tick median {t['median_us']:8.1f} us "
                  f"[p10 {t['p10_us']:.1f}, p90 {t['p90_us']:.1f}, p99 {t['p99_us']:.1f}; CPU median "
                  f"{cpu['median_us']:.1f}, p99 {cpu['p99_us']:.1f}], solve {r['solve']['median_us']:.1f}, "
                  f"QP backend {r['qp_backend']['median_us']:.1f}, raw QP {r['raw_qp']['median_us']:.1f}, "
                  f"statuses {r['statuses']}")
        f = report["cells_fit"]["tick"]
        print(f"fit: tick = {f['intercept_us']} us + {f['slope_us_per_cell']} us/cell (R² {f['r2']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
