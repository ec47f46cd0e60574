"""Tetrahedral meshing with gmsh: global size, local refinement near interfaces, order 1 or 2,
high-order optimisation of folded curved cells, element quality and a memory estimate made
before meshing."""
from __future__ import annotations

import os

import numpy as np

from contracts.errors import InputError

from . import curved_cells, local_refinement
from .gmsh_api import gmsh

ALGORITHMS_3D = {"delaunay": 1, "frontal": 4, "hxt": 10}   # HXT is parallel and ~10x faster
SURFACE_DELAUNAY = 5                      # gmsh Mesh.Algorithm (2-D): Delaunay
HXT_ABOVE_TETS = 2e5
MIN_QUALITY = 0.01                        # radius ratio below which a tetrahedron is a sliver

# Calibrated on gmsh 4.8 meshes of boxes (see bench/RESULTS.md): tetrahedra per volume/size^3,
# P2 nodes per tetrahedron, and peak preprocess memory per P2 degree of freedom.
TETS_PER_H3 = 4.15
P2_NODES_PER_TET = 1.459
P1_NODES_PER_TET = 0.196
BYTES_PER_DOF = 6700.0


def estimate_dofs(volume: float, size: float, order: int, refined_tets: float = 0.0) -> float:
    return 3 * (estimate_tets(volume, size) + refined_tets) * (P2_NODES_PER_TET if order == 2 else P1_NODES_PER_TET)


def available_memory() -> float:
    """Bytes of memory available now (MemAvailable), or the physical memory size."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def check_memory(volume: float, size: float, order: int, where: str, interfaces: dict, box: np.ndarray):
    """Refuse a mesh that would not fit in memory, before spending minutes meshing it: the
    global size's tetrahedra plus those of each interface's refined region (local_refinement)."""
    have = available_memory()
    refined = {k: refined_tets(itf, size, volume, box) for k, itf in interfaces.items()}
    dofs = estimate_dofs(volume, size, order, sum(refined.values()))
    need = dofs * BYTES_PER_DOF
    if need <= have:
        return
    worst = max(refined, key=refined.get, default=None)
    if worst is not None and refined[worst] > estimate_tets(volume, size):
        itf = interfaces[worst]

        def fits(h):                          # this interface at local size h, the others as they are
            others = sum(refined.values()) - refined[worst]
            tets = others + refined_tets(itf | {"mesh_size": h}, size, volume, box)
            return BYTES_PER_DOF * estimate_dofs(volume, size, order, tets) <= have
        raise InputError(f"{where}.interfaces.{worst}.mesh_size", itf["mesh_size"],
                         f"refining near interface {worst} gives about {dofs:.2e} DOFs needing "
                         f"~{need / 2**30:.3g} GiB, more than the {have / 2**30:.0f} GiB available; allowed: "
                         f"mesh_size >= {local_refinement.smallest(fits, itf['mesh_size'], size):.3g}")
    smallest = size * (need / have) ** (1 / 3)
    raise InputError(f"{where}.mesh.size", size,
                     f"gives about {dofs:.2e} DOFs needing ~{need / 2**30:.0f} GiB, more than the "
                     f"{have / 2**30:.0f} GiB available; allowed: size >= {smallest:.3g}")


def refined_tets(itf: dict, size: float, volume: float, box: np.ndarray) -> float:
    """Tetrahedra an interface's local mesh_size adds (local_refinement, same calibration)."""
    return TETS_PER_H3 * local_refinement.inverse_cube_integral(itf, size, volume, box)


def bounding_box() -> np.ndarray:
    """(2, 3) lower and upper corners of the current gmsh model."""
    return np.array(gmsh.model.getBoundingBox(-1, -1)).reshape(2, 3)


def add_refinement(interfaces: dict, size: float):
    """Background size field: the global size, smaller near interfaces that ask for `mesh_size`.

    A ball of radius `within` (or a slab around a plane) gets the local size, growing linearly
    back to the global size over one more radius (or the local size x 20 for planes)."""
    fields = []
    mf = gmsh.model.mesh.field
    for itf in interfaces.values():
        h = itf.get("mesh_size")
        if h is None or h >= size:
            continue
        sel = itf["select"]
        c = itf["center"]
        if "plane" in sel:
            p, n = np.asarray(sel["plane"]["point"]), np.asarray(sel["plane"]["normal"], float)
            n /= np.linalg.norm(n)
            dist = f"Fabs({n[0]!r}*(x-({p[0]!r}))+{n[1]!r}*(y-({p[1]!r}))+{n[2]!r}*(z-({p[2]!r})))"
            ramp = 20 * h
        else:
            r = sel.get("within", size)
            dist = f"Max(0, Sqrt((x-({c[0]!r}))^2+(y-({c[1]!r}))^2+(z-({c[2]!r}))^2)-{r!r})"
            ramp = max(r, h)
        f = mf.add("MathEval")
        mf.setString(f, "F", f"Min({size!r}, {h!r} + ({size - h!r})*{dist}/{ramp!r})")
        fields.append(f)
    if fields:
        fmin = mf.add("Min")
        mf.setNumbers(fmin, "FieldsList", fields)
        mf.setAsBackgroundMesh(fmin)
        # gmsh 4.8's default surface mesher (Frontal-Delaunay) can leave a small zone inside a
        # face unrefined (a local size of 1/8 the global one was ignored on a box's end face);
        # its Delaunay mesher follows the background field
        gmsh.option.setNumber("Mesh.Algorithm", SURFACE_DELAUNAY)


def estimate_tets(volume: float, size: float) -> float:
    return TETS_PER_H3 * volume / size**3


def choose_algorithm(algorithm: str, volume: float, size: float) -> str:
    if algorithm != "auto":
        return algorithm
    return "hxt" if estimate_tets(volume, size) >= HXT_ABOVE_TETS else "delaunay"


