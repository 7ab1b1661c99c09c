"""Assemble a :class:`~lexstack.dsl.spec.Spec` from either front-end and check it.

Checks done here need no robot model: schema, units, ranges, duplicate names,
references to undeclared sensors / contacts / uncertainties / references, control
mode and base type compatibility, an empty stack. Checks against the robot model
(link, frame and joint names) live in :mod:`lexstack.compiler.resolve`.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Iterable

from . import spec as S
from .errors import Reporter, SourceLoc, SourceText, SpecError, read_source
from .schema import SECTION_REFERS, decode, params_of
from .syntax import RESERVED_WORDS, Syn, SynArg, SynBool, SynCall, SynList, SynMap, SynName, SynString
from .text_frontend import parse_text
from .yaml_frontend import parse_yaml

TEXT_SUFFIXES = (".stack",)
YAML_SUFFIXES = (".stack.yaml", ".stack.yml", ".yaml", ".yml")

YAML_SECTIONS = ("robot", "control", "sensors", "contacts", "uncertainties", "references", "stack")


def spec_format(path: str | Path) -> str:
    """'stack' (text form) or 'yaml', decided by the file name."""
    name = str(path)
    if name.endswith(TEXT_SUFFIXES):
        return "stack"
    if name.endswith(YAML_SUFFIXES):
        return "yaml"
    raise SpecError([_diag(SourceLoc(name, 0, 0), "unknown spec file type",
                           "a file ending in .stack (text form) or .stack.yaml (YAML form)")])


def _diag(loc, message, expected=None):
    from .errors import Diagnostic
    return Diagnostic(loc, message, expected)


def load_spec(path: str | Path) -> S.Spec:
    """Read and check a spec file (text or YAML form, by its suffix)."""
    fmt = spec_format(path)
    return parse_spec(read_source(path), fmt)


def parse_spec(source: SourceText, fmt: str) -> S.Spec:
    """Parse spec text in format ``stack`` or ``yaml``; raises SpecError on any problem."""
    rep = Reporter(source)
    builder = _Builder(rep, source)
    if fmt == "stack":
        builder.from_text(parse_text(source))
    elif fmt == "yaml":
        builder.from_yaml(parse_yaml(source))
    else:
        raise ValueError(f"unknown spec format {fmt!r}")
    rep.raise_if_any()
    spec = builder.build()
    rep.raise_if_any()
    validate(spec, rep)
    rep.raise_if_any()
    return spec


def as_call(syn: Syn, rep: Reporter, what: str, kinds: Iterable[str]) -> SynCall | None:
    """A call from text, or a one-key YAML mapping ``{kind: {params}}`` / ``{kind: value}``."""
    kinds = tuple(kinds)
    if isinstance(syn, SynCall):
        call = syn
    elif isinstance(syn, SynMap) and len(syn.entries) == 1:
        e = syn.entries[0]
        if isinstance(e.value, SynMap):
            call = SynCall(e.key_loc, e.key, (), e.value.entries, mapping=True)
        elif isinstance(e.value, SynString) and e.value.value == "" and not e.value.quoted:
            call = SynCall(e.key_loc, e.key, (), (), mapping=True)
        else:
            call = SynCall(e.key_loc, e.key, (e.value,), (), mapping=True)
    elif isinstance(syn, SynName) and syn.value in kinds:
        call = SynCall(syn.loc, syn.value, (), (), mapping=True)
    else:
        shown = " or ".join(kinds[:4]) + (" ..." if len(kinds) > 4 else "")
        rep.error(syn.loc, f"{what} must be one of {shown}, got {syn.describe()}",
                  expected="{kind: {parameters}}" if isinstance(syn, SynMap) else "kind(parameters)",
                  choices=kinds)
        return None
    if call.kind not in kinds:
        rep.error(call.loc, f"unknown {what} '{call.kind}'", expected=_a(what), choices=kinds, near=call.kind)
        return None
    return call


class _Builder:
    def __init__(self, rep: Reporter, source: SourceText):
        self.rep = rep
        self.source = source
        self.robot: S.Robot | None = None
        self.control: S.Control | None = None
        self.sensors: list = []
        self.contacts: list = []
        self.uncertainties: list = []
        self.references: list = []
        self.levels: list[S.Level] = []
        self.first_loc = SourceLoc(source.name, 1, 1)
        self._robot_loc: SourceLoc | None = None
        self._control_loc: SourceLoc | None = None

    def _decode(self, cls, syn, what, extra=None):
        return decode(cls, syn, self.rep, what, extra=extra)

    # -- robot / control ----------------------------------------------------------------
    def set_robot(self, syn: Syn, loc: SourceLoc) -> None:
        if self._robot_loc is not None:
            self.rep.error(loc, f"robot declared twice (first at line {self._robot_loc.line})")
            return
        self._robot_loc = loc
        self.robot = self._decode(S.Robot, syn, "robot")

    def set_control(self, syn: Syn, loc: SourceLoc) -> None:
        if self._control_loc is not None:
            self.rep.error(loc, f"control declared twice (first at line {self._control_loc.line})")
            return
        self._control_loc = loc
        self.control = self._decode(S.Control, syn, "control")

    # -- named declarations -------------------------------------------------------------
    def declare(self, section: str, name: str, name_loc: SourceLoc, syn: Syn) -> None:
        kinds = {"sensor": S.SENSOR_KINDS, "contact": S.CONTACT_KINDS, "uncertainty": S.UNCERTAINTY_KINDS,
                 "reference": S.REFERENCE_KINDS}[section]
        what = {"sensor": "sensor kind", "contact": "contact kind", "uncertainty": "uncertainty kind",
                "reference": "reference kind"}[section]
        by_kind = {k.KIND: k for k in kinds}
        call = as_call(syn, self.rep, what, tuple(by_kind))
        if call is None:
            return
        node = self._decode(by_kind[call.kind], call, f"{section} '{name}'", extra={"name": name})
        if node is None:
            return
        node = _with_name_loc(node, name_loc)
        {"sensor": self.sensors, "contact": self.contacts, "uncertainty": self.uncertainties,
         "reference": self.references}[section].append(node)

    # -- tasks and levels ---------------------------------------------------------------
    def task(self, syn: Syn, name: tuple[str, SourceLoc] | None) -> S.Task | None:
        call = as_call(syn, self.rep, "task kind", tuple(S.TASKS_BY_KIND))
        if call is None:
            return None
        keywords = list(call.keywords)
        for kw in list(keywords):
            if kw.key == "name":
                keywords.remove(kw)
                if name is not None:
                    self.rep.error(kw.key_loc, "task named twice")
                    return None
                if not isinstance(kw.value, (SynName, SynString)):
                    self.rep.error(kw.value.loc, f"a task name must be a plain name, got {kw.value.describe()}")
                    return None
                name = (kw.value.value, kw.value.loc)
        call = SynCall(call.loc, call.kind, call.positional, tuple(keywords), call.mapping)
        extra = {"name": name[0] if name else None}
        node = self._decode(S.TASKS_BY_KIND[call.kind], call, f"task '{name[0] if name else call.kind}'", extra)
        if node is not None and name is not None:
            node = _with_name_loc(node, name[1])
        return node

    def level(self, loc: SourceLoc, hard: bool, name: tuple[str, SourceLoc] | None, tasks: list) -> None:
        if not tasks:
            self.rep.error(loc, "a level needs at least one task")
            return
        if any(t is None for t in tasks):
            return
        lvl = S.Level(loc=loc, name=name[0] if name else None, hard=hard, tasks=tuple(tasks),
                      field_locs=((("name", name[1]),) if name else ()))
        self.levels.append(lvl)

    # -- front-end specific walkers -----------------------------------------------------
    def from_text(self, statements: list) -> None:
        for kind, loc, payload in statements:
            if kind == "robot":
                self.set_robot(_args_call("robot", loc, payload), loc)
            elif kind == "control":
                self.set_control(_args_call("control", loc, payload), loc)
            elif kind == "level":
                tasks = [self.task(t["call"], t["name"]) for t in payload["tasks"]]
                self.level(loc, payload["hard"], payload["name"], tasks)
            else:
                name, name_loc, value = payload
                self.declare(kind, name, name_loc, value)

    def from_yaml(self, root: Syn | None) -> None:
        if root is None:
            self.rep.error(self.first_loc, "empty spec file", expected="a YAML mapping with robot, control and stack")
            return
        if not isinstance(root, SynMap):
            self.rep.error(root.loc, f"a spec must be a YAML mapping, got {root.describe()}",
                           choices=YAML_SECTIONS)
            return
        for e in root.entries:
            if e.key not in YAML_SECTIONS:
                self.rep.error(e.key_loc, f"unknown section '{e.key}'", expected="a spec section",
                               choices=YAML_SECTIONS, near=e.key)
        robot = root.get("robot")
        if robot is not None:
            self.set_robot(robot.value, robot.key_loc)
        control = root.get("control")
        if control is not None:
            self.set_control(control.value, control.key_loc)
        for section, single in (("sensors", "sensor"), ("contacts", "contact"),
                                ("uncertainties", "uncertainty"), ("references", "reference")):
            entry = root.get(section)
            if entry is None:
                continue
            if not isinstance(entry.value, SynMap):
                self.rep.error(entry.value.loc, f"'{section}' must map names to declarations, got "
                                                f"{entry.value.describe()}",
                               expected=f"{section}: {{name: {{kind: {{...}}}}}}")
                continue
            for d in entry.value.entries:
                self.declare(single, d.key, d.key_loc, d.value)
        stack = root.get("stack")
        if stack is not None:
            if not isinstance(stack.value, SynList):
                self.rep.error(stack.value.loc, f"'stack' must be a list of levels, got {stack.value.describe()}")
                return
            for item in stack.value.items:
                self._yaml_level(item)

    def _yaml_level(self, item: Syn) -> None:
        if isinstance(item, SynMap) and item.get("tasks") is None and (item.get("level") is not None
                                                                     or item.get("hard") is not None):
            # '- level: NAME' (or '- hard: true') is a level, not a task kind: its tasks are missing
            v = item.get("level").value if item.get("level") is not None else None
            named = f"level '{v.value}'" if isinstance(v, (SynName, SynString)) else "this level"
            self.rep.error(item.loc, f"{named} has no 'tasks'",
                           expected="- {level: NAME, tasks: [- kind: {...}, ...]}",
                           hint="list its tasks under 'tasks:', indented below 'level:'")
            return
        if isinstance(item, SynMap) and item.get("tasks") is not None:
            allowed = ("level", "hard", "tasks")
            ok = True
            for e in item.entries:
                if e.key not in allowed:
                    self.rep.error(e.key_loc, f"unknown level key '{e.key}'", choices=allowed, near=e.key)
                    ok = False
            name = None
            if item.get("level") is not None:
                v = item.get("level").value
                if isinstance(v, (SynName, SynString)):
                    name = (v.value, v.loc)
                else:
                    self.rep.error(v.loc, f"a level name must be a plain name, got {v.describe()}")
                    ok = False
            hard = False
            if item.get("hard") is not None:
                v = item.get("hard").value
                if isinstance(v, SynBool):
                    hard = v.value
                else:
                    self.rep.error(v.loc, f"'hard' must be true or false, got {v.describe()}")
                    ok = False
            tasks_syn = item.get("tasks").value
            if not isinstance(tasks_syn, SynList):
                self.rep.error(tasks_syn.loc, f"'tasks' must be a list of tasks, got {tasks_syn.describe()}")
                return
            tasks = [self.task(t, None) for t in tasks_syn.items]
            if ok:
                self.level(item.loc, hard, name, tasks)
            return
        self.level(item.loc, False, None, [self.task(item, None)])

    def build(self) -> S.Spec:
        if self.robot is None and self._robot_loc is None:
            self.rep.error(self.first_loc, "missing robot declaration",
                           expected="'robot ur5' (text) or 'robot: {model: ur5}' (YAML)")
        if self.control is None and self._control_loc is None:
            self.rep.error(self.first_loc, "missing control declaration",
                           expected="'control velocity, dt 10 ms' (text) or "
                                    "'control: {mode: velocity, dt: 10 ms}' (YAML)")
        return S.Spec(loc=self.first_loc, robot=self.robot, control=self.control, sensors=tuple(self.sensors),
                      contacts=tuple(self.contacts), uncertainties=tuple(self.uncertainties),
                      references=tuple(self.references), levels=tuple(self.levels))


def _args_call(kind: str, loc: SourceLoc, args: list) -> SynCall:
    positional = tuple(a for a in args if not isinstance(a, SynArg))
    keywords = tuple(a for a in args if isinstance(a, SynArg))
    return SynCall(loc, kind, positional, keywords)


def _with_name_loc(node, name_loc: SourceLoc):
    import dataclasses
    return dataclasses.replace(node, field_locs=node.field_locs + (("name", name_loc),))


# =========================================================================================
# semantic checks that need no robot model
# =========================================================================================


def validate(spec: S.Spec, rep: Reporter) -> None:
    """Cross-reference and consistency checks; problems go to ``rep``."""
    robot, control = spec.robot, spec.control
    if robot is not None:
        given = [k for k in ("model", "urdf", "mjcf") if getattr(robot, k) is not None]
        if len(given) != 1:
            rep.error(robot.loc, "robot needs exactly one of model, urdf or mjcf" +
                      (f" (got {', '.join(given)})" if given else ""),
                      expected="robot ur5 | robot urdf \"path.urdf\" | robot mjcf \"path.xml\"")

    _unique(rep, spec.sensors, "sensor")
    _unique(rep, spec.contacts, "contact")
    _unique(rep, spec.uncertainties, "uncertainty")
    _unique(rep, spec.references, "reference")
    for items, what in ((spec.sensors, "sensor"), (spec.contacts, "contact"), (spec.uncertainties, "uncertainty"),
                        (spec.references, "reference")):
        for it in items:
            _check_name(rep, it.loc_of("name"), it.name, what)
    # levels are reported by label (Step.violations, logs): the level's name, else its tasks' labels
    # joined by '+'. Two levels of one label would be one entry, so labels must differ.
    level_labels: dict[str, tuple[int, SourceLoc]] = {}
    for number, level in enumerate(spec.levels, 1):
        if level.name is not None:
            _check_name(rep, level.loc_of("name"), level.name, "level")
        loc = level.loc_of("name") if level.name is not None else level.loc
        first = level_labels.get(level.label)
        if first is None:
            level_labels[level.label] = (number, loc)
        elif level.name is not None and spec.levels[first[0] - 1].name is not None:
            rep.error(loc, f"duplicate level name '{level.name}' (first at line {first[1].line})",
                      hint="give each level its own name")
        elif level.name is not None or spec.levels[first[0] - 1].name is not None:
            # (two unnamed levels of one label have tasks of one label: reported as duplicate tasks)
            rep.error(loc, f"level {number} would be reported as '{level.label}', like level {first[0]} "
                           f"(line {first[1].line})",
                      hint="a level is reported by its name, else by its tasks' labels: rename the level "
                           "('level NAME { ... }', or 'level: NAME' in YAML) or name the task "
                           "('NAME = kind(...)', or 'name: NAME' in YAML)")
        for t in level.tasks:
            if t.name is not None:
                _check_name(rep, t.loc_of("name"), t.name, "task")
    for r in spec.references:
        if r.name in S.BUILTIN_REFERENCES:
            rep.error(r.loc_of("name"), f"'{r.name}' is a built-in reference and cannot be redeclared")

    for c in spec.contacts:
        if isinstance(c, S.PointContact):
            if sum(x * x for x in c.normal) < 1e-12:
                rep.error(c.loc_of("normal"), f"point contact '{c.name}' has a zero normal")
        elif len(c.corners) < 3:
            rep.error(c.loc_of("corners"), f"a sole needs at least 3 corner points, got {len(c.corners)}")
    for p in spec.uncertainties:
        if p.vertices and p.com > 0:
            rep.error(p.loc_of("vertices"), "give either 'com' (a box) or 'vertices', not both")
        if p.mass == 0 and p.com == 0 and not p.vertices:
            rep.error(p.loc, f"uncertainty '{p.name}' is empty: give mass, com or vertices")
    for r in spec.references:
        if isinstance(r, S.JointPosture) and bool(r.q) == (r.state is not None):
            rep.error(r.loc, "a joint_posture needs exactly one of q or state")
        if isinstance(r, S.JointTrajectory):
            for w, message in S.waypoint_problems(r.waypoints):
                rep.error(w.loc, message)
    for s in spec.sensors:
        if isinstance(s, S.CellList):
            if not s.cells:
                rep.error(s.loc_of("cells"), f"'{s.name}' lists no cells",
                          expected="at least one cell(link L, position [x, y, z], normal [nx, ny, nz])")
            for i, cell in enumerate(s.cells):
                if sum(x * x for x in cell.normal) < 1e-12:
                    rep.error(cell.loc_of("normal"), f"cell {i} of '{s.name}' has a zero normal")
        if isinstance(s, S.LinkCover) and s.cells < len(s.links):
            rep.error(s.loc_of("cells"), f"'{s.name}' covers {len(s.links)} links with {s.cells} cell(s); "
                      "every link gets at least one", expected=f"cells ≥ {len(s.links)}")

    if not spec.levels:
        rep.error(spec.loc, "empty stack: declare at least one level",
                  expected="'level posture(initial, gain 1 /s)' (text) or 'stack: [...]' (YAML)")

    mode = control.mode if control is not None else None
    floating = robot is not None and robot.base == "floating"
    labels: dict[str, SourceLoc] = {}
    names = {
        "sensor": {s.name: s for s in spec.sensors},
        "contact": {c.name: c for c in spec.contacts},
        "uncertainty": {u.name: u for u in spec.uncertainties},
        "reference": {r.name: r for r in spec.references},
    }
    has_eom = False
    used: set[str] = set()                  # the uncertainties some task names
    for li, level in enumerate(spec.levels):
        for t in level.tasks:
            loc = t.loc_of("name") if t.name is not None else t.loc
            if t.label in labels:
                rep.error(loc, f"duplicate task name '{t.label}' (first at line {labels[t.label].line})",
                          hint=f"name tasks to tell them apart: 'my_{t.KIND} = {t.KIND}(...)' or 'name: ...'")
            else:
                labels[t.label] = loc
            if mode is not None and mode not in t.MODES:
                rep.error(t.loc, f"task '{t.KIND}' is not available in {mode} mode",
                          expected=f"control mode {' or '.join(t.MODES)}")
            if t.FLOATING_ONLY and robot is not None and not floating:
                rep.error(t.loc, f"task '{t.KIND}' needs a floating-base robot, but robot base is fixed",
                          hint="declare the robot with 'base floating'")
            if isinstance(t, S.EquationsOfMotion):
                has_eom = True
                if t.contacts and not floating:
                    rep.error(t.loc, "contacts in equations_of_motion need a floating-base robot")
            _check_gains(rep, t, mode)
            _check_modes(rep, t, mode)
            refs = _check_refs(rep, t, names)
            used.update(node.name for nodes in refs.values() for node in nodes
                        if isinstance(node, S.UNCERTAINTY_KINDS))
            t.check(level, refs, rep)
            if control is not None:
                t.check_control(control, rep)
    active = {c for _, t in spec.tasks() if isinstance(t, S.EquationsOfMotion) for c in t.contacts}
    for _, t in spec.tasks():
        if isinstance(t, (S.FrictionCone, S.ForceRegularization)):
            missing = [c for c in t.contacts if c not in active and c in names["contact"]]
            if missing:
                rep.error(t.loc_of("contacts"), f"contact(s) {', '.join(missing)} of '{t.label}' are not in "
                          f"equations_of_motion: their forces are not variables of the stack",
                          hint="name them in equations_of_motion's contacts, or leave them out here")
    refs_by_name = {r.name: r for r in spec.references}
    for name, message in S.relative_target_problems(spec, {r.name: r.relative for r in spec.references
                                                           if isinstance(r, S.FrameTarget)}):
        rep.error(refs_by_name[name].loc_of("relative"), message,
                  hint="declare one relative frame_target per task, each named in its own task")
    if mode == "torque" and spec.levels and not has_eom:
        rep.error(spec.levels[0].loc, "a torque-mode stack needs equations_of_motion in a hard level")
    for u in (spec.uncertainties if not rep.diagnostics else ()):      # a spec with errors: those first
        if u.name not in used:
            rep.warn(u.loc_of("name"), f"uncertainty '{u.name}' is declared but no task uses it: it bounds nothing, "
                     f"and the controller is not robust to it",
                     hint=f"name it in a capture-point task's 'robust [{u.name}]' or 'chance [{u.name}]', or remove it")


_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*[A-Za-z0-9_]|[A-Za-z_]")


def _a(word: str) -> str:
    """'a sensor', 'an uncertainty'."""
    return ("an " if word[:1].lower() in "aeiou" else "a ") + word


def _check_name(rep: Reporter, loc: SourceLoc, name: str, what: str) -> None:
    """A name both forms can write: the text form's names, and not one of its keywords."""
    if name in RESERVED_WORDS:
        rep.error(loc, f"'{name}' is a keyword of the spec language and cannot name {_a(what)}",
                  hint=f"call it e.g. '{name}_{what.split()[0]}'")
    elif not _NAME.fullmatch(name):
        rep.error(loc, f"'{name}' is not a valid {what} name",
                  expected="letters, digits and _ (also . and - inside), starting with a letter or _")


