"""Scene geometry -> a gmsh model in metres: primitives, CAD files (STEP/IGES/BREP) and .msh files.

Runs on one rank (gmsh is serial). Every volume ends up in exactly one volume physical group
(a region); `gmshio.model_to_mesh` needs that, and per-region materials use it.
"""
from __future__ import annotations

import contextlib
import errno
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

from contracts.errors import InputError
from contracts.primitives import box_corner, cylinder_base
from contracts.scene import LENGTH_UNITS

from .gmsh_api import gmsh

CAD_KINDS = ("step", "iges", "brep")
DEFAULT_REGION = "body"


@dataclass
class GeometryInfo:
    kind: str                         # box | cylinder | step | iges | brep | msh
    source: str                       # file path or primitive description
    cad_volume: float | None          # OpenCASCADE's volume (m^3); None for a given mesh
    regions: dict = field(default_factory=dict)   # region name -> volume physical group tag
    scale: float = 1.0                # applied to the mesh nodes after meshing (msh files only)
    premeshed: bool = False


def geometry_kind(geom: dict) -> str:
    return next(k for k in ("box", "cylinder", *CAD_KINDS, "msh") if k in geom)


def build_geometry(geom: dict, resolve, where: str) -> GeometryInfo:
    """Fill the current gmsh model from a scene's `geometry` table. `resolve` maps a scene path
    to a filesystem path; `where` is the field prefix for error messages."""
    kind = geometry_kind(geom)
    occ = gmsh.model.occ
    if kind == "box":
        corner, size = box_corner(geom["box"])
        occ.addBox(*corner, *size)
        source = "box {} x {} x {} m".format(*geom["box"])
    elif kind == "cylinder":
        c = geom["cylinder"]
        base, d, r = cylinder_base(c)
        occ.addCylinder(*base, *d, r)
        source = f"cylinder r = {r} m, length = {c['length']} m along {c['axis']}"
    elif kind in CAD_KINDS:
        source = str(_existing_file(geom[kind], resolve, f"{where}.geometry.{kind}"))
        _import_cad(source, kind, geom.get("unit"), f"{where}.geometry")
    else:
        source = str(_existing_file(geom["msh"], resolve, f"{where}.geometry.msh"))
        return _load_msh(source, geom.get("unit", "m"), where)
    occ.synchronize()
    return _regions_from_volumes(kind, source, geom.get("allow_disjoint", False), where)


def _existing_file(path: str, resolve, fieldname: str) -> Path:
    p = resolve(path)
    if p.is_dir():
        raise InputError(fieldname, path, f"is a directory ({p}); allowed: a file")
    if not p.is_file():
        try:
            os.stat(p)
        except OSError as e:                 # a symlink loop, a dangling symlink, no such file
            why = "a symlink that never reaches a file" if e.errno == errno.ELOOP else \
                f"a symlink to a missing file ({os.path.realpath(p)})" if p.is_symlink() else "no such file"
            raise InputError(fieldname, path, f"{why} ({p})") from None
        raise InputError(fieldname, path, f"is not a regular file ({p})")
    try:
        with open(p, "rb") as f:
            f.read(1)
    except OSError as e:
        raise InputError(fieldname, path, f"cannot be read ({e.strerror})") from None
    return p


# --- CAD files ---------------------------------------------------------------------------------

def _import_cad(path: str, kind: str, unit: str | None, where: str):
    # OpenCASCADE converts STEP/IGES coordinates from the file's declared unit to metres;
    # BREP carries no unit (OpenCASCADE's own unit, millimetres, unless `unit` says otherwise).
    if kind == "brep":
        scale = LENGTH_UNITS[unit or "mm"]
    elif unit is None:
        scale = 1.0
    elif kind == "step":
        declared = step_length_unit(path)
        if declared is None:
            raise InputError(f"{where}.unit", unit, f"cannot override: no length unit found in {path}")
        scale = LENGTH_UNITS[unit] / declared
    else:
        raise InputError(f"{where}.unit", unit, "an override is supported for STEP, BREP and msh files; "
                         "IGES files are converted from their declared unit")
    gmsh.option.setString("Geometry.OCCTargetUnit", "M" if kind != "brep" else "")
    # Scale on import (gp_Trsf, exact): occ.dilate is a general affine map (BRepBuilderAPI_GTransform)
    # that re-approximates the faces as B-splines and changes the part.
    gmsh.option.setNumber("Geometry.OCCScaling", scale)
    try:
        with _stdout_to_devnull():          # OpenCASCADE prints its parse errors on fd 1
            gmsh.model.occ.importShapes(path)
    except Exception as e:  # gmsh raises a bare Exception with its last error
        raise InputError(f"{where}.{kind}", path, f"OpenCASCADE cannot read it as {kind.upper()} ({e})") from None
    finally:
        gmsh.option.setNumber("Geometry.OCCScaling", 1.0)


