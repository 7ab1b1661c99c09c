"""Walk every robot of the installed example-robot-data package through lexstack's CLI.

    python benchmarks/robot_walk.py [--only NAME[,NAME]] [--json OUT.json] [--timeout 300]

For every URDF in the package's ``robots/`` folder (found from the package's installed files, as
``lexstack.compiler.robots.robots_dir`` does) that has collision geometry, the script writes a
small generic velocity-mode spec to ``/tmp/robot_walk/<name>.stack`` and runs, one subprocess at a
time, each with a timeout:

    lexstack robot URDF [--srdf SRDF] --base BASE --json       (describe: the skin is chosen from it)
    lexstack check SPEC
    lexstack compile SPEC -o /tmp/robot_walk/build/<name>
    lexstack run SPEC --duration 0 --no-progress --json
    lexstack run SPEC --duration 0.1 --no-progress --json

and records each exit code, whether its output holds a Python traceback and the first meaningful
line of its error. It prints a markdown table with one row per URDF (each cell ``ok``,
``refused: <message>``, ``TRACEBACK: <exception line>`` or ``timeout``), then the URDFs it
skipped and why; ``--json`` also writes every command, its output's tail and the run summaries.

Choices the generic spec makes:

* name: the URDF's stem, prefixed with its folder (``anymal_b_simple-anymal``) when two folders
  hold the same stem; ``--only`` matches that name, the stem or the folder (``talos``, ``ur``).
* SRDF: ``<folder>/srdf/<stem>.srdf``, else the SRDF of that folder whose stem is the longest
  prefix of the URDF's (``ur5_robot`` -> ``ur5``, ``solo12`` -> ``solo``), else the folder's
  only SRDF (``baxter`` -> ``baxter_manipulation``), else none.
* base: floating for the folders of :data:`FLOATING` (legged robots, humanoids, and free
  flyers: robots whose root link is not bolted to the world), except the files of
  :data:`FIXED_FILES`; fixed otherwise (arms, hands, wheeled bases, the Alex upper body).
* skin, read from ``lexstack robot --json``, with a velocity damper: among the links an actuated
  joint moves (in joint order), else among the other links, that have collision geometry, a
  ``link_cover`` of 16 cells over the first one with a collision mesh, else (only primitives:
  boxes, cylinders, spheres) an 8-cell ``proximity_ring`` of radius 5 cm on the first one; no
  skin and no damper when ``lexstack robot`` lists no collision geometry at all.
  When ``lexstack robot`` fails, no spec is written and the other steps are not run.
* ``velocity_limits(scale 50 %)`` only when every actuated joint has a velocity limit in the file.
* posture: towards the SRDF's first named state when it has one, else towards the initial posture.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from _common import machine_info, version

import lexstack
from lexstack.compiler.robots import robots_dir

#: where the specs, compiled stacks and MuJoCo's log go
SCRATCH = Path("/tmp/robot_walk")

#: folders (without ``_description`` / ``_data``) whose robots get a floating base
FLOATING = {
    # quadrupeds
    "a1": "Unitree A1", "anymal_b_simple": "ANYmal B", "anymal_c_simple": "ANYmal C", "b1": "Unitree B1",
    "go1": "Unitree Go1", "go2": "Unitree Go2", "hyq": "IIT HyQ", "laikago": "Unitree Laikago",
    "quadruped": "a generic quadruped", "solo": "ODRI Solo", "centauro": "IIT Centauro (legs with wheels)",
    # bipeds and humanoids
    "alexander": "Alexander, lower body", "bolt": "ODRI Bolt", "cassie": "Agility Cassie", "g1": "Unitree G1",
    "human": "a human model", "icub": "iCub", "romeo": "Aldebaran Romeo", "simple_humanoid": "a simple humanoid",
    "talos": "PAL Talos",
    # free flyers: aerial robots, their base moves freely too
    "borinot": "Borinot flying arm", "hector": "Hector quadrotor", "hextilt": "hextilt flying arm",
    "iris": "3DR Iris quadrotor",
}

#: URDF stems in a FLOATING folder that are mounted on a fixed base
FIXED_FILES = {"talos_left_arm": "Talos's left arm alone"}

#: the generic skin: a cover for a link with a collision mesh, a ring for one with primitives only
COVER = "link_cover(links [{link}], cells 16, range 6 cm)"
RING = "proximity_ring(link {link}, cells 8, radius 5 cm, range 6 cm)"

#: entries of ``lexstack run --json``'s summary kept in the JSON results
SUMMARY_KEYS = ("ticks", "sim_time_s", "min_distance_m", "contacts", "solver_failures", "fallback_ticks",
                "relaxed_ticks", "hard_infeasible", "nonfinite_rows", "state_faults")


@dataclass
class Robot:
    """One URDF of the package and what the walk found out about it."""

    name: str
    folder: str
    urdf: Path
    srdf: Path | None
    base: str
    skin: str | None = None
    spec: Path | None = None
    steps: dict = field(default_factory=dict)


def short_folder(folder: str) -> str:
    """``talos_data`` -> ``talos``, ``ur_description`` -> ``ur``."""
    for suffix in ("_description", "_data"):
        if folder.endswith(suffix):
            return folder[: -len(suffix)]
    return folder


def collision_count(urdf: Path) -> tuple[int, int]:
    """(links, collision elements) of a URDF, read as plain XML."""
    root = ET.parse(urdf).getroot()
    links = root.findall("link")
    return len(links), sum(len(link.findall("collision")) for link in links)


def find_srdf(urdf: Path, folder: Path) -> Path | None:
    """The SRDF of ``urdf`` (see the module docstring for the rule)."""
    srdfs = sorted(folder.rglob("*.srdf"))
    stem = urdf.stem
    exact = [s for s in srdfs if s.stem == stem]
    if exact:
        return exact[0]
    prefixes = [s for s in srdfs if stem.startswith(s.stem)]
    if prefixes:
        return max(prefixes, key=lambda s: len(s.stem))
    return srdfs[0] if len(srdfs) == 1 else None


def discover(root: Path) -> tuple[list[Robot], list[tuple[str, str]]]:
    """Every URDF with collision geometry, and (file, reason) for the robots left out."""
    urdfs = sorted(root.rglob("*.urdf"))
    stems = [u.stem for u in urdfs]
    robots, skipped = [], []
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        if not any(u.is_relative_to(folder) for u in urdfs):
            others = sorted({p.suffix for p in folder.rglob("*.*") if p.suffix in (".sdf", ".xacro", ".xml")})
            skipped.append((folder.name, "no URDF" + (f" (only {', '.join(others)} files)" if others else "")))
    for urdf in urdfs:
        rel = str(urdf.relative_to(root))
        folder = urdf.relative_to(root).parts[0]
        short = short_folder(folder)
        try:
            links, collisions = collision_count(urdf)
        except ET.ParseError as e:
            skipped.append((rel, f"not valid XML: {e}"))
            continue
        if links == 0:
            skipped.append((rel, "no links (an empty <robot>)"))
            continue
        if collisions == 0:
            skipped.append((rel, f"no collision geometry ({links} links, none with a <collision>)"))
            continue
        name = urdf.stem if stems.count(urdf.stem) == 1 else f"{short}-{urdf.stem}"
        floating = short in FLOATING and urdf.stem not in FIXED_FILES
        robots.append(Robot(name, short, urdf, find_srdf(urdf, root / folder), "floating" if floating else "fixed"))
    return robots, skipped


def lexstack_command() -> list[str]:
    """The ``lexstack`` console script next to this Python, else the one on the PATH."""
    beside = Path(sys.executable).with_name("lexstack")
    if beside.exists():
        return [str(beside)]
    found = shutil.which("lexstack")
    if found is None:
        raise SystemExit("the lexstack command is not installed (pip install -e .)")
    return [found]


def first_error_line(text: str) -> str:
    """The first line that says what went wrong: one with 'error', else the first non-empty one."""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    for line in lines:
        if "error" in line.lower():
            return line
    return lines[0] if lines else "(no output)"


def exception_line(text: str) -> str:
    """The exception of the last traceback in ``text``: its first unindented line after the frames,
    with the lines that continue it (MuJoCo's errors take two)."""
    tail = text.rsplit("Traceback (most recent call last)", 1)[1].splitlines()[1:]
    start = next((i for i, line in enumerate(tail) if line.strip() and not line.startswith((" ", "\t"))), None)
    if start is None:
        return tail[-1].strip() if tail else "(empty traceback)"
    lines = []
    for line in tail[start:]:
        if not line.strip():
            break
        lines.append(line.strip())
    return " / ".join(lines)


def run_step(cmd: list[str], timeout: float) -> dict:
    """Run one command in its own process group; its outcome as a JSON-able dict."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=SCRATCH, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        return {"command": cmd, "status": "timeout", "exit_code": None, "message": f"timeout after {timeout:g} s",
                "seconds": round(time.perf_counter() - t0, 2), "stderr_tail": err.splitlines()[-15:]}
    result = {"command": cmd, "exit_code": proc.returncode, "seconds": round(time.perf_counter() - t0, 2),
              "traceback": "Traceback (most recent call last)" in out + err}
    if result["traceback"]:
        text = err if "Traceback (most recent call last)" in err else out
        result.update(status="traceback", message=exception_line(text), traceback_tail=text.splitlines()[-20:])
    elif proc.returncode != 0:
        result.update(status="refused", message=first_error_line(err or out), stderr_tail=err.splitlines()[-15:])
    else:
        result.update(status="ok", message="")
        warnings = [line.strip() for line in err.splitlines() if "warning" in line.lower()]
        if warnings:
            result["warnings"] = warnings
    result["stdout"] = out
    return result


def describe(robot: Robot, cli: list[str], timeout: float) -> dict | None:
    """``lexstack robot ... --json`` of the robot (the step's outcome goes into ``robot.steps``)."""
    srdf = ["--srdf", str(robot.srdf)] if robot.srdf is not None else []
    step = run_step([*cli, "robot", str(robot.urdf), *srdf, "--base", robot.base, "--json"], timeout)
    info = json.loads(step["stdout"]) if step["status"] == "ok" else None
    step["stdout"] = step["stdout"][-2000:]
    robot.steps["describe"] = step
    return info


def pick_skin(info: dict) -> str | None:
    """The skin sensor's definition from ``lexstack robot --json`` (see the module docstring)."""
    actuated = [j["name"] for j in info["joints"]]
    with_geometry = [link for link in info["links"] if link["collision"]]
    moved = sorted((link for link in with_geometry if link["joint"] in actuated),
                   key=lambda link: actuated.index(link["joint"]))
    others = [link for link in with_geometry if link not in moved]
    for group in (moved, others):
        meshed = [link for link in group if any("." in shape for shape in link["collision"])]
        if meshed:
            return COVER.format(link=meshed[0]["name"])
        if group:
            return RING.format(link=group[0]["name"])
    return None


def write_spec(robot: Robot, info: dict) -> Path:
    """The generic spec of the robot, in the text form."""
    robot_line = f'robot urdf "{robot.urdf}"'
    if robot.srdf is not None:
        robot_line += f', srdf "{robot.srdf}"'
    if robot.base == "floating":
        robot_line += ", base floating"
    lines = [f"# generated by benchmarks/robot_walk.py for {robot.urdf.name}", robot_line, "control velocity, dt 10 ms"]
    if robot.skin is not None:
        lines.append(f"sensor skin = {robot.skin}")
    states = list(info["states"])
    if states:
        lines.append(f"reference home = joint_posture(state {states[0]})")
    lines.append("level joint_limits(gain 0.2 /s)")
    if info["joints"] and all(j["velocity"] > 0 for j in info["joints"]):
        lines.append("level velocity_limits(scale 50 %)")
    if robot.skin is not None:
        lines.append("level velocity_damper(skin, d_min 3 cm, gain 0.5 /s)")
    lines.append(f"level posture({'home' if states else 'initial'}, gain 1 /s)")
    path = SCRATCH / f"{robot.name}.stack"
    path.write_text("\n".join(lines) + "\n")
    return path


def walk(robot: Robot, cli: list[str], timeout: float) -> None:
    """Describe the robot, write its spec, and check, compile and run it."""
    info = describe(robot, cli, timeout)
    if info is None:
        return
    robot.skin = pick_skin(info)
    robot.spec = write_spec(robot, info)
    spec = str(robot.spec)
    steps = {
        "check": [*cli, "check", spec],
        "compile": [*cli, "compile", spec, "-o", str(SCRATCH / "build" / robot.name)],
        "run": [*cli, "run", spec, "--duration", "0", "--no-progress", "--json"],
        "run_0.1s": [*cli, "run", spec, "--duration", "0.1", "--no-progress", "--json"],
    }
    for name, cmd in steps.items():
        step = run_step(cmd, timeout)
        if name.startswith("run") and step["status"] == "ok":
            try:
                summary = json.loads(step["stdout"])
            except json.JSONDecodeError:
                step["summary"] = "stdout is not the JSON summary --json promises"
            else:
                step["summary"] = {k: summary.get(k) for k in SUMMARY_KEYS}
        step["stdout"] = step["stdout"][-2000:]
        robot.steps[name] = step


def cell(step: dict | None) -> str:
    """A markdown table cell for one step's outcome (spec paths without their folder)."""
    if step is None:
        return "-"
    message = step["message"].replace(f"{SCRATCH}/", "")
    text = {"ok": "ok", "timeout": "timeout", "refused": f"refused: {message}",
            "traceback": f"TRACEBACK: {message}"}[step["status"]]
    if len(text) > 160:
        text = text[:157] + "..."
    return text.replace("|", "\\|")


COLUMNS = ("describe", "check", "compile", "run", "run_0.1s")


def table(robots: list[Robot]) -> str:
    """The markdown table of every robot's outcomes."""
    head = ["robot", "file", "base", "describe", "check", "compile", "run (0 s)", "run (0.1 s)"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in robots:
        rel = r.urdf.relative_to(robots_dir())
        rows.append(f"| {r.name} | {rel} | {r.base} | " + " | ".join(cell(r.steps.get(c)) for c in COLUMNS) + " |")
    return "\n".join(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--only", help="comma-separated robot names, URDF stems or folders (talos, ur, ...)")
    p.add_argument("--json", metavar="PATH", help="write every step's outcome to this file")
    p.add_argument("--timeout", type=float, default=300.0, help="seconds per command (default 300)")
    args = p.parse_args(argv)

    SCRATCH.mkdir(parents=True, exist_ok=True)
    root = robots_dir()
    robots, skipped = discover(root)
    if args.only:
        wanted = {w.strip() for w in args.only.split(",") if w.strip()}
        robots = [r for r in robots if wanted & {r.name, r.urdf.stem, r.folder}]
        skipped = [(f, why) for f, why in skipped if wanted & {Path(f).stem, short_folder(Path(f).parts[0])}]
        if not robots:
            raise SystemExit(f"no robot with collision geometry matches --only {args.only}")
    cli = lexstack_command()
    t0 = time.perf_counter()
    for i, robot in enumerate(robots, 1):
        print(f"[{i}/{len(robots)}] {robot.name} ({robot.base})", file=sys.stderr, flush=True)
        walk(robot, cli, args.timeout)
        print("    " + ", ".join(f"{c}: {s['status']}" for c, s in robot.steps.items()), file=sys.stderr, flush=True)

    print(table(robots))
    if skipped:
        print("\nskipped:\n")
        for f, why in skipped:
            print(f"* {f}: {why}")
    if args.json:
        report = {"lexstack_package": str(Path(lexstack.__file__).parent),
                  "example_robot_data": version("example-robot-data"), "robots_dir": str(root),
                  "timeout_s": args.timeout, "wall_s": round(time.perf_counter() - t0, 1), "machine": machine_info(),
                  "robots": [{"name": r.name, "folder": r.folder, "urdf": str(r.urdf),
                              "srdf": str(r.srdf) if r.srdf else None, "base": r.base, "skin": r.skin,
                              "spec": str(r.spec) if r.spec else None, "steps": r.steps} for r in robots],
                  "skipped": [{"file": f, "reason": why} for f, why in skipped]}
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
