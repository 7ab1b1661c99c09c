"""Hand-written bad specs: each must fail with the right line, column and message."""
from __future__ import annotations


import pytest

from lexstack.compiler.resolve import resolve
from lexstack.dsl import SpecError, parse_spec
from lexstack.dsl.errors import Reporter, SourceText

UR5 = """\
robot ur5
control velocity, dt 10 ms
sensor skin = proximity_ring(link upper_arm_link, cells 8, radius 6 cm, at 20 cm, range 6 cm)
reference trajectory = joint_trajectory()
"""

TALOS_YAML = """\
robot: {model: talos, base: floating}
control: {mode: torque, dt: 2 ms}
contacts:
  lf: {sole: {frame: left_sole_link, corners: [[0.1, 0.06, 0], [0.1, -0.06, 0], [-0.1, 0, 0]], mu: 0.3}}
"""

# (name, format, source, line, column, message fragment, hint fragment or None)
CASES = [
    ("syntax: unknown statement", "stack", UR5 + "levle posture(trajectory, gain 1 /s)\n", 5, 1,
     "unknown statement 'levle'", "did you mean 'level'?"),
    ("syntax: missing comma", "stack", UR5 + "level velocity_damper(skin d_min 58 mm)\n", 5, 28,
     "missing ',' before 'd_min'", "separate arguments with commas"),
    ("syntax: missing comma after a number", "stack", UR5 + "level velocity_damper(skin, d_min 58 gain 1 /s)\n",
     5, 38, "missing ',' before 'gain'", "reads as the unit of 58"),
    ("syntax: unclosed parenthesis", "stack",
     UR5 + "level joint_limits(gain 0.2 /s\nlevel posture(trajectory, gain 1 /s)\n", 5, 31, "missing ')'",
     "before the statement on line 6"),
    ("syntax: unclosed brace", "stack",
     UR5 + "level a {\n  joint_limits(gain 0.2 /s)\nlevel posture(trajectory, gain 1 /s)\n", 6, 28,
     "missing '}': the '{' opened at line 5, column 9 is not closed", None),
    ("syntax: keyword as a level name", "stack", UR5 + "level hard expr {\n  joint_limits(gain 0.2 /s)\n}\n", 5, 12,
     "'expr' is a keyword", None),
    ("syntax: a keyword followed by letters is a word", "stack", UR5 + "levels joint_limits(gain 0.2 /s)\n", 5, 1,
     "unknown statement 'levels'", "did you mean 'level'?"),
    ("syntax: malformed number", "stack", UR5 + "level joint_limits(gain 1.2.3 /s)\n", 5, 25,
     "malformed number '1.2.3'", None),
    ("syntax: unit-looking word", "stack", UR5 + "level joint_limits(gain -0.2 /sec)\n", 5, 25,
     "unknown unit '/sec'", "did you mean '/s'"),
    ("syntax: stray character", "stack", UR5 + "level joint_limits(gain 0.2 /s) @\n", 5, 33,
     "unexpected character '@'", None),
    ("unknown task kind", "stack", UR5 + "level joint_limit(gain 0.2 /s)\n", 5, 7, "unknown task kind 'joint_limit'",
     "did you mean 'joint_limits'?"),
    ("unknown parameter", "stack", UR5 + "level joint_limits(gian 0.2 /s)\n", 5, 20, "unknown parameter 'gian'",
     "did you mean 'gain'?"),
    ("missing required field", "stack", UR5 + "level velocity_damper(skin, gain 0.1 /s)\n", 5, 7,
     "missing required parameter 'd_min'", None),
    ("wrong unit", "stack", UR5 + "level velocity_damper(skin, d_min 0.1 /s, gain 0.1 /s)\n", 5, 35,
     "unit '/s' is a rate (gain), but this parameter is a length", None),
    ("unknown unit", "stack", UR5 + "level velocity_damper(skin, d_min 58 mmm, gain 0.1 /s)\n", 5, 35,
     "unknown unit 'mmm'", None),
    ("negative gain", "stack", UR5 + "level joint_limits(gain -0.2 /s)\n", 5, 25, "'gain' must be > 0 /s", None),
    ("dt must be positive", "stack", "robot ur5\ncontrol velocity, dt 0 ms\nlevel joint_limits(gain 1 /s)\n", 2, 22,
     "'dt' must be ≥ 0.01 ms, got 0 ms", None),
    ("d_min above sensor range", "stack", UR5 + "level velocity_damper(skin, d_min 7 cm, gain 0.1 /s)\n", 5, 35,
     "d_min (70 mm) must be smaller than the range of sensor 'skin' (60 mm)", None),
    ("misspelled link", "stack", UR5.replace("upper_arm_link", "upper_arm_lnk") + "level joint_limits(gain 1 /s)\n",
     3, 35, "unknown link 'upper_arm_lnk'", "did you mean 'upper_arm_link'"),
    ("duplicate sensor name", "stack",
     UR5 + "sensor skin = proximity_ring(link forearm_link, cells 4, radius 5 cm, range 6 cm)\n"
     "level joint_limits(gain 1 /s)\n", 5, 8, "duplicate sensor name 'skin' (first at line 3)", None),
    ("undeclared sensor", "stack", UR5 + "level velocity_damper(skn, d_min 58 mm, gain 0.1 /s)\n", 5, 23,
     "undeclared sensor 'skn'", "did you mean 'skin'?"),
    ("undeclared reference", "stack", UR5 + "level posture(trajectroy, gain 1 /s)\n", 5, 15,
     "undeclared reference 'trajectroy'", "did you mean 'trajectory'?"),
    ("empty stack", "stack", UR5, 1, 1, "empty stack", None),
    ("floating-base task on fixed robot", "stack", "robot ur5\ncontrol torque, dt 2 ms\n"
     "contact c = sole(frame tool0, corners [[0,0,0],[1,0,0],[0,1,0]] cm, mu 0.5)\n"
     "level hard equations_of_motion()\nlevel capture_point(c)\n", 5, 7,
     "task 'capture_point' needs a floating-base robot", "base floating"),
    ("task not available in mode", "stack", UR5 + "level torque_limits()\n", 5, 7,
     "task 'torque_limits' is not available in velocity mode", None),
    ("unknown robot", "stack", "robot ur55\ncontrol velocity, dt 10 ms\nlevel joint_limits(gain 1 /s)\n", 1, 7,
     "unknown robot model 'ur55'", "did you mean 'ur5'"),
    ("unknown frame in expression", "stack", UR5 + "level expr(position(tool1)[2] >= 30 cm, gain 1 /s)\n", 5, 21,
     "unknown frame 'tool1'", "did you mean 'tool0'"),
    ("bad expression index", "stack", UR5 + "level expr(com[3] >= 0, gain 1 /s)\n", 5, 16,
     "index 3 out of range", None),
    ("waypoint size", "stack", "robot ur5\ncontrol velocity, dt 10 ms\n"
     "reference t = joint_trajectory([waypoint([0, 0, 0] deg)])\nlevel posture(t, gain 1 /s)\n", 3, 42,
     "waypoint 0 has 3 joint values, robot 'ur5' has 6", None),
    ("yaml: unknown section", "yaml", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 ms}\nstak: []\n", 3, 1,
     "unknown section 'stak'", "did you mean 'stack'?"),
    ("yaml: syntax error", "yaml", "robot: {model: ur5\ncontrol: {mode: velocity, dt: 10 ms}\n", 1, 19,
     "missing '}'", "end of line 1"),
    ("yaml: unclosed quote", "yaml", "robot: {model: ur5}\ncontrol: {mode: 'velocity, dt: 10 ms}\n", 2, 17,
     "unclosed quote", None),
    ("yaml: level without tasks", "yaml", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 ms}\n"
     "stack:\n  - level: a\n", 4, 5, "level 'a' has no 'tasks'", None),
    ("yaml: wrong unit", "yaml",
     "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 m}\nstack:\n  - joint_limits: {gain: 1 /s}\n", 2, 31,
     "unit 'm' is a length, but this parameter is a duration", None),
    ("yaml: undeclared contact", "yaml", TALOS_YAML + "stack:\n  - level: d\n    hard: true\n    tasks:\n"
     "      - equations_of_motion: {contacts: [lf, rf]}\n", 9, 46, "undeclared contact 'rf'", None),
    ("yaml: uncertainty pattern", "yaml",
     TALOS_YAML + "uncertainties:\n  u: {polytope: {links: [\"lag_*\"], mass: 10 %}}\n"
     "stack:\n  - level: d\n    hard: true\n    tasks: [{equations_of_motion: {contacts: [lf]}}]\n", 6, 26,
     "link pattern 'lag_*' matches no moving link", None),
    ("yaml: choice", "yaml", "robot: {model: ur5, base: flying}\ncontrol: {mode: velocity, dt: 10 ms}\n"
     "stack:\n  - joint_limits: {gain: 1 /s}\n", 1, 27, "unknown 'base' 'flying'", None),
    ("yaml: expression inside a string", "yaml", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 ms}\n"
     "stack:\n  - expr: {constraint: \"com[2] >= 30 cm @\", gain: 1 /s}\n", 4, 41, "unexpected character '@'", None),
    ("fewer cover cells than links", "yaml", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 ms}\n"
     "sensors:\n  skin:\n    link_cover: {links: [forearm_link, wrist_1_link], cells: 1, range: 6 cm}\n"
     "stack:\n  - joint_limits: {gain: 1 /s}\n", 5, 62, "covers 2 links with 1 cell(s)", "cells ≥ 2"),
    ("yaml: polytope named twice in robust", "yaml", TALOS_YAML + "uncertainties:\n  u: {polytope: {links: [\"*\"], "
     "mass: 10 %}}\nstack:\n  - level: d\n    hard: true\n    tasks: [{equations_of_motion: {contacts: [lf]}}]\n"
     "  - capture_point: {support: [lf], robust: [u, u]}\n", 11, 48, "uncertainty 'u' is listed twice in 'robust'",
     "name each one once"),
    ("reserved word as a sensor name", "stack", "robot ur5\ncontrol velocity, dt 10 ms\nsensor level = proximity_ring("
     "link upper_arm_link, cells 8, radius 6 cm, range 6 cm)\nlevel joint_limits(gain 1 /s)\n", 3, 8,
     "'level' is a keyword of the spec language and cannot name a sensor", "level_sensor"),
    ("reserved word as a task name", "stack", "robot ur5\ncontrol velocity, dt 10 ms\n"
     "level robot = posture(initial, gain 1 /s)\n", 3, 7, "'robot' is a keyword", None),
    ("yaml name the text form cannot write", "yaml", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 ms}\n"
     "references:\n  \"home posture #1\": {joint_posture: {q: [0, 0, 0, 0, 0, 0]}}\nstack:\n"
     "  - joint_limits: {gain: 1 /s}\n", 4, 3, "'home posture #1' is not a valid reference name", None),
    ("yaml name starting with a digit", "yaml", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 ms}\n"
     "references:\n  4rajectory: {joint_trajectory: {}}\nstack:\n  - joint_limits: {gain: 1 /s}\n", 4, 3,
     "'4rajectory' is not a valid reference name", None),
    ("nan quantity", "stack", "robot ur5\ncontrol velocity, dt 10 ms\nlevel joint_limits(gain nan /s)\n", 3, 25,
     "'nan' is not allowed: quantities must be finite", None),
    ("inf quantity", "stack", UR5 + "level velocity_damper(skin, d_min inf mm, gain 0.1 /s)\n", 5, 35,
     "'inf' is not allowed", None),
    ("minus inf quantity", "stack", UR5 + "level velocity_damper(skin, d_min -inf mm, gain 0.1 /s)\n", 5, 36,
     "'inf' is not allowed", None),
    ("reserved word as an uncertainty name", "stack", UR5 + "uncertainty level = polytope([\"*\"], mass 10 %)\n"
     "level joint_limits(gain 1 /s)\n", 5, 13, "cannot name an uncertainty", None),
    ("expression unit of another dimension", "stack", UR5 + "level expr(position(tool0)[2] >= 30 s, gain 1 /s)\n",
     5, 34, "unit 's' is a duration, but the expression it bounds is a length", None),
    ("expression angle for a length", "stack", UR5 + "level expr(com[0] in [-5 deg, 5 cm], gain 1 /s)\n", 5, 23,
     "unit 'deg' is an angle, but the expression it bounds is a length", None),
    ("yaml expression unit", "yaml", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 ms}\nstack:\n"
     "  - expr: {constraint: \"position(tool0)[2] >= 30 deg\", gain: 1 /s}\n", 4, 47, "is an angle", None),
    ("length in the wrong unit", "stack", UR5 + "level velocity_damper(skin, d_min 58 ms, gain 0.1 /s)\n", 5, 35,
     "unit 'ms' is a duration, but this parameter is a length", "did you mean 'mm'"),
    ("duplicate level name", "stack", "robot ur5\ncontrol velocity, dt 10 ms\nlevel a {\n  joint_limits(gain 1 /s)\n}\n"
     "level a {\n  posture(initial, gain 1 /s)\n}\n", 6, 7, "duplicate level name 'a' (first at line 3)", None),
    ("yaml level name that is another level's task label", "yaml", "robot: {model: ur5}\ncontrol: {mode: velocity, "
     "dt: 10 ms}\nstack:\n  - {level: posture, tasks: [{joint_limits: {gain: 1 /s}}]}\n"
     "  - posture: {reference: initial, gain: 1 /s}\n", 5, 5, "level 2 would be reported as 'posture', like level 1",
     "rename the level"),
    ("text level name that is another level's task label", "stack", "robot ur5\ncontrol velocity, dt 10 ms\n"
     "level joint_limits(gain 1 /s)\nlevel joint_limits {\n  posture(initial, gain 1 /s)\n}\n", 4, 7,
     "level 2 would be reported as 'joint_limits', like level 1 (line 3)", "name the task"),
    ("a single yaml mapping where a list is expected", "yaml", "robot: {model: ur5}\ncontrol: {mode: velocity, "
     "dt: 10 ms}\nreferences:\n  traj:\n    joint_trajectory:\n      waypoints: {q: [0, 0, 0, 0, 0, 0], "
     "duration: 1 s}\nstack:\n  - posture: {reference: traj, gain: 1 /s}\n", 6, 18,
     "'waypoints' must be a list of waypoint, got one mapping", "one-item YAML list"),
    ("polytope mass error of 100 %", "yaml", TALOS_YAML + "uncertainties:\n  u: {polytope: {links: [\"*\"], "
     "mass: 100 %}}\nstack:\n  - level: d\n    hard: true\n    tasks: [{equations_of_motion: {contacts: [lf]}}]\n",
     6, 38, "'mass' must be ≤ 99 %", None),
    ("a velocity horizon shorter than the period", "stack", "robot fr3\ncontrol torque, dt 1 ms\n"
     "level hard equations_of_motion()\nlevel velocity_limits(scale 90 %, horizon 0.5 ms)\n", 4, 43,
     "horizon 0.5 ms is shorter than the control period 1 ms", "at least 1 ms"),
    ("a velocity horizon in velocity mode", "stack", UR5 + "level velocity_limits(horizon 50 ms)\n", 5, 23,
     "'horizon' of task 'velocity_limits' applies in torque", None),
    ("an unknown gravity choice of torque_limits", "stack", "robot fr3\ncontrol torque, dt 1 ms\n"
     "level hard equations_of_motion()\nlevel torque_limits(gravity without)\n", 4, 29,
     "gravity", "excluded"),
]