def generate(size: float, order: int, algorithm: str, threads: int = 2):
    """Mesh the current gmsh model's volumes with tetrahedra of the given order."""
    opt = gmsh.option.setNumber
    opt("Mesh.MeshSizeMax", size)
    opt("Mesh.MeshSizeMin", 0.0)
    opt("Mesh.Algorithm3D", ALGORITHMS_3D[algorithm])
    opt("General.NumThreads", threads if algorithm == "hxt" else 1)   # threads reorder nodes run to run
    opt("Mesh.SecondOrderLinear", 0)          # P2 mid-edge nodes on the CAD surfaces
    try:                                      # mpirun binds rank 0 to one core: give gmsh's threads all of them
        bound = os.sched_getaffinity(0)
        os.sched_setaffinity(0, range(os.cpu_count() or 1))
    except (AttributeError, OSError):
        bound = None
    try:
        gmsh.model.mesh.generate(3)
        set_order(order)
    finally:
        if bound is not None:
            os.sched_setaffinity(0, bound)


def set_order(order: int):
    opt = gmsh.option.setNumber
    opt("Mesh.SecondOrderIncomplete", 0)
    gmsh.model.mesh.setOrder(order)


def optimise_high_order():
    """Untangle curved cells, as gmsh's Mesh.HighOrderOptimize = 2 "elastic+optimization" does
    after generate (gmsh reference manual, Mesh.HighOrderOptimize; setOrder alone runs none):
    the elastic smoother (optimize "HighOrderElastic") treats the curved boundary as a
    displacement of the straight mesh and moves the interior nodes as a linear-elastic solid,
    then the direct optimiser (optimize "HighOrder") moves the nodes of the cells whose scaled
    Jacobian is still below Mesh.HighOrderThresholdMin (0.1), boundary nodes on the CAD.
    On the crankshaft at 2 mm the smoother alone took 30 inverted cells to 4, the direct
    optimiser alone none (bench/RESULTS.md).

    When some cell stays below the threshold gmsh reports an error ("Failed to reach critical
    value"), raised by the API, yet keeps the improved nodes: no failure for ffrf, whose test
    is det J > 0 afterwards (curved_cells.inverted)."""
    for method in ("HighOrderElastic", "HighOrder"):
        try:
            gmsh.model.mesh.optimize(method)
        except Exception:  # noqa: BLE001 - gmsh raises a bare Exception; the check afterwards decides
            pass


def tetra_nodes():
    """Node coordinates (ntet, 4 | 10, 3) of all tetrahedra in the current gmsh model, in
    dolfinx's node order (gmsh numbers the P2 edge nodes differently)."""
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    lookup = np.zeros(int(node_tags.max()) + 1, dtype=np.int64)
    lookup[node_tags.astype(np.int64)] = np.arange(len(node_tags))
    x = coords.reshape(-1, 3)
    cells = []
    for etype, nodes in zip(*gmsh.model.mesh.getElements(3)[::2]):
        name, _, _, nn, ref, _ = gmsh.model.mesh.getElementProperties(etype)
        if not name.lower().startswith("tetra") or nn not in (4, 10):
            raise InputError("geometry.msh", name, "unsupported element; allowed: tetrahedra of order 1 or 2")
        perm = curved_cells.to_dolfinx_order(np.asarray(ref).reshape(-1, 3))
        cells.append(x[lookup[nodes.astype(np.int64).reshape(-1, nn)[:, perm]]])
    return np.concatenate(cells) if cells else np.zeros((0, 4, 3))


def warn_quality(q: np.ndarray, name: str, mesh_opts: dict, progress):
    """Warn when slivers (radius ratio below MIN_QUALITY) are in the mesh: their stiffness and
    stresses are unreliable, and they make the stiffness matrix ill-conditioned. In a model made
    for an estimate (a progress context) it is said, not warned: the scene has nothing to change."""
    bad = int(np.sum(q < MIN_QUALITY))
    if not bad:
        return
    said = f"body {name}: {bad} tetrahedra of quality below {MIN_QUALITY:g} (radius ratio, 1 = regular; " \
           f"minimum {q.min():.2g})"
    if progress.context:              # a model made for something else (an estimate's): nothing to act on
        progress.say(f"{said} in this mesh of size {mesh_opts['size']:g} m, not the scene's own")
    else:
        progress.warn(f"{said}: try another bodies.{name}.mesh.size (now {mesh_opts['size']:g}) or "
                      f"mesh.algorithm (now '{mesh_opts['algorithm']}')")


def tet_quality(v: np.ndarray) -> np.ndarray:
    """Radius ratio gamma = 3 r_in / R_circ of tetrahedra (1 regular, -> 0 degenerate).

    r_in = 3V / (total face area); R_circ = |a^2 (b x c) + b^2 (c x a) + c^2 (a x b)| / (12 V)
    with a, b, c the edges from vertex 0."""
    a, b, c = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0], v[:, 3] - v[:, 0]
    bxc, cxa, axb = np.cross(b, c), np.cross(c, a), np.cross(a, b)
    vol6 = np.abs(np.einsum("ij,ij->i", a, bxc))
    faces = [axb, bxc, cxa, np.cross(v[:, 2] - v[:, 1], v[:, 3] - v[:, 1])]
    area = 0.5 * sum(np.linalg.norm(f, axis=1) for f in faces)
    r_in = 0.5 * vol6 / area
    num = (a * a).sum(1)[:, None] * bxc + (b * b).sum(1)[:, None] * cxa + (c * c).sum(1)[:, None] * axb
    r_circ = np.linalg.norm(num, axis=1) / (2 * vol6)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.where(vol6 > 0, 3 * r_in / r_circ, 0.0)
    return q
