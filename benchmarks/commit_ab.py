"""The control tick of this working tree against lexstack at an earlier commit, in one process, on the
same states, in alternating batches; and whether the two give the same decision vector x.

    python benchmarks/commit_ab.py REV [--stack balance|robust|robust_all|chance|ur5] [--passes 3] [--batch 50]
                                       [--no-codegen] [--peer] [--json]

The package as it was at ``REV`` is unpacked (``git archive``) into a temporary folder as a package of
another name, ``lexstack_before`` (every ``lexstack.`` import renamed), so both versions load side by
side; each compiles the bundled spec itself (``--codegen`` as the peer benchmarks: generated C, cached
by content). The states:

* ``balance``, ``robust``, ``robust_all``, ``chance``: every tick of a closed-loop MuJoCo run of balance-test2 with
  ``talos_<stack>.stack.yaml`` (the working tree's), read through the good state estimator's noise
  (seeded, lexstack.runtime.noise) — the states ``benchmarks/talos_vs_placo.py`` replays;
* ``ur5``: a run of ur5-test1 with ``ur5_skin.stack``, the joints read through the same noise and the
  skin as the recorded state gives it — the states ``benchmarks/ur5_vs_mink.py`` replays.

Each controller is reset before each pass and follows its own history. Timed: ``Controller.step``,
wall clock and the thread's CPU time, the first pass untimed (caches filling). Prints per side the
medians (tick, CPU; pack, evaluate, solve), the CPU p99 and max, the ratio of the CPU medians (now /
before) and the largest |x_now − x_before| over the first timed pass.
"""
from __future__ import annotations

import argparse
import importlib
import io
import json
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import machine_info, noisy_states, stats  # noqa: E402 - this folder's shared helpers

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "lexstack_before"
#: the installed package's folders: import name -> folder in the repository (pyproject's package-dir)
FOLDERS = {"": "api", "compiler": "compiler", "dsl": "dsl", "runtime": "runtime", "drivers": "drivers",
           "specs": "specs"}


