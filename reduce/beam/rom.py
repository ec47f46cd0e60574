"""The beam route's reduction: beam body -> modes on the constrained system -> invariants ->
ROM (same schema as the solid route, so multibody is unchanged). numpy/scipy only.

Modes: the lowest `reduction.modes` eigenpairs of B2ᵀ K B2 v = λ B2ᵀ M B2 v (seed eq. 18–19),
dense LAPACK up to DENSE_BELOW coordinates, scipy's shift-invert Lanczos above; the nodal
modes are Φ = B2 V, M-orthonormal (reduced M = I, K = diag(ω²)). "free": the rigid motions
are dropped and the rest made M-orthogonal to them (mean axes at the centre of mass).

ROM contents: nodes = SUBDIVISION points per element along the centreline (body frame) with
their translation rows (3 per node, `modes`); order 0 and no cells; interfaces "start", "end",
"mid" (arc-length midpoint), "vertex<i>" at interior centreline points and every named
`points` entry (attached to the nearest section, rigidly offset), each with Phi_t and Phi_r
from the nodal translations and rotations (slopes).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from contracts.cache import cache_path
from contracts.errors import InputError
from contracts.hashing import beam_input_hash, rom_input_hash
from contracts.progress import Progress
from contracts.rom import ROM, load_case_names, write_rom
from contracts.scene import Scene
from preprocess.beam.model import BeamBody, build_beam_model

from . import geometric_stiffness as bgs
from .invariants import beam_invariants
from .reference_conditions import (RIGID_MOTIONS, check_conditions, fixed_conditions, named_conditions,
                                   reference_matrix, rigid_modes)
from ..modal_basis import damping_matrix, rayleigh_ritz

DENSE_BELOW = 3000               # constrained coordinates: dense eigensolver below, sparse above


def constrained_modes(K, M, B2, n_modes: int, rigid=None, field: str = "reduction.modes"):
    """(λ (m,), Φ (N, m)): the lowest modes of the constrained system, Φ = B2 V M-orthonormal.
    With `rigid` (N, r) and B2 = I: the r rigid modes are dropped (free–free)."""
    K, M, B2 = sp.csr_matrix(K), sp.csr_matrix(M), sp.csr_matrix(B2)
    N = K.shape[0]
    if n_modes == 0:
        return np.zeros(0), np.zeros((N, 0)), "none"
    Kc, Mc = (B2.T @ K @ B2).tocsc(), (B2.T @ M @ B2).tocsc()
    n = Kc.shape[0]
    nr = 0 if rigid is None else rigid.shape[1]
    k = n_modes + nr
    if k > n or (n > DENSE_BELOW and k >= n - 1):
        raise InputError(field, n_modes, f"allowed: at most {n - nr - (1 if n > DENSE_BELOW else 0)} "
                         f"for this many elements ({n} constrained coordinates); use more elements")
    if n <= DENSE_BELOW:
        lam, V = la.eigh(Kc.toarray(), Mc.toarray(), subset_by_index=[0, k - 1])
        solver = "dense"
    else:
        ratio = Kc.diagonal() / np.where(Mc.diagonal() > 0, Mc.diagonal(), np.inf)
        sigma = 0.0 if rigid is None else -1e-8 * float(ratio.max())
        lam, V = spla.eigsh(Kc, k=k, M=Mc, sigma=sigma, which="LM")
        solver = "sparse"
    order = np.argsort(lam)
    Phi = B2 @ V[:, order]
    if nr:
        Phi = Phi[:, nr:]
        R = np.asarray(rigid, float)
        MR = np.asarray(M @ R)
        Phi = Phi - R @ la.solve(R.T @ MR, MR.T @ Phi)                  # M-orthogonal to rigid motions
    lam, Phi = rayleigh_ritz(K, M, Phi)
    A = np.abs(Phi)                                                     # deterministic signs: the first
    big = np.argmax(A >= (1 - 1e-6) * A.max(axis=0), axis=0)            # of the largest entries > 0
    Phi = Phi * np.sign(Phi[big, np.arange(Phi.shape[1])])
    return np.clip(lam, 0.0, None), Phi, solver


def _conditions(scene: Scene, b: dict, body: BeamBody, where: str):
    red = b["reduction"]
    rc, fix = b.get("reference_conditions"), red.get("fix")
    if red["method"] == "free-free":
        if rc not in (None, "free") or fix:
            raise InputError(f"{where}.reduction.method", "free-free",
                             "a free-free beam has no reference conditions; drop reference_conditions / fix")
        rc = "free"
    if rc is not None and fix:
        raise InputError(f"{where}.reduction.fix", fix, f"give either reference_conditions = '{rc}' or "
                         "reduction.fix, not both")
    if rc is None and not fix:
        raise InputError(f"{where}.reference_conditions", None, "a beam needs reference conditions: 'clamped', "
                         "'pinned-sliding', 'free', or reduction.fix = { start = [...], end = [...] }")
    if fix:
        conds, comps, text = fixed_conditions(body.kind, body.vertex_nodes, len(body.nodes), fix,
                                              f"{where}.reduction.fix")
        shown, field = fix, f"{where}.reduction.fix"
    else:
        conds, comps, text = named_conditions(body.kind, body.nodes, body.vertex_nodes, rc)
        shown, field = rc, f"{where}.reference_conditions"
    check_conditions(body.kind, conds, rigid_modes(body.kind, body.nodes), body.dofs_per_node, field, shown)
    return rc == "free", conds, comps, text


def _interface_sites(b: dict, body: BeamBody) -> dict:
    """name -> (element, ξ, center, offset): start, end, mid, vertex<i>, named points."""
    ne = len(body.elements)
    sites = {"start": (0, 0.0), "end": (ne - 1, 1.0), "mid": body.locate_arc(0.5 * body.length)}
    out = {}
    for name, (j, xi) in sites.items():
        c = body.nodes[body.elements[j, 0]] * (1 - xi) + body.nodes[body.elements[j, 1]] * xi
        out[name] = (j, xi, c, np.zeros(3))
    for i, node in enumerate(body.vertex_nodes[1:-1], start=1):
        j = int(np.flatnonzero(body.elements[:, 1] == node)[0])
        out[f"vertex{i}"] = (j, 1.0, body.nodes[node], np.zeros(3))
    for name, p in (b.get("points") or {}).items():
        j, xi, c = body.nearest(p)
        out[name] = (j, xi, np.asarray(p, float), np.asarray(p, float) - c)
    return out


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def build_beam_rom(scene: Scene, name: str, progress: Progress | None = None):
    """(ROM, info) of beam body `name`: the whole beam route in memory."""
    progress = progress or Progress(enabled=False)
    b = scene.body(name)
    where = f"bodies.{name}"
    red = b.get("reduction")
    if red is None:
        raise InputError(f"{where}.reduction", None, "a flexible beam needs reduction = { method = 'modes', modes = ... }")
    if red["method"] not in ("modes", "free-free"):
        raise InputError(f"{where}.reduction.method", red["method"], "allowed for a beam: modes, free-free")
    with progress.stage("beam", f"beam elements of {name}") as info:
        body = build_beam_model(scene, name)
        info["done"] = f"{len(body.elements)} {body.kind} elements, {body.n_dofs} nodal coordinates"
    free, conds, comps, text = _conditions(scene, b, body, where)
    origin = body.mass_properties()["center_of_mass"] if free else np.zeros(3)
    nodes0 = body.nodes - origin
    with progress.stage("modes", f"modes of {name}") as info:
        if free:
            B2, R = sp.identity(body.n_dofs, format="csr"), rigid_modes(body.kind, nodes0)
        else:
            B2, R = reference_matrix(body.n_dofs, body.dofs_per_node, conds), None
        lam, Phi, solver = constrained_modes(body.K, body.M, B2, red["modes"], R, f"{where}.reduction.modes")
        info["done"] = f"{solver}, {B2.shape[1]} constrained coordinates"
    omega = np.sqrt(lam)
    inv = beam_invariants(body.S_bar, body.S_kl, body.q0(origin), Phi, body.mass, body.P0_section, body.P1_section)
    samples = body.sample_points()
    rows = [body.rows_at(j, xi) for j, xi in samples]
    X = np.array([(body.nodes[body.elements[j, 0]] * (1 - xi) + body.nodes[body.elements[j, 1]] * xi)
                  for j, xi in samples]) - origin
    modes = np.vstack([T for T, _ in rows]) @ Phi                           # dof 3*i+k: component k of node i
    interfaces, rows = {}, {}
    for itf, (j, xi, center, offset) in _interface_sites(b, body).items():
        T, Rr = body.rows_at(j, xi)
        T = T - _skew(offset) @ Rr                                         # u(p) = u(c) + θ × (p − c)
        rows[itf] = (T, Rr)
        interfaces[itf] = {"center": center - origin, "coupling": "rigid", "Phi_t": T @ Phi, "Phi_r": Rr @ Phi}
    stiffening = {}
    if red.get("geometric_stiffening"):
        with progress.stage("stiffening", f"geometric stiffness of {name}") as info:
            loaded = {k: v for k, v in rows.items() if k not in bgs.frame_points(comps, body.kind)}
            F = np.hstack([bgs.inertial_loads(body, origin), bgs.interface_loads(loaded, body.n_dofs)])
            U = bgs.static_solution(body, F, B2, free, origin)
            stiffening = {"cases": load_case_names(loaded), "K_G": bgs.reduced_geometric_stiffness(body, U, Phi)}
            info["done"] = f"{F.shape[1]} load cases"
    mp = body.mass_properties(origin)
    rom = ROM(
        name=name, input_hash=rom_input_hash(beam_input_hash(scene, b), red),
        method="free-free" if free else "modes",
        frame={"origin_in_geometry": origin, "axes": "geometry",
               "description": f"beam ({body.kind} Euler–Bernoulli elements): " + text,
               "reference_conditions": comps},
        order=0, nodes=X, cells=np.zeros((0, 4), dtype=np.int64), modes=modes,
        frequencies_hz=omega / (2 * np.pi), K=np.diag(lam), M=np.eye(len(lam)),
        D=damping_matrix(omega, red.get("rayleigh"), red.get("damping_ratio")),
        invariants=inv, interfaces=interfaces, stress_modes=None,
        mass_properties={"mass": mp["mass"], "center_of_mass": mp["center_of_mass"], "inertia": mp["inertia"]},
        geometric_stiffness=stiffening, units="SI")
    info = {"body": body, "Phi": Phi, "B2": B2, "eigensolver": solver, "conditions": conds}
    return rom, info


def reduce_beam(scene: Scene, name: str, out=None, build_dir="build", progress: Progress | None = None) -> dict:
    """Build beam body `name`'s ROM and write it (default: its place in the build cache,
    <build_dir>/<name>-<hash>.rom.h5); the summary of docs/design.md section 3 (rom, frequencies_hz,
    modes, method, wall_s) plus the element data."""
    t0 = time.perf_counter()
    progress = progress or Progress(enabled=False)
    rom, info = build_beam_rom(scene, name, progress)
    out = Path(out) if out else cache_path(build_dir, name, rom.input_hash, "rom")
    with progress.stage("output", f"writing {out}"):
        write_rom(out, rom)
    body = info["body"]
    return {"body": name, "rom": str(out), "method": rom.method, "modes": rom.n_modes,
            "normal_modes": rom.n_modes, "constraint_modes": 0, "frequencies_hz": rom.frequencies_hz.tolist(),
            "dofs": body.n_dofs, "elements": int(len(body.elements)), "element": body.kind,
            "load_cases": len(rom.geometric_stiffness.get("cases", [])),
            "eigensolver": info["eigensolver"], "stage_s": {k: round(v, 3) for k, v in progress.times.items()},
            "wall_s": time.perf_counter() - t0}


__all__ = ["build_beam_rom", "reduce_beam", "constrained_modes", "RIGID_MOTIONS"]