@pytest.mark.parametrize("name,fmt,source,line,column,message,hint", CASES, ids=[c[0] for c in CASES])
def test_bad_spec(name, fmt, source, line, column, message, hint):
    fname = "bad.stack" if fmt == "stack" else "bad.stack.yaml"
    src = SourceText(fname, source)
    with pytest.raises(SpecError) as info:
        spec = parse_spec(src, fmt)
        resolve(spec, Reporter(src))
    d = info.value.first
    rendered = info.value.render()
    assert (d.loc.file, d.loc.line, d.loc.column) == (fname, line, column), rendered
    assert message in d.message, rendered
    if hint is not None:
        assert hint in ((d.hint or "") + " " + " ".join(d.choices) + " " + (d.expected or "")), rendered
    # the rendering quotes the offending line and puts a caret under the column
    lines = rendered.splitlines()
    assert lines[0].startswith(f"{fname}:{line}:{column}: error: ")
    assert lines[1] == "    " + source.splitlines()[line - 1]
    assert lines[2] == " " * (4 + column - 1) + "^"


def test_several_problems_reported_at_once():
    src = SourceText("bad.stack", UR5 + "level joint_limits(gain -1 /s)\nlevel posture(nothing, gain 1 /s, extra 1)\n")
    with pytest.raises(SpecError) as info:
        parse_spec(src, "stack")
    assert len(info.value.diagnostics) >= 2


