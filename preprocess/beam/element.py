"""One beam element of the seed (lecture 6, eq. 1–4 and 8–11): its shape functions and matrices.

Shape functions in the element frame, the intermediate element frame, and one element's
stiffness, inertia shape integrals and geometric stiffness.

Two kinds, both Euler–Bernoulli (axial linear, transverse cubic Hermite), ξ = x/l:
  "planar"   per node (u_x, u_y, θ_z): the seed's e1…e6 = (axial, transverse, slope) at A and B
  "spatial"  per node (u_x, u_y, u_z, θ_x, θ_y, θ_z): axial, two bending planes (v in y with
             slope v' = θ_z, w in z with slope w' = −θ_y), torsion θ_x linear
Nodal coordinates of the body are in the body frame; the intermediate frame K_i^ij is fixed to
the body and parallel at t = 0 to the element frame, so e = C̄ q_n with a constant C̄ (eq. 9)
and u = C S C̄ q_n (eq. 11). C's columns are the element axes in the body frame.

Inertia: the seed's element carries ρA on the centreline (no rotary inertia of bending). The
spatial element adds the torsional inertia of the section, ρ Ip (Ip = Iy + Iz), by the field
u(x, η) = C [S e + θ_x (e_x × η)] over the section η = (0, y, z); its rigid geometry x̄ = x_c + C η
also gives the section's own second moments ρ l diag(0, Iz, Iy) (exact for prismatic bars).
All integrals are exact: 4-point Gauss–Legendre integrates degree 7, the products here are
of degree ≤ 6.
"""
from __future__ import annotations

import numpy as np

DOFS_PER_NODE = {"planar": 3, "spatial": 6}
_g, _w = np.polynomial.legendre.leggauss(4)
GAUSS_XI, GAUSS_W = 0.5 * (_g + 1.0), 0.5 * _w          # on [0, 1], weights sum to 1


# ---------------------------------------------------------------- seed eq. 1–4 (planar)

def planar_polynomials(x) -> np.ndarray:
    """X(x) of w = X a (eq. 1): w_x = a0 + a1 x, w_y = a2 + a3 x + a4 x² + a5 x³; (..., 2, 6)."""
    x = np.asarray(x, float)
    o, z = np.ones_like(x), np.zeros_like(x)
    return np.stack([np.stack([o, x, z, z, z, z], -1), np.stack([z, z, o, x, x**2, x**3], -1)], -2)


def planar_nodal_matrix(l: float) -> np.ndarray:
    """X̄ of e = X̄ a (eq. 3): w_x(0), w_y(0), w_y'(0), w_x(l), w_y(l), w_y'(l); (6, 6)."""
    return np.array([[1, 0, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, 0, 1, 0, 0],
                     [1, l, 0, 0, 0, 0], [0, 0, 1, l, l**2, l**3], [0, 0, 0, 1, 2 * l, 3 * l**2]], float)


def planar_shape_from_polynomials(xi, l: float) -> np.ndarray:
    """S = X X̄⁻¹ (eq. 4 derived as the seed does); (..., 2, 6)."""
    return planar_polynomials(np.asarray(xi, float) * l) @ np.linalg.inv(planar_nodal_matrix(l))


def _hermite(xi, l):
    """Cubic Hermite functions H1…H4 of eq. 4 and their first and second x-derivatives."""
    xi = np.asarray(xi, float)
    H = np.stack([1 - 3 * xi**2 + 2 * xi**3, l * (xi - 2 * xi**2 + xi**3), 3 * xi**2 - 2 * xi**3,
                  l * (xi**3 - xi**2)], -1)
    dH = np.stack([(-6 * xi + 6 * xi**2) / l, 1 - 4 * xi + 3 * xi**2, (6 * xi - 6 * xi**2) / l,
                   3 * xi**2 - 2 * xi], -1)
    ddH = np.stack([(-6 + 12 * xi) / l**2, (-4 + 6 * xi) / l, (6 - 12 * xi) / l**2, (6 * xi - 2) / l], -1)
    return H, dH, ddH


def planar_shape(xi, l: float) -> np.ndarray:
    """Eq. 4: S = [[1−ξ, 0, 0, ξ, 0, 0], [0, 1−3ξ²+2ξ³, l(ξ−2ξ²+ξ³), 0, 3ξ²−2ξ³, l(ξ³−ξ²)]]; (..., 2, 6)."""
    xi = np.asarray(xi, float)
    H, _, _ = _hermite(xi, l)
    S = np.zeros(xi.shape + (2, 6))
    S[..., 0, 0], S[..., 0, 3] = 1 - xi, xi
    S[..., 1, [1, 2, 4, 5]] = H
    return S


# ---------------------------------------------------------------- fields of both kinds (element frame)

_V = {"planar": [1, 2, 4, 5], "spatial": [1, 5, 7, 11]}         # v, v' = θ_z at A; v, v' at B
_W, _W_SIGN = [2, 4, 8, 10], np.array([1.0, -1.0, 1.0, -1.0])    # w, w' = −θ_y


