"""The reduce job: FE body model -> modal basis -> invariants -> ROM file (rank 0 writes).

Builds the FE model first when its file is missing, stale (input hash) or fails its checks,
so that `ffrf reduce` alone takes a scene all the way to a ROM.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mpi4py import MPI

from contracts.cache import cache_path
from contracts.errors import InputError
from contracts.hashing import body_input_hash, rom_input_hash
from contracts.parallel import on_root, share
from contracts.progress import Progress
from contracts.rom import INTERFACE_LOADS, ROM, load_case_names, write_rom
from contracts.scene import Scene
from preprocess import cached_fe_body, preprocess_body, read_fe_body, read_fe_stiffness, stored_checksum
from preprocess.shape_integrals import VectorMass

from .coupling import COMPONENTS, build_transform, interface_dofs, rigid_fit
from .craig_bampton import craig_bampton
from .free_free import free_free_modes
from .geometric_stiffness import reduced_geometric_stiffness
from .invariants import invariants
from .load_cases import solid_inertial_loads
from .modal_basis import damping_matrix
from .mode_selection import AUTO_MAX, keep_excited, residual_flexibility
from .reference_conditions import check_reference_conditions
from .stress_modes import element_stress_modes, nodal_stress_modes


def fe_path(scene: Scene, name: str, build_dir: Path) -> Path:
    """Where the body's FE model is in the build cache."""
    return cache_path(build_dir, name, body_input_hash(scene, scene.body(name)), "fe")


def fe_model(scene: Scene, name: str, build_dir: Path, comm, progress: Progress):
    """The body's FE model from the build cache on root (None elsewhere), built when missing,
    stale or failing its checks (contracts.cache.cached)."""
    want = body_input_hash(scene, scene.body(name))
    path = fe_path(scene, name, build_dir)
    fe = on_root(comm, lambda: cached_fe_body(path, want, progress))
    if share(comm, fe is None if comm.rank == 0 else None):
        preprocess_body(scene, name, path, comm, progress)
        return read_fe_body(path) if comm.rank == 0 else None
    if progress is not None:
        progress.say(f"FE model {path} is up to date")
    return fe


class Matrices:
    """K and M of root's FE model for the modes stage, held only while asked for: the first K()
    hands over the model's own K (the model then holds none), a later one reads it again from the
    FE file (~0.3 s at 1e6 DOFs) and gives it back to the model; M() is M = M_s ⊗ I3 as an
    operator, never formed (preprocess/shape_integrals.py VectorMass). So rank 0 need not keep K
    and M through the factorisation of K − σM (bench/RESULTS.md, "Reduce memory under mpirun")."""

    def __init__(self, fe, path: Path):
        self.fe, self.path, self.checksum = fe, path, stored_checksum(path)

    def K(self):
        fe = self.fe
        if fe.K is None:
            fe.K = read_fe_stiffness(self.path, self.checksum)
            return fe.K
        K, fe.K = fe.K, None
        return K

    def M(self) -> VectorMass:
        return VectorMass(self.fe.M_s)


@dataclass
class Plan:
    """What a reduction method condenses and fixes, and where its body frame is."""
    condensed: dict                   # interface name -> Interface, condensed to a 6-dof master
    fixed: dict                       # interface name -> components held at zero
    boundary: list                    # interfaces whose masters are Craig–Bampton boundary dofs
    origin: np.ndarray                # body frame origin in the geometry frame (axes: geometry)
    description: str


def _check_held(red: dict, fe, where: str):
    """An FE model that holds nodes without their stiffness (fe.held_nodes: MAPDL's D in a .full,
    K has no rows for them) reduces only with them held: a Craig–Bampton frame interface that
    holds every one rigidly. Its fixed-interface modes need K_ii, M_ii alone, and the frame's
    constraint modes are the rigid motions of the body frame; free–free modes, reference
    conditions or an average coupling need the missing rows. Refused in one line otherwise."""
    held = fe.held_nodes
    if not len(held):
        return
    how = (f"the FE model holds {len(held)} nodes without their stiffness (not in the export: MAPDL's D); allowed: "
           "method 'craig-bampton' with its frame on an interface that holds them all, rigid coupling (select = "
           "{ nset = \"D\" })")
    if red["method"] != "craig-bampton":
        raise InputError(f"{where}.reduction.method", red["method"], how)
    itf = fe.interfaces[red["frame"]]
    n_in = int(np.isin(held, itf.nodes).sum())
    if n_in < len(held) or itf.coupling != "rigid":
        raise InputError(f"{where}.interfaces.{red['frame']}", f"{n_in} of the {len(held)} held nodes, coupling "
                         f"{itf.coupling}", how)


