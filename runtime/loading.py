"""From user files to what a controller runs: spec, scenario, robot model, compiled stack.

:func:`prepare` is the one place that loads a spec (a path, spec text or a ``Spec``),
applies and checks a scenario against it, resolves the robot and compiles the stack;
the CLI, :func:`lexstack.load`, sweeps and benchmarks all go through it.

Bundled specs and scenarios ship inside the package (``lexstack.specs``): a spec or
scenario path that does not exist but names a bundled file (``ur5_skin.stack``,
``scenarios/ur5-test1.yaml`` or ``ur5-test1.yaml``) is read from there.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lexstack.compiler.resolve import check_scenario_against, resolve
from lexstack.compiler.robots import RobotModel
from lexstack.compiler.stack import CompiledStack, compile_spec
from lexstack.dsl import scenario as SC
from lexstack.dsl import spec as S
from lexstack.dsl.errors import Reporter, SourceText, SpecError, read_source
from lexstack.dsl.loader import parse_spec, spec_format


def bundled_specs_dir() -> Path:
    """The folder of the bundled specs (``scenarios/`` inside it), installed or in the source tree."""
    import lexstack.specs
    return Path(next(iter(lexstack.specs.__path__)))


def find_file(path: str | Path) -> Path:
    """``path`` itself when it exists, else the bundled spec or scenario of that name, else ``path``
    unchanged (reading it then gives the usual 'file not found' error)."""
    p = Path(path)
    if p.exists() or p.is_absolute():
        return p
    root = bundled_specs_dir()
    for candidate in (root / p, root / "scenarios" / p, root / p.name, root / "scenarios" / p.name):
        if candidate.is_file():
            return candidate
    return p


def _looks_like_text(spec: str) -> bool:
    return "\n" in spec or spec.lstrip().startswith(("robot ", "robot:"))


def load_any_spec(spec: "str | Path | S.Spec") -> S.Spec:
    """A ``Spec`` from a path, from spec text (text form or YAML, told apart by their first
    statement) or as given."""
    if isinstance(spec, S.Spec):
        return spec
    if isinstance(spec, str) and _looks_like_text(spec):
        first = next((ln.strip() for ln in spec.splitlines() if ln.strip() and not ln.lstrip().startswith("#")), "")
        fmt = "yaml" if first.startswith("robot:") or first.endswith(":") else "stack"
        return parse_spec(SourceText("<spec text>", spec), fmt)
    path = find_file(spec)
    return parse_spec(read_source(path), spec_format(path))


def load_any_scenario(scenario: "str | Path | SC.Scenario | None") -> tuple[SC.Scenario | None, SourceText | None]:
    """(scenario, its source for error messages) from a path or as given."""
    if scenario is None or isinstance(scenario, SC.Scenario):
        return scenario, None
    source = read_source(find_file(scenario))
    return SC.parse_scenario(source), source


@dataclass(frozen=True)
class Prepared:
    """Everything a run needs, checked against each other."""

    spec: S.Spec
    scenario: SC.Scenario | None
    robot: RobotModel
    compiled: CompiledStack

    def __iter__(self):
        return iter((self.spec, self.scenario, self.robot, self.compiled))


def spec_robot_name(spec: S.Spec) -> str:
    """The name a scenario's ``robot:`` must give for this spec: the model name, or the robot
    file's stem."""
    return spec.robot.model or Path(spec.robot.urdf or spec.robot.mjcf or "").stem


#: robot files a scenario's ``robot:`` may name by their stem, and where they are looked for when the
#: scenario is checked without its spec (the scenario's folder, its parent, and a robots/ folder in either)
ROBOT_FILE_SUFFIXES = (".urdf", ".xml", ".mjcf")


def robot_file_near(scenario_path: "str | Path", name: str) -> Path | None:
    """A robot file ``NAME.urdf`` / ``.xml`` / ``.mjcf`` next to a scenario (its folder, the folder
    above, or ``robots/`` in either: the layout of specs/ and specs/scenarios/), or None."""
    here = Path(scenario_path).resolve().parent
    for folder in (here, here / "robots", here.parent, here.parent / "robots"):
        for suffix in ROBOT_FILE_SUFFIXES:
            candidate = folder / f"{name}{suffix}"
            if candidate.is_file():
                return candidate
    return None