def test_quoted_yaml_quantities_are_read_like_plain_ones():
    src = SourceText("q.stack.yaml", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: '10 ms'}\n"
                                     "stack:\n  - joint_limits: {gain: \"0.2 /s\"}\n")
    spec = parse_spec(src, "yaml")
    assert spec.control.dt == 0.01 and spec.levels[0].tasks[0].gain == 0.2


@pytest.mark.parametrize("word", ["no", "off", "on", "yes", "null", "True"])
def test_yaml_special_words_as_names_survive_fmt_both_ways(word):
    from lexstack.dsl import to_text, to_yaml
    text = (f"robot ur5\ncontrol velocity, dt 10 ms\nreference {word} = joint_posture(q [0, 0, 0, 0, 0, 0])\n"
            f"level {word} = posture({word}, gain 1 /s)\n")
    spec = parse_spec(SourceText("w.stack", text), "stack")
    again = parse_spec(SourceText("w.stack.yaml", to_yaml(spec)), "yaml")
    assert again == spec
    assert parse_spec(SourceText("w2.stack", to_text(again)), "stack") == spec


@pytest.mark.parametrize("fmt,source,line,column", [
    ("stack", "robot ur5\ncontrol velocity, dt 10 ms\nlevel velocity_limits(scale 50)\n", 3, 29),
    ("yaml", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 ms}\nstack:\n"
             "  - velocity_limits: {scale: 2}\n", 4, 30),
])
def test_bare_fraction_above_one_warns_and_is_accepted(fmt, source, line, column):
    import warnings
    from lexstack.dsl import SpecWarning
    fname = "w.stack" if fmt == "stack" else "w.stack.yaml"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        spec = parse_spec(SourceText(fname, source), fmt)
    found = [w.message for w in caught if isinstance(w.message, SpecWarning)]
    assert len(found) == 1
    d = found[0].diagnostic
    assert (d.loc.line, d.loc.column, d.severity) == (line, column, "warning")
    assert "which means" in d.message and "%" in d.hint
    assert spec.levels[0].tasks[0].scale > 1.0        # accepted as written


