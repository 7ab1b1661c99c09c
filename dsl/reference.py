"""Generate the parameter reference of the spec language from the schema itself.

``docs/spec-language.md`` embeds the output between two markers; a test checks
that it is current, so the documentation cannot drift from the code.
"""
from __future__ import annotations

from . import scenario as SC
from . import spec as S
from .schema import MISSING, field_default, params_of
from .units import DIMENSIONS, DIMENSIONLESS, format_quantity, units_of

BEGIN = "<!-- BEGIN GENERATED REFERENCE (python -m lexstack.dsl.reference) -->"
END = "<!-- END GENERATED REFERENCE -->"


def _default_text(f, p) -> str:
    d = field_default(f)
    if d is MISSING:
        return "**required**"
    if d is None or d == ():
        return "—"
    if p.kind == "quantity":
        return f"`{format_quantity(d, p.dim)}`"
    if isinstance(d, tuple):
        return "`[" + ", ".join(str(x) for x in d) + "]`"
    if isinstance(d, bool):
        return f"`{'true' if d else 'false'}`"
    return f"`{d}`"


def _type_text(p) -> str:
    if p.kind == "quantity":
        return p.dim.name if p.dim is not DIMENSIONLESS else "number"
    if p.kind == "choice":
        return " \\| ".join(p.choices)
    if p.kind == "vec":
        unit = f" {p.dim.name}" if p.dim is not DIMENSIONLESS else ""
        return f"{p.length or 'n'}-vector{unit}"
    if p.kind == "vecs":
        return f"list of {p.length}-vectors" + (f" ({p.dim.name})" if p.dim is not DIMENSIONLESS else "")
    if p.kind == "nodes":
        return "list of " + ", ".join(t.KIND for t in p.node_types)
    return p.kind


def _table(cls) -> list[str]:
    rows = ["| parameter | type | default | meaning |", "|---|---|---|---|"]
    for f, p in params_of(cls):
        pos = " (first, may be unnamed)" if p.positional else ""
        rows.append(f"| `{f.name}`{pos} | {_type_text(p)} | {_default_text(f, p)} | {p.doc} |")
    return rows


def _section(title: str, classes) -> list[str]:
    out = [f"### {title}", ""]
    for cls in classes:
        doc = " ".join((cls.__doc__ or "").split())
        out += [f"#### `{cls.KIND}`", "", doc, ""]
        modes = getattr(cls, "MODES", None)
        if modes is not None and issubclass(cls, S.Task):
            out += [f"Modes: {', '.join(modes)}" + ("; needs a floating base." if cls.FLOATING_ONLY else "."), ""]
        out += _table(cls) + [""]
    return out


def reference_markdown() -> str:
    out = [BEGIN, "", "## Reference", "", "### Units", "", "| dimension | units (first is canonical) |", "|---|---|"]
    for d in DIMENSIONS.values():
        if d is DIMENSIONLESS:
            continue
        out.append(f"| {d.name} | {', '.join(units_of(d))} |")
    out += ["", "A bare number is SI (fractions: a bare number is 0..1, `10 %` is 0.1).", ""]
    out += _section("Statements", (S.Robot, S.Control))
    out += _section("Sensors", S.SENSOR_KINDS + (S.Cell,))
    out += _section("Contacts", S.CONTACT_KINDS)
    out += _section("Uncertainty", S.UNCERTAINTY_KINDS)
    out += _section("References", S.REFERENCE_KINDS + (S.Waypoint,))
    out += _section("Tasks", S.TASK_KINDS)
    out += ["Every task also takes `weight` (default 1) and a name: `reach = frame_position(...)` in text, "
            "`name: reach` in YAML.", ""]
    out += _section("Scenario sections", (SC.Initial, SC.TrajectorySupply, SC.TargetSupply, SC.Box, SC.Sphere,
                                          SC.Capsule, SC.PathPoint, SC.SyntheticDistances, SC.CellProfile,
                                          SC.Sample, SC.Push, SC.SensorFault, SC.ModelErrors, SC.Fall, SC.Phase))
    out += [END]
    return "\n".join(out) + "\n"


def update_file(path: str) -> bool:
    """Replace the generated part of a markdown file (or append it); True if the file changed."""
    from pathlib import Path
    p = Path(path)
    text = p.read_text(encoding="utf-8") if p.exists() else ""
    ref = reference_markdown()
    if BEGIN in text and END in text:
        new = text[: text.index(BEGIN)] + ref + text[text.index(END) + len(END) + 1:]
    else:
        new = text + ("\n" if text and not text.endswith("\n") else "") + ref
    if new != text:
        p.write_text(new, encoding="utf-8")
    return new != text


if __name__ == "__main__":  # pragma: no cover
    import sys
    if len(sys.argv) == 3 and sys.argv[1] == "--write":
        print("updated" if update_file(sys.argv[2]) else "up to date")
    else:
        print(reference_markdown(), end="")
