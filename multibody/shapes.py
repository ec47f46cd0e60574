"""What each body looks like in the animation: a `Shape` per body, in its body frame.

Every shape is points X (n, 3), their modal displacement rows (3n, m: u = modes @ q, dof 3*i+k
is component k of point i) and cells of one kind, so that one rule draws every body:
x = R + A (X + u) (results.deformed_points).

  solid        the ROM's tetrahedral mesh ("tetra" | "tetra10", VTK node order), its stress modes
  beam         the centreline (the ROM's nodes) swept with the section: a closed triangle
               surface; each section vertex moves with its centreline node (translation; the
               section's small rotation by the slope is not drawn: second order for a section
               small against the length)
  rigid        two or more points (the scene's `points`, the ROM's interfaces) joined in order
               by a square bar of side BAR_SIDE x its length; otherwise the uniform box of the
               body's mass and inertia (the box with the same principal moments), at its centre
               of mass, along its principal axes

numpy only. `scene_shapes` takes the section and points from the scene; `rom_shape` works from
a ROM alone (a beam then gets a square section of BAR_SIDE x its length).
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from contracts.errors import InputError
from contracts.p2_tetrahedron import DOLFINX_TO_VTK_TET10

CIRCLE_SIDES = 12          # polygon of a round section
BAR_SIDE = 0.04            # section side of a bar drawn without a given section, x its length
MIN_BOX = 0.02             # a flat box's thinnest side, x its largest (a box of zero thickness is invisible)


@dataclass(eq=False)
class Shape:
    kind: str                      # "tetra" | "tetra10" | "triangle"
    points: np.ndarray             # (n, 3) body frame, m
    cells: np.ndarray              # (c, 4 | 10 | 3) point indices, VTK order
    modes: np.ndarray              # (3n, m)
    stress_modes: np.ndarray | None = None   # (m, n, 6) Voigt, Pa per unit q (solids)

    @property
    def size(self) -> float:
        """The largest extent of the undeformed shape, m."""
        return float(np.ptp(self.points, axis=0).max()) if len(self.points) else 0.0


def file_stem(name: str) -> str:
    """A body name as a file name part."""
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", name)


# ---------------------------------------------------------------- per kind of body

def solid_shape(nodes, cells, modes, stress_modes=None, where: str = "rom") -> Shape:
    """A meshed body: its tetrahedra (dolfinx order, (c, 4) or (c, 10)), checked for shapes."""
    nodes = np.asarray(nodes, dtype=float)
    cells = np.asarray(cells)
    modes = np.asarray(modes, dtype=float)
    n = len(nodes)
    if nodes.ndim != 2 or nodes.shape[1] != 3:
        raise InputError(f"{where}.nodes shape", nodes.shape, "allowed: (n, 3)")
    if cells.ndim != 2 or cells.shape[1] not in (4, 10) or cells.dtype.kind not in "iu":
        raise InputError(f"{where}.cells shape", cells.shape, "allowed: integer (c, 4) or (c, 10)")
    if cells.min() < 0 or cells.max() >= n:
        raise InputError(f"{where}.cells", f"node index {cells.min()}..{cells.max()}", f"allowed: 0..{n - 1}")
    if modes.ndim != 2 or modes.shape[0] != 3 * n:
        raise InputError(f"{where}.modes shape", modes.shape, f"allowed: ({3 * n}, m)")
    m = modes.shape[1]
    if stress_modes is not None:
        stress_modes = np.asarray(stress_modes, dtype=float)
        if stress_modes.shape != (m, n, 6):
            raise InputError(f"{where}.stress_modes shape", stress_modes.shape, f"allowed: ({m}, {n}, 6)")
    kind, vtk = ("tetra10", cells[:, DOLFINX_TO_VTK_TET10]) if cells.shape[1] == 10 else ("tetra", cells)
    return Shape(kind, nodes, np.ascontiguousarray(vtk, dtype=np.int64), modes, stress_modes)


def section_outline(section: dict | None, length: float) -> np.ndarray:
    """The section's outline (k, 2) in its (y, z) axes (preprocess/beam/section.py): a rectangle
    [b, h] (b along y), a circle or tube (its outer circle) as a polygon, A with Iy, Iz as the
    rectangle of the same radii of gyration; without a section, a square of BAR_SIDE x length."""
    section = section or {}
    if "rectangle" in section:
        b, h = section["rectangle"]
    elif "circle" in section or "tube" in section:
        d = section["circle"] if "circle" in section else section["tube"][0]
        a = 2 * np.pi * np.arange(CIRCLE_SIDES) / CIRCLE_SIDES
        return 0.5 * d * np.column_stack([np.cos(a), np.sin(a)])
    elif {"A", "Iy", "Iz"} <= set(section):
        b, h = np.sqrt(12 * section["Iz"] / section["A"]), np.sqrt(12 * section["Iy"] / section["A"])
    else:
        b = h = BAR_SIDE * length
    return 0.5 * np.array([[-b, -h], [b, -h], [b, h], [-b, h]], dtype=float)


def section_axes(line) -> np.ndarray:
    """(n, 3, 3) per point of a polyline (n, 3): columns tangent t (central differences),
    y = e_z x t (e_y where t is along z), z = t x y: the beam element's axes
    (preprocess/beam/element.element_frame), averaged at interior points."""
    line = np.asarray(line, dtype=float)
    t = np.gradient(line, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    y = np.cross([0.0, 0.0, 1.0], t)
    norm = np.linalg.norm(y, axis=1, keepdims=True)
    y = np.where(norm > 1e-9, y / np.where(norm > 1e-9, norm, 1.0), [0.0, 1.0, 0.0])
    return np.stack([t, y, np.cross(t, y)], axis=2)


def swept_surface(line, outline) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A polyline (n, 3) swept with a section outline (k, 2): the points ((n k + 2), 3; ring i
    is points i*k .. i*k+k-1, then the two end centres), closed triangles (2 k (n - 1) + 2 k, 3)
    and, per point, the index of the line point it moves with."""
    line, outline = np.asarray(line, dtype=float), np.asarray(outline, dtype=float)
    n, k = len(line), len(outline)
    axes = section_axes(line)
    rings = line[:, None, :] + outline[None, :, 0, None] * axes[:, None, :, 1] \
        + outline[None, :, 1, None] * axes[:, None, :, 2]
    points = np.vstack([rings.reshape(-1, 3), line[[0, -1]]])
    i, j = np.meshgrid(np.arange(n - 1), np.arange(k), indexing="ij")
    a, b = i * k + j, i * k + (j + 1) % k                   # ring i, vertices j and j+1
    sides = np.concatenate([np.stack([a, b, b + k], -1).reshape(-1, 3), np.stack([a, b + k, a + k], -1).reshape(-1, 3)])
    j = np.arange(k)
    start, end = n * k, n * k + 1
    caps = np.concatenate([np.column_stack([np.full(k, start), (j + 1) % k, j]),
                           np.column_stack([np.full(k, end), (n - 1) * k + j, (n - 1) * k + (j + 1) % k])])
    follows = np.concatenate([np.repeat(np.arange(n), k), [0, n - 1]])
    return points, np.concatenate([sides, caps]).astype(np.int64), follows


