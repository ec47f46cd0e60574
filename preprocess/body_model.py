"""Geometry -> mesh -> FE body model: the preprocess stage's one entry point.

`build_body_model(scene, name)` runs under `mpirun -n N` unchanged: gmsh meshes on rank 0,
dolfinx distributes the mesh and assembles in parallel, and the assembled model is gathered
to rank 0 (global numbering), which alone receives the `FEBody`.
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from mpi4py import MPI

from contracts.errors import InputError
from contracts.files import locked_temporary
from contracts.hashing import body_input_hash
from contracts.interrupt import exit_on_interrupt
from contracts.parallel import bcast_json, gather_csr, gather_rows, on_root
from contracts.progress import Progress
from contracts.scene import Scene

from . import fe_assembly, geometry, mesh_process
from .interfaces import select_interfaces
from .mass_properties import mass_properties
from .shape_integrals import nodal_masses, vector_mass



@dataclass
class FEBody:
    """A discretised flexible body: what the reduce stage needs, all in SI units.

    Dof 3*i + k of K (and of M = M_s ⊗ I3) is displacement component k of node i."""
    name: str
    order: int                        # Lagrange order (1 or 2), isoparametric geometry
    nodes: np.ndarray                 # (n, 3) node coordinates, geometry frame, m
    cells: np.ndarray                 # (ncells, 4 | 10) node indices, dolfinx local order
    cell_regions: np.ndarray          # (ncells,) volume physical group tag of each cell
    regions: dict                     # region name -> tag
    materials: dict                   # region name -> {E, nu, rho}
    M_s: sp.csr_matrix                # (n, n) scalar consistent mass
    K: sp.csr_matrix                  # (3n, 3n) stiffness
    interfaces: dict                  # name -> Interface
    volume: float                     # m^3, of the meshed geometry
    cad_volume: float | None          # m^3, OpenCASCADE's, for CAD and primitive geometry
    quality: dict                     # {"min", "mean"} tetrahedron radius ratio
    input_hash: str
    timings: dict = field(default_factory=dict)
    # an imported body (preprocess/fe_import): its elements {name: (c, nn) node indices, the
    # element's node order (preprocess/elements)}, the material its K confirmed for their stresses
    # ({E, nu, lambda, mu, source}, {} when not available) and the note saying which and why
    elements: dict = field(default_factory=dict)
    elastic: dict = field(default_factory=dict)
    stress_note: str = ""
    # nodes an imported model holds without their stiffness (MAPDL's D in a .full: K has no rows
    # or columns for their DOFs, M was rebuilt from the elements): they must stay held, by a
    # Craig–Bampton frame interface on them (reduce/run.py)
    held_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def M(self) -> sp.csr_matrix:
        return vector_mass(self.M_s)

    @property
    def nodal_masses(self) -> np.ndarray:
        return nodal_masses(self.M_s)

    @cached_property
    def cell_lame(self) -> np.ndarray:
        """(ncells, 2): the Lamé parameters (lambda, mu) of each cell, from its region's material."""
        return fe_assembly.cell_lame(self.cell_regions, self.regions, self.materials)

    def mass_properties(self, origin=None) -> dict:
        """mass_properties.mass_properties of the body, node coordinates relative to `origin`
        (default: the geometry origin)."""
        return mass_properties(self.M_s, self.nodes if origin is None else self.nodes - origin)

    def element_counts(self) -> dict:
        """{element name: count}: an import's own elements (its cells are tetrahedra to draw and
        locate points in), else the mesh's Lagrange tetrahedra."""
        if self.elements:
            return {name: int(len(c)) for name, c in sorted(self.elements.items())}
        return {f"P{self.order} tetrahedra": int(self.cells.shape[0])}

    def summary(self) -> dict:
        """The keys `ffrf preprocess --json` prints (docs/design.md section 3)."""
        mp = self.mass_properties()
        return {
            "body": self.name,
            "mass": mp["mass"],
            "center_of_mass": mp["center_of_mass"].tolist(),
            "inertia": mp["inertia"].tolist(),
            "volume": self.volume,
            "cad_volume": self.cad_volume,
            "nodes": int(self.nodes.shape[0]),
            "dofs": int(3 * self.nodes.shape[0]),
            "cells": int(self.cells.shape[0]),
            "order": self.order,
            "elements": self.element_counts(),
            "quality": self.quality,
            "interfaces": {k: int(len(v.nodes)) for k, v in self.interfaces.items()},
            "stage_s": {k: round(v, 3) for k, v in self.timings.items()},
        }


def _materials_by_region(body: dict, regions: dict, where: str) -> dict:
    extra = sorted(set(body.get("regions", {})) - set(regions))
    if extra:
        raise InputError(f"{where}.regions.{extra[0]}", extra[0],
                         f"no such volume group in the geometry; allowed: {', '.join(sorted(regions))}")
    return {name: body.get("regions", {}).get(name, {}).get("material", body["material"]) for name in regions}


