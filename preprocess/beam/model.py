"""A beam body of the seed's route: centreline polyline -> elements -> Boolean connectivity
(eq. 12–13) -> assembled stiffness, mass and inertia shape integrals (S̄, S_kl, S_ff) in the
body frame. numpy/scipy only (no gmsh, no dolfinx).

Nodal coordinates q_n of the body (eq. 13): per node, in the body frame (= geometry frame),
  "planar":  u_x, u_y, θ_z           (scene.planar = true; the centreline lies in a plane z = const)
  "spatial": u_x, u_y, u_z, θ_x, θ_y, θ_z
Adjacent elements share the node's coordinates, so a polyline corner is rigid (an L-shaped bar,
a crank web). Undeformed coordinates q_0 (eq. 17): node positions, zero rotations.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from contracts.errors import InputError

from .element import (DOFS_PER_NODE, body_rows, element_frame, element_section_moments,
                           element_shape_integrals, element_stiffness)
from .section import section_properties

SUBDIVISION = 4                  # stored ROM nodes per element (animation, mode rows): ξ = 0, ¼, ½, ¾


@dataclass(eq=False)
class BeamBody:
    name: str
    kind: str                     # "planar" | "spatial"
    nodes: np.ndarray             # (n, 3) element-end nodes, geometry frame
    elements: np.ndarray          # (ne, 2) node indices
    lengths: np.ndarray           # (ne,)
    frames: np.ndarray            # (ne, 3, 3) C of each element (columns: element axes)
    vertex_nodes: np.ndarray      # node index of each centreline point
    section: dict                 # A, Iy, Iz, J, Ip
    material: dict                # E, nu, rho
    dofs: np.ndarray              # (ne, nd) B1 of eq. 12 as index arrays: q_n^ij = q_n[dofs[j]]
    K: sp.csr_matrix              # (N, N) stiffness
    M: sp.csr_matrix              # (N, N) mass = S_ff
    S_bar: np.ndarray             # (3, N) S̄ = ∫ρ N dV
    S_kl: list                    # 3 x 3 csr (N, N): S_kl = ∫ρ N_kᵀ N_l dV
    P0_section: np.ndarray        # (3, 3) the section's own second moments
    P1_section: np.ndarray        # (3, 3, N) spin–torsion rows (zero for "planar")

    @property
    def dofs_per_node(self) -> int:
        return DOFS_PER_NODE[self.kind]

    @property
    def n_dofs(self) -> int:
        return self.dofs_per_node * len(self.nodes)

    @property
    def length(self) -> float:
        return float(self.lengths.sum())

    @property
    def mass(self) -> float:
        return float(self.material["rho"] * self.section["A"] * self.length)

    def q0(self, origin=(0.0, 0.0, 0.0)) -> np.ndarray:
        return undeformed_coordinates(self.nodes - np.asarray(origin, float), self.kind)

    def mass_properties(self, origin=(0.0, 0.0, 0.0)) -> dict:
        """mass, center_of_mass (relative to origin) and the inertia about it (geometry axes), from
        P0 = q0ᵀ S_kl q0 + P0_section, exact for straight prismatic segments."""
        q0 = self.q0(origin)
        m = self.mass
        c = self.S_bar @ q0 / m
        P = np.array([[q0 @ (self.S_kl[k][l] @ q0) for l in range(3)] for k in range(3)]) + self.P0_section
        Pc = 0.5 * (P + P.T) - m * np.outer(c, c)
        return {"mass": m, "center_of_mass": c, "inertia": np.trace(Pc) * np.eye(3) - Pc}

    def rows_at(self, element: int, xi: float):
        """(3, N) translation and rotation rows of the section at ξ of `element` (eq. 14–16:
        N = C S C̄ B1), on the body's nodal coordinates."""
        T, R = body_rows(self.kind, xi, self.lengths[element], self.frames[element])
        Tn, Rn = np.zeros((3, self.n_dofs)), np.zeros((3, self.n_dofs))
        Tn[:, self.dofs[element]], Rn[:, self.dofs[element]] = T, R
        return Tn, Rn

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

    def sample_points(self):
        """Stored ROM nodes along the centreline: (element, ξ) of SUBDIVISION points per element
        plus the last end, in centreline order."""
        out = [(j, k / SUBDIVISION) for j in range(len(self.elements)) for k in range(SUBDIVISION)]
        return out + [(len(self.elements) - 1, 1.0)]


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
    G = E / (2 * (1 + nu))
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


def beam_kind(scene) -> str:
    """The element of a beam body: "planar" in a planar scene, "spatial" otherwise."""
    return "planar" if scene.data["scene"]["planar"] else "spatial"


def build_beam_model(scene, name: str) -> BeamBody:
    """The BeamBody of scene body `name` (model = "beam")."""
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
    nodes, elements, vertex_nodes = discretise_centerline(P, b["elements"], f"{where}.centerline")
    lengths, frames, dofs, K, M, Sb, S_kl, P0, P1 = assemble(kind, nodes, elements, sec, b["material"])
    return BeamBody(name=name, kind=kind, nodes=nodes, elements=elements, lengths=lengths, frames=frames,
                    vertex_nodes=vertex_nodes, section=sec, material=dict(b["material"]), dofs=dofs,
                    K=K, M=M, S_bar=Sb, S_kl=S_kl, P0_section=P0, P1_section=P1)