def _plan(body: dict, fe, where: str) -> Plan:
    red = body["reduction"]
    method = red["method"]
    _check_held(red, fe, where)
    centers = {k: v.center for k, v in fe.interfaces.items()}
    if method == "craig-bampton":
        frame = red["frame"]                      # an interface of the body (contracts.references)
        fixed = {frame: list(COMPONENTS)}
        return Plan(fe.interfaces, fixed, [k for k in fe.interfaces if k != frame], centers[frame],
                    f"attached to interface '{frame}' (its 6-dof master held at zero), geometry axes")
    if method == "modes":
        fixed = red.get("fix")
        if not fixed:
            raise InputError(f"{where}.reduction.fix", None, "method 'modes' needs reference conditions, "
                             "e.g. fix = { A = ['x', 'y', 'z', 'rx'], B = ['y', 'z'] }")
        check_reference_conditions(fixed, centers, where)
        return Plan({k: fe.interfaces[k] for k in fixed}, fixed, [], np.zeros(3),
                    "reference conditions " + json.dumps(fixed) + " (seed eq. 18), geometry origin and axes")
    com = fe.mass_properties()["center_of_mass"]
    return Plan({}, {}, [], com, "mean axes: center of mass, geometry axes (modes M-orthogonal to rigid motions)")


# What a factorisation and eigensolve do not depend on: reduction tables that differ only in
# these share them (reduce_body's siblings)
PER_ROM = ("modes", "geometric_stiffening", "rayleigh", "damping_ratio")


def shares_factorisation(a: dict, b: dict) -> bool:
    """Whether two reduction tables of one FE model can be reduced from one factorisation and
    eigensolve: equal but in PER_ROM, and neither with "auto" modes (those it keeps are known
    only after its eigensolve)."""
    def rest(r):
        return {k: v for k, v in r.items() if k not in PER_ROM}
    return rest(a) == rest(b) and "auto" not in (a["modes"], b["modes"])


def reduce_body(scene: Scene, name: str, out=None, build_dir="build", comm=MPI.COMM_WORLD,
                progress: Progress | None = None, siblings=()) -> dict:
    """Reduce body `name` to a ROM file (default: its place in the build cache,
    <build_dir>/<name>-<hash>.rom.h5); the summary of docs/design.md section 3 on every rank.
    `siblings`: more reduction tables of the body that share its factorisation
    (shares_factorisation: more modes, geometric stiffening, damping), reduced from the same
    factorisation, eigensolve and static load cases, each written to its place in the build
    cache; their ROM paths in the summary's "siblings"."""
    t0 = time.perf_counter()
    progress = progress if progress is not None and comm.rank == 0 else Progress(enabled=False)
    body = scene.body(name)
    where = f"bodies.{name}"
    if body["type"] != "flexible" or "reduction" not in body:
        raise InputError(f"{where}.reduction", body.get("reduction"), "a flexible body with a reduction table is needed")
    build_dir = Path(build_dir)
    red = body["reduction"]
    settings = [red, *siblings]
    if not all(shares_factorisation(red, s) for s in siblings):
        raise ValueError(f"{where}: siblings must share the body's factorisation (reduce.run.shares_factorisation)")
    fe = fe_model(scene, name, build_dir, comm, progress)
    root = comm.rank == 0
    plan = on_root(comm, lambda: _plan(body, fe, where))
    matrices = Matrices(fe, fe_path(scene, name, build_dir)) if root else None
    if any(s.get("geometric_stiffening", False) for s in settings):
        _check_stiffening(fe, where, comm)
    auto = red["modes"] == "auto"
    counts = [AUTO_MAX] if auto else [s["modes"] for s in settings]     # normal modes per ROM
    cases = on_root(comm, lambda: _loaded_interfaces(body, fe))     # static load cases: always (residual
    with progress.stage("modes", f"{red['method']} modes of {name}"):   # flexibility), K_G when stiffened
        if red["method"] == "free-free":
            loads = _nodal_loads(fe, plan, cases) if root else None
            bases, U = free_free_modes(matrices, fe.nodes if root else None, plan.origin if root else None,
                                       counts, comm, progress, where + ".reduction", loads)
        else:
            tr = on_root(comm, lambda: build_transform(fe.nodes, plan.condensed, fe.nodal_masses, plan.fixed))
            boundary = np.concatenate([tr.master_cols[k] for k in plan.boundary] or [np.zeros(0, np.int64)]) \
                if root else None
            loads = (lambda: _condensed_loads(fe, plan, tr, cases)) if root else None
            held = "frame" if red["method"] == "craig-bampton" else "fix"     # what holds the body
            bases, U = craig_bampton(matrices, tr.T if root else None, boundary, counts, comm, progress,
                                     where + ".reduction", loads, (f"{where}.reduction.{held}", red.get(held)))
        if auto and root:
            bases = [keep_excited(fe.K, *bases[0], U, load_case_names(cases), fe.nodes,
                                  fe.mass_properties()["mass"], red, progress, where)]
    written = []                                  # (ROM, path) per reduction table
    for k, s in enumerate(settings):
        lam, Phi = bases[k] if root else (None, None)
        K_G = None
        if s.get("geometric_stiffening", False):
            with progress.stage("stiffening", f"geometric stiffness of {name}: {U.shape[1] if root else ''} load cases"):
                K_G = reduced_geometric_stiffness(fe, U, Phi, comm, progress)
        # on root, a refusal by the ROM's checks raised on every rank: none is left waiting
        rom_and_path = on_root(comm, lambda: _write_reduced(fe, body, s, plan, lam, Phi, U, cases, K_G,
                                                            out if k == 0 else None, build_dir, progress))
        if root:
            written.append(rom_and_path)
    summary = None
    if root:
        rom, path = written[0]
        normal = rom.n_modes if auto else red["modes"]         # "auto" keeps leading modes of the whole basis
        summary = {"body": name, "rom": str(path), "method": red["method"], "modes": rom.n_modes,
                   "normal_modes": normal, "constraint_modes": rom.n_modes - normal,
                   "frequencies_hz": rom.frequencies_hz.tolist(), "dofs": int(3 * len(fe.nodes)),
                   "load_cases": len(rom.geometric_stiffness.get("cases", [])),
                   "siblings": [str(p) for _, p in written[1:]],
                   "stage_s": {k: round(v, 3) for k, v in progress.times.items()},
                   "mpi_ranks": comm.size, "wall_s": time.perf_counter() - t0}
    return share(comm, summary)