@pytest.mark.parametrize("value", ["0.5", "50 %", "1", "150 %"])
def test_fraction_with_percent_or_at_most_one_does_not_warn(value):
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parse_spec(SourceText("ok.stack", f"robot ur5\ncontrol velocity, dt 10 ms\nlevel velocity_limits(scale "
                                          f"{value})\n"), "stack")


def test_a_yaml_tab_gets_the_tab_hint():
    src = SourceText("t.stack.yaml", "robot: {model: ur5}\ncontrol:\n\tmode: velocity\n")
    with pytest.raises(SpecError) as info:
        parse_spec(src, "yaml")
    d = info.value.first
    assert (d.loc.line, d.loc.column) == (3, 1)
    assert "tab" in d.message and d.hint == "indent with spaces, not tabs"


@pytest.mark.parametrize("text,line,column,message", [
    # a NUL byte (PyYAML's ReaderError) at its place
    ("robot: {model: ur5}\ncontrol: {mode: velo\x00city, dt: 10 ms}\n", 2, 21, "#x0000"),
    # an alias bomb at the alias whose copy crosses the bound: lines 1-4 are 12,345 values, each *d of
    # line 5 11,111 more, so the 8th crosses 100,000
    ("a: &a [" + ",".join(["x"] * 10) + "]\n" + "".join(f"{n}: &{n} [" + ",".join([f"*{p}"] * 10) + "]\n"
                                                        for p, n in zip("abcd", "bcde")),
     5, 8 + 7 * 3, "expands to more than"),
    # block nesting: at the 65th collection (the root mapping is the first)
    ("x:\n" + "".join("  " * (i + 1) + "-\n" for i in range(70)), 65, 129, "nested deeper than 64"),
])
def test_yaml_bounds_and_bad_characters_are_reported_where_they_are(text, line, column, message):
    src = SourceText("b.stack.yaml", text)
    with pytest.raises(SpecError) as info:
        parse_spec(src, "yaml")
    d = info.value.first
    assert (d.loc.line, d.loc.column) == (line, column), info.value.render()
    assert message in d.message


