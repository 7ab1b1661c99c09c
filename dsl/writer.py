"""Write a :class:`~lexstack.dsl.spec.Spec` in either form (``lexstack fmt``).

Reading what this writes gives back an equal Spec. Quantities are written in SI
with their canonical unit (``0.058 m``); fields at their default are left out.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import yaml

from .schema import QuotedStr, encode_fields, node_text, node_yaml

if TYPE_CHECKING:
    from . import spec as S


def _args_text(node) -> str:
    parts = []
    for f in encode_fields(node):
        parts.append(f.text if f.positional or f.spread else f"{f.name} {f.text}")
    return ", ".join(parts)


def to_text(spec: S.Spec) -> str:
    """The spec in the text form (``*.stack``)."""
    lines = [f"robot {_args_text(spec.robot)}", f"control {_args_text(spec.control)}"]
    for keyword, items in (("sensor", spec.sensors), ("contact", spec.contacts),
                           ("uncertainty", spec.uncertainties), ("reference", spec.references)):
        for it in items:
            lines.append(f"{keyword} {it.name} = {node_text(it)}")
    for level in spec.levels:
        head = "level" + (" hard" if level.hard else "")
        tasks = [_task_text(t) for t in level.tasks]
        if level.name is None and len(tasks) == 1:
            lines.append(f"{head} {tasks[0]}")
        else:
            lines.append(f"{head}{' ' + level.name if level.name else ''} {{")
            lines.extend(f"  {t}" for t in tasks)
            lines.append("}")
    return "\n".join(lines) + "\n"


def _task_text(t: S.Task) -> str:
    body = node_text(t)
    return f"{t.name} = {body}" if t.name is not None else body


def _task_yaml(t: S.Task) -> dict:
    body = {f.name: f.yaml for f in encode_fields(t)}
    if t.name is not None:
        body = {"name": t.name, **body}
    return {t.KIND: body}


def to_data(spec: S.Spec) -> dict:
    """The spec as plain YAML data."""
    data: dict = {
        "robot": {f.name: f.yaml for f in encode_fields(spec.robot)},
        "control": {f.name: f.yaml for f in encode_fields(spec.control)},
    }
    for key, items in (("sensors", spec.sensors), ("contacts", spec.contacts),
                       ("uncertainties", spec.uncertainties), ("references", spec.references)):
        if items:
            data[key] = {it.name: node_yaml(it) for it in items}
    stack = []
    for level in spec.levels:
        if level.name is None and not level.hard and len(level.tasks) == 1:
            stack.append(_task_yaml(level.tasks[0]))
        else:
            entry: dict = {}
            if level.name is not None:
                entry["level"] = level.name
            if level.hard:
                entry["hard"] = True
            entry["tasks"] = [_task_yaml(t) for t in level.tasks]
            stack.append(entry)
    data["stack"] = stack
    return data


class _Dumper(yaml.SafeDumper):
    pass


def _flow_lists(dumper, data):
    flow = all(not isinstance(x, (dict,)) for x in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


def _quoted(dumper, data):
    return dumper.represent_scalar("tag:yaml.org,2002:str", str(data), style='"')


_Dumper.add_representer(list, _flow_lists)
_Dumper.add_representer(QuotedStr, _quoted)


def to_yaml(spec: S.Spec) -> str:
    """The spec in the YAML form (``*.stack.yaml``)."""
    return yaml.dump(to_data(spec), Dumper=_Dumper, sort_keys=False, allow_unicode=True, width=110)
