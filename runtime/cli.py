"""The ``lexstack`` command line.

    lexstack check FILE...            parse, validate and resolve specs and scenarios
    lexstack fmt FILE --to yaml       convert between the text and YAML forms
    lexstack compile SPEC -o DIR      lower a spec and print the structure of its stack
    lexstack run SPEC --scenario F    simulate a spec in a scenario
    lexstack bench SPEC               time the tick (evaluate, solve, total)
    lexstack sweep SPEC --scenario F  Monte Carlo over inertial-parameter errors
    lexstack reproduce balance        the thesis' Tables 3.3 and 3.4

Exit codes: 0 success, 1 invalid input or failed run, 2 usage error.
"""
from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from lexstack.dsl import SpecError
from lexstack.dsl.errors import LexstackError, SpecWarning
from lexstack.runtime.usage import UsageError


def _is_spec_file(path: str) -> bool:
    return path.endswith((".stack", ".stack.yaml", ".stack.yml"))


def _is_scenario_file(path: str) -> bool:
    return path.endswith((".yaml", ".yml")) and not _is_spec_file(path)


# -------------------------------------------------------------------------------------------
# check
# -------------------------------------------------------------------------------------------

def spec_summary(spec, robot) -> str:
    from lexstack.dsl import spec as S
    mode = spec.control.mode
    parts = [f"robot {robot.name} ({robot.n_actuated} dof, {'floating' if robot.floating else 'fixed'} base)",
             f"{mode} control at {1.0 / spec.control.dt:g} Hz"]
    lines = [", ".join(parts) + f", {len(spec.levels)} level(s):"]
    for i, level in enumerate(spec.levels, 1):
        tasks = []
        for t in level.tasks:
            extra = ""
            if isinstance(t, S.VelocityDamper):
                from lexstack.compiler.resolve import cell_count
                n = sum(cell_count(spec.sensor(s)) for s in t.sensors)
                extra = f" [{n} cells]"
            w = f" w={t.weight:g}" if len(level.tasks) > 1 else ""
            tasks.append(f"{t.label}{extra}{w}")
        lines.append(f"    {i}. {'hard ' if level.hard else ''}{', '.join(tasks)}")
    return "\n".join(lines)


def check_file(path: str, robots: "set[str] | tuple[str, ...]" = (), dry: bool = True) -> tuple[bool, str, list[dict]]:
    """Check one file: (valid, human-readable report, json diagnostics). ``robots``: the robot names
    of the specs checked with it (a scenario may name one of them); ``dry``: a spec is also dry-run
    (:func:`lexstack.runtime.dry_run.dry_run`)."""
    from lexstack.compiler.resolve import check_scenario_against, resolve
    from lexstack.compiler.robots import ASSETS, load_robot
    from lexstack.dsl import load_spec
    from lexstack.dsl.errors import Reporter, read_source
    from lexstack.dsl.scenario import load_scenario
    from lexstack.runtime.dry_run import dry_run
    from lexstack.runtime.loading import scenario_robot_error

    try:
        if _is_spec_file(path):
            spec = load_spec(path)
            robot = resolve(spec)
            if dry:
                dry_run(spec, robot)
            return True, f"{path}: ok — {spec_summary(spec, robot)}", []
        if _is_scenario_file(path):
            scen = load_scenario(path)
            source = read_source(path)
            rep = Reporter(source)
            robot = None
            # a bundled robot is checked here; a robot file's (its name is the file's stem) when the
            # scenario is checked against a spec that loads it; any other name is unknown
            err = scenario_robot_error(scen, source, known=robots)
            if err is not None:
                raise err
            if scen.robot is not None and scen.robot in ASSETS:
                robot = load_robot(model=scen.robot, floating=ASSETS[scen.robot].base == "floating")
            check_scenario_against(scen, None, robot, rep)
            rep.raise_if_any()
            bits = [f"{scen.duration:g} s"]
            if scen.obstacles:
                bits.append(f"{len(scen.obstacles)} obstacle(s)")
            if scen.trajectory is not None:
                bits.append(f"{len(scen.trajectory.waypoints)} waypoint(s)")
            if scen.targets:
                bits.append(f"{len(scen.targets)} target(s)")
            if scen.synthetic_distances is not None:
                bits.append("synthetic distances")
            return True, f"{path}: ok — scenario {scen.name}" + (f" for {scen.robot}" if scen.robot else "") + \
                ": " + ", ".join(bits), []
        from lexstack.dsl.errors import Diagnostic, SourceLoc
        raise SpecError([Diagnostic(SourceLoc(path, 0, 0), "unknown file type",
                                    "a spec (.stack, .stack.yaml) or a scenario (.yaml)")])
    except SpecError as err:
        return False, err.render(), [d.as_json() for d in err.diagnostics]