def test_integer_literals_are_exact():
    big = str(2 ** 53 + 1)
    src = SourceText("i.stack", UR5.replace("cells 8", "cells " + big) + "level joint_limits(gain 1 /s)\n")
    with pytest.raises(SpecError) as info:
        parse_spec(src, "stack")
    assert "too large for an integer" in info.value.first.message and big in info.value.first.message
    src = SourceText("j.stack", UR5.replace("cells 8", "cells 10001") + "level joint_limits(gain 1 /s)\n")
    with pytest.raises(SpecError) as info:
        parse_spec(src, "stack")
    assert info.value.first.message == "'cells' must be ≤ 10000, got 10001"


@pytest.mark.parametrize("robot,constraint,column,message", [
    ("ur5", "q[0] <= 30 cm", 20, "unit 'cm' is a length, but the expression it bounds is an angle"),
    ("ur5", "q[1] - 5 mm >= 0", 19, "unit 'mm' is a length, but it is subtracted from an angle"),
    ("panda", "q[8] <= 5 deg", 20, "unit 'deg' is an angle, but the expression it bounds is a length"),
    ("ur5", "q[6] <= 1", 14, "index 6 out of range"),
    ("ur5", "rotation(tool0)[0, 3] == 0", 31, "index 3 out of range for dimension 1"),
    ("ur5", "position(tool0)[2, 0] == 0", 31, "too many indices"),
])
def test_expressions_are_checked_against_the_robot_where_the_mistake_is(robot, constraint, column, message):
    src = SourceText("e.stack", f"robot {robot}\ncontrol velocity, dt 10 ms\nlevel expr({constraint}, gain 1 /s)\n")
    with pytest.raises(SpecError) as info:
        resolve(parse_spec(src, "stack"), Reporter(src))
    d = info.value.first
    assert (d.loc.line, d.loc.column) == (3, column), info.value.render()
    assert message in d.message


def test_joint_coordinates_in_their_own_units_are_fine():
    src = SourceText("e.stack", "robot panda\ncontrol velocity, dt 10 ms\n"
                                "level a = expr(q[0] <= 30 deg, gain 1 /s)\nlevel b = expr(q[8] <= 2 cm, gain 1 /s)\n"
                                "level c = expr(com[2] - 0.1 * rotation(panda_hand)[2, 2] >= 30 cm, gain 1 /s)\n")
    resolve(parse_spec(src, "stack"), Reporter(src))
