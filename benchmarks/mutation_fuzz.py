"""Mutation fuzzer for the whole pipeline: ``lexstack check``, then ``lexstack run --duration 0``.

    python benchmarks/mutation_fuzz.py [--count 10000] [--seed 0] [--workers 1] [--json out.json]
                                       [--keep DIR] [--time-limit S] [--timeout S] [--subprocess]

tests/test_fuzz.py garbles the bundled files at the level of characters and lines and asks that the
readers answer with a SpecError. This script asks the same of the compiler and the runtime, so its
mutations are *semantic*: each keeps the file mostly well formed and changes what it means —

* numbers: 0, negative, 1e9, 1e-9, 1e300, nan, inf, the bounds of the parameter's range, scaled
  values; bounds swapped (``speed_min``/``speed_max``, ``start``/``end``, ``[lo, hi]``), lists reversed;
* units: another unit of the same dimension, of another dimension, a unit dropped (a bare SI number)
  or added to a bare number;
* names: a link, frame or joint swapped for another of the same robot (or another robot's, or a typo),
  a declared sensor, contact, reference or task name for another one or for ``initial``;
* structure: statements, levels, tasks and YAML blocks deleted, duplicated or swapped, lists and
  mappings emptied, task kinds and enumerated choices (``axes``, ``terms``, ``fault``, ...) changed;
* the control mode (velocity <-> torque, gains ported), the base (fixed <-> floating), the robot model
  (another bundled one, an MJCF or URDF file, the whole spec ported to another robot's names and joint
  count);
* schema-driven additions: a parameter added, dropped or given a new value of its type (values near
  its documented minimum and maximum included), sensors, contacts, uncertainties, references and tasks
  (user expressions among them) added; scenario sections added or replaced (sensor faults, pushes,
  model errors, synthetic distances, overrides, obstacles, targets, phases, ...).

Each mutant is a bundled spec paired with one of the bundled scenarios it checks with (or none), one
to three mutations applied to the spec, the scenario or both. It is checked with ``lexstack check SPEC
[SCENARIO]`` and, only when the check accepts it (exit 0), run with ``lexstack run SPEC --duration 0
[--scenario SCENARIO] [--json]``. A mutant *fails* when a step lets an exception escape the CLI or
prints a Python traceback, exits with a code other than 0, 1 or 2 (a signal included: the worker died),
or does not finish within ``--timeout`` seconds. Every mutant is a function of (seed, index) only, so a
failure is replayed with ``--only INDEX`` whatever ``--workers`` was.

The CLI runs in-process by default (``lexstack.cli.main(argv)`` with stdout and stderr captured, also
at the file-descriptor level) in worker processes the script supervises: a hang in Python is
interrupted by ``signal.alarm``, a hang in C code or a crash is caught by the supervisor, which ends the
worker (by its PID) and starts another. ``--subprocess`` runs each step as its own ``lexstack``
process instead (about ten times slower). After the run, one mutant per distinct failure class is
minimised (changed lines reverted while the class stays the same) and confirmed with the
``lexstack`` command in a subprocess. Scratch files go to /tmp/mutation_fuzz/.
"""
from __future__ import annotations

import argparse
import bisect
import contextlib
import dataclasses
import difflib
import faulthandler
import io
import json
import math
import multiprocessing as mp
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
import traceback
from collections import Counter, defaultdict
from multiprocessing.connection import wait as wait_connections
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
SCRATCH = Path("/tmp/mutation_fuzz")
TRACEBACK = "Traceback (most recent call last)"
GOOD_EXITS = (0, 1, 2)

# =============================================================================================
# the bundled files and what the mutations need to know about them
# =============================================================================================


@dataclasses.dataclass
class Vocab:
    """The names of one robot: joints (command order, with limits), links, frames, SRDF states."""

    name: str
    joints: list[str]
    limits: list[tuple[float | None, float | None]]
    links: list[str]
    frames: list[str]
    states: list[str]
    floating: bool
    robot_line: str          # how a text spec names it ("ur5", 'mjcf "robots/arm3.xml"')

    @property
    def dof(self) -> int:
        return len(self.joints)


@dataclasses.dataclass
class SpecInfo:
    """What the original spec declares (the mutations draw their names from it)."""

    robot: str
    mode: str
    sensors: list[str]
    contacts: list[str]
    uncertainties: list[str]
    references: dict[str, str]       # name -> kind
    tasks: dict[str, str]            # label -> kind
    levels: list[str]


@dataclasses.dataclass
class Doc:
    """One file of a mutant: its role, format, name in the mutant's folder, original and current text."""

    role: str                        # "spec" | "scenario"
    fmt: str                         # "stack" | "yaml"
    name: str                        # "ur5_skin.stack", "scenarios/ur5-test1.yaml"
    original: str
    text: str


def _schema():
    """Node classes by kind and by role, and each parameter key's possible Params."""
    from lexstack.dsl import scenario as SC
    from lexstack.dsl import spec as S
    from lexstack.dsl.schema import params_of
    tasks = dict(S.TASKS_BY_KIND)
    families = {
        "task": list(tasks),
        "sensor": [c.KIND for c in S.SENSOR_KINDS],
        "reference": [c.KIND for c in S.REFERENCE_KINDS],
        "contact": [c.KIND for c in S.CONTACT_KINDS],
        "uncertainty": [c.KIND for c in S.UNCERTAINTY_KINDS],
        "obstacle": [c.KIND for c in SC.OBSTACLE_KINDS],
    }
    classes = {}
    for cls in (S.Robot, S.Control, *S.SENSOR_KINDS, S.Cell, *S.CONTACT_KINDS, *S.UNCERTAINTY_KINDS,
                *S.REFERENCE_KINDS, S.Waypoint, *tasks.values(), *SC.OBSTACLE_KINDS, SC.PathPoint, SC.Initial,
                SC.TrajectorySupply, SC.TargetSupply, SC.Sample, SC.SyntheticDistances, SC.Push, SC.SensorFault,
                SC.ModelErrors, SC.Fall, SC.Floor, SC.Phase):
        classes.setdefault(cls.KIND, cls)
    list_items = {"waypoints": S.Waypoint, "default": SC.Sample, "profile": SC.Sample, "path": SC.PathPoint,
                  "sensor_faults": SC.SensorFault, "phases": SC.Phase, "cells": SC.CellProfile}
    sections = {"initial": SC.Initial, "trajectory": SC.TrajectorySupply, "synthetic_distances": SC.SyntheticDistances,
                "model_errors": SC.ModelErrors, "fall": SC.Fall, "floor": SC.Floor, "<scenario>": SC.Scenario}
    by_key: dict[str, list] = defaultdict(list)
    choices: dict[str, list[tuple[str, ...]]] = defaultdict(list)
    for cls in list(classes.values()) + [SC.CellProfile, SC.Scenario]:
        for f, p in params_of(cls):
            by_key[f.name].append(p)
            if p.kind == "choice":
                words = tuple(p.choices) + tuple(r[0] for r in p.rejected)
                for w in words:
                    choices[w].append(words)
    #: words that are syntax (keys, kinds, choices, keywords) wherever they occur: never renamed
    words = set(by_key) | set(classes) | set(choices) | set(SC.SECTIONS) | {
        "robot", "control", "sensor", "contact", "uncertainty", "reference", "level", "hard", "expr", "true",
        "false", "in", "initial", "sensors", "contacts", "uncertainties", "references", "stack", "tasks", "name"}
    return {"families": families, "classes": classes, "list_items": list_items, "sections": sections,
            "by_key": dict(by_key), "choices": dict(choices), "params_of": params_of, "S": S, "SC": SC,
            "words": words}


def load_vocab() -> dict[str, Vocab]:
    """Every bundled robot's names, and the MJCF arm of specs/robots/arm3.xml."""
    from lexstack.compiler.robots import ASSETS, load_robot
    out = {}
    todo = [(name, dict(model=name, floating=a.base == "floating"), name) for name, a in ASSETS.items()]
    todo.append(("arm3", dict(mjcf=str(SPECS / "robots" / "arm3.xml")), 'mjcf "robots/arm3.xml"'))
    for name, kw, line in todo:
        d = load_robot(**kw).describe()
        out[name] = Vocab(name, [j["name"] for j in d["joints"]], [(j["lower"], j["upper"]) for j in d["joints"]],
                          [link["name"] for link in d["links"]], list(d["frames"]), list(d["states"]),
                          bool(kw.get("floating")), line)
    return out


def spec_info(path: Path) -> SpecInfo:
    from lexstack.dsl import load_spec
    from lexstack.runtime.loading import spec_robot_name
    spec = load_spec(path)
    return SpecInfo(spec_robot_name(spec), spec.control.mode, [s.name for s in spec.sensors],
                    [c.name for c in spec.contacts], [u.name for u in spec.uncertainties],
                    {r.name: r.KIND for r in spec.references}, {t.label: t.KIND for _, t in spec.tasks()},
                    [level.label for level in spec.levels])


def base_pairs(log=print) -> tuple[list[tuple[str, str | None]], dict[str, SpecInfo]]:
    """(spec, scenario) pairs of bundled files that ``check`` accepts together (file names relative to
    specs/), and (spec, None) for each spec; with the SpecInfo of each spec."""
    from lexstack.dsl import SpecError
    from lexstack.dsl.scenario import load_scenario
    from lexstack.runtime.loading import check_together
    specs = sorted(p.name for p in SPECS.glob("*.stack")) + sorted(p.name for p in SPECS.glob("*.stack.yaml"))
    scenarios = sorted(p.name for p in (SPECS / "scenarios").glob("*.yaml"))
    infos = {s: spec_info(SPECS / s) for s in specs}
    robots = {sc: load_scenario(SPECS / "scenarios" / sc).robot for sc in scenarios}
    pairs: list[tuple[str, str | None]] = []
    for s in specs:
        pairs.append((s, None))
        for sc in scenarios:
            if robots[sc] not in (None, infos[s].robot):
                continue
            try:
                check_together(str(SPECS / s), str(SPECS / "scenarios" / sc))
            except SpecError:
                continue
            pairs.append((s, sc))
    log(f"base pairs: {len(pairs)} ({len(specs)} specs, {len(scenarios)} scenarios; "
        f"{sum(1 for _, sc in pairs if sc)} spec+scenario pairs that check accepts)")
    return pairs, infos


# =============================================================================================
# text helpers: comments, brackets, tokens, blocks
# =============================================================================================

IDENT_RE = re.compile(r"(?<![\w.\-])[A-Za-z_][\w.\-]*")
NUM_RE = re.compile(r"(?<![\w.\-^/])[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?(?![\w./^])")
OPENERS, CLOSERS = "([{", ")]}"