@contextlib.contextmanager
def _stdout_to_devnull():
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


_SI_PREFIX = {"$": 1.0, ".MILLI.": 1e-3, ".CENTI.": 1e-2, ".DECI.": 1e-1, ".KILO.": 1e3, ".MICRO.": 1e-6}
_NAMED_UNITS = {"INCH": 0.0254, "FOOT": 0.3048, "MILLIMETRE": 1e-3, "METRE": 1.0}


def step_length_unit(path: str) -> float | None:
    """The length unit (in metres) declared in a STEP file's LENGTH_UNIT, or None."""
    text = Path(path).read_text(errors="replace")
    for entity in re.findall(r"#\d+\s*=\s*\((.*?)\)\s*;", text, flags=re.S):
        if "LENGTH_UNIT" not in entity:
            continue
        si = re.search(r"SI_UNIT\s*\(\s*(\$|\.\w+\.)\s*,\s*\.METRE\.\s*\)", entity)
        if si:
            return _SI_PREFIX.get(si.group(1))
        named = re.search(r"CONVERSION_BASED_UNIT\s*\(\s*'([^']+)'", entity)
        if named:
            return _NAMED_UNITS.get(named.group(1).upper())
    return None


def _regions_from_volumes(kind: str, source: str, allow_disjoint: bool, where: str) -> GeometryInfo:
    occ = gmsh.model.occ
    volumes = [t for _, t in occ.getEntities(3)]
    if not volumes:
        raise InputError(f"{where}.geometry.{kind}", source,
                         "contains no solid; allowed: a file with at least one closed solid volume")
    names = {v: _label(gmsh.model.getEntityName(3, v)) for v in volumes}
    cad_volume = sum(occ.getMass(3, v) for v in volumes)
    if len(volumes) > 1:
        # Touching volumes of one part become one conformal body (shared faces meshed once).
        _, out_map = occ.fragment([(3, v) for v in volumes], [])
        occ.synchronize()
        names = {t: names[v] for v, children in zip(volumes, out_map) for d, t in children if d == 3}
        volumes = sorted(names)
        cad_volume = sum(occ.getMass(3, v) for v in volumes)
        pieces = connected_components(volumes, lambda v: {abs(t) for _, t in
                                                          gmsh.model.getBoundary([(3, v)], oriented=False)})
        if len(pieces) > 1 and not allow_disjoint:
            raise InputError(f"{where}.geometry.{kind}", source,
                             f"has {len(pieces)} disjoint pieces (volumes {pieces}); allowed: one connected "
                             "part, or set geometry.allow_disjoint = true")
    regions: dict[str, list[int]] = {}
    for v in volumes:
        regions.setdefault(names[v] or DEFAULT_REGION, []).append(v)
    tags = {name: gmsh.model.addPhysicalGroup(3, vols) for name, vols in regions.items()}
    for name, tag in tags.items():
        gmsh.model.setPhysicalName(3, tag, name)
    return GeometryInfo(kind, source, cad_volume, tags)


def _label(name: str) -> str:
    # gmsh names imported STEP solids "Shapes/<product>"; keep the last part.
    return name.rsplit("/", 1)[-1].strip() if name else ""


def connected_components(nodes, neighbours_key) -> list[list[int]]:
    """Groups of volumes that share a boundary surface (union–find on shared keys)."""
    parent = {v: v for v in nodes}

    def find(v):
        while parent[v] != v:
            parent[v] = parent[parent[v]]
            v = parent[v]
        return v

    owner = {}
    for v in nodes:
        for key in neighbours_key(v):
            if key in owner:
                parent[find(v)] = find(owner[key])
            else:
                owner[key] = v
    groups: dict[int, list[int]] = {}
    for v in nodes:
        groups.setdefault(find(v), []).append(v)
    return sorted(groups.values())


# --- gmsh mesh files -----------------------------------------------------------------------------

def _load_msh(path: str, unit: str, where: str) -> GeometryInfo:
    try:
        gmsh.merge(path)
    except Exception as e:
        raise InputError(f"{where}.geometry.msh", path, f"gmsh cannot read it ({e})") from None
    if not gmsh.model.getEntities(3) or not any(
            len(gmsh.model.mesh.getElements(3, t)[0]) for _, t in gmsh.model.getEntities(3)):
        raise InputError(f"{where}.geometry.msh", path, "holds no volume elements; allowed: a 3-D tetrahedral mesh")
    regions = {gmsh.model.getPhysicalName(3, t) or f"region{t}": t for _, t in gmsh.model.getPhysicalGroups(3)}
    if not regions:
        tag = gmsh.model.addPhysicalGroup(3, [t for _, t in gmsh.model.getEntities(3)])
        gmsh.model.setPhysicalName(3, tag, DEFAULT_REGION)
        regions = {DEFAULT_REGION: tag}
    return GeometryInfo("msh", path, None, regions, scale=LENGTH_UNITS[unit], premeshed=True)