def beam_shape(nodes, modes, section: dict | None = None) -> Shape:
    """A beam: its centreline nodes (n, 3) with their translation rows `modes` (3n, m), swept
    with `section` (scene key; None: a square of BAR_SIDE x the length)."""
    nodes, modes = np.asarray(nodes, dtype=float), np.asarray(modes, dtype=float)
    length = float(np.linalg.norm(np.diff(nodes, axis=0), axis=1).sum())
    points, cells, follows = swept_surface(nodes, section_outline(section, length))
    rows = (3 * follows[:, None] + np.arange(3)).ravel()
    return Shape("triangle", points, cells, modes[rows], None)


def bar_shape(points) -> Shape:
    """Rigid points (k >= 2, body frame) joined in order by a square bar of side BAR_SIDE x its length."""
    points = np.asarray(points, dtype=float)
    length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
    x, cells, _ = swept_surface(points, section_outline(None, length))
    return Shape("triangle", x, cells, np.zeros((3 * len(x), 0)), None)


def equivalent_box(mass: float, inertia) -> tuple[np.ndarray, np.ndarray]:
    """(sides (3,), axes (3, 3) columns) of the uniform box with the principal moments of
    `inertia` (about the centre of mass): J_1 = m (b² + c²) / 12 ..., so a² = 6 (J_2 + J_3 − J_1) / m;
    a side the moments make zero (a planar body's) is MIN_BOX x the largest."""
    J, axes = np.linalg.eigh(0.5 * (np.asarray(inertia, dtype=float) + np.asarray(inertia, dtype=float).T))
    axes[:, 2] *= np.sign(np.linalg.det(axes))                   # right-handed: the faces stay outward
    sides = np.sqrt(np.clip(6.0 * (J.sum() - 2 * J) / mass, 0.0, None))
    return np.maximum(sides, MIN_BOX * sides.max()), axes


def box_shape(mass: float, center_of_mass, inertia) -> Shape:
    """A rigid body without points: its equivalent uniform box (equivalent_box), 12 triangles."""
    sides, axes = equivalent_box(mass, inertia)
    corners = np.array([[i, j, k] for i in (-0.5, 0.5) for j in (-0.5, 0.5) for k in (-0.5, 0.5)])
    points = np.asarray(center_of_mass, dtype=float) + (corners * sides) @ axes.T
    faces = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
             [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    return Shape("triangle", points, np.array(faces, dtype=np.int64), np.zeros((24, 0)), None)


# ---------------------------------------------------------------- per body of a run

def rom_shape(rom, section: dict | None = None, points=None, where: str = "rom") -> Shape:
    """The shape of a body from its ROM (contracts.rom.ROM): a mesh if it has cells, a beam if it
    has nodes but no cells (`section`: the scene's), else rigid: a bar through `points` (k, 3),
    body frame, when there are two or more, else its equivalent box."""
    if len(rom.cells):
        return solid_shape(rom.nodes, rom.cells, rom.modes, rom.stress_modes, where)
    if len(rom.nodes) >= 2:
        return beam_shape(rom.nodes, rom.modes, section)
    points = np.zeros((0, 3)) if points is None else np.asarray(points, dtype=float).reshape(-1, 3)
    if len(np.unique(points, axis=0)) >= 2:
        return bar_shape(points)
    mp = rom.mass_properties
    return box_shape(mp["mass"], mp["center_of_mass"], mp["inertia"])


def scene_shapes(scene, roms: dict) -> dict:
    """{body name: Shape} of every body of `scene` ({name: ROM} as run): a beam's section and a
    rigid body's points (its `points`, then its ROM's interface centres) come from the scene."""
    out = {}
    for b in scene.bodies:
        rom = roms[b["name"]]
        origin = np.asarray(rom.frame["origin_in_geometry"], dtype=float)
        points = [np.asarray(p, dtype=float) - origin for p in b.get("points", {}).values()]
        points += [np.asarray(itf["center"], dtype=float) for itf in rom.interfaces.values()]
        out[b["name"]] = rom_shape(rom, b.get("section"), np.array(points).reshape(-1, 3), f"bodies.{b['name']}.rom")
    return out
