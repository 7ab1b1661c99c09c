"""Runtime subcommands of the CLI: compile, run, bench (sweep and reproduce live in sweep.py).

Only argument handling and printing live here; loading is :mod:`lexstack.runtime.loading`,
ticking is :class:`lexstack.runtime.controller.Controller`."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from .loading import find_file, prepare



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


#: without --log, --plot or a video, ``lexstack run`` keeps only this many ticks of the per-tick log
RING_TICKS = 6000


def cmd_run(args) -> int:
    from lexstack.runtime import video as V
    V.check_mujoco_gl()                 # with a MUJOCO_GL that cannot load, MuJoCo cannot even be imported
    from lexstack.runtime.loop import RunOptions

    video = None
    if args.video:
        if args.viewer:
            from lexstack.runtime.usage import UsageError
            raise UsageError("--video and --viewer cannot be combined: record the run, or watch it")
        video = V.check_request(args.video, args.video_size, args.video_fps)     # before any work is done
    spec, scenario, robot, compiled = prepare(args.spec, args.scenario, args.disable, args.codegen)
    from lexstack.runtime.noise import STATE_NOISE
    options = RunOptions(backend=args.solver, plan_clock=args.plan_clock, plan_worker=args.plan_worker,
                         realtime=args.realtime, state_noise=STATE_NOISE[args.state_noise])
    stream = None
    if (args.log or args.plot) and not (args.video or args.viewer):
        # the log is written (or drawn) at the end: the ring's ticks go to files beside it as the run goes
        import tempfile
        where = Path(args.log or args.plot).resolve().parent
        where.mkdir(parents=True, exist_ok=True)
        stream = tempfile.mkdtemp(prefix=".lexstack-log-", dir=where)
        options.log_ticks, options.log_stream = RING_TICKS, stream
    elif not (args.video or args.viewer) and compiled.mode == "velocity":
        # nothing reads the per-tick log: keep a bounded ring (a balance run's task time reads its whole
        # hand trace, and balance runs are seconds long)
        options.log_ticks = RING_TICKS
    try:
        return _run(args, spec, scenario, robot, compiled, options, video)
    finally:
        if stream is not None:
            import shutil
            shutil.rmtree(stream, ignore_errors=True)


def _run(args, spec, scenario, robot, compiled, options, video) -> int:
    from lexstack.runtime import video as V
    from lexstack.runtime.loading import scenario_model_errors
    from lexstack.runtime.loop import Simulation
    from lexstack.runtime.report import format_summary, plot_run, save_log
    options.mass_errors, options.com_errors = scenario_model_errors(robot, scenario)
    sim = Simulation(compiled, robot, scenario, options)
    if args.viewer:
        return _run_with_viewer(sim, args)
    duration = args.duration if args.duration is not None else (scenario.duration if scenario else 5.0)
    if scenario is not None and duration > scenario.duration and any(getattr(ob, "path", ()) for ob in
                                                                     scenario.obstacles):
        print(f"warning: --duration {duration:g} s is longer than scenario '{scenario.name}' ({scenario.duration:g} "
              f"s): its moving obstacles' paths end there and they stand still after it (crossings are drawn over "
              f"the scenario's own duration: give the scenario a longer one)", file=sys.stderr)
    recorder = V.VideoRecorder(sim, *video) if video else None      # opens the OpenGL context: fails early
    bar, update = _progress_bar(int(round(duration / compiled.dt)), not args.no_progress, Path(args.spec).name)
    progress = update
    if recorder is not None:
        def progress(k, n):
            recorder.on_tick(k, n)
            if update is not None:
                update(k, n)
    try:
        result = sim.run(duration, progress=progress)
    finally:
        if bar is not None:
            bar.close()
        if recorder is not None:
            recorder.close()
    if recorder is not None:
        print(f"video: {recorder.path} ({recorder.frames} frames, {recorder.width}x{recorder.height} px, "
              f"{recorder.fps:g} fps, MUJOCO_GL={recorder.backend})", file=sys.stderr)
    summary = result.summary
    summary["spec"] = str(find_file(args.spec))
    summary["scenario"] = str(find_file(args.scenario)) if args.scenario else None
    summary["disabled"] = list(args.disable)
    if args.log:
        save_log(args.log, result.log, robot.joints, summary)
    if args.plot:
        d_min = next((t.d_min for _, t in spec.tasks() if hasattr(t, "d_min")), None)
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
        from lexstack.runtime.usage import UsageError
        raise UsageError("--viewer needs a display (DISPLAY is not set)")
    import mujoco.viewer
    w = sim.world
    # robot geoms are transparent so that the skin does not see the robot (docs/runtime.md);
    # the viewer shows the obstacles, the skin sites and the joint frames
    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or ""
    if not _window_system_available():
        from lexstack.runtime.usage import UsageError
        raise UsageError(f"--viewer cannot open a window on display {display!r}: no window system answers there; "
                         "check that an X server runs on it, or run without --viewer")
    try:
        viewer = mujoco.viewer.launch_passive(w.model, w.data)
    except Exception as exc:        # GLFW / OpenGL errors come as several types, none of ours
        from lexstack.runtime.usage import UsageError
        raise UsageError(f"--viewer cannot open a window on DISPLAY={os.environ.get('DISPLAY', '')!r} ({exc}); "
                         "check that an X server runs there, or run without --viewer") from None
    with viewer:
        result = sim.run(args.duration, progress=lambda k, n: viewer.sync())
    print(json.dumps(_jsonable(result.summary), indent=2))
    return 0


def _window_system_available() -> bool:
    """Whether GLFW (which MuJoCo's viewer uses) can reach a window system."""
    import warnings
    try:
        import glfw
    except ImportError:
        return False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ok = bool(glfw.init())
    if ok:
        glfw.terminate()
    return ok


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
    from lexstack.runtime.noise import STATE_NOISE
    report = bench_stack(args.spec, args.scenario, ticks=args.ticks, backend=args.solver, codegen=args.codegen,
                         repeats=args.repeats, state_noise=STATE_NOISE[args.state_noise])
    if args.json:
        print(json.dumps(_jsonable(report), indent=2))
    else:
        for k, v in report.items():
            print(f"  {k:28s} {v}")
    return 0


def cmd_robot(args) -> int:
    from lexstack.compiler.robots import ASSETS, load_robot
    from lexstack.runtime.usage import UsageError
    floating = args.base == "floating"
    if args.robot in ASSETS:
        robot = load_robot(model=args.robot, floating=floating if args.base else ASSETS[args.robot].base == "floating")
    elif Path(args.robot).is_file():
        from lexstack.compiler.robots import is_mjcf
        if is_mjcf(args.robot):
            robot = load_robot(mjcf=args.robot, srdf=args.srdf, floating=floating)
        else:
            robot = load_robot(urdf=args.robot, srdf=args.srdf, floating=floating)
    else:
        raise UsageError(f"'{args.robot}' is neither a bundled robot ({', '.join(ASSETS)}) nor a URDF or MJCF file")
    info = robot.describe()
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{info['name']}: {info['base']} base, {len(info['joints'])} actuated joints (nq {info['nq']}, "
          f"nv {info['nv']}), {info['total_mass']:.2f} kg — {info['file']}")
    print("joints (command order; waypoints list one value per joint in this order):")
    for j in info["joints"]:
        lim = "no limits" if j["lower"] is None else f"[{j['lower']:.4g}, {j['upper']:.4g}]"
        print(f"  {j['index']:2d} {j['name']:32s} {j['type']:10s} {lim:22s} |v| ≤ {j['velocity']:.3g}, "
              f"|τ| ≤ {j['effort']:.3g}, moves {j['moved_mass']:.3g} kg")
    print("links (collision geometry):")
    for link in info["links"]:
        print(f"  {link['name']:32s} on {link['joint']:28s} {', '.join(link['collision']) or '-'}")
    others = sorted(set(info["frames"]) - {link["name"] for link in info["links"]})
    print(f"other frames ({len(others)}): {', '.join(others)}")
    for name, q in info["states"].items():
        print(f"state {name}: [{', '.join(f'{x:.4g}' for x in q)}]")
    return 0


def _state_noise_option(parser, default: str) -> None:
    """``--state-noise NAME``: the noise on the state the controller reads (never on the physics)."""
    from lexstack.runtime.noise import ESTIMATOR, STATE_NOISE
    parser.add_argument("--state-noise", choices=tuple(STATE_NOISE), default=default,
                        help=f"noise on the state the controller reads, the physics unchanged: 'estimator' is a "
                             f"good state estimator's ({ESTIMATOR.describe()}), 'none' the exact state "
                             f"(default: {default})")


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
    r.add_argument("--video", metavar="OUT.mp4|OUT.gif",
                   help="render the run offscreen to a video (MUJOCO_GL=egl or osmesa; unset: tries both)")
    r.add_argument("--video-size", default="480x360", metavar="WxH", help="video frame size in pixels")
    r.add_argument("--video-fps", type=float, default=25.0, metavar="FPS",
                   help="video frames per second of simulated time (a whole number of ticks per frame)")
    r.add_argument("--plan-clock", default="modelled", choices=("modelled", "measured"),
                   help="when a planning query's answer reaches the simulated robot: after its state checks at "
                        "10,000 a second (modelled: runs repeat), or after the wall time it took (measured)")
    r.add_argument("--plan-worker", default="process", choices=("process", "thread"),
                   help="where planning queries run beside the loop")
    _state_noise_option(r, default="none")
    r.add_argument("--realtime", action="store_true",
                   help="pace the simulation to the wall clock, the planner really beside it; reports the ticks "
                        "that missed their period")
    r.add_argument("--no-progress", action="store_true")
    r.set_defaults(func=cmd_run)

    b = sub.add_parser("bench", help="time the control tick: evaluate, solve, total (median, p99)")
    b.add_argument("spec", metavar="SPEC", nargs="?", default="ur5_skin.stack",
                   help="default: the bundled ur5_skin.stack")
    b.add_argument("--scenario", metavar="FILE", help="default: the bundled test scenario for the robot")
    b.add_argument("--ticks", type=int, default=None)
    b.add_argument("--repeats", type=int, default=1)
    b.add_argument("--solver", default="daqp", choices=("daqp", "clarabel"))
    b.add_argument("--codegen", action="store_true")
    _state_noise_option(b, default="estimator")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_bench)

    rb = sub.add_parser("robot", help="describe a robot: joints in order with limits, links, frames, states")
    rb.add_argument("robot", metavar="NAME|URDF", help="a bundled robot name or a URDF file")
    rb.add_argument("--srdf", metavar="FILE", help="SRDF with named states (URDF files only)")
    rb.add_argument("--base", choices=("fixed", "floating"), default=None, help="default: the robot's usual base")
    rb.add_argument("--json", action="store_true")
    rb.set_defaults(func=cmd_robot)

    from lexstack.runtime import sweep
    sweep.register(sub)