def check_against(spec_path: str, scenario_path: str, dry: bool = True) -> tuple[bool, str, list[dict]]:
    """Check a scenario against a spec it will run with: robot, overrides, waypoint and
    initial sizes, references, targets and sensors; ``dry``: and dry-run them together."""
    from lexstack.runtime.dry_run import dry_run
    from lexstack.runtime.loading import check_together
    try:
        spec, scenario, robot = check_together(spec_path, scenario_path)
        if dry:
            dry_run(spec, robot, scenario)
        return True, f"{scenario_path}: ok with {spec_path}", []
    except SpecError as err:
        return False, err.render(), [d.as_json() for d in err.diagnostics]


def _pairs(files: list[str], valid: set[str], spec_robots: dict[str, str]) -> list[tuple[str, str]]:
    """(spec, scenario) pairs to check together: each valid scenario with every valid spec given for
    its robot (every spec when it names no robot); a scenario for which no spec given is for its robot
    is checked with every spec given, so that `check SPEC SCENARIO` reports a scenario written for
    another robot (or a misspelled one) as ``run`` would refuse it. ``spec_robots``: see
    :func:`_spec_robots`."""
    from lexstack.dsl.scenario import load_scenario
    specs = {p: name for p, name in spec_robots.items() if p in valid}
    out = []
    for p in files:
        if _is_scenario_file(p) and p in valid:
            robot = load_scenario(p).robot
            mine = [s for s, name in specs.items() if robot is None or robot == name]
            out += [(s, p) for s in (mine or specs)]
    return out


def _specs_with_their_scenario(files: list[str], spec_robots: dict[str, str]) -> set[str]:
    """The specs among ``files`` that a readable scenario among them is written for (its robot, or
    none named): their dry run is the one with the scenario."""
    from lexstack.dsl.scenario import load_scenario
    out = set()
    for p in files:
        if not _is_scenario_file(p):
            continue
        try:
            robot = load_scenario(p).robot
        except SpecError:
            continue
        out |= {s for s, name in spec_robots.items() if robot is None or robot == name}
    return out


def _spec_robots(files: list[str]) -> dict[str, str]:
    """Per spec among ``files`` that can be read, its robot name (model, or robot file stem)."""
    from lexstack.dsl import load_spec
    from lexstack.runtime.loading import spec_robot_name
    out = {}
    for p in files:
        if _is_spec_file(p):
            try:
                out[p] = spec_robot_name(load_spec(p))
            except (SpecError, AttributeError):
                pass
    return out


def cmd_check(args) -> int:
    from lexstack.runtime.loading import find_file
    # a bundled spec or scenario by its name, as run and lexstack.load take it
    scenarios = [str(find_file(p)) for p in args.scenarios]
    not_scenarios = [p for p in scenarios if not _is_scenario_file(p)]
    if not_scenarios:
        raise UsageError(f"--scenario {not_scenarios[0]}: not a scenario file (a scenario's name ends in .yaml, "
                         f"a spec's in .stack or .stack.yaml: name a spec as a FILE)")
    args.files = [str(find_file(p)) for p in args.files] + scenarios
    if not args.files:
        raise UsageError("name at least one FILE (a spec or a scenario) or --scenario FILE")
    ok_all = True
    results = []
    valid = set()
    spec_robots = _spec_robots(args.files) if any(_is_scenario_file(p) for p in args.files) else {}
    robots = set(spec_robots.values())
    # a spec checked with a scenario is dry-run with it (below); alone only when no scenario is given for it
    paired = _specs_with_their_scenario(args.files, spec_robots) if args.dry_run else set()
    for path in args.files:
        ok, text, diags = check_file(path, robots, args.dry_run and path not in paired)
        ok_all &= ok
        if ok:
            valid.add(path)
        if args.json:
            results.append({"file": path, "valid": ok, "errors": diags})
        else:
            print(text, file=sys.stdout if ok else sys.stderr)
    for spec_path, scenario_path in _pairs(args.files, valid, spec_robots):
        ok, text, diags = check_against(spec_path, scenario_path, args.dry_run)
        ok_all &= ok
        if args.json:
            results.append({"file": scenario_path, "spec": spec_path, "valid": ok, "errors": diags})
        elif ok:
            print(text)
        else:
            print(f"{scenario_path} with {spec_path}:\n{text}", file=sys.stderr)
    if args.json:
        print(json.dumps({"valid": ok_all, "files": results,
                          "errors": [d for r in results for d in r["errors"]],
                          "warnings": args.spec_warnings.kept}, indent=2))
    return 0 if ok_all else 1


# -------------------------------------------------------------------------------------------
# fmt
# -------------------------------------------------------------------------------------------

def cmd_fmt(args) -> int:
    from lexstack.dsl import load_spec, to_text, to_yaml
    try:
        spec = load_spec(args.file)
    except SpecError as err:
        print(err.render(), file=sys.stderr)
        return 1
    out = to_yaml(spec) if args.to == "yaml" else to_text(spec)
    if args.output:
        Path(args.output).write_text(out, encoding="utf-8")
    else:
        sys.stdout.write(out)
    return 0


# -------------------------------------------------------------------------------------------

def cmd_schema(args) -> int:
    from lexstack.dsl.json_schema import json_schema
    print(json.dumps(json_schema(), indent=1))
    return 0


