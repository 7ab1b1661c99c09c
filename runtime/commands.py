"""Runtime subcommands of the CLI: compile, run, bench (sweep and reproduce live in sweep.py)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from lexstack.dsl import SpecError

#: scenario used by `lexstack bench` when none is given, by robot model
DEFAULT_BENCH_SCENARIO = {"ur5": "ur5-test1.yaml", "talos": "balance-test2.yaml"}


def bundled_specs_dir() -> Path:
    return Path(__file__).resolve().parents[1] / "specs"


def prepare(spec_path: str, scenario_path: str | None, disable=(), codegen: bool = False, spec_override=None):
    """Load, check (spec against scenario and robot) and compile; returns (spec, scenario, robot, compiled)."""
    from lexstack.compiler.resolve import check_scenario_against, resolve
    from lexstack.compiler.stack import compile_spec
    from lexstack.dsl import load_spec
    from lexstack.dsl.errors import Reporter, read_source
    from lexstack.dsl.scenario import apply_overrides, load_scenario

    spec = spec_override if spec_override is not None else load_spec(spec_path)
    scenario = None
    if scenario_path is not None:
        scenario = load_scenario(scenario_path)
        source = read_source(scenario_path)
        spec_robot = spec.robot.model or Path(spec.robot.urdf or spec.robot.mjcf or "").stem
        if scenario.robot is not None and scenario.robot != spec_robot:
            raise Reporter(source).fail(scenario.loc_of("robot"), f"scenario is written for robot "
                                                                  f"'{scenario.robot}', the spec uses '{spec_robot}'")
        spec = apply_overrides(spec, scenario, source)
    robot = resolve(spec)
    if scenario is not None:
        rep = Reporter(read_source(scenario_path))
        check_scenario_against(scenario, spec, robot, rep)
        rep.raise_if_any()
    compiled = compile_spec(spec, robot, disable=tuple(disable))
    if codegen:
        from lexstack.compiler.codegen import codegen_stack
        codegen_stack(compiled)
    return spec, scenario, robot, compiled


# -------------------------------------------------------------------------------------------
def cmd_compile(args) -> int:
    _, _, _, compiled = prepare(args.spec, None, args.disable, args.codegen)
    out = compiled.save(args.output)
    if args.json:
        print(json.dumps({**compiled.summary_json(), "output": str(out),
                          "codegen_library": compiled.codegen_library}, indent=2))
    else:
        print(compiled.structure())
        if compiled.codegen_library:
            print(f"C library: {compiled.codegen_library}")
        print(f"saved to {out}/")
    return 0


# -------------------------------------------------------------------------------------------
def _progress_bar(total: int, enabled: bool, desc: str):
    if not enabled:
        return None, None
    from tqdm import tqdm
    bar = tqdm(total=total, desc=desc, unit="tick", file=sys.stderr, leave=False, mininterval=0.25)
    state = {"n": 0}

    def update(k, n):
        bar.update(k - state["n"])
        state["n"] = k
    return bar, update


def cmd_run(args) -> int:
    from lexstack.runtime.loop import RunOptions, Simulation, sample_model_errors
    from lexstack.runtime.report import format_summary, plot_run, save_log

    spec, scenario, robot, compiled = prepare(args.spec, args.scenario, args.disable, args.codegen)
    options = RunOptions(backend=args.solver)
    if scenario is not None and scenario.model_errors is not None:
        me = scenario.model_errors
        options.mass_errors, options.com_errors = sample_model_errors(robot, me.mass, me.com, me.seed)
    sim = Simulation(compiled, robot, scenario, options)
    if args.viewer:
        return _run_with_viewer(sim, args)
    duration = args.duration if args.duration is not None else (scenario.duration if scenario else 5.0)
    bar, update = _progress_bar(int(round(duration / compiled.dt)), not args.no_progress, Path(args.spec).name)
    try:
        result = sim.run(duration, progress=update)
    finally:
        if bar is not None:
            bar.close()
    summary = result.summary
    summary["spec"] = args.spec
    summary["scenario"] = args.scenario
    summary["disabled"] = list(args.disable)
    if args.log:
        save_log(args.log, result.log, robot.joints, summary)
    if args.plot:
        d_min = next((t.d_min for _, t in spec.tasks() if t.KIND == "velocity_damper"), None)
        ranges = {g: cells[0].range for g, cells in compiled.cells.items() if cells}
        cell = 0 if scenario is not None and scenario.synthetic_distances is not None else None
        title = f"{Path(args.spec).name} in {scenario.name if scenario else 'no scenario'}" + \
            (f" without {', '.join(args.disable)}" if args.disable else "")
        if compiled.mode == "velocity":
            plot_run(args.plot, result.log, robot.joints, summary, title, ranges, d_min, cell)
        else:
            from lexstack.runtime.balance import plot_balance
            plot_balance(args.plot, result.log, summary, title)
    if args.json:
        print(json.dumps(_jsonable(summary), indent=2))
    else:
        print(f"{args.spec} in {scenario.name if scenario else '(no scenario)'}:")
        print(format_summary(summary))
    return 0


def _run_with_viewer(sim, args) -> int:
    import os
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY") and sys.platform.startswith("linux"):
        from lexstack.runtime.cli import UsageError
        raise UsageError("--viewer needs a display (DISPLAY is not set)")
    import mujoco.viewer
    w = sim.world
    # robot geoms are transparent so that the skin does not see the robot (docs/runtime.md);
    # the viewer shows the obstacles, the skin sites and the joint frames
    with mujoco.viewer.launch_passive(w.model, w.data) as viewer:
        result = sim.run(args.duration, progress=lambda k, n: viewer.sync())
    print(json.dumps(_jsonable(result.summary), indent=2))
    return 0


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


# -------------------------------------------------------------------------------------------
def cmd_bench(args) -> int:
    from lexstack.runtime.bench import bench_stack
    report = bench_stack(args.spec, args.scenario, ticks=args.ticks, backend=args.solver, codegen=args.codegen,
                         repeats=args.repeats)
    if args.json:
        print(json.dumps(_jsonable(report), indent=2))
    else:
        for k, v in report.items():
            print(f"  {k:28s} {v}")
    return 0


def register(sub) -> None:
    c = sub.add_parser("compile", help="lower a spec to a compiled stack and print its structure")
    c.add_argument("spec", metavar="SPEC")
    c.add_argument("-o", "--output", required=True, metavar="DIR")
    c.add_argument("--codegen", action="store_true", help="generate C, build it and load it back (cached)")
    c.add_argument("--disable", action="append", default=[], metavar="TASK", help="leave a task out (repeatable)")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_compile)

    r = sub.add_parser("run", help="simulate a spec in a scenario")
    r.add_argument("spec", metavar="SPEC")
    r.add_argument("--scenario", metavar="FILE")
    r.add_argument("--disable", action="append", default=[], metavar="TASK", help="leave a task out (repeatable)")
    r.add_argument("--solver", default="daqp", choices=("daqp", "clarabel"))
    r.add_argument("--codegen", action="store_true")
    r.add_argument("--duration", type=float, metavar="S")
    r.add_argument("--log", metavar="OUT.npz|OUT.csv")
    r.add_argument("--plot", metavar="OUT.png")
    r.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    r.add_argument("--viewer", action="store_true", help="show the simulation (needs a display)")
    r.add_argument("--no-progress", action="store_true")
    r.set_defaults(func=cmd_run)

    b = sub.add_parser("bench", help="time the control tick: evaluate, solve, total (median, p99)")
    b.add_argument("spec", metavar="SPEC")
    b.add_argument("--scenario", metavar="FILE", help="default: the bundled test scenario for the robot")
    b.add_argument("--ticks", type=int, default=None)
    b.add_argument("--repeats", type=int, default=1)
    b.add_argument("--solver", default="daqp", choices=("daqp", "clarabel"))
    b.add_argument("--codegen", action="store_true")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_bench)

    from lexstack.runtime import sweep
    sweep.register(sub)