def _mesh_on_root(scene: Scene, body: dict, where: str, progress: Progress):
    """gmsh part (rank 0): geometry, memory check, meshing and its checks in a child process
    (mesh_process), whose mesh is loaded into this process's gmsh model; surface-group node
    coordinates."""
    from .gmsh_api import gmsh

    with locked_temporary(Path(tempfile.gettempdir()) / "ffrf-mesh") as workdir:    # a killed run's goes next time
        out = mesh_process.mesh_in_child(body, scene.base_dir, where, progress, workdir)
        for stage, seconds in out["times"].items():
            progress.times[stage] = progress.times.get(stage, 0.0) + seconds
        with progress.stage("transfer", "reading the mesh of the meshing process"):
            gmsh.merge(out["msh"])
    info_geo = geometry.GeometryInfo(**out["geometry"])
    groups = {}
    for dim, tag in gmsh.model.getPhysicalGroups(2):
        pts = gmsh.model.mesh.getNodesForPhysicalGroup(dim, tag)[1].reshape(-1, 3) * info_geo.scale
        groups[gmsh.model.getPhysicalName(dim, tag) or f"surface{tag}"] = pts
    return info_geo, out["quality"], groups


@dataclass
class Discretisation:
    """The distributed dolfinx model of a body (every rank), before gathering."""
    mesh: object
    cell_tags: object
    V_s: object                       # scalar Lagrange space
    V: object                         # vector Lagrange space, same node numbering
    rho: object                       # DG0 material fields
    lam: object
    mu: object
    regions: dict                     # region name -> cell tag
    materials: dict                   # region name -> {E, nu, rho}
    geometry: geometry.GeometryInfo | None   # rank 0 only
    quality: dict | None                     # rank 0 only
    surface_groups: dict | None              # rank 0 only: name -> node coordinates


def discretise(scene: Scene, name: str, comm=MPI.COMM_WORLD, progress: Progress | None = None) -> Discretisation:
    """Geometry -> gmsh mesh (rank 0) -> distributed dolfinx mesh, spaces and material fields."""
    from .gmsh_api import gmsh
    from dolfinx.io import gmshio

    body = scene.body(name)
    where = f"bodies.{name}"
    if "geometry" not in body:
        raise InputError(f"{where}.geometry", None, "is required to preprocess a body")
    progress = progress if progress is not None and comm.rank == 0 else Progress(enabled=False)
    root = comm.rank == 0
    with exit_on_interrupt():                    # gmsh: Ctrl-C is one line and exit 130 here too
        if root:
            gmsh.initialize(readConfigFiles=False)
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.model.add(name)
        try:
            meshed = on_root(comm, lambda: _mesh_on_root(scene, body, where, progress))
            info_geo, quality, groups = meshed if root else (None, None, None)
            materials = on_root(comm, lambda: _materials_by_region(body, info_geo.regions, where))
            with progress.stage("distribution", "dolfinx mesh"):
                mesh, cell_tags, _ = gmshio.model_to_mesh(gmsh.model if root else None, comm, 0)
        finally:
            if root:
                gmsh.finalize()
    data = [materials, info_geo.regions, info_geo.scale] if root else None
    materials, regions, scale = bcast_json(comm, data) if comm.size > 1 else data
    if scale != 1.0:
        mesh.geometry.x[:] *= scale
    with progress.stage("spaces", "function spaces and material fields"):
        V_s, V = fe_assembly.function_spaces(mesh, body["mesh"]["order"])
        rho, lam, mu = fe_assembly.material_fields(mesh, cell_tags, {regions[r]: m for r, m in materials.items()})
    return Discretisation(mesh, cell_tags, V_s, V, rho, lam, mu, regions, materials, info_geo, quality, groups)


def build_body_model(scene: Scene, name: str, comm=MPI.COMM_WORLD, progress: Progress | None = None) -> FEBody | None:
    """Mesh and discretise body `name` of `scene`. Collective over `comm`; returns the FEBody
    on rank 0 and None on the other ranks."""
    progress = progress if progress is not None and comm.rank == 0 else Progress(enabled=False)
    body = scene.body(name)
    d = discretise(scene, name, comm, progress)
    mesh, V_s = d.mesh, d.V_s
    with progress.stage("assembly", "assembly of M_s and K") as info:
        A_ms = fe_assembly.scalar_mass(V_s, d.rho)
        A_k = fe_assembly.stiffness(d.V, d.lam, d.mu)
        vol = fe_assembly.volume(mesh)
        info["done"] = f"{3 * V_s.dofmap.index_map.size_global} dofs"
    with progress.stage("gather", "gathering the model on rank 0"):
        M_s, K = gather_csr(comm, A_ms), gather_csr(comm, A_k)
        im = V_s.dofmap.index_map
        nodes = gather_rows(comm, V_s.tabulate_dof_coordinates()[: im.size_local])
        cmap = mesh.topology.index_map(3)
        ndpc = V_s.dofmap.dof_layout.num_dofs
        local_cells = V_s.dofmap.list.array.reshape(-1, ndpc)[: cmap.size_local]
        cells = gather_rows(comm, im.local_to_global(local_cells.ravel()).reshape(-1, ndpc).astype(np.int64))
        tag_of_cell = np.zeros(cmap.size_local + cmap.num_ghosts, dtype=np.int32)
        tag_of_cell[d.cell_tags.indices] = d.cell_tags.values
        cell_regions = gather_rows(comm, tag_of_cell[: cmap.size_local])
    for A in (A_ms, A_k):
        A.destroy()
    interfaces = on_root(comm, lambda: select_interfaces(nodes, body.get("interfaces", {}), d.surface_groups,
                                                         f"bodies.{name}"))
    if comm.rank != 0:
        return None
    return FEBody(name=name, order=body["mesh"]["order"], nodes=nodes, cells=cells, cell_regions=cell_regions,
                  regions=d.regions, materials=d.materials, M_s=M_s, K=K, interfaces=interfaces,
                  volume=vol, cad_volume=d.geometry.cad_volume, quality=d.quality,
                  input_hash=body_input_hash(scene, body), timings=dict(progress.times))