def _unique(rep: Reporter, items, what: str) -> None:
    seen: dict[str, SourceLoc] = {}
    for it in items:
        loc = it.loc_of("name")
        if it.name in seen:
            rep.error(loc, f"duplicate {what} name '{it.name}' (first at line {seen[it.name].line})")
        else:
            seen[it.name] = loc


def _check_gains(rep: Reporter, t: S.Task, mode: str | None) -> None:
    has_gain = hasattr(t, "gain")
    has_kp = hasattr(t, "kp")
    if mode == "velocity":
        if has_kp and (t.kp is not None or t.kd is not None):
            rep.error(t.key_loc_of("kp" if t.kp is not None else "kd"),
                      f"'kp'/'kd' are torque-mode gains; task '{t.label}' runs in velocity mode",
                      hint="use 'gain' (/s)")
        if has_gain and getattr(t, "gain") is None and not isinstance(t, S.VelocityDamper):
            rep.error(t.loc, f"task '{t.label}' needs a 'gain' in velocity mode", expected="gain such as 1 /s")
    elif mode == "torque":
        if has_gain and getattr(t, "gain", None) is not None and not isinstance(t, (S.VelocityDamper,)):
            rep.error(t.key_loc_of("gain"), f"'gain' is a velocity-mode gain; task '{t.label}' runs in torque mode",
                      hint="use 'kp' (/s^2) and optionally 'kd' (/s)")
        if has_kp and t.kp is None:
            rep.error(t.loc, f"task '{t.label}' needs 'kp' in torque mode", expected="kp such as 10 /s^2")