def build_parser(extra_commands=()) -> argparse.ArgumentParser:
    """The parser of every command; ``extra_commands``: functions that add the commands of the
    layers above the runtime (the drivers, see ``lexstack.cli``) to its subparsers."""
    p = argparse.ArgumentParser(prog="lexstack", description="Declarative prioritized robot control.")
    p.add_argument("--version", action="version", version=f"lexstack {_version()}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    c = sub.add_parser("check", help="parse, validate and resolve spec and scenario files, then do what a run does "
                                     "before and at its first tick (compile, build the simulation, one tick); each "
                                     "scenario is also checked against every spec given for its robot (when none "
                                     "is: every spec)")
    c.add_argument("files", nargs="*", metavar="FILE")
    c.add_argument("--scenario", dest="scenarios", action="append", default=[], metavar="FILE",
                   help="a scenario file, as run takes it (the same as naming it among the FILEs; repeatable)")
    c.add_argument("--no-dry-run", dest="dry_run", action="store_false",
                   help="parse, validate and resolve only: no compile, no simulation, no tick (fast; what only "
                        "those find is then found by run)")
    c.add_argument("--json", action="store_true",
                   help="machine-readable errors and warnings {file, line, column, message, hint}")
    c.set_defaults(func=cmd_check)

    f = sub.add_parser("fmt", help="convert a spec between the text and YAML forms")
    f.add_argument("file", metavar="FILE")
    f.add_argument("--to", choices=("yaml", "stack"), required=True)
    f.add_argument("-o", "--output", metavar="OUT", help="write here instead of stdout")
    f.set_defaults(func=cmd_fmt)

    sc = sub.add_parser("schema", help="print the JSON Schema of the YAML spec and scenario forms (for editors)")
    sc.add_argument("--format", choices=("json-schema",), default="json-schema")
    sc.set_defaults(func=cmd_schema)

    from lexstack.runtime import commands
    commands.register(sub)
    for register in extra_commands:
        register(sub)

    return p


#: commands that run controllers: BLAS single-threaded in them (see lexstack.runtime.threads)
COMPUTING_COMMANDS = ("run", "bench", "sweep", "reproduce", "drive")


class _SpecWarnings:
    """Shows each distinct :class:`SpecWarning` once, compiler style on stderr, or keeps it for
    ``check --json``; other warnings are shown as Python shows them."""

    def __init__(self, keep: bool):
        self.keep = keep
        self.kept: list[dict] = []
        self._seen: set = set()
        self._default = warnings.showwarning

    def show(self, message, category, filename, lineno, file=None, line=None):
        if not issubclass(category, SpecWarning):
            self._default(message, category, filename, lineno, file, line)
            return
        d = message.diagnostic
        if (d.loc, d.message) in self._seen:
            return
        self._seen.add((d.loc, d.message))
        if self.keep:
            self.kept.append(d.as_json())
        else:
            print(d.render(), file=sys.stderr)


def main(argv: list[str] | None = None, extra_commands=()) -> int:
    parser = build_parser(extra_commands)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    if args.command in COMPUTING_COMMANDS:
        from lexstack.runtime.threads import limit_blas_threads
        limit_blas_threads(1)
    sink = _SpecWarnings(keep=args.command == "check" and args.json)
    args.spec_warnings = sink
    with warnings.catch_warnings():
        warnings.simplefilter("always", SpecWarning)
        warnings.showwarning = sink.show
        return _dispatch(args)


#: commands whose --json output is one object: on failure it is an error object (see _json_error)
JSON_RESULT_COMMANDS = ("run", "bench", "compile", "robot", "drive")


def _json_error(args, message: str, code: int, diagnostics=()) -> None:
    """With --json, a command that fails still prints one JSON object on stdout."""
    if getattr(args, "json", False) and args.command in JSON_RESULT_COMMANDS:
        print(json.dumps({"ok": False, "error": {"message": message, "exit_code": code,
                                                 "diagnostics": list(diagnostics)}}, indent=2))


def _dispatch(args) -> int:
    try:
        return int(args.func(args) or 0)
    except UsageError as exc:
        print(f"lexstack {args.command}: {exc}", file=sys.stderr)
        _json_error(args, str(exc), 2)
        return 2
    except SpecError as err:
        print(err.render(), file=sys.stderr)
        _json_error(args, err.diagnostics[0].message if err.diagnostics else str(err), 1,
                    [d.as_json() for d in err.diagnostics])
        return 1
    except LexstackError as exc:
        print(f"lexstack {args.command}: error: {exc}", file=sys.stderr)
        _json_error(args, str(exc), 1)
        return 1
    except BrokenPipeError:
        # the reader went away (`lexstack compile ... | head -3`): not an error of ours
        _silence_stdout()
        return 0
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush does not fail again."""
    import os
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def _version() -> str:
    import importlib.metadata as md
    try:
        return md.version("lexstack")
    except md.PackageNotFoundError:
        return "unknown (not installed)"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