def _write_reduced(fe, body: dict, red: dict, plan: Plan, lam, Phi, U, cases: list, K_G, out,
                   build_dir: Path, progress) -> tuple:
    """(ROM, its path) of one reduction table `red` of the body, written (default: its place in
    the build cache)."""
    with progress.stage("invariants", "invariants, interface rows, stress modes"):
        rom = _assemble_rom(fe, red, plan, lam, Phi)
        rom.residual_flexibility = _residual_flexibility(fe, plan, lam, Phi, U, load_case_names(cases))
        if K_G is not None:
            rom.geometric_stiffness = {"cases": load_case_names(cases), "K_G": K_G}
    out = Path(out) if out else cache_path(build_dir, body["name"], rom.input_hash, "rom")
    with progress.stage("output", f"writing {out}"):
        write_rom(out, rom)
    return rom, out


def _loaded_interfaces(body: dict, fe) -> list:
    """The interfaces that get unit load cases: all but a Craig–Bampton frame (its reactions
    balance the body's loads)."""
    frame = body["reduction"].get("frame") if body["reduction"]["method"] == "craig-bampton" else None
    return [k for k in fe.interfaces if k != frame]


def _residual_flexibility(fe, plan: Plan, lam: np.ndarray, Phi: np.ndarray, U: np.ndarray, cases: list) -> dict:
    """What the modes miss of each unit load case's static displacement: U_c − Φ Λ⁻¹ Φᵀ K U_c,
    the K-orthogonal complement of U_c to the modes (Φᵀ K Φ = Λ, and Φᵀ K U_c = Φᵀ f_c on the
    body's free coordinates: relieved for a free body, held at its frame for Craig–Bampton):
    the static part of mode truncation (residual flexibility, MacNeal 1971). At each interface
    centre: the rigid fit of its nodes, as for its Phi_t rows."""
    Rc = residual_flexibility(fe.K, lam, Phi, U)
    X = fe.nodes - plan.origin
    rows = {k: rigid_fit(X[itf.nodes], itf.center - plan.origin, fe.nodal_masses[itf.nodes])[:3]
            @ Rc[interface_dofs(itf.nodes)] for k, itf in fe.interfaces.items()}
    return {"cases": cases, "U": Rc, "interfaces": rows}