def _nd(kind):
    return 2 * DOFS_PER_NODE[kind]


def translation_rows(kind: str, xi, l: float) -> np.ndarray:
    """Centreline displacement S(ξ) in the element frame (eq. 4 and its spatial twin); (..., 3, nd).
    The planar kind has a zero z row."""
    xi = np.asarray(xi, float)
    H, _, _ = _hermite(xi, l)
    S = np.zeros(xi.shape + (3, _nd(kind)))
    B = DOFS_PER_NODE[kind]
    S[..., 0, 0], S[..., 0, B] = 1 - xi, xi                              # axial, linear
    S[..., 1, _V[kind]] = H                                              # v, cubic Hermite
    if kind == "spatial":
        S[..., 2, _W] = H * _W_SIGN                                      # w, cubic Hermite
    return S


def rotation_rows(kind: str, xi, l: float) -> np.ndarray:
    """Small rotation of the section (θ_x torsion, θ_y = −w', θ_z = v') in the element frame; (..., 3, nd)."""
    xi = np.asarray(xi, float)
    _, dH, _ = _hermite(xi, l)
    R = np.zeros(xi.shape + (3, _nd(kind)))
    R[..., 2, _V[kind]] = dH
    if kind == "spatial":
        R[..., 0, 3], R[..., 0, 9] = 1 - xi, xi
        R[..., 1, _W] = -dH * _W_SIGN
    return R


def torsion_row(kind: str, xi, l: float) -> np.ndarray:
    """θ_x(ξ) (zero for the planar kind); (..., nd)."""
    return rotation_rows(kind, xi, l)[..., 0, :]


def strain_rows(kind: str, xi, l: float) -> np.ndarray:
    """Generalised strains: axial u', curvatures v'' and w'', twist θ_x' (planar: the first two); (..., s, nd)."""
    xi = np.asarray(xi, float)
    _, _, ddH = _hermite(xi, l)
    B = DOFS_PER_NODE[kind]
    E = np.zeros(xi.shape + ((4 if kind == "spatial" else 2), _nd(kind)))
    E[..., 0, 0], E[..., 0, B] = -1 / l, 1 / l
    E[..., 1, _V[kind]] = ddH
    if kind == "spatial":
        E[..., 2, _W] = ddH * _W_SIGN
        E[..., 3, 3], E[..., 3, 9] = -1 / l, 1 / l
    return E


# ---------------------------------------------------------------- intermediate element frame (eq. 8–11)