def scenario_robot_error(scenario: SC.Scenario, source: SourceText | None, spec_robot: str | None = None,
                         known: "tuple[str, ...] | set[str]" = ()) -> SpecError | None:
    """The error for a scenario's ``robot:`` that cannot be right, or None.

    With a spec (``spec_robot``, the name its scenarios must give), the name must be that one: another
    bundled model is a mismatch, any other name an unknown robot (with a did-you-mean). Without one, a
    name is accepted when it is a bundled model, in ``known`` (the robots of the specs checked with it),
    or the stem of a robot file near the scenario (:func:`robot_file_near`); anything else is an
    unknown robot."""
    from lexstack.compiler.robots import ASSETS
    name = scenario.robot
    if name is None:
        return None
    rep = Reporter(source) if source is not None else Reporter()
    loc = scenario.loc_of("robot")
    if spec_robot is not None:
        if name == spec_robot:
            return None
        if name in ASSETS:
            return rep.fail(loc, f"scenario is written for robot '{name}', the spec uses '{spec_robot}'")
        return rep.fail(loc, f"unknown robot '{name}': the spec uses '{spec_robot}'",
                        expected=f"'{spec_robot}', the robot of the spec it runs with",
                        choices=tuple(dict.fromkeys((spec_robot, *ASSETS))), near=name)
    if name in ASSETS or name in known or (source is not None and robot_file_near(source.name, name)):
        return None
    from lexstack.dsl.errors import suggest
    choices = tuple(dict.fromkeys((*ASSETS, *sorted(known))))
    return rep.fail(loc, f"unknown robot '{name}'", expected="a bundled robot model, or the stem of the robot "
                                                             "file of the spec it runs with",
                    choices=choices,
                    hint=suggest(name, choices) or "for a robot file (robot urdf \"my_arm.urdf\" is 'my_arm'), "
                                                   "check the scenario with its spec: lexstack check SPEC SCENARIO")


def check_together(spec: "str | Path | S.Spec", scenario: "str | Path | SC.Scenario | None" = None):
    """Load the spec and scenario and check them against each other and the robot (robot name,
    overrides, sizes, references, sensors); returns (spec with the overrides, scenario, robot)."""
    spec = load_any_spec(spec)
    scenario, source = load_any_scenario(scenario)
    if scenario is not None:
        err = scenario_robot_error(scenario, source, spec_robot_name(spec))
        if err is not None:
            raise err
        spec = SC.apply_overrides(spec, scenario, source)
    robot = resolve(spec)
    if scenario is not None:
        rep = Reporter(source)
        check_scenario_against(scenario, spec, robot, rep)
        rep.raise_if_any()
    return spec, scenario, robot


def prepare(spec: "str | Path | S.Spec", scenario: "str | Path | SC.Scenario | None" = None, disable=(),
            codegen: bool = False) -> Prepared:
    """Load, check (spec against scenario and robot) and compile; unpacks as
    ``(spec, scenario, robot, compiled)``. Raises SpecError (a LexstackError) on any problem."""
    spec, scenario, robot = check_together(spec, scenario)
    compiled = compile_spec(spec, robot, disable=tuple(disable))
    if codegen:
        from lexstack.compiler.codegen import codegen_stack
        codegen_stack(compiled)
    return Prepared(spec, scenario, robot, compiled)


def sample_model_errors(robot: RobotModel, mass: float, com: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Uniform errors of the controller's model (thesis §3.5.1): per body mass within ±mass
    (relative to the true value) and CoM within ±com per axis [m]. Bodies without mass get none.
    Returns (relative mass errors (nb,), CoM offsets (nb, 3), body frame)."""
    rng = np.random.default_rng(seed)
    nb = robot.model.njoints - 1
    masses = np.array([robot.model.inertias[j].mass for j in range(1, robot.model.njoints)])
    me = rng.uniform(-mass, mass, nb) * (masses > 0)
    ce = rng.uniform(-com, com, (nb, 3)) * (masses > 0)[:, None]
    return me, ce


def scenario_model_errors(robot: RobotModel, scenario: SC.Scenario | None):
    """The scenario's ``model_errors`` as sampled (mass, CoM) errors, or (None, None)."""
    if scenario is None or scenario.model_errors is None:
        return None, None
    me = scenario.model_errors
    return sample_model_errors(robot, me.mass, me.com, me.seed)
