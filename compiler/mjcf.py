"""MJCF robot files as people write them (MuJoCo Menagerie style), read the same way by both sides.

An MJCF file from elsewhere may ``<include>`` other files, keep its meshes under a ``meshdir``
or ``assetdir``, give its geoms materials and classes of defaults, and carry any suffix
(``.xml``, ``.mjcf``). MuJoCo reads all of that; pinocchio's MJCF parser reads the kinematic
tree but not included assets (a geom's material defined in an included file is "not found").
So lexstack reads every MJCF through MuJoCo once:

* :func:`flat_mjcf_text` inlines the includes (relative to the main file's folder, as MuJoCo
  resolves them) and makes the asset folders absolute, so the text compiles from anywhere and
  whatever the file's suffix;
* :func:`mjcf_spec` is that text as a ``mujoco.MjSpec`` (the simulation's starting point);
* :func:`pinocchio_mjcf` writes, under the temporary folder, the same model for pinocchio: every
  body's inertia as MuJoCo compiled it (so that the controller's model and the simulated one
  have the same masses, also for bodies whose inertia MuJoCo derives from their geoms), and no
  materials or textures (visual only, and what pinocchio cannot resolve).

Errors name the file and what is wrong (:class:`MjcfError`).
"""
from __future__ import annotations

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

from lexstack.dsl.errors import LexstackError

if TYPE_CHECKING:
    import mujoco


class MjcfError(LexstackError, ValueError):
    """An MJCF robot file that MuJoCo cannot read or compile."""


#: elements inside <compiler> naming a folder relative to the main file
_ASSET_DIRS = ("assetdir", "meshdir", "texturedir")
#: includes nested deeper than this are taken for a cycle
_MAX_INCLUDE_DEPTH = 16


def _parse(path: Path) -> ET.Element:
    try:
        return ET.parse(str(path)).getroot()
    except ET.ParseError as exc:
        line, col = exc.position
        raise MjcfError(f"{path}:{line}:{col + 1}: not well-formed XML ({exc.msg if hasattr(exc, 'msg') else exc})") \
            from None
    except OSError as exc:
        raise MjcfError(f"cannot read MJCF file {path}: {exc.strerror or exc}") from None


def _inline_includes(element: ET.Element, folder: Path, depth: int, where: Path) -> None:
    """Replace each <include file="..."/> below ``element`` by the children of the included
    file's root (``<mujoco>`` or ``<mujocoinclude>``), recursively."""
    for child in list(element):
        if child.tag != "include":
            _inline_includes(child, folder, depth, where)
            continue
        name = child.get("file")
        if not name:
            raise MjcfError(f"{where}: an <include> without a file")
        if depth >= _MAX_INCLUDE_DEPTH:
            raise MjcfError(f"{where}: includes nested more than {_MAX_INCLUDE_DEPTH} deep (a cycle?) at '{name}'")
        included = (folder / name) if not Path(name).is_absolute() else Path(name)
        if not included.exists():
            raise MjcfError(f"{where}: included file '{name}' not found (looked in {folder})")
        root = _parse(included)
        _inline_includes(root, folder, depth + 1, included)
        position = list(element).index(child)
        element.remove(child)
        for k, grandchild in enumerate(list(root)):
            element.insert(position + k, grandchild)


def flat_mjcf_text(path: str | Path) -> str:
    """The MJCF file's text with its includes inlined and its asset folders absolute."""
    path = Path(path).resolve()
    root = _parse(path)
    if root.tag != "mujoco":
        raise MjcfError(f"{path}: the root element is <{root.tag}>, an MJCF file's is <mujoco>")
    folder = path.parent
    _inline_includes(root, folder, 0, path)
    compilers = root.findall("compiler")
    if not compilers:
        compilers = [ET.Element("compiler")]
        root.insert(0, compilers[0])
    assetdir = None
    for c in compilers:
        for attr in _ASSET_DIRS:
            value = c.get(attr)
            if value is not None:
                absolute = str((folder / value).resolve()) if not Path(value).is_absolute() else value
                c.set(attr, absolute)
                assetdir = absolute if attr == "assetdir" else assetdir
    for attr in ("meshdir", "texturedir"):
        if not any(c.get(attr) for c in compilers):
            compilers[-1].set(attr, assetdir or str(folder))
    return ET.tostring(root, encoding="unicode")


def mjcf_spec(path: str | Path):
    """The MJCF file as a ``mujoco.MjSpec`` (includes inlined, folders absolute)."""
    import mujoco   # here, not at the top: importing the compiler must not import MuJoCo, whose
                    # import fails outright on a bad MUJOCO_GL before the CLI can say so
    try:
        return mujoco.MjSpec.from_string(flat_mjcf_text(path))
    except ValueError as exc:
        raise MjcfError(f"MuJoCo cannot read MJCF file {path}: {exc}") from None


def _compiled(path: str | Path) -> tuple["mujoco.MjSpec", "mujoco.MjModel"]:
    spec = mjcf_spec(path)
    try:
        return spec, spec.compile()
    except ValueError as exc:
        raise MjcfError(f"MuJoCo cannot compile MJCF file {path}: {exc}") from None


def pinocchio_mjcf(path: str | Path) -> Path:
    """A copy of the MJCF file for pinocchio (see the module docstring), written once per content
    under the temporary folder; returns its path."""
    import mujoco
    spec, model = _compiled(path)
    inertials = {}
    for bid in range(1, model.nbody):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, bid)
        if name and model.body_mass[bid] > 0:
            inertials[name] = {"pos": model.body_ipos[bid], "quat": model.body_iquat[bid],
                               "mass": model.body_mass[bid:bid + 1], "diaginertia": model.body_inertia[bid]}
    root = ET.fromstring(spec.to_xml())
    for parent in root.iter():
        for child in list(parent):
            if child.tag in ("material", "texture", "skin", "actuator", "sensor", "tendon", "equality", "contact",
                             "keyframe"):
                parent.remove(child)
    for element in root.iter():
        element.attrib.pop("material", None)
        values = inertials.get(element.get("name", "")) if element.tag == "body" else None
        if values is not None:
            # as MuJoCo compiled it, to the last bit (to_xml rounds to 6 digits)
            for old in element.findall("inertial"):
                element.remove(old)
            inertial = ET.Element("inertial", {k: " ".join(repr(float(x)) for x in v) for k, v in values.items()})
            element.insert(0, inertial)
    text = ET.tostring(root, encoding="unicode")
    folder = Path(tempfile.gettempdir()) / f"lexstack-mjcf-{os.getuid() if hasattr(os, 'getuid') else 0}"
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / f"{Path(path).stem}-{hashlib.sha256(text.encode()).hexdigest()[:16]}.xml"
    if not target.exists():
        scratch = target.with_suffix(f".{os.getpid()}.tmp")
        scratch.write_text(text, encoding="utf-8")
        os.replace(scratch, target)
    return target