def _interface_distribution(fe, name: str) -> np.ndarray:
    """Nodal loads (3n x 6) of a unit force / moment at the interface center, distributed as
    RBE3 does (Gᵀ, G the weighted rigid fit of coupling.py)."""
    itf = fe.interfaces[name]
    G = rigid_fit(fe.nodes[itf.nodes], itf.center, fe.nodal_masses[itf.nodes])
    F = np.zeros((3 * len(fe.nodes), 6))
    F[interface_dofs(itf.nodes)] = G.T
    return F


def _nodal_loads(fe, plan: Plan, cases: list) -> np.ndarray:
    """The 12 inertial loads about the body-frame origin, then 6 per interface (3n x k)."""
    F = [solid_inertial_loads(VectorMass(fe.M_s), fe.nodes - plan.origin)]
    return np.hstack(F + [_interface_distribution(fe, k) for k in cases])


def _condensed_loads(fe, plan: Plan, tr, cases: list) -> np.ndarray:
    """The load cases on the condensed coordinates ũ (u = T ũ): Tᵀ f of the inertial loads; a
    unit load on the master of a condensed interface (through its rigid or average coupling),
    none on a held master component; Tᵀ Gᵀ of an interface that is not condensed."""
    Tt = tr.T.T.tocsr()
    out = [Tt @ solid_inertial_loads(VectorMass(fe.M_s), fe.nodes - plan.origin)]
    for k in cases:
        if k in plan.condensed:
            F = np.zeros((tr.T.shape[1], len(INTERFACE_LOADS)))
            cols = tr.master_cols[k]
            F[cols[cols >= 0], np.flatnonzero(cols >= 0)] = 1.0
        else:
            F = Tt @ _interface_distribution(fe, k)
        out.append(F)
    return np.hstack(out)


def _stress_modes(fe, X: np.ndarray, Phi: np.ndarray) -> np.ndarray | None:
    """Nodal stresses per unit modal coordinate, from each cell's material; of an imported FE
    model (preprocess/fe_import) from its elements and the material its K confirmed, None when
    that is not available (FEBody.stress_note says why)."""
    if fe.elements:
        return element_stress_modes(X, fe.elements, fe.elastic["lambda"], fe.elastic["mu"], Phi) \
            if fe.elastic else None
    lm = fe.cell_lame
    return nodal_stress_modes(X, fe.cells, lm[:, 0], lm[:, 1], Phi)


def _check_stiffening(fe, where: str, comm):
    """Geometric stiffening needs stress states: refused in one line for an imported body whose
    stresses are not available."""
    note = share(comm, fe.stress_note if comm.rank == 0 and fe.elements and not fe.elastic else None)
    if note:
        raise InputError(f"{where}.reduction.geometric_stiffening", True, f"needs the body's stress states, but {note}; "
                         "allowed: false for this body")


def _assemble_rom(fe, red: dict, plan: Plan, lam: np.ndarray, Phi: np.ndarray) -> ROM:
    origin = np.asarray(plan.origin, float)
    X = fe.nodes - origin
    omega = np.sqrt(np.clip(lam, 0.0, None))
    w = fe.nodal_masses
    interfaces = {}
    for k, itf in fe.interfaces.items():
        rows = rigid_fit(X[itf.nodes], itf.center - origin, w[itf.nodes]) @ Phi[interface_dofs(itf.nodes)]
        interfaces[k] = {"center": itf.center - origin, "coupling": itf.coupling,
                         "Phi_t": rows[:3], "Phi_r": rows[3:]}
    mp = fe.mass_properties(origin)
    fixed = plan.fixed
    return ROM(
        name=fe.name, input_hash=rom_input_hash(fe.input_hash, red), method=red["method"],
        frame={"origin_in_geometry": origin, "axes": "geometry", "description": plan.description,
               "reference_conditions": {k: list(v) for k, v in fixed.items()}},
        order=fe.order, nodes=X, cells=fe.cells, modes=Phi, frequencies_hz=omega / (2 * np.pi),
        K=np.diag(lam), M=np.eye(len(lam)), D=damping_matrix(omega, red.get("rayleigh"), red.get("damping_ratio")),
        invariants=invariants(fe.M_s, X, Phi), interfaces=interfaces,
        stress_modes=_stress_modes(fe, X, Phi),
        mass_properties={"mass": mp["mass"], "center_of_mass": mp["center_of_mass"], "inertia": mp["inertia"]},
        geometric_stiffness={}, units="SI", stress_note=fe.stress_note)
