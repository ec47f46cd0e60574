"""Centreline + section -> the beam FE model (BeamModel), the one thing reduce/beam reads.

Elements, Boolean connectivity (seed eq. 12–13), assembled stiffness, mass and inertia shape
integrals (S̄, S_kl, S_ff), and everything the reduction reads off them (interface rows, stored
nodes, loads of affine acceleration fields, axial-force rows and geometric stiffness per unit
axial force), in the body frame. numpy/scipy only (no gmsh, no dolfinx).

Nodal coordinates q_n of the body (eq. 13): per node, in the body frame (= geometry frame),
  "planar":  u_x, u_y, θ_z           (scene.planar = true; the centreline lies in a plane z = const)
  "spatial": u_x, u_y, u_z, θ_x, θ_y, θ_z
Adjacent elements share the node's coordinates, so a polyline corner is rigid (an L-shaped bar,
a crank web). Undeformed coordinates q_0 (eq. 17): node positions, zero rotations.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from contracts.errors import InputError
from contracts.isotropic import lame
from contracts.tensors import skew

from .element import (DOFS_PER_NODE, GAUSS_W, GAUSS_XI, axial_force, body_rows, element_frame,
                      element_geometric_stiffness, element_section_moments, element_shape_integrals,
                      element_stiffness, nodal_transform, strain_rows)
from .section import section_properties

SUBDIVISION = 4                  # stored ROM nodes per element (animation, mode rows): ξ = 0, ¼, ½, ¾


@dataclass
class BeamInterface:
    """A point of the beam a joint, force or sensor attaches to: rigidly to the section at it."""
    center: np.ndarray            # (3,) geometry frame
    T: np.ndarray                 # (3, N) its translation rows: u(p) = u(c) + θ × (p − c) on q_n
    R: np.ndarray                 # (3, N) its rotation rows (the section's small rotation)


@dataclass(eq=False)
class BeamModel:
    """A beam body's FE model: what the reduce stage needs, all in SI units, body frame
    (= geometry frame, origin of the geometry)."""
    name: str
    kind: str                     # "planar" | "spatial"
    nodes: np.ndarray             # (n, 3) element-end nodes
    elements: np.ndarray          # (ne, 2) node indices
    lengths: np.ndarray           # (ne,)
    frames: np.ndarray            # (ne, 3, 3) C of each element (columns: element axes)
    vertex_nodes: np.ndarray      # node index of each centreline point
    section: dict                 # A, Iy, Iz, J, Ip
    material: dict                # E, nu, rho
    dofs_per_node: int            # 3 planar, 6 spatial
    n_dofs: int                   # N = dofs_per_node · n
    dofs: np.ndarray              # (ne, nd) B1 of eq. 12 as index arrays: q_n^ij = q_n[dofs[j]]
    K: sp.csr_matrix              # (N, N) stiffness
    M: sp.csr_matrix              # (N, N) mass = S_ff
    S_bar: np.ndarray             # (3, N) S̄ = ∫ρ N dV
    S_kl: list                    # 3 x 3 csr (N, N): S_kl = ∫ρ N_kᵀ N_l dV
    P0_section: np.ndarray        # (3, 3) the section's own second moments
    P1_section: np.ndarray        # (3, 3, N) spin–torsion rows (zero for "planar")
    q0: np.ndarray                # (N,) undeformed nodal coordinates (eq. 17)
    length: float                 # of the centreline
    mass: float                   # ρ A length
    center_of_mass: np.ndarray    # (3,) S̄ q0 / m
    # read off the above by build_beam_model, for the ROM and its load cases:
    interfaces: dict = field(default_factory=dict)       # name -> BeamInterface
    sample_nodes: np.ndarray = None                      # (ns, 3) stored ROM nodes along the centreline
    sample_rows: sp.csr_matrix = None                    # (3 ns, N) their translation rows, row 3 i + k
    acceleration_loads: np.ndarray = None                # (N, 3, 4) consistent loads of affine fields
    axial_force_rows: np.ndarray = None                  # (ne, nd) N_e = row · q_n[dofs[e]]
    geometric_stiffness_blocks: np.ndarray = None        # (ne, nd, nd) K_G,e of N_e = 1

    def rows_at(self, element: int, xi: float):
        """(3, N) translation and rotation rows of the section at ξ of `element` (eq. 14–16:
        N = C S C̄ B1), on the body's nodal coordinates."""
        T, R = body_rows(self.kind, xi, self.lengths[element], self.frames[element])
        Tn, Rn = np.zeros((3, self.n_dofs)), np.zeros((3, self.n_dofs))
        Tn[:, self.dofs[element]], Rn[:, self.dofs[element]] = T, R
        return Tn, Rn

    def point_at(self, element: int, xi: float) -> np.ndarray:
        """The centreline point at ξ of `element`."""
        a, b = self.elements[element]
        return self.nodes[a] * (1 - xi) + self.nodes[b] * xi

    def locate_arc(self, s: float):
        """(element, ξ) at arc length s from the start."""
        ends = np.cumsum(self.lengths)
        j = int(min(np.searchsorted(ends, s - 1e-12 * self.length), len(ends) - 1))
        s0 = ends[j] - self.lengths[j]
        return j, float(np.clip((s - s0) / self.lengths[j], 0.0, 1.0))

    def nearest(self, p):
        """(element, ξ, centreline point) nearest to p."""
        p = np.asarray(p, float)
        a, b = self.nodes[self.elements[:, 0]], self.nodes[self.elements[:, 1]]
        d = b - a
        xi = np.clip(np.einsum("ij,ij->i", p - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
        c = a + xi[:, None] * d
        j = int(np.argmin(np.linalg.norm(c - p, axis=1)))
        return j, float(xi[j]), c[j]


# ---------------------------------------------------------------- seed eq. 12–13, 17

def connectivity_dofs(elements, dofs_per_node: int) -> np.ndarray:
    """B1 of eq. 12 as index arrays: row j lists the body coordinates of element j's nodal
    coordinates (its first node's, then its second node's); (ne, 2 d)."""
    elements = np.asarray(elements, dtype=np.int64)
    per = elements[:, :, None] * dofs_per_node + np.arange(dofs_per_node)
    return per.reshape(len(elements), -1)


def connectivity_matrices(elements, dofs_per_node: int, n_nodes: int) -> list:
    """The Boolean matrices B1^ij of eq. 12 (q_n^ij = B1^ij q_n), dense, one per element."""
    out = []
    for row in connectivity_dofs(elements, dofs_per_node):
        B = np.zeros((len(row), dofs_per_node * n_nodes))
        B[np.arange(len(row)), row] = 1.0
        out.append(B)
    return out


def undeformed_coordinates(nodes, kind: str) -> np.ndarray:
    """q_0 of eq. 17: node positions (planar: x, y), zero rotations; (N,)."""
    nodes = np.asarray(nodes, float)
    d = DOFS_PER_NODE[kind]
    q0 = np.zeros((len(nodes), d))
    q0[:, :2 if kind == "planar" else 3] = nodes[:, :2 if kind == "planar" else 3]
    return q0.ravel()


def discretise_centerline(points, elements: int, where: str = "centerline"):
    """Nodes and elements of a polyline: `elements` spread over its segments in proportion to
    their length (at least one each). Returns nodes (n, 3), elements (ne, 2), vertex_nodes."""
    P = np.asarray(points, float)
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    if np.any(seg <= 1e-12 * max(1.0, seg.max(initial=0.0))):
        k = int(np.argmin(seg))
        raise InputError(where, P.tolist(), f"segment {k} ({P[k].tolist()} -> {P[k + 1].tolist()}) has zero length")
    if elements < len(seg):
        raise InputError(where.rsplit(".", 1)[0] + ".elements", elements,
                         f"must be >= {len(seg)}, one element per centreline segment")
    counts = np.maximum(1, np.floor(elements * seg / seg.sum())).astype(int)
    while counts.sum() < elements:
        counts[np.argmax(seg / counts)] += 1
    while counts.sum() > elements:
        cand = np.where(counts > 1, seg / counts, np.inf)
        counts[np.argmin(cand)] -= 1
    nodes, vertex_nodes = [P[0]], [0]
    for i, n in enumerate(counts):
        for k in range(1, n + 1):
            nodes.append(P[i] + (P[i + 1] - P[i]) * k / n)
        vertex_nodes.append(len(nodes) - 1)
    n = len(nodes)
    return np.array(nodes), np.column_stack([np.arange(n - 1), np.arange(1, n)]), np.array(vertex_nodes)


# ---------------------------------------------------------------- assembly

def _scatter(dofs, blocks, N):
    """Σ_j B1ᵀ block_j B1 as a CSR matrix."""
    nd = dofs.shape[1]
    rows = np.repeat(dofs, nd, axis=1).ravel()
    cols = np.tile(dofs, (1, nd)).ravel()
    return sp.csr_matrix((np.asarray(blocks).ravel(), (rows, cols)), shape=(N, N))


def assemble(kind: str, nodes, elements, sec: dict, material: dict):
    """Element matrices (body-frame nodal coordinates, eq. 9–11) assembled with B1 (eq. 12).
    Returns lengths, frames, dofs, K, M, S̄, S_kl (3x3 csr), P0_section, P1_section."""
    E, nu, rho = material["E"], material["nu"], material["rho"]
    G = lame(E, nu)[1]
    d = DOFS_PER_NODE[kind]
    N = d * len(nodes)
    dofs = connectivity_dofs(elements, d)
    a, b = nodes[elements[:, 0]], nodes[elements[:, 1]]
    lengths = np.linalg.norm(b - a, axis=1)
    frames = np.array([element_frame(p, q) for p, q in zip(a, b)])
    Ke, Sb, Skl, P0, P1 = [], np.zeros((3, N)), [], np.zeros((3, 3)), np.zeros((3, 3, N))
    for j, (l, C) in enumerate(zip(lengths, frames)):
        Ke.append(element_stiffness(kind, l, sec, E, G, C))
        s_bar, s_kl = element_shape_integrals(kind, l, sec, rho, C)
        np.add.at(Sb, (slice(None), dofs[j]), s_bar)                    # S̄ = Σ S̄^ij B1^ij
        Skl.append(s_kl)
        p0, p1 = element_section_moments(kind, l, sec, rho, C)
        P0 += p0
        np.add.at(P1, (slice(None), slice(None), dofs[j]), p1)
    Skl = np.array(Skl)                                                 # (ne, 3, 3, nd, nd)
    S_kl = [[_scatter(dofs, Skl[:, k, l], N) for l in range(3)] for k in range(3)]   # Σ B1ᵀ S_kl^ij B1
    M = (S_kl[0][0] + S_kl[1][1] + S_kl[2][2]).tocsr()                 # S_ff = S_xx + S_yy + S_zz
    K = _scatter(dofs, np.array(Ke), N)
    return lengths, frames, dofs, K, 0.5 * (M + M.T), Sb, S_kl, 0.5 * (P0 + P0.T), P1


def acceleration_loads(kind: str, nodes, elements, lengths, frames, dofs, rhoA: float) -> np.ndarray:
    """L[:, k, m] = ∫ρA N_kᵀ φ_m dx with φ = (x̄_x, x̄_y, x̄_z, 1), x̄ the centreline point (geometry
    frame): the consistent nodal load of the field a_k = φ_m, so that an affine acceleration field
    a(x̄) = A x̄ + b has the consistent load Σ_km L[:, k, m] [A | b]_km. Centreline mass only (ρA;
    the section's rotary inertia is left out, as in the seed's element); the fields are linear in
    x̄, so the 4 Gauss points integrate them exactly; (N, 3, 4)."""
    L = np.zeros((DOFS_PER_NODE[kind] * len(nodes), 3, 4))
    for j, (a, b) in enumerate(elements):
        Ng, _ = body_rows(kind, GAUSS_XI, lengths[j], frames[j])                  # (g, 3, nd)
        phi = np.column_stack([nodes[a][None] + GAUSS_XI[:, None] * (nodes[b] - nodes[a])[None],
                               np.ones(len(GAUSS_XI))])                           # (g, 4)
        np.add.at(L, dofs[j], rhoA * lengths[j] * np.einsum("g,gka,gm->akm", GAUSS_W, Ng, phi))
    return L


def geometric_stiffness_data(kind: str, lengths, frames, EA: float):
    """Per element: the row of N = EA (u_B − u_A)/l on its nodal coordinates (ne, nd), and its
    geometric stiffness C̄ᵀ K_G,e C̄ of a unit axial force (ne, nd, nd) (preprocess/beam/element.py)."""
    eye = np.eye(2 * DOFS_PER_NODE[kind])
    rows = np.array([axial_force(kind, l, EA, C, eye) for l, C in zip(lengths, frames)])
    blocks = np.array([element_geometric_stiffness(kind, l, 1.0, C) for l, C in zip(lengths, frames)])
    return rows, blocks


def interface_sites(model: BeamModel, points: dict) -> dict:
    """name -> BeamInterface: "start", "end", "mid" (arc-length midpoint), "vertex<i>" at the
    interior centreline points, and every named `points` entry, attached to the nearest section
    and rigidly offset from it (u(p) = u(c) + θ × (p − c))."""
    ne = len(model.elements)
    out = {}
    for name, (j, xi) in {"start": (0, 0.0), "end": (ne - 1, 1.0), "mid": model.locate_arc(0.5 * model.length)}.items():
        out[name] = BeamInterface(model.point_at(j, xi), *model.rows_at(j, xi))
    for i, node in enumerate(model.vertex_nodes[1:-1], start=1):
        j = int(np.flatnonzero(model.elements[:, 1] == node)[0])
        out[f"vertex{i}"] = BeamInterface(model.nodes[node], *model.rows_at(j, 1.0))
    for name, p in (points or {}).items():
        j, xi, c = model.nearest(p)
        T, R = model.rows_at(j, xi)
        out[name] = BeamInterface(np.asarray(p, float), T - skew(np.asarray(p, float) - c) @ R, R)
    return out


def sample_points(model: BeamModel):
    """The stored ROM nodes along the centreline, SUBDIVISION per element plus the last end in
    centreline order: their positions (ns, 3) and translation rows (3 ns, N) on q_n."""
    samples = [(j, k / SUBDIVISION) for j in range(len(model.elements)) for k in range(SUBDIVISION)]
    samples.append((len(model.elements) - 1, 1.0))
    X = np.array([model.point_at(j, xi) for j, xi in samples])
    nd = model.dofs.shape[1]
    rows, cols, vals = [], [], []
    for i, (j, xi) in enumerate(samples):
        T, _ = body_rows(model.kind, xi, model.lengths[j], model.frames[j])      # (3, nd)
        rows.append(np.repeat(3 * i + np.arange(3), nd))
        cols.append(np.tile(model.dofs[j], 3))
        vals.append(T.ravel())
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(3 * len(samples), model.n_dofs))
    return X, T


def sample_strains(model: BeamModel, Phi: np.ndarray):
    """At the sample points of sample_points: the generalised strains [u', v'', w'', θ'] (element
    axes; planar: [u', v'', 0, 0]) of each column of Phi (N, m), (m, ns, 4), and the element
    frames (ns, 3, 3). Within an element u' is constant and the curvatures linear in ξ (cubic
    Hermite deflections), so linear interpolation between its samples is exact; across its last
    quarter it meets the next element's start (the curvature jumps there by O(h))."""
    samples = [(j, k / SUBDIVISION) for j in range(len(model.elements)) for k in range(SUBDIVISION)]
    samples.append((len(model.elements) - 1, 1.0))
    strains = np.zeros((Phi.shape[1], len(samples), 4))
    for i, (j, xi) in enumerate(samples):
        E = strain_rows(model.kind, xi, model.lengths[j]) @ nodal_transform(model.kind, model.frames[j])
        strains[:, i, :E.shape[0]] = (E @ Phi[model.dofs[j]]).T
    return strains, np.array([model.frames[j] for j, _ in samples])


def beam_kind(scene) -> str:
    """The element of a beam body: "planar" in a planar scene, "spatial" otherwise."""
    return "planar" if scene.data["scene"]["planar"] else "spatial"


def build_beam_model(scene, name: str) -> BeamModel:
    """The BeamModel of scene body `name` (model = "beam"), with everything the reduction needs."""
    b = scene.body(name)
    where = f"bodies.{name}"
    for key in ("centerline", "section", "elements", "material"):
        if key not in b:
            raise InputError(f"{where}.{key}", None, "is required for a beam body (model = 'beam')")
    kind = beam_kind(scene)
    P = np.asarray(b["centerline"], float)
    if kind == "planar" and np.ptp(P[:, 2]) > 0:
        raise InputError(f"{where}.centerline", b["centerline"],
                         "a planar scene needs the centreline in a plane z = const (all z equal)")
    sec = section_properties(b["section"], f"{where}.section", need_torsion=kind == "spatial")
    material = dict(b["material"])
    nodes, elements, vertex_nodes = discretise_centerline(P, b["elements"], f"{where}.centerline")
    lengths, frames, dofs, K, M, Sb, S_kl, P0, P1 = assemble(kind, nodes, elements, sec, material)
    q0 = undeformed_coordinates(nodes, kind)
    length = float(lengths.sum())
    mass = float(material["rho"] * sec["A"] * length)
    model = BeamModel(name=name, kind=kind, nodes=nodes, elements=elements, lengths=lengths, frames=frames,
                      vertex_nodes=vertex_nodes, section=sec, material=material,
                      dofs_per_node=DOFS_PER_NODE[kind], n_dofs=DOFS_PER_NODE[kind] * len(nodes), dofs=dofs,
                      K=K, M=M, S_bar=Sb, S_kl=S_kl, P0_section=P0, P1_section=P1, q0=q0, length=length,
                      mass=mass, center_of_mass=Sb @ q0 / mass)
    model.interfaces = interface_sites(model, b.get("points"))
    model.sample_nodes, model.sample_rows = sample_points(model)
    model.acceleration_loads = acceleration_loads(kind, nodes, elements, lengths, frames, dofs,
                                                  material["rho"] * sec["A"])
    model.axial_force_rows, model.geometric_stiffness_blocks = geometric_stiffness_data(
        kind, lengths, frames, material["E"] * sec["A"])
    return model
