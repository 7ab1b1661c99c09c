"""``lexstack drive SPEC --robot franka://HOST``: run a spec on a real robot."""
from __future__ import annotations

import json


def cmd_drive(args) -> int:
    from lexstack.runtime.controller import load
    from .franka import FrankaDriver, parse_robot_url
    host = parse_robot_url(args.robot)
    controller = load(args.spec, args.scenario, codegen=args.codegen, solver=args.solver)
    with controller:
        result = FrankaDriver(controller, host, realtime=args.realtime, recover=args.recover).run(args.duration)
    report = result.as_dict()
    if result.error:
        import sys
        print(f"lexstack drive: the robot ended the run: {result.error}", file=sys.stderr)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        unit = ("Nm/s" if controller.compiled.mode == "torque"
                else f"rad/s², jerk {result.max_command_jerk} rad/s³")
        print(f"{result.ticks} ticks ({result.stop_ticks} stopping) in {result.robot_time_s:.3f} s robot time, "
              f"{result.wall_s:.3f} s wall; missed cycles {result.missed_cycles}, "
              f"commands lost {result.lost_commands}; statuses {result.statuses}; "
              f"controller step p50/p99/max {result.tick_us.get('p50')}/{result.tick_us.get('p99')}/"
              f"{result.tick_us.get('max')} µs; the command's largest rate {result.max_command_rate} "
              f"{unit}; "
              f"final joint error {result.final_joint_error_rad}")
        if result.error:
            print(f"the robot ended the run: {result.error}")
            if result.recovered is not None:
                print(f"automatic error recovery: {'done' if result.recovered else 'failed'}")
    return 1 if result.error else 0


def register(sub) -> None:
    d = sub.add_parser("drive", help="run a spec on a real robot at its own clock (a Franka arm through libfranka)")
    d.add_argument("spec", metavar="SPEC")
    d.add_argument("--robot", required=True, metavar="URL", help="franka://HOST (the robot or a simulator)")
    d.add_argument("--scenario", metavar="FILE", help="overrides and references for the run")
    d.add_argument("--duration", type=float, default=5.0, metavar="S", help="robot time before the stop [s]")
    d.add_argument("--realtime", choices=("ignore", "enforce"), default="ignore",
                   help="libfranka's realtime-kernel check (enforce on a robot's control PC)")
    d.add_argument("--recover", action="store_true",
                   help="after a reflex, call libfranka's automatic error recovery (default: leave the robot stopped)")
    d.add_argument("--solver", default="daqp", choices=("daqp", "clarabel"))
    d.add_argument("--codegen", action="store_true")
    d.add_argument("--json", action="store_true")
    d.set_defaults(func=cmd_drive)