def _check_modes(rep: Reporter, t: S.Task, mode: str | None) -> None:
    """A parameter set away from its default in a control mode it does not apply to."""
    if mode is None:
        return
    for f, p in params_of(type(t)):
        if p.modes and mode not in p.modes and getattr(t, f.name) != f.default:
            rep.error(t.key_loc_of(f.name), f"'{f.name}' of task '{t.label}' applies in {' or '.join(p.modes)} "
                      f"mode; this stack runs in {mode} mode", hint=f"remove '{f.name}'")


def _check_refs(rep: Reporter, t: S.Task, names: dict) -> dict[str, tuple]:
    """Every field of ``t`` that names declarations of the spec (``refers`` in the schema): each name
    declared, of an allowed kind, given once. Returns field -> the nodes it names."""
    declared: dict[str, tuple] = {}
    for f, p in params_of(type(t)):
        if p.refers not in SECTION_REFERS:
            continue
        section = p.refers
        value = getattr(t, f.name)
        values = value if isinstance(value, tuple) else (value,)
        allowed = p.refers_kinds
        choices = tuple(n for n, d in names[section].items() if not allowed or d.KIND in allowed) + p.builtins
        found = []
        for i, v in enumerate(values):
            loc = t.loc_of(f"{f.name}[{i}]") if isinstance(value, tuple) else t.loc_of(f.name)
            if v in values[:i]:
                rep.error(loc, f"{section} '{v}' is listed twice in '{f.name}' of task '{t.label}'",
                          hint="name each one once")
                continue
            if v in p.builtins:
                continue
            node = names[section].get(v)
            if node is None:
                rep.error(loc, f"undeclared {section} '{v}' in task '{t.label}'",
                          expected=f"{_a(section)} declared in this spec", choices=choices, near=v)
            elif allowed and node.KIND not in allowed:
                rep.error(loc, f"{section} '{v}' is a {node.KIND}, but '{t.KIND}' needs a {' or '.join(allowed)}",
                          choices=choices)
            else:
                found.append(node)
        declared[f.name] = tuple(found)
    return declared