def unpack_before(rev: str, folder: Path) -> None:
    """The package at ``rev`` as ``folder/lexstack_before`` (its imports of lexstack renamed)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev, *FOLDERS.values()],
                             capture_output=True, check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(folder / "src", filter="data")
    package = folder / BEFORE
    for sub, src in FOLDERS.items():
        target = package / sub if sub else package
        for path in (folder / "src" / src).rglob("*"):
            if path.is_dir():
                continue
            out = target / path.relative_to(folder / "src" / src)
            out.parent.mkdir(parents=True, exist_ok=True)
            if path.suffix == ".py":
                text = path.read_text(encoding="utf-8")
                text = re.sub(r"\bfrom lexstack\b", f"from {BEFORE}", text)
                text = re.sub(r"\bimport lexstack\b", f"import {BEFORE}", text)
                text = re.sub(r"\blexstack\.(?=[a-z_])", f"{BEFORE}.", text)
                out.write_text(text, encoding="utf-8")
            else:
                out.write_bytes(path.read_bytes())


def states_of(stack: str, codegen: bool = True, peer: bool = False):
    """([(q, v, t, sensors)] to replay (module docstring), recorded with the working tree; the UR5's
    mink peer (ur5_vs_mink.MinkPeer) on the recording's world when ``peer``, else None)."""
    from lexstack.runtime.loading import prepare
    from lexstack.runtime.loop import RunOptions, Simulation
    spec_path, scenario_path = paths(stack)
    if stack == "ur5":
        spec, scenario, robot, compiled = prepare(spec_path, scenario_path, (), codegen)
        from lexstack.runtime.sensing import SkinSensing
        sim = Simulation(compiled, robot, scenario, RunOptions(clearance=False))
        qs = sim.run().log["q"]
        sensing = SkinSensing(sim.world, {g: len(c) for g, c in compiled.cells.items()}, scenario)
        v = np.zeros(robot.nv)
        read = [q for q, _, _ in noisy_states(robot, [(q, v, 0.0) for q in qs])]
        out = []
        for k, q in enumerate(qs):
            sim.world.set_state(q)
            distances, _ = sensing.read(k * compiled.dt, k)
            out.append((read[k], v, k * compiled.dt, {g: np.array(d) for g, d in distances.items()}))
        if not peer:
            return out, None
        from ur5_vs_mink import MinkPeer
        return out, (MinkPeer(sim.world, spec, compiled), sim.world)
    if peer:
        raise SystemExit("--peer: only the UR5 stack has its peer here (mink); PlaCo is benchmarks/talos_vs_placo.py")
    from _common import record_states      # the peer benchmark's recording: the same states
    _, robot, _, seen, _ = record_states(spec_path, scenario_path, codegen)
    return [(q, v, t, None) for q, v, t in noisy_states(robot, seen)], None


def paths(stack: str) -> tuple[str, str]:
    if stack == "ur5":
        return str(ROOT / "specs" / "ur5_skin.stack"), str(ROOT / "specs" / "scenarios" / "ur5-test1.yaml")
    return (str(ROOT / "specs" / f"talos_{stack}.stack.yaml"),
            str(ROOT / "specs" / "scenarios" / "balance-test2.yaml"))


def controller(package: str, stack: str, codegen: bool = True):
    importlib.import_module(f"{package}.runtime.threads").limit_blas_threads(1)
    loading = importlib.import_module(f"{package}.runtime.loading")
    ctl = importlib.import_module(f"{package}.runtime.controller")
    _, scenario, robot, compiled = loading.prepare(*paths(stack), (), codegen)
    return ctl.Controller(compiled, robot, scenario=scenario), ctl.RobotState


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("rev", help="the earlier commit")
    p.add_argument("--stack", choices=("balance", "robust", "robust_all", "chance", "ur5"), default="balance")
    p.add_argument("--passes", type=int, default=3, help="timed passes over the states")
    p.add_argument("--batch", type=int, default=50)
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-codegen", dest="codegen", action="store_false",
                   help="evaluate the rows in CasADi's virtual machine (default: the generated C, as the "
                        "peer benchmarks)")
    p.add_argument("--peer", action="store_true",
                   help="UR5: mink's tick on the same state before each of lexstack's, untimed, as in "
                        "benchmarks/ur5_vs_mink.py (its caches and allocations between lexstack's ticks)")
    args = p.parse_args(argv)
    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.rev], capture_output=True,
                         text=True, check=True).stdout.strip()
    with tempfile.TemporaryDirectory(prefix="lexstack-ab-") as tmp:
        unpack_before(rev, Path(tmp))
        sys.path.insert(0, tmp)
        items, peer = states_of(args.stack, args.codegen, args.peer)
        sides = {"before": controller(BEFORE, args.stack, args.codegen),
                 "now": controller("lexstack", args.stack, args.codegen)}
        wall = {k: [] for k in sides}
        cpu = {k: [] for k in sides}
        parts = {k: [] for k in sides}
        xs = {k: [] for k in sides}
        for rep in range(args.passes + 1):
            for c, state in sides.values():
                c.reset(state(items[0][0], items[0][1]))
            for b, start in enumerate(range(0, len(items), args.batch)):
                order = list(sides) if (b + rep) % 2 == 0 else list(sides)[::-1]
                for who in order:
                    c, state = sides[who]
                    for q, v, t, sensors in items[start:start + args.batch]:
                        if peer is not None:
                            peer[1].set_state(q)
                            peer[0].step(q, c.references.joint_refs(t)["trajectory"][0], c.dt)
                        c0, t0 = time.thread_time(), time.perf_counter()
                        step = c.step(state(q, v), sensors, time_s=t)
                        t1, c1 = time.perf_counter(), time.thread_time()
                        if rep:
                            wall[who].append(t1 - t0)
                            cpu[who].append(c1 - c0)
                            parts[who].append((step.timings.pack, step.timings.evaluate, step.timings.solve))
                        if rep == 1:
                            xs[who].append(np.array(step.x))
    report = {"benchmark": "commit_ab", "stack": args.stack, "before_commit": rev, "states": len(items),
              "passes": args.passes, "batch": args.batch, "codegen": args.codegen, "peer_between_ticks": args.peer,
              "machine": machine_info()}
    for who in sides:
        med = np.median(np.asarray(parts[who]), axis=0) * 1e6
        report[who] = {"tick": stats(wall[who]), "cpu": stats(cpu[who]),
                       "step_timings_median_us": {"pack": round(float(med[0]), 2), "evaluate": round(float(med[1]), 2),
                                                  "solve": round(float(med[2]), 2)}}
    report["cpu_median_ratio_now_over_before"] = round(report["now"]["cpu"]["median_us"]
                                                       / report["before"]["cpu"]["median_us"], 3)
    report["max_abs_x_difference"] = float(max(np.abs(a - b).max() for a, b in zip(xs["now"], xs["before"])))
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for who in sides:
            r = report[who]
            print(f"{who:6s}: tick median {r['tick']['median_us']} us, CPU median {r['cpu']['median_us']} us, "
                  f"CPU p99 {r['cpu']['p99_us']} us, max {r['cpu']['max_us']} us; {r['step_timings_median_us']}")
        print(f"CPU median now / before ({rev}): {report['cpu_median_ratio_now_over_before']}; "
              f"largest |x difference| {report['max_abs_x_difference']:.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