def comment_start(line: str) -> int:
    """Where a line's comment starts (len(line) if none), '#' inside quotes not counted."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'" and (i == 0 or not line[i - 1].isalnum()):
            quote = ch
        elif ch == "#":
            return i
    return len(line)


def code_matches(text: str, regex: re.Pattern) -> list[re.Match]:
    """Matches of ``regex`` outside comments and a scenario's free-text ``description`` (as re.Match
    objects on the whole text)."""
    out, pos, prose = [], 0, False
    for line in text.splitlines(keepends=True):
        if line.startswith("description:"):
            prose = True
        elif prose and not is_blank(line) and indent_of(line) == 0:
            prose = False
        if not prose:
            end = pos + comment_start(line.rstrip("\n"))
            out += list(regex.finditer(text, pos, end))
        pos += len(line)
    return out


def match_close(text: str, i: int) -> int:
    """Index of the bracket closing the one at ``i`` (quotes and comments skipped), -1 if none."""
    depth, quote, j = 0, None, i
    while j < len(text):
        ch = text[j]
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'" and (j == 0 or not text[j - 1].isalnum()):
            quote = ch
        elif ch == "#":
            nl = text.find("\n", j)
            j = len(text) if nl < 0 else nl
            continue
        elif ch in OPENERS:
            depth += 1
        elif ch in CLOSERS:
            depth -= 1
            if depth == 0:
                return j
        j += 1
    return -1


def split_items(text: str, start: int, end: int) -> list[tuple[int, int]]:
    """Spans of the comma-separated items of text[start:end] at bracket depth 0, whitespace trimmed."""
    items, depth, quote, a = [], 0, None, start
    j = start
    while j <= end:
        ch = text[j] if j < end else ","
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'" and j < end and (j == 0 or not text[j - 1].isalnum()):
            quote = ch
        elif ch == "#" and j < end:
            nl = text.find("\n", j, end)
            j = end if nl < 0 else nl
            continue
        elif ch in OPENERS:
            depth += 1
        elif ch in CLOSERS:
            depth -= 1
        elif ch == "," and depth == 0:
            s, e = a, j
            while s < e and text[s].isspace():
                s += 1
            while e > s and text[e - 1].isspace():
                e -= 1
            if e > s:
                items.append((s, e))
            a = j + 1
        j += 1
    return items


def indent_of(line: str) -> int:
    return len(line) - len(line.lstrip(" "))


def is_blank(line: str) -> bool:
    s = line.strip()
    return not s or s.startswith("#")


def yaml_blocks(lines: list[str]) -> list[tuple[int, int]]:
    """(first, last) line of each YAML block: a line and the more indented lines after it."""
    out = []
    for i, line in enumerate(lines):
        if is_blank(line):
            continue
        k, j = indent_of(line), i
        for n in range(i + 1, len(lines)):
            if is_blank(lines[n]):
                continue
            if indent_of(lines[n]) > k:
                j = n
            else:
                break
        out.append((i, j))
    return out


def stack_statements(lines: list[str]) -> list[tuple[int, int]]:
    """(first, last) line of each statement of a text-form spec (continued inside brackets), and of
    each task line inside a ``level { ... }`` block."""
    out, i = [], 0
    while i < len(lines):
        if is_blank(lines[i]):
            i += 1
            continue
        depth, j = 0, i
        while True:
            code = lines[j][:comment_start(lines[j])]
            depth += sum(code.count(c) for c in OPENERS) - sum(code.count(c) for c in CLOSERS)
            if depth <= 0 or j == len(lines) - 1:
                break
            j += 1
        out.append((i, j))
        if lines[i].lstrip().startswith("level") and "{" in lines[i][:comment_start(lines[i])] and j > i:
            k = i + 1
            while k < j:           # the tasks of the block, one statement each
                if is_blank(lines[k]) or lines[k].strip().startswith("}"):
                    k += 1
                    continue
                d, e = 0, k
                while e < j:
                    code = lines[e][:comment_start(lines[e])]
                    d += sum(code.count(c) for c in OPENERS) - sum(code.count(c) for c in CLOSERS)
                    if d <= 0:
                        break
                    e += 1
                out.append((k, e))
                k = e + 1
        i = j + 1
    return out


def blocks_of(doc: Doc) -> list[tuple[int, int]]:
    lines = doc.text.splitlines(keepends=True)
    return stack_statements(lines) if doc.fmt == "stack" else yaml_blocks(lines)


def replace_span(text: str, a: int, b: int, new: str) -> str:
    return text[:a] + new + text[b:]


def line_of(text: str, pos: int) -> int:
    return text.count("\n", 0, pos) + 1


def fmt_number(x) -> str:
    """A number as the spec languages write it (decimal; nan and inf as words)."""
    if isinstance(x, int) and not isinstance(x, bool):
        return str(x)
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x == int(x) and abs(x) < 1e15:
        return str(int(x))
    return f"{x:.6g}".replace("e+", "e")


def _num_list(vals, factor: float = 1.0) -> str:
    return "[" + ", ".join(fmt_number(round(v / factor, 4) if math.isfinite(v) else v) for v in vals) + "]"


# =============================================================================================
# values: plausible and extreme values of a parameter's type
# =============================================================================================

#: per dimension: a plausible SI range
PLAUSIBLE = {"length": (0.005, 0.5), "angle": (-1.5, 1.5), "time": (0.001, 5.0), "rate": (0.05, 10.0),
             "stiffness": (1.0, 200.0), "fraction": (0.01, 1.0), "force": (1.0, 200.0), "torque": (1.0, 100.0),
             "mass": (0.1, 20.0), "speed": (0.01, 1.0), "angular_speed": (0.1, 3.0), "angular_accel": (1.0, 50.0),
             "angular_jerk": (100.0, 5000.0), "torque_rate": (10.0, 1000.0), "dimensionless": (0.0, 1.0)}
EDGES = [0.0, -0.0, -1.0, 1e-9, -1e-9, 1e9, -1e9, 1e300, 1e-300, float("nan"), float("inf"), float("-inf"),
         0.5, 2.0, 1e3, 1e6, 2.0 ** 53, 1e-5]


class Gen:
    """Generates values, calls and documents for one mutant (rng, robot, the spec's declarations)."""

    def __init__(self, rng: random.Random, vocab: dict[str, Vocab], robot: str, info: SpecInfo, schema: dict):
        self.rng, self.vocab, self.robot, self.info, self.schema = rng, vocab, robot, info, schema
        self.fresh = 0

    # -- names ------------------------------------------------------------------------------
    @property
    def voc(self) -> Vocab:
        return self.vocab[self.robot]

    def new_name(self, prefix: str) -> str:
        self.fresh += 1
        return f"{prefix}{self.fresh}"

    def typo(self, name: str) -> str:
        r, n = self.rng, len(name)
        op = r.choice(["drop", "dup", "swap", "case", "suffix"])
        if n < 2 or op == "suffix":
            return name + r.choice(["_", "x", "2", "-"])
        i = r.randrange(n - 1)
        if op == "drop":
            return name[:i] + name[i + 1:]
        if op == "dup":
            return name[:i] + name[i] + name[i:]
        if op == "swap":
            return name[:i] + name[i + 1] + name[i] + name[i + 2:]
        return name.upper() if name.islower() else name.lower()

    def robot_name(self, what: str) -> str:
        """A link / frame / joint name: of this robot mostly, another robot's or a typo sometimes."""
        r = self.rng
        voc = self.voc if r.random() < 0.85 else self.vocab[r.choice(sorted(self.vocab))]
        pool = {"link": voc.links, "frame": voc.frames, "joint": voc.joints}.get(what) or voc.frames
        name = r.choice(pool)
        return self.typo(name) if r.random() < 0.07 else name

    def declared(self, refers: str, kinds=()) -> list[str]:
        i = self.info
        if refers == "sensor":
            return list(i.sensors)
        if refers == "contact":
            return list(i.contacts)
        if refers == "uncertainty":
            return list(i.uncertainties)
        if refers == "reference":
            return [n for n, k in i.references.items() if not kinds or k in kinds]
        return []

    def decl_name(self, p) -> str:
        r = self.rng
        pool = self.declared(p.refers, p.refers_kinds) + list(p.builtins)
        if not pool or r.random() < 0.1:
            pool = pool + self.declared("sensor") + self.declared("contact") + self.declared("reference") + ["initial"]
        name = r.choice(pool) if pool else "nothing"
        return self.typo(name) if r.random() < 0.05 else name

    # -- numbers ----------------------------------------------------------------------------
    def si_value(self, p, wild: bool) -> float:
        r = self.rng
        lo, hi = PLAUSIBLE.get(p.dim.name, (0.0, 1.0))
        if wild:
            cands = list(EDGES)
            if p.minimum is not None:
                cands += [p.minimum, p.minimum + 1e-12, p.minimum - 1e-9]
            if p.maximum is not None:
                cands += [p.maximum, p.maximum * (1 + 1e-9), p.maximum + 1]
            return r.choice(cands)
        if p.minimum is not None:
            lo = max(lo, p.minimum)
        if p.maximum is not None:
            hi = min(hi, p.maximum)
        if hi <= lo:
            hi = lo + 1.0
        return r.uniform(lo, hi)

    def with_unit(self, si: float, dim, allow_bare=True) -> str:
        """``si`` written in a random unit of ``dim`` (or bare, which is SI)."""
        from lexstack.dsl.units import UNITS, units_of
        units = units_of(dim)
        if not units or (allow_bare and self.rng.random() < 0.2):
            return fmt_number(si)
        unit = self.rng.choice(units)
        factor = UNITS[unit][1]
        return f"{fmt_number(si / factor)} {unit}"

    def quantity(self, p, wild: bool) -> str:
        return self.with_unit(self.si_value(p, wild), p.dim)

    def integer(self, p, wild: bool) -> str:
        r = self.rng
        if wild:
            cands = [0, -1, 1, 2, 10 ** 6, 2 ** 53, 2 ** 53 + 1, 10 ** 9]
            if p.minimum is not None:
                cands += [int(p.minimum), int(p.minimum) - 1]
            if p.maximum is not None:
                cands += [int(p.maximum), int(p.maximum) + 1]
            return str(r.choice(cands))
        lo = int(p.minimum) if p.minimum is not None else 0
        hi = min(int(p.maximum), lo + 12) if p.maximum is not None else lo + 12
        return str(r.randint(lo, max(lo, hi)))

    def vector_values(self, n: int, dim, wild: bool, joints: bool = False) -> list[float]:
        """``n`` SI values of ``dim``: joint values within the joint limits when ``joints``."""
        r = self.rng
        vals = []
        for k in range(n):
            if joints and not wild:
                lo, hi = self.voc.limits[k] if k < self.voc.dof else (None, None)
                lo = -math.pi if lo is None else lo
                hi = math.pi if hi is None else hi
                vals.append(r.uniform(lo, hi))
            else:
                lo, hi = PLAUSIBLE.get(dim.name, (-1.0, 1.0))
                vals.append(r.uniform(-hi, hi) if dim.name == "length" else r.uniform(lo, hi))
        if wild and vals:
            vals[r.randrange(len(vals))] = r.choice(EDGES)
        return vals

    def list_unit(self, dim) -> tuple[str | None, float]:
        """A unit for a list of ``dim`` (None: SI numbers) and its factor."""
        from lexstack.dsl.units import UNITS, units_of
        units = units_of(dim)
        unit = self.rng.choice(units) if units and self.rng.random() < 0.6 else None
        return unit, (UNITS[unit][1] if unit else 1.0)

    @staticmethod
    def with_list_unit(body: str, unit: str | None, fmt: str) -> str:
        if unit is None:
            return body
        return f'"{body} {unit}"' if fmt == "yaml" else f"{body} {unit}"

    def vector(self, n: int, dim, fmt: str, wild: bool, joints: bool = False) -> str:
        """A list of ``n`` numbers of ``dim`` written for ``fmt``, with one unit after it or SI."""
        unit, factor = self.list_unit(dim)
        return self.with_list_unit(_num_list(self.vector_values(n, dim, wild, joints), factor), unit, fmt)

    # -- a parameter's value ----------------------------------------------------------------
    def value(self, p, fname: str, fmt: str, wild: bool) -> str | None:
        """A value for parameter ``p`` (field ``fname``) written for ``fmt``; None if not generated."""
        r = self.rng
        k = p.kind
        if k == "quantity":
            return self.quantity(p, wild)
        if k == "int":
            return self.integer(p, wild)
        if k == "bool":
            return r.choice(["true", "false"])
        if k == "choice":
            words = list(p.choices) + [w for w, _, _ in p.rejected]
            return r.choice(words + (["nothing"] if wild else []))
        if k == "name":
            if p.refers in ("link", "frame"):
                return self.robot_name(p.refers)
            if p.refers:
                return self.decl_name(p)
            if fname == "state":
                return r.choice(self.voc.states + ["initial", "half_sitting", "home"])
            if fname in ("body",):
                return self.robot_name("link")
            if fname in ("sensor",):
                return r.choice(self.info.sensors or ["skin"])
            if fname == "reference":
                return r.choice(list(self.info.references) or ["trajectory"])
            return self.new_name("n")
        if k == "names":
            pool = [self.decl_name(p) for _ in range(r.randint(0 if wild else 1, 3))]
            if len(pool) == 1 and r.random() < 0.5:
                return pool[0]
            return "[" + ", ".join(pool) + "]"
        if k in ("string", "strings"):
            names = self.voc.joints + self.voc.links
            pats = ['"*"', f'"{r.choice(names)}"', f'"{r.choice(names)[:3]}*"', '"nomatch_*"', '""']
            if k == "string":
                return r.choice(['"robots/arm3.xml"', '"missing.urdf"'] + pats)
            return "[" + ", ".join(r.sample(pats, r.randint(0 if wild else 1, 2))) + "]"
        if k == "vec":
            joints = p.dim.name == "angle" and p.length is None
            n = p.length or (self.voc.dof if joints else 3)
            if wild and r.random() < 0.4:
                n = r.choice([0, 1, max(0, n - 1), n + 1, 2 * n])
            return self.vector(n, p.dim, fmt, wild, joints)
        if k == "vecs":
            n = r.choice([0, 1, 2, 3, 4, 4, 6]) if wild else r.choice([3, 4, 4])
            unit, factor = self.list_unit(p.dim)
            body = "[" + ", ".join(_num_list(self.vector_values(p.length or 3, p.dim, wild), factor)
                                   for _ in range(n)) + "]"
            return self.with_list_unit(body, unit, fmt)
        if k == "constraint":
            e = self.expression(wild)
            return f'"{e}"' if fmt == "yaml" else e
        if k == "nodes":
            if not p.node_types:
                return None
            cls = p.node_types[0]
            n = r.choice([0, 1, 2, 3]) if wild else r.choice([1, 2, 3])
            return "[" + ", ".join(self.node(cls, fmt, wild) for _ in range(n)) + "]"
        return None

    def fields(self, cls, fmt: str, wild: bool, force: dict | None = None, mode: str | None = None):
        """(name, Param, value) for a node of ``cls``: required ones, the mode's gain, some optional ones."""
        from lexstack.dsl.schema import MISSING
        r = self.rng
        mode = mode or self.info.mode
        out = []
        for f, p in self.schema["params_of"](cls):
            if force and f.name in force:
                out.append((f.name, p, force[f.name]))
                continue
            required = f.default is MISSING and f.default_factory is MISSING
            if f.name in ("gain", "kp", "kd") and issubclass(cls, self.schema["S"].GainedTask):
                if (f.name == "gain") != (mode == "velocity") and not wild:
                    continue                   # the other mode's gain
                required = f.name != "kd"
            elif p.modes and mode not in p.modes and not wild:
                continue
            if f.name == "joints" and cls.KIND == "waypoint":
                continue
            if required or r.random() < (0.35 if wild else 0.2):
                v = self.value(p, f.name, fmt, wild and r.random() < 0.5)
                if v is not None:
                    out.append((f.name, p, v))
        if cls.KIND in ("waypoint",) and not any(n == "q" for n, _, _ in out):
            p = dict((f.name, p) for f, p in self.schema["params_of"](cls))["q"]
            out.insert(0, ("q", p, self.value(p, "q", fmt, wild)))
        return out

    def node(self, cls, fmt: str, wild: bool, force: dict | None = None) -> str:
        """A node written as a call (text form) or a flow mapping (YAML: the kind left out)."""
        fs = self.fields(cls, fmt, wild, force)
        if fmt == "yaml":
            return "{" + ", ".join(f"{n}: {v}" for n, _, v in fs) + "}"
        return f"{cls.KIND}(" + self.args_text(fs, cls.KIND) + ")"

    def args_text(self, fs, kind: str) -> str:
        parts = []
        for i, (n, p, v) in enumerate(fs):
            bare = i == 0 and p.positional and (kind == "expr" or self.rng.random() < 0.6)
            parts.append(v if bare else f"{n} {v}")
        return ", ".join(parts)

    def call(self, kind: str, fmt: str, wild: bool, force: dict | None = None, name: str | None = None) -> str:
        """A declaration's or task's value: ``kind(...)`` (text) or ``kind: {...}`` (YAML)."""
        cls = self.schema["classes"][kind]
        fs = self.fields(cls, fmt, wild, force)
        if fmt == "yaml":
            items = ([f"name: {name}"] if name else []) + [f"{n}: {v}" for n, _, v in fs]
            return f"{kind}: {{{', '.join(items)}}}"
        return (f"{name} = " if name else "") + f"{kind}(" + self.args_text(fs, kind) + ")"

    # -- user expressions -------------------------------------------------------------------
    def expression(self, wild: bool) -> str:
        """A random constraint over q, com, position(F), rotation(F), mostly dimensionally consistent."""
        r = self.rng
        dof = self.voc.dof
        frames = self.voc.frames

        def idx(n):
            return r.randrange(n) if not wild or r.random() < 0.7 else r.choice([n, n + 1, 99])

        def atom():
            c = r.randrange(8)
            f = r.choice(frames) if r.random() < 0.95 else self.typo(r.choice(frames))
            if c == 0:
                return f"q[{idx(max(dof, 1))}]", "angle"
            if c == 1:
                return f"com[{idx(3)}]", "length"
            if c in (2, 3):
                return f"position({f})[{idx(3)}]", "length"
            if c == 4:
                return f"rotation({f})[{idx(3)}, {idx(3)}]", "none"
            if c == 5:
                return f"norm(position({f}))", "length"
            if c == 6:
                return f"{r.choice(['sin', 'cos'])}(q[{idx(max(dof, 1))}])", "none"
            return f"dot(position({f}), position({r.choice(frames)}))", "none"

        e, dim = atom()
        if r.random() < 0.4:
            op = r.choice(["+", "-", "*", "/"])
            e2, dim2 = atom()
            if op in "+-" and dim2 != dim and not wild:
                op = "*"
            e = f"({e} {op} {e2})" if r.random() < 0.5 else f"{e} {op} {e2}"
            dim = dim if op in "+-" else "none"
        if wild and r.random() < 0.3:
            e = r.choice([f"{e} / 0", f"{e} * 1e300", f"- {e}", f"norm([{e}, {e}])"])
            dim = "none" if "/" in e or "*" in e else dim
        unit = {"length": r.choice(["cm", "mm", "m"]), "angle": r.choice(["deg", "rad"])}.get(dim, "")

        def const():
            v = r.choice(EDGES) if wild and r.random() < 0.3 else r.uniform(-50, 50) if unit else r.uniform(-1, 1)
            return (fmt_number(round(v, 3) if math.isfinite(v) else v) + (f" {unit}" if unit else "")).strip()

        op = r.choice(["==", "<=", ">=", "in"])
        if op == "in":
            a, b = const(), const()
            return f"{e} in [{a}, {b}]"
        return f"{e} {op} {const()}"


# =============================================================================================
# containers: the argument lists a parameter can be added to, dropped from or changed in
# =============================================================================================


@dataclasses.dataclass
class Container:
    owner: str | None                # the kind or key the arguments belong to
    style: str                       # "flow": k v, ... in (), {} or a statement; "block": YAML lines
    start: int                       # contents: text[start:end]
    end: int
    items: list[tuple[int, int]]     # flow: char spans; block: (first line, last line) of each entry
    fmt: str


YAML_KEY_RE = re.compile(r"([\w.\-]+)\s*:\s*$")


def containers(doc: Doc) -> list[Container]:
    text = doc.text
    out = []
    if doc.fmt == "stack":
        for m in code_matches(text, re.compile(r"([A-Za-z_][\w.\-]*)\(")):
            o = m.end() - 1
            c = match_close(text, o)
            if c > 0:
                out.append(Container(m.group(1), "flow", o + 1, c, split_items(text, o + 1, c), "stack"))
        for m in code_matches(text, re.compile(r"(?m)^(robot|control)\b[ \t]*([^\n]*)")):
            s = m.start(2)
            e = s + comment_start(m.group(2))
            out.append(Container(m.group(1), "flow", s, e, split_items(text, s, e), "stack"))
        return out
    lines = text.splitlines(keepends=True)
    starts = [0]
    for line in lines:
        starts.append(starts[-1] + len(line))
    for m in code_matches(text, re.compile(r"\{")):
        o = m.start()
        c = match_close(text, o)
        if c < 0:
            continue
        out.append(Container(yaml_owner(text, lines, starts, o), "flow", o + 1, c, split_items(text, o + 1, c), "yaml"))
    for i, line in enumerate(lines):
        mm = re.match(r"^(\s*)(- )?([\w.\-]+):\s*(#.*)?$", line.rstrip("\n"))
        if not mm:
            continue
        k = len(mm.group(1)) + (2 if mm.group(2) else 0)        # the key's column
        kids: list[list[int]] = []
        child = None
        n = i + 1
        while n < len(lines):
            if is_blank(lines[n]):
                n += 1
                continue
            ind = indent_of(lines[n])
            if ind <= k:
                break
            child = ind if child is None else child
            if ind == child:
                kids.append([n, n])
            elif kids:
                kids[-1][1] = n
            n += 1
        if kids and not lines[kids[0][0]].lstrip().startswith("- "):
            out.append(Container(mm.group(3), "block", i, n, [(a, b) for a, b in kids], "yaml"))
    if doc.role == "scenario":
        kids = [(a, b) for a, b in yaml_blocks(lines) if indent_of(lines[a]) == 0]
        out.append(Container("<scenario>", "block", 0, len(lines), kids, "yaml"))
    return out


def yaml_owner(text: str, lines: list[str], starts: list[int], pos: int) -> str | None:
    """The key a YAML flow mapping at ``pos`` is the value of, or the key of the list it is an item of."""
    ln = min(max(0, bisect.bisect_right(starts, pos) - 1), len(lines) - 1)
    before = text[starts[ln]:pos]
    m = YAML_KEY_RE.search(before)
    if m:
        return m.group(1)
    depth = 0
    for j in range(pos - 1, starts[ln] - 1, -1):      # an unclosed '[' on the line: key: [ ..., {
        ch = text[j]
        if ch in CLOSERS:
            depth += 1
        elif ch in OPENERS:
            if depth == 0:
                m = YAML_KEY_RE.search(text[starts[ln]:j])
                return m.group(1) if m else None
            depth -= 1
    k = indent_of(lines[ln])                          # a block list item: the key above it
    for i in range(ln - 1, -1, -1):
        if not is_blank(lines[i]) and indent_of(lines[i]) < k:
            m = re.match(r"^\s*(?:- )?([\w.\-]+):", lines[i])
            return m.group(1) if m else None
    return None


def item_key(text: str, span: tuple[int, int], fmt: str) -> str | None:
    s = text[span[0]:span[1]]
    m = re.match(r"^([A-Za-z_][\w.\-]*)\s*:\s" if fmt == "yaml" else r"^([A-Za-z_][\w.\-]*)\s+(?=\S)", s + " ")
    return m.group(1) if m else None


# =============================================================================================
# mutations
# =============================================================================================


class Mutator:
    """Applies seeded mutations to a (spec, scenario) pair of Docs."""

    def __init__(self, rng: random.Random, gen: Gen, docs: dict[str, Doc], schema: dict):
        self.rng, self.gen, self.docs, self.schema = rng, gen, docs, schema
        self.ops = [
            (12, self.op_number), (6, self.op_unit), (4, self.op_swap_bounds), (8, self.op_name),
            (4, self.op_decl_name), (6, self.op_delete_block), (3, self.op_duplicate_block),
            (3, self.op_swap_blocks), (2, self.op_delete_line), (1, self.op_duplicate_line), (4, self.op_empty),
            (5, self.op_kind), (5, self.op_choice), (3, self.op_mode), (2, self.op_base), (2, self.op_robot),
            (3, self.op_port), (2, self.op_sensor_drop), (4, self.op_sensor_add), (8, self.op_task_add),
            (3, self.op_decl_add), (8, self.op_param_add), (5, self.op_param_drop), (10, self.op_param_value),
            (6, self.op_scenario_section), (2, self.op_scenario_drop),
        ]

    # -- plumbing ---------------------------------------------------------------------------
    def pick_doc(self) -> Doc:
        if "scenario" in self.docs and self.rng.random() < 0.35:
            return self.docs["scenario"]
        return self.docs["spec"]

    def mutate(self, n: int) -> list[str]:
        done = []
        weights = [w for w, _ in self.ops]
        tries = 0
        while len(done) < n and tries < 50:
            tries += 1
            op = self.rng.choices(self.ops, weights)[0][1]
            desc = op()
            if desc:
                done.append(f"{op.__name__[3:]}: {desc}")
        return done

    @property
    def wild(self) -> bool:
        return self.rng.random() < 0.3

    # -- numbers and units ------------------------------------------------------------------
    def op_number(self):
        doc = self.pick_doc()
        ms = code_matches(doc.text, NUM_RE)
        if not ms:
            return None
        m = self.rng.choice(ms)
        old = m.group(0)
        try:
            x = float(old)
        except ValueError:
            return None
        r = self.rng
        new = r.choice([
            lambda: r.choice(EDGES), lambda: -x, lambda: x * 10, lambda: x / 10, lambda: x * 1e6,
            lambda: x + 1, lambda: x - 1, lambda: r.choice([0, 1, 2, 3]), lambda: x * 1e-6,
            lambda: float(int(x)) if math.isfinite(x) else 0.0,
        ])()
        new = fmt_number(int(new)) if isinstance(new, int) or (old.isdigit() and isinstance(new, float)
                                                               and math.isfinite(new) and new == int(new)) \
            else fmt_number(new)
        if new == old:
            new = fmt_number(-x if x else 1.0)
        doc.text = replace_span(doc.text, m.start(), m.end(), new)
        return f"{doc.role}:{line_of(doc.text, m.start())}: number {old} -> {new}"

    def op_unit(self):
        from lexstack.dsl.units import UNITS, units_of
        doc = self.pick_doc()
        r = self.rng
        alts = "|".join(re.escape(u) for u in sorted(UNITS, key=len, reverse=True))
        ms = code_matches(doc.text, re.compile(r"(?<=[\d\]])([ \t]*)(" + alts + r")(?![\w/^])"))
        if not ms or r.random() < 0.1:       # a unit added to a bare number
            bare = [m for m in code_matches(doc.text, NUM_RE) if not re.match(r"[ \t]*[a-zA-Z%/]", doc.text[m.end():])]
            if not bare:
                return None
            m = r.choice(bare)
            unit = r.choice(list(UNITS))
            doc.text = replace_span(doc.text, m.end(), m.end(), f" {unit}")
            return f"{doc.role}:{line_of(doc.text, m.start())}: unit added {m.group(0)} -> {m.group(0)} {unit}"
        m = r.choice(ms)
        old = m.group(2)
        dim = UNITS[old][0]
        c = r.random()
        if c < 0.55:
            new = r.choice([u for u in units_of(dim) if u != old] or [old])
        elif c < 0.85:
            new = r.choice(list(UNITS))
        else:
            new = ""
        if new == old:
            return None
        doc.text = replace_span(doc.text, m.start(1), m.end(2), f" {new}" if new else "")
        return f"{doc.role}:{line_of(doc.text, m.start())}: unit {old} -> {new or '(none)'}"

    def value_span(self, text: str, pos: int) -> tuple[int, int]:
        """The value starting at ``pos``: a bracketed list (with a unit after it), a quoted string, or
        everything up to the next , ) ] } # or newline."""
        if pos < len(text) and text[pos] in "[{(":
            c = match_close(text, pos)
            end = c + 1 if c > 0 else pos
            m = re.match(r"[ \t]+[A-Za-z%/][\w/^%]*", text[end:])
            return pos, end + (m.end() if m else 0)
        if pos < len(text) and text[pos] in "\"'":
            c = text.find(text[pos], pos + 1)
            return pos, (c + 1 if c > 0 else pos)
        m = re.match(r"[^,)\]}#\n]*", text[pos:])
        return pos, pos + len(m.group(0).rstrip())

    def op_swap_bounds(self):
        doc = self.pick_doc()
        r, text = self.rng, doc.text
        c = r.random()
        if c < 0.4:        # key_min / key_max, start / end, lo / hi of an interval
            pairs = []
            for m in code_matches(text, re.compile(r"\b(\w+)_min(\s*:?\s*)")):
                m2 = re.compile(r"\b" + re.escape(m.group(1)) + r"_max(\s*:?\s*)").search(text, m.end())
                if m2:
                    pairs.append((m.end(), m2.end()))
            for m in code_matches(text, re.compile(r"\bstart(\s*:?\s*)")):
                m2 = re.compile(r"\bend(\s*:?\s*)").search(text, m.end(), m.end() + 80)
                if m2:
                    pairs.append((m.end(), m2.end()))
            if not pairs:
                return None
            a, b = r.choice(pairs)
            sa, sb = self.value_span(text, a), self.value_span(text, b)
            va, vb = text[sa[0]:sa[1]], text[sb[0]:sb[1]]
            if not va or not vb or va == vb:
                return None
            doc.text = text[:sa[0]] + vb + text[sa[1]:sb[0]] + va + text[sb[1]:]
            return f"{doc.role}:{line_of(text, a)}: swapped bounds {va} <-> {vb}"
        lists = []
        for m in code_matches(text, re.compile(r"\[")):
            e = match_close(text, m.start())
            if e > 0:
                items = split_items(text, m.start() + 1, e)
                if len(items) >= 2:
                    lists.append(items)
        if not lists:
            return None
        items = r.choice(lists)
        vals = [text[a:b] for a, b in items]
        if c < 0.75 and len(items) >= 2:
            i, j = r.sample(range(len(items)), 2)
            vals[i], vals[j] = vals[j], vals[i]
            what = f"swapped list items {i} and {j}"
        else:
            vals.reverse()
            what = "reversed a list"
        if vals == [text[a:b] for a, b in items]:
            return None
        out, last = [], 0
        for (a, b), v in zip(items, vals):
            out += [text[last:a], v]
            last = b
        doc.text = "".join(out) + text[last:]
        return f"{doc.role}:{line_of(text, items[0][0])}: {what}"

    # -- names ------------------------------------------------------------------------------
    def op_name(self):
        """A robot name (link, frame, joint, state) replaced by another of the same kind."""
        doc = self.pick_doc()
        r, g = self.rng, self.gen
        voc = g.voc
        cats = {**{n: "frame" for n in voc.frames}, **{n: "link" for n in voc.links},
                **{n: "joint" for n in voc.joints}, **{n: "state" for n in voc.states}}
        ms = [m for m in code_matches(doc.text, IDENT_RE) if m.group(0) in cats
              and m.group(0) not in self.schema["words"]]
        if not ms:
            return None
        m = r.choice(ms)
        old = m.group(0)
        c = r.random()
        if c < 0.7:
            pool = {"frame": voc.frames, "link": voc.links, "joint": voc.joints, "state": voc.states}[cats[old]]
            new = r.choice(pool)
        elif c < 0.8:
            new = r.choice(voc.frames + voc.links + voc.joints)
        elif c < 0.9:
            other = self.gen.vocab[r.choice(sorted(self.gen.vocab))]
            new = r.choice(other.links + other.frames)
        else:
            new = g.typo(old)
        if new == old:
            return None
        doc.text = replace_span(doc.text, m.start(), m.end(), new)
        return f"{doc.role}:{line_of(doc.text, m.start())}: name {old} -> {new}"

    def op_decl_name(self):
        """A declared name (sensor, contact, reference, uncertainty, task or level label) swapped."""
        doc = self.pick_doc()
        r, i = self.rng, self.gen.info
        names = set(i.sensors) | set(i.contacts) | set(i.uncertainties) | set(i.references) | set(i.tasks) \
            | set(i.levels) | {"initial"}
        ms = [m for m in code_matches(doc.text, IDENT_RE) if m.group(0) in names]
        if not ms:
            return None
        m = r.choice(ms)
        old = m.group(0)
        c = r.random()
        new = (r.choice(sorted(names)) if c < 0.75 else self.gen.typo(old) if c < 0.9
               else r.choice(["initial", "trajectory", "skin", "goal", "target"]))
        if new == old:
            return None
        doc.text = replace_span(doc.text, m.start(), m.end(), new)
        return f"{doc.role}:{line_of(doc.text, m.start())}: declared name {old} -> {new}"

    # -- structure --------------------------------------------------------------------------
    def _block(self, doc: Doc):
        bl = blocks_of(doc)
        return self.rng.choice(bl) if bl else None

    def op_delete_block(self):
        doc = self.pick_doc()
        b = self._block(doc)
        if not b:
            return None
        lines = doc.text.splitlines(keepends=True)
        gone = lines[b[0]].strip()
        del lines[b[0]:b[1] + 1]
        doc.text = "".join(lines)
        return f"{doc.role}:{b[0] + 1}: deleted block ({b[1] - b[0] + 1} lines) '{gone[:50]}'"

    def op_duplicate_block(self):
        doc = self.pick_doc()
        b = self._block(doc)
        if not b:
            return None
        lines = doc.text.splitlines(keepends=True)
        chunk = lines[b[0]:b[1] + 1]
        if chunk and not chunk[-1].endswith("\n"):
            chunk[-1] += "\n"
            lines[b[1]] = chunk[-1]
        lines[b[1] + 1:b[1] + 1] = chunk
        doc.text = "".join(lines)
        return f"{doc.role}:{b[0] + 1}: duplicated block '{lines[b[0]].strip()[:50]}'"

    def op_swap_blocks(self):
        doc = self.pick_doc()
        lines = doc.text.splitlines(keepends=True)
        bl = blocks_of(doc)
        by_indent = defaultdict(list)
        for a, b in bl:
            by_indent[(indent_of(lines[a]), lines[a].lstrip().startswith("- "))].append((a, b))
        groups = [v for v in by_indent.values() if len(v) >= 2]
        if not groups:
            return None
        g = self.rng.choice(groups)
        (a1, b1), (a2, b2) = sorted(self.rng.sample(g, 2))
        if a2 <= b1:
            return None
        if not lines[-1].endswith("\n"):
            lines[-1] += "\n"
        new = lines[:a1] + lines[a2:b2 + 1] + lines[b1 + 1:a2] + lines[a1:b1 + 1] + lines[b2 + 1:]
        doc.text = "".join(new)
        return f"{doc.role}: swapped blocks at lines {a1 + 1} and {a2 + 1}"

    def _code_line(self):
        """(document, its lines, the index of a random non-blank line), or None when it has none."""
        doc = self.pick_doc()
        lines = doc.text.splitlines(keepends=True)
        code = [i for i, ln in enumerate(lines) if not is_blank(ln)]
        if not code:
            return None
        return doc, lines, self.rng.choice(code)

    def op_delete_line(self):
        picked = self._code_line()
        if picked is None:
            return None
        doc, lines, i = picked
        gone = lines.pop(i).strip()
        doc.text = "".join(lines)
        return f"{doc.role}:{i + 1}: deleted line '{gone[:50]}'"

    def op_duplicate_line(self):
        picked = self._code_line()
        if picked is None:
            return None
        doc, lines, i = picked
        line = lines[i] if lines[i].endswith("\n") else lines[i] + "\n"
        lines[i] = line
        lines.insert(i, line)
        doc.text = "".join(lines)
        return f"{doc.role}:{i + 1}: duplicated line '{line.strip()[:50]}'"

    def op_empty(self):
        doc = self.pick_doc()
        ms = [m for m in code_matches(doc.text, re.compile(r"[\[{(]"))]
        spans = []
        for m in ms:
            c = match_close(doc.text, m.start())
            if c > m.start() + 1:
                spans.append((m.start(), c))
        if not spans:
            return None
        a, c = self.rng.choice(spans)
        gone = doc.text[a:c + 1]
        doc.text = doc.text[:a + 1] + doc.text[c:]
        return f"{doc.role}:{line_of(doc.text, a)}: emptied {gone[:40]!r}"

    def op_kind(self):
        doc = self.pick_doc()
        fam = self.schema["families"]
        kinds = {k: f for f, ks in fam.items() for k in ks}
        ms = [m for m in code_matches(doc.text, IDENT_RE) if m.group(0) in kinds
              and re.match(r"\s*[:(]", doc.text[m.end():])]
        if not ms:
            return None
        m = self.rng.choice(ms)
        old = m.group(0)
        pool = fam[kinds[old]] if self.rng.random() < 0.8 else [k for ks in fam.values() for k in ks]
        new = self.rng.choice(pool)
        if new == old:
            return None
        doc.text = replace_span(doc.text, m.start(), m.end(), new)
        return f"{doc.role}:{line_of(doc.text, m.start())}: kind {old} -> {new}"

    def op_choice(self):
        doc = self.pick_doc()
        ch = self.schema["choices"]
        ms = [m for m in code_matches(doc.text, IDENT_RE) if m.group(0) in ch or m.group(0) in ("true", "false")]
        if not ms:
            return None
        m = self.rng.choice(ms)
        old = m.group(0)
        if old in ("true", "false"):
            new = "false" if old == "true" else "true"
        else:
            new = self.rng.choice(self.rng.choice(ch[old]))
        if new == old:
            return None
        doc.text = replace_span(doc.text, m.start(), m.end(), new)
        return f"{doc.role}:{line_of(doc.text, m.start())}: choice {old} -> {new}"

    # -- mode, base, robot ------------------------------------------------------------------
    def op_mode(self):
        doc = self.docs["spec"]
        pat = r"(?m)^(control\s+)(velocity|torque)" if doc.fmt == "stack" else r"(mode:\s*)(velocity|torque)"
        m = re.search(pat, doc.text)
        if not m:
            return None
        new = "torque" if m.group(2) == "velocity" else "velocity"
        doc.text = replace_span(doc.text, m.start(2), m.end(2), new)
        self.gen.info.mode = new
        desc = f"spec: control {m.group(2)} -> {new}"
        if self.rng.random() < 0.6:       # port the gains too
            if new == "torque":
                doc.text, n = re.subn(r"\bgain(\s*:?\s*)([-\d.e]+)\s*/s\b(?!\^)", r"kp\g<1>\g<2> /s^2", doc.text)
            else:
                doc.text, n = re.subn(r"\bkp(\s*:?\s*)([-\d.e]+)\s*/s\^2", r"gain\g<1>\g<2> /s", doc.text)
                doc.text = re.sub(r",?\s*\bkd\s*:?\s*[-\d.e]+\s*/s\b", "", doc.text)
            desc += f", {n} gain(s) ported"
        return desc

    def op_base(self):
        doc = self.docs["spec"]
        if doc.fmt == "stack":
            m = re.search(r"(?m)^robot\b[^\n#]*", doc.text)
            if not m:
                return None
            line = m.group(0)
            if "base" in line:
                new = re.sub(r"base\s+(fixed|floating)", lambda mm: "base " + ("fixed" if mm.group(1) == "floating"
                                                                              else "floating"), line)
                if self.rng.random() < 0.3:
                    new = re.sub(r",\s*base\s+\w+", "", line)
            else:
                new = line.rstrip() + ", base " + self.rng.choice(["floating", "fixed"])
        else:
            m = re.search(r"(?m)^robot:[^\n#]*", doc.text)
            if not m:
                return None
            line = m.group(0)
            if "base" in line:
                new = line.replace("floating", "FIXED").replace("fixed", "floating").replace("FIXED", "fixed")
            else:
                new = line.replace("}", ", base: floating}") if "}" in line else line
        if new == line:
            return None
        doc.text = replace_span(doc.text, m.start(), m.end(), new)
        return f"spec: robot line {line.strip()!r} -> {new.strip()!r}"

    def robot_line(self, doc: Doc, new: str, base: str | None) -> str | None:
        """Replace the spec's robot statement by one for robot ``new`` (a Vocab name or a file form)."""
        voc = self.gen.vocab.get(new)
        if doc.fmt == "stack":
            m = re.search(r"(?m)^robot\b[^\n#]*", doc.text)
            body = voc.robot_line if voc else new
            line = f"robot {body}" + (f", base {base}" if base else "")
        else:
            m = re.search(r"(?m)^robot:[^\n#]*", doc.text)
            if voc and voc.robot_line.startswith("mjcf"):
                body = "mjcf: robots/arm3.xml"
            elif voc:
                body = f"model: {new}"
            else:            # 'mjcf "robots/fr3.xml"', 'ur5, srdf "x"': the text form's items as YAML keys
                parts = []
                for item in new.split(", "):
                    kw, _, path = item.partition(" ")
                    parts.append(f"{kw}: {path.strip(chr(34))}" if path else f"model: {kw}")
                body = ", ".join(parts)
            line = "robot: {" + body + (f", base: {base}" if base else "") + "}"
        if not m:
            return None
        old = m.group(0)
        doc.text = replace_span(doc.text, m.start(), m.end(), line)
        return f"spec: {old.strip()!r} -> {line!r}"

    def scenario_robot(self, new: str) -> None:
        doc = self.docs.get("scenario")
        if doc is not None:
            doc.text = re.sub(r"(?m)^robot:[^\n#]*", f"robot: {new}", doc.text)

    def op_robot(self):
        r = self.rng
        doc = self.docs["spec"]
        c = r.random()
        if c < 0.7:
            new = r.choice([n for n in sorted(self.gen.vocab) if n != self.gen.robot])
        else:
            new = r.choice(['mjcf "robots/fr3.xml"', 'urdf "robots/fr3.xml"', 'urdf "robots/arm3.xml"',
                            'mjcf "robots/missing.xml"', 'ur5, srdf "robots/arm3.xml"', 'mjcf "robots"',
                            'urdf "robots/fr3.xml", srdf "robots/fr3.xml"'])
        base = r.choice([None, None, "fixed", "floating"])
        desc = self.robot_line(doc, new, base)
        if desc and r.random() < 0.5:
            stem = new if new in self.gen.vocab else Path(new.split('"')[1]).stem if '"' in new else new
            self.scenario_robot(stem)
            desc += " (and the scenario's robot)"
        return desc

    def op_port(self):
        """The pair ported to another robot: robot statement, every link, frame, joint and state name
        (mapped consistently), and every joint vector resized to the new joint count."""
        r, g = self.rng, self.gen
        old, new = g.voc, g.vocab[r.choice([n for n in sorted(g.vocab) if n != g.robot])]
        mapping = {}
        for a_list, b_list in ((old.frames, new.frames), (old.links, new.links), (old.joints, new.joints),
                               (old.states, new.states or ["initial"])):
            for a in a_list:
                if a not in self.schema["words"]:
                    mapping[a] = r.choice(b_list)
        base = "floating" if new.floating else None
        if r.random() < 0.2:
            base = "fixed" if new.floating else "floating"
        desc = self.robot_line(self.docs["spec"], new.name, base)
        if not desc:
            return None
        for doc in self.docs.values():
            doc.text = IDENT_RE.sub(lambda m: mapping.get(m.group(0), m.group(0)), doc.text)
            doc.text = self._resize_joint_vectors(doc.text, old.dof, new)
        self.scenario_robot(new.name)
        g.robot = new.name
        return f"ported to {new.name}: {desc}"

    def _resize_joint_vectors(self, text: str, n_old: int, new: Vocab) -> str:
        out, last = [], 0
        for m in code_matches(text, re.compile(r"\[")):
            if m.start() < last:
                continue
            e = match_close(text, m.start())
            if e < 0:
                continue
            items = split_items(text, m.start() + 1, e)
            vals = [text[a:b] for a, b in items]
            if len(vals) == n_old and all(NUM_RE.fullmatch(v.split(" ")[0]) for v in vals):
                vals = (vals + ["0"] * new.dof)[:new.dof]
                out += [text[last:m.start()], "[" + ", ".join(vals) + "]"]
                last = e + 1
        return "".join(out) + text[last:]

    # -- declarations and tasks -------------------------------------------------------------
    def _insert_stack_statement(self, doc: Doc, stmt: str, before: str = "level") -> int:
        """Insert a statement before a random statement starting with ``before`` (or at the end)."""
        lines = doc.text.splitlines(keepends=True)
        if lines and not lines[-1].endswith("\n"):
            lines[-1] += "\n"
        starts = [a for a, _ in stack_statements(lines) if indent_of(lines[a]) == 0]
        cands = [a for a in starts if lines[a].startswith(before)]
        levels = [a for a in starts if lines[a].startswith("level")]
        if before == "level":             # a new level: anywhere among the levels
            at = self.rng.choice(cands + [len(lines)])
        else:                             # a declaration: before the others of its kind, or the levels
            at = (cands or levels or [len(lines)])[0]
        lines.insert(at, stmt + "\n")
        doc.text = "".join(lines)
        return at + 1

    def _yaml_section_insert(self, doc: Doc, section: str, entry: str) -> int:
        """Add ``entry`` (lines, indented for the section) under the top-level ``section:`` (created if missing)."""
        lines = doc.text.splitlines(keepends=True)
        if lines and not lines[-1].endswith("\n"):
            lines[-1] += "\n"
        for i, line in enumerate(lines):
            if re.match(rf"^{section}:\s*(#.*)?$", line):
                lines.insert(i + 1, entry)
                doc.text = "".join(lines)
                return i + 2
        at = next((i for i, ln in enumerate(lines) if ln.startswith("stack:")), len(lines))
        lines.insert(at, f"{section}:\n" + entry)
        doc.text = "".join(lines)
        return at + 1

    def op_sensor_drop(self):
        doc = self.docs["spec"]
        lines = doc.text.splitlines(keepends=True)
        if doc.fmt == "stack":
            bl = [b for b in stack_statements(lines) if lines[b[0]].startswith("sensor")]
        else:
            sec = next((i for i, ln in enumerate(lines) if ln.startswith("sensors:")), None)
            if sec is None:
                return None
            bl = [b for b in yaml_blocks(lines) if b[0] > sec and indent_of(lines[b[0]]) == 2
                  and all(indent_of(lines[k]) > 0 or is_blank(lines[k]) for k in range(sec + 1, b[0] + 1))]
            if self.rng.random() < 0.3:
                bl = [b for b in yaml_blocks(lines) if b[0] == sec]
        if not bl:
            return None
        a, b = self.rng.choice(bl)
        gone = lines[a].strip()
        del lines[a:b + 1]
        doc.text = "".join(lines)
        return f"spec:{a + 1}: dropped sensor '{gone[:40]}'"

    def op_sensor_add(self):
        r, g = self.rng, self.gen
        doc = self.docs["spec"]
        kind = r.choice(self.schema["families"]["sensor"])
        name = r.choice(g.info.sensors) if g.info.sensors and r.random() < 0.15 else g.new_name("s")
        wild = self.wild
        if doc.fmt == "stack":
            line = self._insert_stack_statement(doc, f"sensor {name} = {g.call(kind, 'stack', wild)}", "sensor")
        else:
            line = self._yaml_section_insert(doc, "sensors", f"  {name}:\n    {g.call(kind, 'yaml', wild)}\n")
        g.info.sensors.append(name)
        desc = f"spec:{line}: added sensor {name} = {kind}"
        if r.random() < 0.6:
            task = r.choice(["velocity_damper", "velocity_damper", "protective_stop", "speed_separation"])
            desc += "; " + self._add_task(doc, task, force={"sensors": name})
        return desc

    def op_decl_add(self):
        r, g = self.rng, self.gen
        doc = self.docs["spec"]
        family = r.choice(["contact", "uncertainty", "reference", "reference"])
        kind = r.choice(self.schema["families"][family])
        existing = {"contact": g.info.contacts, "uncertainty": g.info.uncertainties,
                    "reference": list(g.info.references)}[family]
        name = r.choice(existing) if existing and r.random() < 0.15 else g.new_name(family[0])
        wild = self.wild
        section = {"contact": "contacts", "uncertainty": "uncertainties", "reference": "references"}[family]
        if doc.fmt == "stack":
            line = self._insert_stack_statement(doc, f"{family} {name} = {g.call(kind, 'stack', wild)}", "level")
        else:
            line = self._yaml_section_insert(doc, section, f"  {name}:\n    {g.call(kind, 'yaml', wild)}\n")
        if family == "contact":
            g.info.contacts.append(name)
        elif family == "uncertainty":
            g.info.uncertainties.append(name)
        else:
            g.info.references[name] = kind
        desc = f"spec:{line}: added {family} {name} = {kind}"
        if r.random() < 0.5:
            users = {"contact": ["friction_cone", "force_regularization", "equations_of_motion", "capture_point"],
                     "uncertainty": ["capture_point"],
                     "reference": ["posture", "frame_position", "frame_orientation", "com"]}[family]
            task = r.choice(users)
            key = {"friction_cone": "contacts", "force_regularization": "contacts", "equations_of_motion": "contacts",
                   "capture_point": "support" if family == "contact" else r.choice(["robust", "chance"]),
                   "posture": "reference", "frame_position": "target", "frame_orientation": "target",
                   "com": "target"}[task]
            desc += "; " + self._add_task(doc, task, force={key: name if key not in ("contacts", "support", "robust",
                                                                                      "chance") else f"[{name}]"})
        return desc

    def op_task_add(self):
        r = self.rng
        fam = self.schema["families"]["task"]
        classes = self.schema["classes"]
        mode = self.gen.info.mode
        fit = [k for k in fam if mode in classes[k].MODES]
        kind = r.choice(fit if r.random() < 0.8 else fam)
        return self._add_task(self.docs["spec"], kind)

    def _add_task(self, doc: Doc, kind: str, force: dict | None = None) -> str:
        r, g = self.rng, self.gen
        wild = self.wild
        pre = ""
        if kind in ("frame_position", "frame_orientation") and not force and "frame_target" not in \
                g.info.references.values() and r.random() < 0.8:
            name = g.new_name("goal")
            if doc.fmt == "stack":
                self._insert_stack_statement(doc, f"reference {name} = {g.call('frame_target', 'stack', False)}",
                                             "reference")
            else:
                entry = f"  {name}:\n    {g.call('frame_target', 'yaml', False)}\n"
                self._yaml_section_insert(doc, "references", entry)
            g.info.references[name] = "frame_target"
            pre = f"added reference {name} = frame_target; "
        name = None
        if kind in g.info.tasks and r.random() < 0.8:
            name = g.new_name("t")          # a second task of a kind needs its own label
        elif r.random() < 0.3:
            name = r.choice(list(g.info.tasks)) if g.info.tasks and r.random() < 0.3 else g.new_name("t")
        lines = doc.text.splitlines(keepends=True)
        if lines and not lines[-1].endswith("\n"):
            lines[-1] += "\n"
        if doc.fmt == "stack":
            call = g.call(kind, "stack", wild, force, name)
            inner = [a for a, b in stack_statements(lines) if indent_of(lines[a]) > 0]
            if inner and r.random() < 0.3:       # into a level block
                at = r.choice(inner)
                lines.insert(at, " " * indent_of(lines[at]) + call + "\n")
            else:
                tops = [a for a, _ in stack_statements(lines) if lines[a].startswith("level")]
                at = r.choice(tops + [len(lines)])
                hard = "hard " if r.random() < 0.1 else ""
                lines.insert(at, f"level {hard}{call}\n")
        else:
            call = g.call(kind, "yaml", wild, force, name)
            sec = next((i for i, ln in enumerate(lines) if ln.startswith("stack:")), None)
            if sec is None:
                lines.append(f"stack:\n  - {call}\n")
                at = len(lines) - 1
            else:
                items = [i for i in range(sec + 1, len(lines)) if re.match(r"^\s+- ", lines[i])]
                at = r.choice(items + [len(lines)]) if items else len(lines)
                ind = indent_of(lines[at]) if at < len(lines) else 2
                lines.insert(at, " " * ind + f"- {call}\n")
        doc.text = "".join(lines)
        g.info.tasks.setdefault(name or kind, kind)
        return f"spec:{at + 1}: {pre}added task {name + ' = ' if name else ''}{kind}"

    # -- parameters -------------------------------------------------------------------------
    def _class_of(self, c: Container):
        cl = self.schema["classes"]
        if c.owner in cl:
            return cl[c.owner]
        if c.owner in self.schema["list_items"]:
            return self.schema["list_items"][c.owner]
        if c.owner in self.schema["sections"]:
            return self.schema["sections"][c.owner]
        if c.owner in self.gen.info.tasks:                 # overrides: {label: {...}}
            return cl.get(self.gen.info.tasks[c.owner])
        if c.owner in self.gen.info.references:             # targets: {name: {...}}
            return self.schema["SC"].TargetSupply
        return None

    def _param(self, cls, key: str):
        if cls is not None:
            for f, p in self.schema["params_of"](cls):
                if f.name == key:
                    return p
        ps = self.schema["by_key"].get(key)
        return self.rng.choice(ps) if ps else None

    def _render_item(self, c: Container, key: str, value: str, indent: int = 0) -> str:
        if c.style == "block":
            return " " * indent + f"{key}: {value}\n"
        return f"{key}: {value}" if c.fmt == "yaml" else f"{key} {value}"

    def op_param_add(self):
        doc = self.pick_doc()
        cs = [c for c in containers(doc) if self._class_of(c) is not None]
        if not cs:
            return None
        c = self.rng.choice(cs)
        cls = self._class_of(c)
        if c.style == "flow":
            present = {item_key(doc.text, s, c.fmt) for s in c.items}
        else:
            lines = doc.text.splitlines()
            present = {lines[a].strip().split(":")[0] for a, _ in c.items}
        params = list(self.schema["params_of"](cls))
        if not params:
            return None
        fresh = [(f, p) for f, p in params if f.name not in present]
        f, p = self.rng.choice(fresh if fresh and self.rng.random() < 0.85 else params)
        v = self.gen.value(p, f.name, c.fmt, self.wild)
        if v is None:
            return None
        if c.style == "block":
            lines = doc.text.splitlines(keepends=True)
            if not c.items:
                return None
            first = c.items[0][0]
            lines.insert(first, self._render_item(c, f.name, v, indent_of(lines[first])))
            doc.text = "".join(lines)
            return f"{doc.role}:{first + 1}: added {f.name}: {v} to {c.owner}"
        item = self._render_item(c, f.name, v)
        inside = doc.text[c.start:c.end]
        if not inside.strip():
            doc.text = replace_span(doc.text, c.start, c.end, item)
        else:
            end = c.items[-1][1] if c.items else c.end
            doc.text = replace_span(doc.text, end, end, ", " + item)
        return f"{doc.role}:{line_of(doc.text, c.start)}: added {item} to {c.owner}"

    def op_param_drop(self):
        doc = self.pick_doc()
        cs = [c for c in containers(doc) if c.items]
        if not cs:
            return None
        c = self.rng.choice(cs)
        k = self.rng.randrange(len(c.items))
        if c.style == "block":
            lines = doc.text.splitlines(keepends=True)
            a, b = c.items[k]
            gone = lines[a].strip()
            del lines[a:b + 1]
            doc.text = "".join(lines)
            return f"{doc.role}:{a + 1}: dropped {gone[:40]!r} from {c.owner}"
        a, b = c.items[k]
        gone = doc.text[a:b]
        if k + 1 < len(c.items):
            b = c.items[k + 1][0]
        elif k > 0:
            a = c.items[k - 1][1]
        doc.text = replace_span(doc.text, a, b, "")
        return f"{doc.role}:{line_of(doc.text, a)}: dropped {gone[:40]!r} from {c.owner}"

    def op_param_value(self):
        doc = self.pick_doc()
        cs = [c for c in containers(doc) if c.items]
        if not cs:
            return None
        c = self.rng.choice(cs)
        cls = self._class_of(c)
        k = self.rng.randrange(len(c.items))
        text = doc.text
        if c.style == "block":
            lines = text.splitlines(keepends=True)
            a, b = c.items[k]
            m = re.match(r"^(\s*)([\w.\-]+):(\s*)(.*?)\s*(#.*)?$", lines[a].rstrip("\n"))
            if not m or b != a or not m.group(4):
                return None
            p = self._param(cls, m.group(2))
            v = self.gen.value(p, m.group(2), "yaml", self.wild) if p else None
            if v is None:
                return None
            lines[a] = f"{m.group(1)}{m.group(2)}: {v}\n"
            doc.text = "".join(lines)
            return f"{doc.role}:{a + 1}: {m.group(2)} {m.group(4)!r} -> {v!r}"
        a, b = c.items[k]
        key = item_key(text, (a, b), c.fmt)
        if key is None:                       # a positional argument: the class's positional parameter
            pos = [(f, p) for f, p in self.schema["params_of"](cls)] if cls else []
            pos = [(f, p) for f, p in pos if p.positional]
            if not pos or k != 0:
                return None
            f, p = pos[0]
            v = self.gen.value(p, f.name, c.fmt, self.wild)
            new = v
        else:
            p = self._param(cls, key)
            if p is None:
                return None
            v = self.gen.value(p, key, c.fmt, self.wild)
            new = self._render_item(c, key, v) if v is not None else None
        if new is None:
            return None
        old = text[a:b]
        doc.text = replace_span(text, a, b, new)
        return f"{doc.role}:{line_of(text, a)}: {old[:40]!r} -> {new[:60]!r}"

    # -- scenario sections ------------------------------------------------------------------
    def section_text(self, name: str, wild: bool) -> str | None:
        g, r = self.gen, self.rng
        SC = self.schema["SC"]
        node = lambda cls, force=None: g.node(cls, "yaml", wild, force)  # noqa: E731
        sensor = r.choice(g.info.sensors) if g.info.sensors else "skin"
        if name == "initial":
            p = dict((f.name, p) for f, p in self.schema["params_of"](SC.Initial))
            body = (f"q: {g.value(p['q'], 'q', 'yaml', wild)}" if r.random() < 0.7
                    else f"state: {g.value(p['state'], 'state', 'yaml', wild)}")
            return f"initial: {{{body}}}\n"
        if name in ("trajectory", "synthetic_distances", "model_errors", "fall", "floor"):
            force = {"sensor": sensor} if name == "synthetic_distances" and not wild else None
            if name == "trajectory" and not wild:
                refs = [n for n, k in g.info.references.items() if k in ("joint_trajectory", "cycle", "planned")]
                force = {"reference": r.choice(refs)} if refs else None
            return f"{name}: {node(self.schema['sections'][name], force)}\n"
        if name == "sensor_faults":
            return "sensor_faults:\n" + "".join(f"  - {node(SC.SensorFault, {'sensor': sensor})}\n"
                                                for _ in range(r.randint(1, 2)))
        if name == "perturbations":
            return "perturbations:\n" + "".join(f"  - push: {node(SC.Push)}\n" for _ in range(r.randint(1, 2)))
        if name == "phases":
            return "phases:\n" + "".join(f"  - {node(SC.Phase)}\n" for _ in range(r.randint(1, 2)))
        if name == "obstacles":
            out = "obstacles:\n"
            for _ in range(r.randint(1, 3)):
                kind = r.choice(self.schema["families"]["obstacle"])
                out += f"  - {kind}: {node(self.schema['classes'][kind])}\n"
            return out
        if name == "targets":
            refs = [n for n, k in g.info.references.items() if k == "frame_target"] or ["target"]
            return f"targets:\n  {r.choice(refs)}: {node(SC.TargetSupply)}\n"
        if name == "overrides":
            if not g.info.tasks:
                return None
            label = r.choice(list(g.info.tasks))
            cls = self.schema["classes"][g.info.tasks[label]]
            fs = [(f, p) for f, p in self.schema["params_of"](cls)]
            f, p = r.choice(fs)
            v = g.value(p, f.name, "yaml", wild)
            return None if v is None else f"overrides:\n  {label}: {{{f.name}: {v}}}\n"
        if name in ("duration", "timestep"):
            p = self.schema["params_of"](SC.Scenario)
            p = next(pp for f, pp in p if f.name == name)
            return f"{name}: {g.quantity(p, wild)}\n"
        if name == "seed":
            return f"seed: {r.choice([0, 1, 7, -1, 2 ** 53, 2 ** 64])}\n"
        return None

    def op_scenario_section(self):
        doc = self.docs.get("scenario")
        if doc is None:
            return None
        r = self.rng
        name = r.choice(["initial", "trajectory", "synthetic_distances", "model_errors", "fall", "floor",
                         "sensor_faults", "perturbations", "phases", "obstacles", "targets", "overrides",
                         "overrides", "duration", "timestep", "seed"])
        body = self.section_text(name, self.wild)
        if body is None:
            return None
        lines = doc.text.splitlines(keepends=True)
        if lines and not lines[-1].endswith("\n"):
            lines[-1] += "\n"
        at = next((i for i, ln in enumerate(lines) if re.match(rf"^{name}:", ln)), None)
        if at is not None and r.random() < 0.85:
            end = next(b for a, b in yaml_blocks(lines) if a == at)
            del lines[at:end + 1]
            what = "replaced"
        else:
            at = len(lines)
            what = "added"
        lines.insert(at, body)
        doc.text = "".join(lines)
        return f"scenario:{at + 1}: {what} section {name}: {body.strip()[:80]!r}"

    def op_scenario_drop(self):
        doc = self.docs.get("scenario")
        if doc is None:
            return None
        lines = doc.text.splitlines(keepends=True)
        tops = [(a, b) for a, b in yaml_blocks(lines) if indent_of(lines[a]) == 0]
        if not tops:
            return None
        a, b = self.rng.choice(tops)
        gone = lines[a].split(":")[0]
        del lines[a:b + 1]
        doc.text = "".join(lines)
        return f"scenario:{a + 1}: dropped section {gone}"


# =============================================================================================
# mutants
# =============================================================================================


class Corpus:
    """The bundled files, their pairs, the robots' names and the schema: everything a mutant is made from."""

    def __init__(self, log=print):
        self.schema = _schema()
        self.vocab = load_vocab()
        self.pairs, self.infos = base_pairs(log)
        self.specs = sorted({s for s, _ in self.pairs})
        self.scenarios_of = {s: [sc for ss, sc in self.pairs if ss == s and sc] for s in self.specs}
        self.texts = {}
        for s in self.specs:
            self.texts[s] = (SPECS / s).read_text(encoding="utf-8")
        for p in (SPECS / "scenarios").glob("*.yaml"):
            self.texts["scenarios/" + p.name] = p.read_text(encoding="utf-8")

    def mutant(self, seed: int, index: int) -> dict:
        """Mutant ``index`` of ``seed``: a function of the two only."""
        rng = random.Random(f"lexstack-mutant:{seed}:{index}")
        spec = rng.choice(self.specs)
        scs = self.scenarios_of[spec]
        scen = rng.choice(scs) if scs and rng.random() < 0.9 else None
        info = dataclasses.replace(self.infos[spec])
        info.sensors, info.contacts, info.uncertainties = list(info.sensors), list(info.contacts), \
            list(info.uncertainties)
        info.references, info.tasks = dict(info.references), dict(info.tasks)
        docs = {"spec": Doc("spec", "yaml" if spec.endswith(".yaml") else "stack", spec, self.texts[spec],
                            self.texts[spec])}
        if scen:
            name = "scenarios/" + scen
            docs["scenario"] = Doc("scenario", "yaml", name, self.texts[name], self.texts[name])
        gen = Gen(rng, self.vocab, info.robot, info, self.schema)
        ops = Mutator(rng, gen, docs, self.schema).mutate(rng.choices([1, 2, 3], [55, 30, 15])[0])
        return {"index": index, "spec": spec, "scenario": scen, "ops": ops, "json": rng.random() < 0.3,
                "files": {d.name: d.text for d in docs.values()},
                "originals": {d.name: d.original for d in docs.values()}}


def job_of(m: dict) -> dict:
    """What a worker needs to run a mutant."""
    return {"index": m["index"], "files": m["files"], "spec": m["spec"],
            "scenario": ("scenarios/" + m["scenario"]) if m["scenario"] else None, "json": m["json"]}


def diff_of(m: dict, n: int = 1) -> str:
    out = []
    for name, new in m["files"].items():
        old = m["originals"][name]
        if old != new:
            out += difflib.unified_diff(old.splitlines(keepends=True), new.splitlines(keepends=True),
                                        f"a/specs/{name}", f"b/{name}", n=n)
    return "".join(line if line.endswith("\n") else line + "\n\\ No newline at end of file\n" for line in out)


def changed_lines(m: dict) -> int:
    return sum(1 for line in diff_of(m, 0).splitlines() if line[:1] in "+-" and line[:3] not in ("+++", "---"))


# =============================================================================================
# running a mutant (in a worker process)
# =============================================================================================


class StepTimeout(BaseException):
    """A step ran past --timeout (a BaseException: lexstack's own ``except Exception`` does not catch it)."""


def _frame_sig(frames) -> str:
    """The innermost frame in lexstack's code (else the innermost): 'path:function:line'."""
    root = str(ROOT) + os.sep
    mine = [f for f in frames if f.filename.startswith(root) and "benchmarks" not in f.filename]
    f = (mine or list(frames) or [None])[-1]
    if f is None:
        return "?"
    return f"{f.filename.replace(root, '')}:{f.name}:{f.lineno}"


TB_FRAME_RE = re.compile(r'^\s*File "([^"]+)", line (\d+), in (\S+)', re.M)


def text_sig(tb: str) -> str:
    """'ExcType @ path:function:line' of the last traceback in ``tb``."""
    tb = tb[tb.rfind(TRACEBACK):]
    root = str(ROOT) + os.sep
    frames = [(f, int(n), fn) for f, n, fn in TB_FRAME_RE.findall(tb)]
    mine = [x for x in frames if x[0].startswith(root) and "benchmarks" not in x[0]]
    f = (mine or frames or [("?", 0, "?")])[-1]
    last = [ln for ln in tb.strip().splitlines() if ln and not ln.startswith(" ")]
    etype = last[-1].split(":")[0].strip() if last else "?"
    return f"{etype} @ {f[0].replace(root, '')}:{f[2]}:{f[1]}"


@contextlib.contextmanager
def fd_capture(path: Path):
    """Point file descriptors 1 and 2 at ``path`` (C libraries' and child processes' output)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    try:
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])


def _on_alarm(signum, frame):
    raise StepTimeout()


def lexstack_command() -> list[str]:
    exe = Path(sys.executable).with_name("lexstack")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "lexstack.cli"]


def _limit_memory(gb: float) -> None:
    import resource
    if gb > 0:
        lim = int(gb * 2 ** 30)
        resource.setrlimit(resource.RLIMIT_AS, (lim, lim))


def run_step(argv: list[str], cwd: Path, timeout: float, use_subprocess: bool, memory_gb: float) -> dict:
    """One ``lexstack`` command: exit code, whether it printed or raised a traceback, its signature."""
    t0 = time.monotonic()
    res = {"argv": argv, "rc": None, "status": "ok", "sig": None, "tail": ""}
    if use_subprocess:
        try:
            p = subprocess.run(lexstack_command() + argv, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                               preexec_fn=lambda: _limit_memory(memory_gb), stdin=subprocess.DEVNULL)
            res["rc"], text = p.returncode, p.stdout + p.stderr
        except subprocess.TimeoutExpired as exc:
            res["rc"], text = None, (exc.stdout or b"").decode(errors="replace") + \
                (exc.stderr or b"").decode(errors="replace")
            res.update(status="timeout", sig="timeout (subprocess killed)")
    else:
        from lexstack.cli import main
        out, err = io.StringIO(), io.StringIO()
        cap = cwd / ".fd-output"
        exc_text = None
        with fd_capture(cap), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            previous = signal.signal(signal.SIGALRM, _on_alarm)
            signal.setitimer(signal.ITIMER_REAL, timeout)
            try:
                res["rc"] = main(list(argv))
            except SystemExit as exc:
                res["rc"] = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            except StepTimeout:
                frames = traceback.extract_tb(sys.exc_info()[2])
                res.update(status="timeout", sig=f"timeout after {timeout:g} s", where=_frame_sig(frames))
                exc_text = traceback.format_exc()
            except BaseException as exc:      # anything that escapes main is the finding
                exc_text = traceback.format_exc()
                res.update(status="exception",
                           sig=f"{type(exc).__name__} @ {_frame_sig(traceback.extract_tb(exc.__traceback__))}")
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
                signal.signal(signal.SIGALRM, previous)
        text = out.getvalue() + err.getvalue() + cap.read_text(errors="replace")
        if exc_text:
            text += "\n" + exc_text
    res["seconds"] = round(time.monotonic() - t0, 3)
    if res["status"] == "ok":
        if TRACEBACK in text:
            res.update(status="traceback", sig=text_sig(text))
        elif res["rc"] not in GOOD_EXITS:
            res.update(status="bad-exit", sig=f"exit code {res['rc']}")
    errors = [ln for ln in text.splitlines() if ": error: " in ln or ln.startswith("lexstack ")]
    res["error"] = re.sub(r"^.*?error: ", "", errors[0])[:160] if errors else None
    if res["status"] != "ok":
        i = text.rfind(TRACEBACK)
        res["tail"] = "\n".join((text[i:] if i >= 0 else text).strip().splitlines()[-40:])
    else:
        res["tail"] = "\n".join(text.strip().splitlines()[-3:])
    return res


def execute(job: dict, base: Path, timeout: float, use_subprocess: bool, memory_gb: float) -> dict:
    """Write a mutant's files under ``base`` and run check, then (if accepted) run --duration 0."""
    folder = base / "m"
    if folder.exists():
        shutil.rmtree(folder)
    (folder / "scenarios").mkdir(parents=True)
    (folder / "robots").symlink_to(SPECS / "robots")
    for name, text in job["files"].items():
        (folder / name).write_text(text, encoding="utf-8")
    spec = str(folder / job["spec"])
    scen = str(folder / job["scenario"]) if job["scenario"] else None
    steps = [run_step(["check", spec] + ([scen] if scen else []), base, timeout, use_subprocess, memory_gb)]
    steps[0]["step"] = "check"
    if steps[0]["status"] == "ok" and steps[0]["rc"] == 0:
        argv = ["run", spec, "--duration", "0"] + (["--scenario", scen] if scen else []) + \
            (["--json"] if job["json"] else [])
        steps.append(run_step(argv, base, timeout, use_subprocess, memory_gb))
        steps[-1]["step"] = "run"
    bad = next((s for s in steps if s["status"] != "ok"), None)
    return {"index": job["index"], "steps": steps, "accepted": steps[0]["rc"] == 0 and steps[0]["status"] == "ok",
            "run_rc": steps[1]["rc"] if len(steps) > 1 else None, "failed": bad is not None,
            "sig": f"{bad['step']}: {bad['sig']}" if bad else None, "restart": any(s["status"] == "timeout"
                                                                                   for s in steps)}


def worker_main(conn, wid: int, opts: dict) -> None:
    """A worker: runs the jobs it receives until told to stop (None) or a step timed out."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    base = Path(opts["scratch"]) / f"w{wid}"
    base.mkdir(parents=True, exist_ok=True)
    os.chdir(base)
    fh = open(base / "faulthandler.txt", "w")
    faulthandler.enable(file=fh)
    if not opts["subprocess"]:
        _limit_memory(opts["memory_gb"])
        import lexstack.cli  # noqa: F401 -- import once, before the first job's clock starts
    done = 0
    while True:
        try:
            job = conn.recv()
        except EOFError:
            break
        if job is None:
            break
        fh.seek(0)
        fh.truncate()
        faulthandler.dump_traceback_later(opts["hard_timeout"] - 5, file=fh)
        res = execute(job, base, opts["timeout"], opts["subprocess"], opts["memory_gb"])
        faulthandler.cancel_dump_traceback_later()
        done += 1
        res["restart"] = res["restart"] or done >= opts["recycle"]
        conn.send(res)
        if res["restart"]:
            break


class Worker:
    """A supervised worker process (ended by its own PID on a hang, then replaced)."""

    def __init__(self, wid: int, opts: dict):
        self.wid, self.opts = wid, opts
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=worker_main, args=(child, wid, opts), daemon=True)
        self.proc.start()
        child.close()
        self.job, self.started = None, 0.0

    def submit(self, job: dict) -> None:
        self.job, self.started = job, time.monotonic()
        self.conn.send(job)

    def faulthandler_text(self) -> str:
        p = Path(self.opts["scratch"]) / f"w{self.wid}" / "faulthandler.txt"
        try:
            return p.read_text(errors="replace")
        except OSError:
            return ""

    def stop(self, kill: bool = False) -> None:
        if kill and self.proc.is_alive():
            os.kill(self.proc.pid, signal.SIGKILL)
        else:
            with contextlib.suppress(OSError, BrokenPipeError):
                self.conn.send(None)
        self.proc.join(10)
        if self.proc.is_alive():
            os.kill(self.proc.pid, signal.SIGKILL)
            self.proc.join(5)
        self.conn.close()


def dead_worker_result(w: Worker, hang: bool) -> dict:
    """The record of a job whose worker hung (no answer within the hard timeout) or died."""
    dump = w.faulthandler_text()
    sig_frame = text_sig("Traceback (most recent call last):\n" + dump.replace("File", "  File")) if dump else "?"
    where = sig_frame.split("@", 1)[-1].strip()
    if hang:
        sig, status = f"hang (killed after {w.opts['hard_timeout']:.0f} s) @ {where}", "hang"
    else:
        sig, status = f"worker died, exit code {w.proc.exitcode} @ {where}", "crash"
    step = {"step": "?", "status": status, "sig": sig, "rc": w.proc.exitcode, "tail": dump[-4000:], "argv": []}
    return {"index": w.job["index"], "steps": [step], "accepted": None, "run_rc": None, "failed": True,
            "sig": sig, "restart": True}


class Pool:
    """K supervised workers; ``map`` yields each job's result as it comes."""

    def __init__(self, k: int, opts: dict):
        self.opts = opts
        self.workers = [Worker(i, opts) for i in range(k)]

    def map(self, jobs, deadline: float | None = None):
        jobs = iter(jobs)
        pending = True
        while True:
            for i, w in enumerate(self.workers):
                if w.job is None and pending and (deadline is None or time.monotonic() < deadline):
                    job = next(jobs, None)
                    if job is None:
                        pending = False
                    else:
                        w.submit(job)
            busy = [w for w in self.workers if w.job is not None]
            if not busy:
                return
            ready = wait_connections([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=1.0)
            for i, w in enumerate(self.workers):
                if w.job is None:
                    continue
                res = None
                if w.conn in ready:
                    try:
                        res = w.conn.recv()
                    except (EOFError, OSError):
                        res = None
                if res is None and (w.proc.sentinel in ready or not w.proc.is_alive()):
                    w.proc.join(5)
                    res = dead_worker_result(w, hang=False)
                elif res is None and time.monotonic() - w.started > self.opts["hard_timeout"]:
                    os.kill(w.proc.pid, signal.SIGKILL)
                    w.proc.join(5)
                    res = dead_worker_result(w, hang=True)
                if res is None:
                    continue
                w.job = None
                if res["restart"]:
                    w.stop(kill=not w.proc.is_alive() or res["steps"][-1]["status"] in ("hang", "crash"))
                    self.workers[i] = Worker(w.wid, self.opts)
                yield res

    def close(self) -> None:
        for w in self.workers:
            with contextlib.suppress(Exception):
                w.stop(kill=w.job is not None)


# =============================================================================================
# minimising and confirming
# =============================================================================================


def minimise(m: dict, sig: str, pool: Pool, budget: int = 40) -> tuple[dict, int]:
    """Revert the mutant's changed hunks one at a time while the failure keeps signature ``sig``."""
    tries = 0
    changed = True
    while changed and tries < budget:
        changed = False
        for name in list(m["files"]):
            old = m["originals"][name].splitlines(keepends=True)
            new = m["files"][name].splitlines(keepends=True)
            ops = [op for op in difflib.SequenceMatcher(None, old, new, autojunk=False).get_opcodes()
                   if op[0] != "equal"]
            if len(ops) <= 1 and sum(1 for n in m["files"] if m["files"][n] != m["originals"][n]) <= 1:
                continue
            hunks = [(i1, i2, j1, j2) for _, i1, i2, j1, j2 in reversed(ops)]
            hunks += [(i1 + d, i1 + d + 1, j1 + d, j1 + d + 1) for tag, i1, i2, j1, j2 in ops
                      if tag == "replace" and i2 - i1 == j2 - j1 > 1 for d in range(i2 - i1)]
            for i1, i2, j1, j2 in hunks:
                if tries >= budget:
                    break
                cand = new[:j1] + old[i1:i2] + new[j2:]
                trial = {**m, "files": {**m["files"], name: "".join(cand)}}
                if trial["files"] == m["originals"]:
                    continue
                tries += 1
                res = next(pool.map([job_of(trial)]))
                if res["failed"] and res["sig"] == sig:
                    m, changed = trial, True
                    break
            if changed:
                break
    return m, tries


def save_mutant(m: dict, folder: Path, res: dict | None = None) -> dict:
    """Write a mutant's files (with a robots/ link) and its diff; returns the commands that replay it."""
    if folder.exists():
        shutil.rmtree(folder)
    (folder / "scenarios").mkdir(parents=True)
    (folder / "robots").symlink_to(SPECS / "robots")
    for name, text in m["files"].items():
        (folder / name).write_text(text, encoding="utf-8")
    (folder / "mutant.diff").write_text(diff_of(m), encoding="utf-8")
    meta = {k: m[k] for k in ("index", "spec", "scenario", "ops", "json")}
    if res is not None:
        meta["result"] = res
    (folder / "mutant.json").write_text(json.dumps(meta, indent=1, default=str), encoding="utf-8")
    spec = folder / m["spec"]
    scen = folder / "scenarios" / m["scenario"] if m["scenario"] else None
    check = ["check", str(spec)] + ([str(scen)] if scen else [])
    run = ["run", str(spec), "--duration", "0"] + (["--scenario", str(scen)] if scen else []) + \
        (["--json"] if m["json"] else [])
    return {"check": check, "run": run}


def confirm(cmds: dict, step: str, timeout: float, memory_gb: float) -> dict:
    """Re-run the failing step (and the check before it) as ``lexstack`` subprocesses."""
    out = {}
    for name in (["check"] if step == "check" else ["check", "run"]):
        r = run_step(cmds[name], SCRATCH, timeout, True, memory_gb)
        out[name] = {"rc": r["rc"], "status": r["status"], "sig": r["sig"], "seconds": r["seconds"],
                     "tail": r["tail"]}
    return out


# =============================================================================================
# the command
# =============================================================================================


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--count", type=int, default=10000, help="mutants to try (default 10000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--start", type=int, default=0, help="index of the first mutant")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--json", metavar="PATH", help="write the results here (also every minute while running)")
    p.add_argument("--keep", metavar="DIR", help="save each failing mutant's files here (at most --keep-per-class)")
    p.add_argument("--keep-per-class", type=int, default=20)
    p.add_argument("--timeout", type=float, default=60.0, help="seconds per step before it counts as a hang")
    p.add_argument("--time-limit", type=float, default=None, help="stop starting mutants after this many seconds")
    p.add_argument("--subprocess", action="store_true", help="run every step as a `lexstack` process")
    p.add_argument("--memory-gb", type=float, default=8.0, help="address-space limit of a step (0: none)")
    p.add_argument("--recycle", type=int, default=400, help="replace a worker after this many mutants")
    p.add_argument("--no-minimise", action="store_true")
    p.add_argument("--no-confirm", action="store_true", help="do not re-run each class's mutant as subprocesses")
    p.add_argument("--only", type=int, metavar="INDEX", help="print mutant INDEX (its ops and diff) and run it")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)

    def log(*a):
        if not args.quiet:
            print(*a, file=sys.stderr, flush=True)

    SCRATCH.mkdir(parents=True, exist_ok=True)
    t_setup = time.monotonic()
    corpus = Corpus(log)
    opts = {"scratch": str(SCRATCH / f"run-{os.getpid()}"), "timeout": args.timeout, "subprocess": args.subprocess,
            "memory_gb": args.memory_gb, "hard_timeout": 2 * args.timeout + 30, "recycle": args.recycle}

    if args.only is not None:
        m = corpus.mutant(args.seed, args.only)
        print(f"mutant {m['index']}: {m['spec']} + {m['scenario']}\n  " + "\n  ".join(m["ops"]))
        print(diff_of(m, 2))
        base = Path(opts["scratch"]) / "only"
        base.mkdir(parents=True, exist_ok=True)
        res = execute(job_of(m), base, args.timeout, args.subprocess, args.memory_gb)
        for s in res["steps"]:
            print(f"{s['step']}: rc {s['rc']} {s['status']} {s['sig'] or ''} ({s['seconds']} s)\n{s['tail']}\n")
        return 1 if res["failed"] else 0

    pool = Pool(args.workers, opts)
    totals = Counter()
    op_stats: dict[str, Counter] = defaultdict(Counter)
    rejections: dict[str, Counter] = defaultdict(Counter)
    classes: dict[str, dict] = {}
    mutants: dict[int, dict] = {}
    failures = []
    t0 = time.monotonic()
    last_save = t0
    deadline = t0 + args.time_limit if args.time_limit else None
    keep = Path(args.keep) if args.keep else None

    def jobs():
        for i in range(args.start, args.start + args.count):
            m = corpus.mutant(args.seed, i)
            mutants[i] = m
            yield job_of(m)

    def summary(final: bool) -> dict:
        wall = time.monotonic() - t0
        return {
            "config": {k: getattr(args, k) for k in ("count", "seed", "start", "workers", "timeout", "time_limit",
                                                     "subprocess", "memory_gb")},
            "base_pairs": corpus.pairs, "wall_s": round(wall, 1), "setup_s": round(t0 - t_setup, 1),
            "mutants_per_s": round(totals["mutants"] / wall, 3) if wall > 0 else None, "final": final,
            "totals": dict(totals),
            "ops": {k: {**v, "top_rejections": dict(rejections[k].most_common(8))}
                    for k, v in sorted(op_stats.items())},
            "classes": sorted(classes.values(), key=lambda c: -c["count"]),
            "failures": failures,
        }

    def write_json(final: bool) -> None:
        if args.json:
            Path(args.json).write_text(json.dumps(summary(final), indent=1, default=str), encoding="utf-8")

    interrupted = False
    try:
        for res in pool.map(jobs(), deadline):
            m = mutants.pop(res["index"])
            totals["mutants"] += 1
            if res["accepted"]:
                totals["accepted_by_check"] += 1
                rc = res["run_rc"]
                totals[f"run_exit_{rc}" if isinstance(rc, int) else "run_raised_or_timed_out"] += 1
            elif res["steps"][0]["status"] == "ok":
                totals[f"check_exit_{res['steps'][0]['rc']}"] += 1
            reason = None
            if res["steps"][0]["status"] == "ok" and not res["accepted"]:
                reason = re.sub(r"'[^']*'", "'X'", res["steps"][0].get("error") or "?")
                reason = re.sub(r"-?\d[\d.e+-]*", "N", reason)[:100]
            elif len(res["steps"]) > 1 and res["steps"][1]["status"] == "ok" and res["run_rc"] != 0:
                reason = "run: " + re.sub(r"'[^']*'", "'X'", res["steps"][1].get("error") or "?")[:100]
            for op in m["ops"]:
                kind = op.split(":")[0]
                op_stats[kind]["mutants"] += 1
                op_stats[kind]["accepted"] += bool(res["accepted"])
                op_stats[kind]["failed"] += bool(res["failed"])
                if reason:
                    rejections[kind][reason] += 1
            if res["failed"]:
                step = next(s for s in res["steps"] if s["status"] != "ok")
                totals[{"exception": "tracebacks", "traceback": "tracebacks", "timeout": "timeouts",
                        "hang": "timeouts", "bad-exit": "bad_exits", "crash": "bad_exits"}[step["status"]]] += 1
                totals["failed"] += 1
                sig = res["sig"]
                failures.append({"index": res["index"], "sig": sig, "spec": m["spec"], "scenario": m["scenario"],
                                 "ops": m["ops"], "changed_lines": changed_lines(m)})
                c = classes.setdefault(sig, {"sig": sig, "status": step["status"], "step": step["step"], "count": 0,
                                             "indices": [], "best": None})
                c["count"] += 1
                c["indices"].append(res["index"])
                n = changed_lines(m)
                if c["best"] is None or n < c["best"]["changed_lines"]:
                    c["best"] = {"index": res["index"], "changed_lines": n, "tail": step["tail"], "mutant": m}
                if c["count"] == 1:
                    log(f"  NEW [{res['index']}] {sig}")
                if keep is not None and c["count"] <= args.keep_per_class:
                    save_mutant(m, keep / f"{res['index']:06d}", res)
            if totals["mutants"] % 50 == 0:
                wall = time.monotonic() - t0
                log(f"[{totals['mutants']}/{args.count}] {wall:.0f} s, {totals['mutants'] / wall:.2f}/s, accepted "
                    f"{totals['accepted_by_check']}, failed {totals['failed']} in {len(classes)} class(es)")
            if time.monotonic() - last_save > 60:
                write_json(False)
                last_save = time.monotonic()
    except KeyboardInterrupt:
        interrupted = True
        log("interrupted: stopping the workers")
    wall = time.monotonic() - t0

    # one mutant per class: minimised, saved, confirmed as subprocesses
    reports = []
    if not interrupted:
        for n, c in enumerate(sorted(classes.values(), key=lambda c: -c["count"]), 1):
            best = c["best"]
            m = best["mutant"]
            tries = 0
            # the code may have changed since (or the failure be flaky): minimise only what still fails
            res = next(pool.map([job_of(m)]))
            reproduced = res["failed"] and res["sig"] == c["sig"]
            if reproduced and not args.no_minimise and c["status"] not in ("hang", "crash", "timeout"):
                m, tries = minimise(m, c["sig"], pool)
                res = next(pool.map([job_of(m)]))
                reproduced = res["failed"] and res["sig"] == c["sig"]
            folder = SCRATCH / "classes" / f"{n:02d}-{m['index']:06d}"
            cmds = save_mutant(m, folder, res)
            step = next((s for s in res["steps"] if s["status"] != "ok"), res["steps"][-1])
            tail = step["tail"] if reproduced else best["tail"]     # else: the traceback as first seen
            rep = {"n": n, "sig": c["sig"], "count": c["count"], "status": c["status"], "index": m["index"],
                   "ops": m["ops"], "spec": m["spec"], "scenario": m["scenario"], "minimise_tries": tries,
                   "reproduced_at_end": reproduced, "diff": diff_of(m),
                   "command": "lexstack " + " ".join(cmds[c["step"] if c["step"] in cmds else "run"]),
                   "check_command": "lexstack " + " ".join(cmds["check"]), "folder": str(folder),
                   "tail": "\n".join(tail.splitlines()[-15:]), "examples": c["indices"][:10]}
            if not args.no_confirm and not args.subprocess:
                rep["subprocess"] = confirm(cmds, c["step"], args.timeout, args.memory_gb)
            reports.append(rep)
            c.pop("best", None)
            c["report"] = rep
    pool.close()
    write_json(True)

    print(f"\n{totals['mutants']} mutants in {wall:.0f} s ({totals['mutants'] / max(wall, 1e-9):.2f}/s, "
          f"{'subprocess' if args.subprocess else 'in-process'}, {args.workers} worker(s), seed {args.seed})")
    print(f"  accepted by check: {totals['accepted_by_check']}  run exits: "
          + ", ".join(f"{k[9:]}: {v}" for k, v in sorted(totals.items()) if k.startswith("run_exit_")))
    print(f"  failed: {totals['failed']} (tracebacks {totals['tracebacks']}, timeouts {totals['timeouts']}, "
          f"bad exits {totals['bad_exits']}) in {len(classes)} distinct class(es)")
    for rep in reports:
        print(f"\n=== class {rep['n']}: {rep['sig']}  ({rep['count']} mutant(s), e.g. {rep['examples'][:5]})")
        print(f"mutant {rep['index']} ({rep['spec']} + {rep['scenario']}; ops before minimising: "
              + "; ".join(rep["ops"]) + ")")
        if not rep["reproduced_at_end"]:
            print("NOT reproduced when re-run at the end (code changed, or flaky): not minimised; the traceback "
                  "below is the one first seen")
        print(rep["diff"].rstrip())
        print(f"$ {rep['check_command']}\n$ {rep['command']}")
        print(rep["tail"])
        if "subprocess" in rep:
            print("subprocess: " + ", ".join(f"{k} rc {v['rc']} {v['status']}" for k, v in rep["subprocess"].items()))
    return 1 if classes else 0


if __name__ == "__main__":
    sys.exit(main())
