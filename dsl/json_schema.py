"""A JSON Schema of the YAML spec and scenario forms, generated from the schema that drives the
parsers (the same :class:`~lexstack.dsl.schema.Param` of every node), so it cannot drift.

Editors that speak the YAML language server read it from a first-line comment::

    # yaml-language-server: $schema=lexstack.schema.json

It describes structure and types (sections, kinds, parameter names, value shapes, choices);
what needs the robot (link names, sizes) or the whole spec (references between declarations)
is checked by ``lexstack check``.
"""
from __future__ import annotations

from . import scenario as SC
from . import spec as S
from .loader import YAML_SECTIONS
from .schema import MISSING, field_default, params_of
from .units import DIMENSIONLESS

DRAFT = "https://json-schema.org/draft/2020-12/schema"
_NUMBER_TEXT = r"^\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?(\s*\S.*)?$"
_LIST_TEXT = r"^\s*\[.*\]\s*\S*\s*$"


def _quantity(p) -> dict:
    unit = f" [{p.dim.si_unit}]" if p.dim is not DIMENSIONLESS and p.dim.si_unit else ""
    return {"anyOf": [{"type": "number"}, {"type": "string", "pattern": _NUMBER_TEXT}],
            "description": f"{p.doc}{unit}, e.g. {p.example}" if p.example else f"{p.doc}{unit}"}


def _value(p) -> dict:
    k = p.kind
    if k == "quantity":
        return _quantity(p)
    if k == "int":
        return {"anyOf": [{"type": "integer"}, {"type": "string", "pattern": r"^\s*[+-]?\d+\s*$"}],
                "description": p.doc}
    if k == "bool":
        return {"type": "boolean", "description": p.doc}
    if k in ("name", "string", "constraint"):
        return {"type": "string", "description": p.doc}
    if k in ("names", "strings"):
        return {"anyOf": [{"type": "string"}, {"type": "array", "items": {"type": "string"}}], "description": p.doc}
    if k == "choice":
        return {"enum": list(p.choices), "description": p.doc}
    if k == "vec":
        return {"anyOf": [{"type": "array", "items": _quantity(p)}, {"type": "string", "pattern": _LIST_TEXT}],
                "description": p.doc}
    if k == "vecs":
        return {"anyOf": [{"type": "array", "items": {"type": "array", "items": _quantity(p)}},
                          {"type": "string", "pattern": _LIST_TEXT}], "description": p.doc}
    if k == "nodes":
        kinds = [wrapped(t) for t in p.node_types]
        if len(p.node_types) == 1:
            kinds.append(body(p.node_types[0]))
        return {"type": "array", "items": {"anyOf": kinds}, "description": p.doc}
    raise ValueError(f"no JSON schema for parameter kind {k!r}")


def body(cls, extra: dict | None = None, rename: dict | None = None) -> dict:
    """The mapping of one node's parameters (``{param: value}``)."""
    props, required, spread = {}, [], None
    for f, p in params_of(cls):
        if p.kind == "named":
            spread = _quantity(p)
            continue
        key = (rename or {}).get(f.name, f.name)
        props[key] = _value(p)
        if field_default(f) is MISSING:
            required.append(key)
    props.update(extra or {})
    out = {"type": "object", "properties": props, "additionalProperties": spread if spread is not None else False}
    if required:
        out["required"] = required
    if cls.__doc__:
        out["description"] = " ".join(cls.__doc__.split())
    return out


def wrapped(cls, extra: dict | None = None) -> dict:
    """``{kind: {param: value}}``."""
    return {"type": "object", "properties": {cls.KIND: body(cls, extra)}, "required": [cls.KIND],
            "additionalProperties": False}


def _named(kinds) -> dict:
    return {"type": "object", "additionalProperties": {"anyOf": [wrapped(k) for k in kinds]}}


def spec_schema() -> dict:
    """The YAML spec form."""
    task_name = {"name": {"type": "string", "description": "labels the task's rows"}}
    task = {"anyOf": [wrapped(t, task_name) for t in S.TASK_KINDS]}
    level = {"type": "object", "properties": {"level": {"type": "string"}, "hard": {"type": "boolean"},
                                              "tasks": {"type": "array", "items": task}},
             "required": ["tasks"], "additionalProperties": False}
    props = {"robot": body(S.Robot), "control": body(S.Control), "sensors": _named(S.SENSOR_KINDS),
             "contacts": _named(S.CONTACT_KINDS), "uncertainties": _named(S.UNCERTAINTY_KINDS),
             "references": _named(S.REFERENCE_KINDS), "stack": {"type": "array", "items": {"anyOf": [task, level]}}}
    if set(props) != set(YAML_SECTIONS):
        raise ValueError("the JSON schema's sections differ from the YAML front-end's")
    return {"type": "object", "properties": props, "required": ["robot", "control", "stack"],
            "additionalProperties": False}


def scenario_schema() -> dict:
    """The scenario form."""
    head = body(SC.Scenario, rename={"name": "scenario"})
    props = dict(head["properties"])
    listed = {"obstacles": SC.OBSTACLE_KINDS, "perturbations": (SC.Push,), "sensor_faults": (SC.SensorFault,),
              "skin_models": (SC.SkinModel,), "phases": (SC.Phase,)}
    for key, kinds in listed.items():
        items = [wrapped(k) for k in kinds] + ([body(kinds[0])] if len(kinds) == 1 else [])
        props[key] = {"type": "array", "items": {"anyOf": items}}
    for key, cls in (("initial", SC.Initial), ("trajectory", SC.TrajectorySupply),
                     ("synthetic_distances", SC.SyntheticDistances), ("model_errors", SC.ModelErrors),
                     ("fall", SC.Fall), ("floor", SC.Floor)):
        props[key] = body(cls)
    props["targets"] = {"type": "object", "additionalProperties": body(SC.TargetSupply)}
    props["overrides"] = {"type": "object", "additionalProperties": {"type": "object"},
                          "description": "task name -> new values of its parameters"}
    unknown = set(props) - set(SC.SECTIONS)
    if unknown:
        raise ValueError(f"the JSON schema has sections the scenario reader does not: {sorted(unknown)}")
    return {"type": "object", "properties": {k: props[k] for k in SC.SECTIONS if k in props},
            "required": ["scenario"], "additionalProperties": False}


def json_schema() -> dict:
    """One schema for both YAML forms: a spec (robot, control, stack...) or a scenario (scenario: name...)."""
    return {"$schema": DRAFT, "$id": "lexstack.schema.json", "title": "lexstack spec or scenario (YAML form)",
            "$defs": {"spec": spec_schema(), "scenario": scenario_schema()},
            "oneOf": [{"$ref": "#/$defs/spec"}, {"$ref": "#/$defs/scenario"}]}