def element_frame(a, b) -> np.ndarray:
    """C (3, 3): columns are the element axes in the body frame: x along a→b, y = e_z × x
    (in the body's x–y plane; e_y for an element along z), z = x × y."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    l = np.linalg.norm(b - a)
    t = (b - a) / l
    y = np.cross([0.0, 0.0, 1.0], t)
    y = y / np.linalg.norm(y) if np.linalg.norm(y) > 1e-9 else np.array([0.0, 1.0, 0.0])
    return np.column_stack([t, y, np.cross(t, y)])


def nodal_transform(kind: str, C: np.ndarray) -> np.ndarray:
    """C̄ of e = C̄ q_n (eq. 9), constant: per node, translations by Cᵀ; rotations by Cᵀ (spatial)
    or unchanged (planar, θ_z about the common z axis); (nd, nd)."""
    C = np.asarray(C, float)
    block = np.eye(3) if kind == "planar" else np.zeros((6, 6))
    if kind == "planar":
        block[:2, :2] = C[:2, :2].T
    else:
        block[:3, :3] = block[3:, 3:] = C.T
    return np.kron(np.eye(2), block)


def body_rows(kind: str, xi, l: float, C: np.ndarray):
    """Translation and rotation rows of the section at ξ in the body frame, on the element's
    body-frame nodal coordinates: u = C S C̄ q_n (eq. 11), θ = C R C̄ q_n; each (..., 3, nd)."""
    Cb = nodal_transform(kind, C)
    return C @ translation_rows(kind, xi, l) @ Cb, C @ rotation_rows(kind, xi, l) @ Cb


# ---------------------------------------------------------------- one element's matrices (body frame)

def element_stiffness(kind: str, l: float, sec: dict, E: float, G: float, C: np.ndarray) -> np.ndarray:
    """C̄ᵀ (∫ Bᵀ D B dx) C̄ with D = diag(EA, EIz, EIy, GJ) (planar: EA, EIz); (nd, nd)."""
    D = np.array([E * sec["A"], E * sec["Iz"], E * sec["Iy"], G * sec["J"]])[:(4 if kind == "spatial" else 2)]
    Bg = strain_rows(kind, GAUSS_XI, l)                                     # (g, s, nd)
    Ke = l * np.einsum("g,gsa,s,gsb->ab", GAUSS_W, Bg, D, Bg)
    Cb = nodal_transform(kind, C)
    return Cb.T @ (0.5 * (Ke + Ke.T)) @ Cb


def element_shape_integrals(kind: str, l: float, sec: dict, rho: float, C: np.ndarray):
    """The element's inertia shape integrals in body-frame nodal coordinates (B1 not applied):
      S̄  = C (∫ρ S dV) C̄                                                   (3, nd)
      S_kl = C̄ᵀ ∫ρ (C S)_kᵀ (C S)_l dV C̄ + ρ (C Q Cᵀ)_kl C̄ᵀ ∫Tᵀ T dx C̄,     (3, 3, nd, nd)
    Q = ∫ w wᵀ dA = diag(0, Iy, Iz) for the torsion field w = e_x × η (spatial kind only)."""
    Cb = nodal_transform(kind, C)
    N = C @ translation_rows(kind, GAUSS_XI, l) @ Cb                       # (g, 3, nd)
    rhoA = rho * sec["A"]
    S_bar = rhoA * l * np.einsum("g,gka->ka", GAUSS_W, N)
    S_kl = rhoA * l * np.einsum("g,gka,glb->klab", GAUSS_W, N, N)
    if kind == "spatial":
        T = torsion_row(kind, GAUSS_XI, l) @ Cb                            # (g, nd)
        TT = l * np.einsum("g,ga,gb->ab", GAUSS_W, T, T)
        Q = C @ np.diag([0.0, sec["Iy"], sec["Iz"]]) @ C.T
        S_kl = S_kl + rho * Q[:, :, None, None] * TT
    return S_bar, S_kl


def element_section_moments(kind: str, l: float, sec: dict, rho: float, C: np.ndarray):
    """What the section adds to the second moments beyond the centreline (x̄ = x_c + C η):
      P0_e[k,l] = ρ l (C diag(0, Iz, Iy) Cᵀ)_kl                       (3, 3)
      P1_e[k,l] = ρ (C W Cᵀ)_kl ∫T dx C̄,  W = ∫ η (e_x × η)ᵀ dA        (3, 3, nd)
    with W = [[0, 0, 0], [0, 0, Iz], [0, −Iy, 0]] (the spin–torsion coupling ρ Ip ∫θ_x)."""
    P0 = rho * l * C @ np.diag([0.0, sec["Iz"], sec["Iy"]]) @ C.T
    nd = _nd(kind)
    if kind != "spatial":
        return P0, np.zeros((3, 3, nd))
    T_int = l * (GAUSS_W @ torsion_row(kind, GAUSS_XI, l)) @ nodal_transform(kind, C)
    W = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, sec["Iz"]], [0.0, -sec["Iy"], 0.0]])
    return P0, rho * (C @ W @ C.T)[:, :, None] * T_int


# ---------------------------------------------------------------- geometric stiffening (docs/beam-route.md)

def axial_force(kind: str, l: float, EA: float, C: np.ndarray, q_e: np.ndarray) -> np.ndarray:
    """N = EA (u_B − u_A)/l (tension > 0, constant over the element) of element nodal
    coordinates q_e (body frame; (nd,) or (nd, k) for k cases)."""
    e = nodal_transform(kind, C) @ q_e
    return EA * (e[DOFS_PER_NODE[kind]] - e[0]) / l


def _hermite_geometric(l: float) -> np.ndarray:
    """∫ H'ᵀ H' dx of the cubic Hermite functions on (v_A, v'_A, v_B, v'_B):
    (1/30l)[[36, 3l, −36, 3l], [3l, 4l², −3l, −l²], [−36, −3l, 36, −3l], [3l, −l², −3l, 4l²]]
    (Przemieniecki, Theory of Matrix Structural Analysis (1968), ch. 15; Cook, Malkus, Plesha &
    Witt, Concepts and Applications of Finite Element Analysis, 4th ed. (2002), sec. 18.3)."""
    return np.array([[36, 3 * l, -36, 3 * l], [3 * l, 4 * l**2, -3 * l, -l**2],
                     [-36, -3 * l, 36, -3 * l], [3 * l, -l**2, -3 * l, 4 * l**2]]) / (30 * l)


def element_geometric_stiffness(kind: str, l: float, N: float, C: np.ndarray) -> np.ndarray:
    """C̄ᵀ K_G,e C̄ of an axial force N: the initial-stress stiffness N ∫ (u'² + v'² + w'²) dx
    with the element's own shape functions (the beam form of ∫ σ_ij ∂u_k/∂x_i ∂v_k/∂x_j dV):
    (N/l)[[1, −1], [−1, 1]] on the axial coordinates, N ∫ H'ᵀ H' dx on each bending plane; (nd, nd)."""
    nd, B = _nd(kind), DOFS_PER_NODE[kind]
    Kg = np.zeros((nd, nd))
    ax = [0, B]
    Kg[np.ix_(ax, ax)] = np.array([[1.0, -1.0], [-1.0, 1.0]]) / l
    H = _hermite_geometric(l)
    Kg[np.ix_(_V[kind], _V[kind])] += H
    if kind == "spatial":
        Kg[np.ix_(_W, _W)] += _W_SIGN[:, None] * H * _W_SIGN[None, :]   # (w, w') = (w, −θ_y)
    Cb = nodal_transform(kind, C)
    return N * (Cb.T @ Kg @ Cb)
