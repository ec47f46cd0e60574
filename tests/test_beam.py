"""The seed's beam route (model = "beam"): the lecture's worked examples reproduced exactly, one
element against eq. 4 and the closed-form shape integrals, rigid motions, convergence to
Euler–Bernoulli, agreement with the solid route, invariants, the pipeline and bad input."""
import numpy as np
import pytest
from scipy.optimize import brentq

from conftest import ROOT, run_ffrf, scene_dict, solid_body
from contracts.cache import cache_path
from contracts.errors import InputError
from ffrf.pipeline import body_roms, built_inputs
from ffrf.simulation import simulate_scene
from contracts.rom import read_rom
from contracts.scene import load_scene, scene_from_dict
from preprocess.beam.element import (DOFS_PER_NODE, GAUSS_W, GAUSS_XI, body_rows, element_frame,
                                     element_shape_integrals, element_stiffness, nodal_transform, planar_shape,
                                     planar_shape_from_polynomials)
from preprocess.beam import build_beam_model
from preprocess.beam.model import connectivity_matrices, undeformed_coordinates
from preprocess.beam.section import rectangle_torsion_constant, section_properties
from reduce.beam import build_beam_rom
from reduce.beam import modes as beam_modes
from reduce.beam.modes import constrained_modes
from reduce.beam.reference_conditions import fixed_coordinates_matrix, reference_matrix, rigid_modes

E, NU, RHO = 2.1e11, 0.3, 7850.0
G = E / (2 * (1 + NU))
L, B, H = 1.0, 0.02, 0.012                        # 1:50 (y) and 1:83 (z) steel bar


def beam_body(rc="clamped", elements=16, section=None, centerline=None, modes=6, **extra):
    body = {"name": "bar", "type": "flexible", "model": "beam",
            "centerline": centerline or [[-L / 2, 0.0, 0.0], [L / 2, 0.0, 0.0]],
            "section": section or {"rectangle": [B, H]}, "elements": elements,
            "material": {"E": E, "nu": NU, "rho": RHO}, "reduction": {"method": "modes", "modes": modes}}
    if rc is not None:
        body["reference_conditions"] = rc
    body.update(extra)
    return body


def beam_scene(planar=False, **kw):
    return scene_from_dict({"scene": {"planar": planar}, "bodies": [beam_body(**kw)]})


def rom_of(planar=False, **kw):
    return build_beam_rom(beam_scene(planar, **kw), "bar")


# ---------------------------------------------------------------- the lecture's worked examples

def test_lecture_connectivity_two_elements_eq_13():
    # two elements, 2 nodal coordinates per node, joined at node 2: q_n = [e1 … e6] (eq. 13)
    B11, B12 = connectivity_matrices([[0, 1], [1, 2]], 2, 3)
    I = np.eye(6)
    assert np.array_equal(B11, I[[0, 1, 2, 3]])            # [[1 0 0 0 0 0], [0 1 0 0 0 0], ...]
    assert np.array_equal(B12, I[[2, 3, 4, 5]])            # [[0 0 1 0 0 0], ..., [0 0 0 0 0 1]]
    assert B11.dtype == float and set(np.unique(np.r_[B11.ravel(), B12.ravel()])) == {0.0, 1.0}


def test_lecture_slider_crank_reference_conditions_eq_18():
    # The seed's two-element rod, 2 coordinates per node (axial, transverse): A pinned (e1, e2 = 0),
    # B sliding (its transverse e6 = 0), so q_f = [(e_f)3, (e_f)4, (e_f)5] as the lecture writes.
    # The lecture's printed B2 has its last two rows swapped against that q_f and its text (it
    # keeps e6 and fixes e5); both are reproduced exactly: the printed matrix from the fixed
    # coordinates {e1, e2, e5}, the text's conditions from {e1, e2, e6}.
    printed = np.array([[0, 0, 0], [0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0], [0, 0, 1]], float)
    assert np.array_equal(fixed_coordinates_matrix(6, [0, 1, 4]), printed)
    assert np.array_equal(reference_matrix(6, 2, [(0, [1.0, 0.0]), (0, [0.0, 1.0]), (2, [1.0, 0.0])]).toarray(),
                          printed)
    text = np.eye(6)[:, [2, 3, 4]]                          # q̄_f = B2 q_f with q_f = [e3, e4, e5]
    assert np.array_equal(fixed_coordinates_matrix(6, [0, 1, 5]), text)
    assert np.array_equal(reference_matrix(6, 2, [(0, [1.0, 0.0]), (0, [0.0, 1.0]), (2, [0.0, 1.0])]).toarray(),
                          text)


def test_pinned_sliding_rod_gives_the_seed_conditions():
    rom, info = rom_of(planar=True, rc="pinned-sliding", elements=2, modes=2)
    # planar nodes (u_x, u_y, θ_z) x 3: fixed u_x, u_y at A and u_y at B; 6 free coordinates
    B2 = info["B2"].toarray()
    assert np.array_equal(B2, fixed_coordinates_matrix(9, [0, 1, 7]))
    assert rom.frame["reference_conditions"] == {"start": ["x", "y"], "end": ["y"]}


def test_intermediate_frame_example_eq_9_to_11():
    # lecture example: element at angle β, its first node at (d_x, d_y) in the intermediate frame:
    # e0 = C̄ q0 = [d_x, d_y, 0, d_x + l, d_y, 0] and S e0 = [x + d_x, d_y]
    beta, l = 0.7, 0.3
    a = np.array([0.2, -0.1, 0.0])
    b = a + l * np.array([np.cos(beta), np.sin(beta), 0.0])
    C = element_frame(a, b)
    assert np.allclose(C[:2, :2], [[np.cos(beta), -np.sin(beta)], [np.sin(beta), np.cos(beta)]], atol=1e-15)
    d = C.T @ a
    e0 = nodal_transform("planar", C) @ undeformed_coordinates(np.array([a, b]), "planar")
    assert np.allclose(e0, [d[0], d[1], 0.0, d[0] + l, d[1], 0.0], atol=1e-15)
    xi = np.linspace(0, 1, 7)
    assert np.allclose(planar_shape(xi, l) @ e0, np.column_stack([xi * l + d[0], np.full(7, d[1])]), atol=1e-15)


# ---------------------------------------------------------------- one element

def test_shape_function_is_eq_4():
    l = 0.37
    xi = np.linspace(0.0, 1.0, 11)
    S = planar_shape(xi, l)
    assert np.allclose(S, planar_shape_from_polynomials(xi, l), atol=1e-12)     # S = X X̄⁻¹
    for x, s in zip(xi, S):
        eq4 = [[1 - x, 0, 0, x, 0, 0],
               [0, 1 - 3 * x**2 + 2 * x**3, l * (x - 2 * x**2 + x**3), 0, 3 * x**2 - 2 * x**3, l * (x**3 - x**2)]]
        assert np.allclose(s, eq4, rtol=0, atol=1e-15)


@pytest.mark.parametrize("kind", ["planar", "spatial"])
def test_rigid_translation_and_small_rotation_are_reproduced_exactly(kind):
    rng = np.random.default_rng(5)
    a = rng.normal(size=3)
    b = a + rng.normal(size=3)
    if kind == "planar":
        a[2] = b[2] = 0.4
    l, C = np.linalg.norm(b - a), element_frame(a, b)
    xi = np.linspace(0, 1, 9)
    Tr, Rr = body_rows(kind, xi, l, C)
    d, n = DOFS_PER_NODE[kind], (3 if kind == "spatial" else 2)
    t = np.r_[rng.normal(size=n), np.zeros(3 - n)]
    q = np.zeros(2 * d)
    q[:n] = q[d:d + n] = t[:n]
    assert np.allclose(Tr @ q, t, atol=1e-14)                 # any translation, exactly (seed p. 6)
    assert np.allclose(Rr @ q, 0.0, atol=1e-14)
    # an infinitesimal rotation ω about the origin: u = ω × x, θ = ω at the nodes; exact inside too
    R = rigid_modes(kind, np.array([a, b]))
    w = rng.normal(size=R.shape[1])
    x = a + xi[:, None] * (b - a)
    omega = w[2:3] * np.array([[0, 0, 1.0]]) if kind == "planar" else w[None, 3:]
    tr = np.r_[w[:2], 0.0] if kind == "planar" else w[:3]
    assert np.allclose(Tr @ (R @ w), tr + np.cross(omega, x), atol=1e-13)
    assert np.allclose(Rr @ (R @ w), np.broadcast_to(omega, (len(xi), 3)), atol=1e-13)
    K = element_stiffness(kind, l, section_properties({"rectangle": [0.02, 0.01]}), E, G, C)
    assert np.abs(K @ R).max() <= 1e-9 * np.abs(K).max()      # zero strain energy


def _closed_form_planar(l, rhoA):
    """S̄ and S_kl of one planar element in its own frame (integrals of eq. 4 by hand)."""
    S_bar = rhoA * l * np.array([[1 / 2, 0, 0, 1 / 2, 0, 0], [0, 1 / 2, l / 12, 0, 1 / 2, -l / 12], [0] * 6])
    S = np.zeros((3, 3, 6, 6))
    S[0, 0][np.ix_([0, 3], [0, 3])] = rhoA * l / 6 * np.array([[2, 1], [1, 2]])
    S[1, 1][np.ix_([1, 2, 4, 5], [1, 2, 4, 5])] = rhoA * l / 420 * np.array(
        [[156, 22 * l, 54, -13 * l], [22 * l, 4 * l**2, 13 * l, -3 * l**2],
         [54, 13 * l, 156, -22 * l], [-13 * l, -3 * l**2, -22 * l, 4 * l**2]])
    S[0, 1][np.ix_([0, 3], [1, 2, 4, 5])] = rhoA * l * np.array([[7 / 20, l / 20, 3 / 20, -l / 30],
                                                                  [3 / 20, l / 30, 7 / 20, -l / 20]])
    S[1, 0] = S[0, 1].T
    return S_bar, S


@pytest.mark.parametrize("beta", [0.0, 0.9])
def test_shape_integrals_equal_their_closed_forms(beta):
    l, sec = 0.25, section_properties({"rectangle": [0.02, 0.01]})
    rhoA = RHO * sec["A"]
    a = np.array([0.1, 0.2, 0.0])
    C = element_frame(a, a + l * np.array([np.cos(beta), np.sin(beta), 0.0]))
    Cb = nodal_transform("planar", C)
    S_bar, S_kl = element_shape_integrals("planar", l, sec, RHO, C)
    Sb0, S0 = _closed_form_planar(l, rhoA)
    # body frame: S̄ = C S̄' C̄ and S_kl = C̄ᵀ (Σ_ab C_ka C_lb S'_ab) C̄ (lecture's i S_kl^ij)
    assert np.allclose(S_bar, C @ Sb0 @ Cb, rtol=0, atol=1e-15 * rhoA)
    assert np.allclose(S_kl, np.einsum("ka,lb,ij,abjm,mn->klin", C, C, Cb.T, S0, Cb), rtol=0, atol=1e-15 * rhoA)
    assert np.allclose(S_kl[2, 2], 0.0) and np.allclose(S_kl[0, 2], 0.0)
    # S_ff = S_xx + S_yy + S_zz is the consistent mass; the stiffness is the classic one
    K = element_stiffness("planar", l, sec, E, G, C)
    EI = E * sec["Iz"]
    K0 = np.zeros((6, 6))
    K0[np.ix_([0, 3], [0, 3])] = E * sec["A"] / l * np.array([[1, -1], [-1, 1]])
    K0[np.ix_([1, 2, 4, 5], [1, 2, 4, 5])] = EI / l**3 * np.array(
        [[12, 6 * l, -12, 6 * l], [6 * l, 4 * l**2, -6 * l, 2 * l**2],
         [-12, -6 * l, 12, -6 * l], [6 * l, 2 * l**2, -6 * l, 4 * l**2]])
    assert np.allclose(K, Cb.T @ K0 @ Cb, rtol=0, atol=1e-12 * np.abs(K0).max())


def test_spatial_element_closed_forms_and_torsional_inertia():
    l, sec = 0.25, section_properties({"rectangle": [0.02, 0.01]})
    rhoA = RHO * sec["A"]
    _, S = element_shape_integrals("spatial", l, sec, RHO, np.eye(3))
    w = [2, 4, 8, 10]                                       # w and its slope w' = −θ_y
    assert np.allclose(S[2, 2][np.ix_(w, w)], rhoA * l / 420 * np.array(
        [[156, -22 * l, 54, 13 * l], [-22 * l, 4 * l**2, -13 * l, -3 * l**2],
         [54, -13 * l, 156, 22 * l], [13 * l, -3 * l**2, 22 * l, 4 * l**2]]), rtol=1e-14, atol=0)
    t = [3, 9]                                              # twist: ρ Iy into S_yy, ρ Iz into S_zz
    assert np.allclose(S[1, 1][np.ix_(t, t)], RHO * sec["Iy"] * l / 6 * np.array([[2, 1], [1, 2]]), rtol=1e-14)
    assert np.allclose(S[2, 2][np.ix_(t, t)], RHO * sec["Iz"] * l / 6 * np.array([[2, 1], [1, 2]]), rtol=1e-14)
    M = S[0, 0] + S[1, 1] + S[2, 2]
    assert np.allclose(M[np.ix_(t, t)], RHO * sec["Ip"] * l / 6 * np.array([[2, 1], [1, 2]]), rtol=1e-14)


def test_section_properties():
    s = section_properties({"rectangle": [0.03, 0.01]})
    assert np.isclose(s["A"], 3e-4) and np.isclose(s["Iz"], 0.01 * 0.03**3 / 12) and np.isclose(s["Iy"], 0.03 * 0.01**3 / 12)
    # Saint-Venant J of a square: 0.140577 a⁴ (Timoshenko & Goodier), of a thin strip → a c³/3
    assert np.isclose(rectangle_torsion_constant(1.0, 1.0), 0.1405770, rtol=1e-6)
    assert np.isclose(rectangle_torsion_constant(1.0, 1e-3) / (1e-9 / 3), 1 - 0.630 * 1e-3, rtol=1e-5)
    c = section_properties({"circle": 0.02})
    assert np.isclose(c["J"], np.pi * 0.02**4 / 32) and np.isclose(c["Ip"], c["J"])
    t = section_properties({"tube": [0.02, 0.016]})
    assert np.isclose(t["A"], np.pi * (0.02**2 - 0.016**2) / 4) and np.isclose(t["J"], np.pi * (0.02**4 - 0.016**4) / 32)
    g = section_properties({"A": 1e-4, "Iy": 1e-9, "Iz": 2e-9, "J": 2.5e-9})
    assert g == {"A": 1e-4, "Iy": 1e-9, "Iz": 2e-9, "J": 2.5e-9, "Ip": 1e-9 + 2e-9}


# ---------------------------------------------------------------- Euler–Bernoulli

def _betas(kind):
    if kind == "clamped":
        return [brentq(lambda x: np.cos(x) * np.cosh(x) + 1, a, a + 1) for a in (1.5, 4.5, 7.5)]
    if kind == "free":
        return [brentq(lambda x: np.cos(x) * np.cosh(x) - 1, a, a + 1) for a in (4.5, 7.5, 10.5)]
    return [np.pi, 2 * np.pi, 3 * np.pi]                     # pinned-sliding = simply supported


def f_eb(beta_l, I):
    return beta_l**2 / (2 * np.pi * L**2) * np.sqrt(E * I / (RHO * B * H))


def _bending(rom, plane):
    """Frequencies of the modes that bend in `plane` ('y' or 'z'), by their modal mass share."""
    P2 = rom.invariants["P2"]
    k = "xyz".index(plane)
    share = np.array([P2[k, k, j, j] for j in range(rom.n_modes)])
    return rom.frequencies_hz[share > 0.5]


@pytest.mark.parametrize("rc", ["clamped", "free", "pinned-sliding"])
@pytest.mark.parametrize("planar", [True, False])
def test_frequencies_converge_to_euler_bernoulli(rc, planar):
    # Cubic Hermite elements with consistent mass: the frequency error falls as h⁴ (measured order
    # 3.9–4.0 here); at 64 elements the first three bending modes are within 1e-6 (worst: the
    # third free–free mode, 6e-7), and both bending planes converge to their own EI.
    errs = []
    for n in (8, 16, 64):
        rom, _ = rom_of(planar=planar, rc=rc, elements=n, modes=4 if planar else 8)
        e = [_bending(rom, "y")[:3] / [f_eb(b, H * B**3 / 12) for b in _betas(rc)] - 1]
        if not planar:
            e.append(_bending(rom, "z")[:3] / [f_eb(b, B * H**3 / 12) for b in _betas(rc)] - 1)
        errs.append(np.array(e))
    worst = [np.abs(e).max() for e in errs]
    print(rc, planar, worst)
    assert worst[-1] < 1e-6
    assert np.log2(worst[0] / worst[1]) > 3.8                # h⁴
    assert all(e.min() > 0 for e in errs)                    # Rayleigh–Ritz: from above


def test_torsion_and_axial_modes_of_the_spatial_element():
    # clamped–free: f = (2n − 1)/(4L) sqrt(GJ/(ρ Ip)) and (2n − 1)/(4L) sqrt(E/ρ); linear
    # interpolation converges as h² (error ≈ (π/(2N))²/24 for the first mode: 2.5e-5 at N = 64)
    rom, _ = rom_of(rc="clamped", elements=64, modes=40, section={"circle": 0.02})
    f, end = rom.frequencies_hz, rom.interfaces["end"]
    axial = f[np.abs(end["Phi_t"][0]) > 1e-6 * np.abs(end["Phi_t"]).max()]
    torsion = f[np.abs(end["Phi_r"][0]) > 1e-6 * np.abs(end["Phi_r"]).max()]
    assert np.isclose(axial[0], np.sqrt(E / RHO) / (4 * L), rtol=1e-4)
    assert np.isclose(torsion[0], np.sqrt(G / RHO) / (4 * L), rtol=1e-4)        # circle: J = Ip
    assert np.isclose(torsion[1], 3 * np.sqrt(G / RHO) / (4 * L), rtol=1e-3)


def test_sparse_eigensolver_agrees_with_dense(monkeypatch):
    dense = {rc: rom_of(rc=rc, elements=40, modes=6)[0] for rc in ("free", "clamped")}
    monkeypatch.setattr(beam_modes, "DENSE_BELOW", 10)
    for rc, d in dense.items():
        sparse, info = rom_of(rc=rc, elements=40, modes=6)
        assert info["eigensolver"] == "sparse"
        assert np.allclose(sparse.frequencies_hz, d.frequencies_hz, rtol=1e-9)
        assert np.allclose(sparse.invariants["P2"], d.invariants["P2"], atol=1e-8)


# ---------------------------------------------------------------- invariants

def _volume_integrals(body, q0, Phi, ng=3):
    """Brute force over the prismatic volume of the beam field u(x, η) = N e + θ_x (t × Cη),
    x̄ = x_c + Cη: Gauss in the section (exact for these quadratics), 4 points along each element."""
    b, h = body.section_dims
    g, w = np.polynomial.legendre.leggauss(ng)
    P0, P1, P2 = np.zeros((3, 3)), np.zeros((3, 3, Phi.shape[1])), np.zeros((3, 3, Phi.shape[1], Phi.shape[1]))
    s0, I3 = np.zeros(3), np.zeros((3, Phi.shape[1]))
    for j in range(len(body.elements)):
        C, l = body.frames[j], body.lengths[j]
        for xi, wx in zip(GAUSS_XI, GAUSS_W):
            T, R = body.rows_at(j, xi)
            xc, U, th = T @ q0, T @ Phi, R @ Phi
            tors = C[:, 0] @ th                                 # θ_x about the element axis, (m,)
            for y, wy in zip(g * b / 2, w * b / 2):
                for z, wz in zip(g * h / 2, w * h / 2):
                    eta = C @ [0.0, y, z]
                    dV = RHO * l * wx * wy * wz
                    x = xc + eta
                    u = U + np.outer(np.cross(C[:, 0], eta), tors)
                    s0 += dV * x
                    I3 += dV * u
                    P0 += dV * np.outer(x, x)
                    P1 += dV * np.einsum("k,la->kla", x, u)
                    P2 += dV * np.einsum("ka,lb->klab", u, u)
    return {"s0": s0, "I3": I3, "P0": P0, "P1": P1, "P2": P2}


@pytest.mark.parametrize("rc", ["clamped", "free"])
def test_invariants_are_the_volume_integrals_of_the_beam_field(rc):
    # an L-shaped bar (two elements at 90° in the x–y plane, then one along z): every element frame
    # and the section's twist terms take part
    cl = [[0.0, 0.0, 0.0], [0.4, 0.0, 0.0], [0.4, 0.3, 0.0], [0.4, 0.3, 0.2]]
    rom, info = rom_of(rc=rc, elements=9, modes=5, centerline=cl, section={"rectangle": [0.03, 0.02]})
    body = info["model"]
    body.section_dims = (0.03, 0.02)
    origin = rom.frame["origin_in_geometry"]
    ref = _volume_integrals(body, undeformed_coordinates(body.nodes - origin, body.kind), info["Phi"])
    inv = rom.invariants
    assert np.isclose(inv["mass"], RHO * 0.03 * 0.02 * 0.9, rtol=1e-14)
    m, size = inv["mass"], 0.5
    for k, natural in (("s0", m * size), ("I3", m**0.5), ("P0", m * size**2), ("P1", m**0.5 * size), ("P2", 1.0)):
        assert np.abs(inv[k] - ref[k]).max() <= 1e-12 * natural, k
    assert np.allclose(np.einsum("kkab->ab", inv["P2"]), np.eye(rom.n_modes), atol=1e-12)   # Σ P2[k,k] = M = I
    if rc == "free":                                        # mean axes: ∫ρu = 0, ∫ρ x̄ × u = 0
        assert np.abs(inv["I3"]).max() < 1e-12
        eps = np.zeros((3, 3, 3))
        eps[0, 1, 2] = eps[1, 2, 0] = eps[2, 0, 1] = 1
        eps[0, 2, 1] = eps[2, 1, 0] = eps[1, 0, 2] = -1
        assert np.abs(np.einsum("abc,bcm->am", eps, inv["P1"])).max() < 1e-12


def _box(m, dims, c):
    """Inertia about the origin of a box of mass m, edge lengths dims, centred at c (axes aligned)."""
    a, b, h = dims
    Jc = m / 12 * np.diag([b**2 + h**2, a**2 + h**2, a**2 + b**2])
    c = np.asarray(c, float)
    return Jc + m * (c @ c * np.eye(3) - np.outer(c, c))


def test_rigid_mass_properties_are_exact_for_prismatic_segments():
    # straight bar = box; an L = the two boxes whose centrelines meet at the corner (they overlap
    # in one corner quarter and miss the other: exactly what the centreline integral is)
    rom, _ = rom_of(rc="clamped", elements=8)
    m = RHO * L * B * H
    mp = rom.mass_properties
    assert np.isclose(mp["mass"], m, rtol=1e-14)
    assert np.allclose(mp["inertia"], _box(m, (L, B, H), (0, 0, 0)), rtol=1e-12, atol=0)
    assert mp["inertia"][0, 0] > 0                          # a spin about the axis has inertia (ρ L Ip)
    a, c = 0.4, 0.3
    rom, _ = rom_of(rc="free", elements=7, centerline=[[0, 0, 0], [a, 0, 0], [a, c, 0]])
    ma, mc = RHO * a * B * H, RHO * c * B * H
    J0 = _box(ma, (a, B, H), (a / 2, 0, 0)) + _box(mc, (B, c, H), (a, c / 2, 0))
    com = (ma * np.array([a / 2, 0, 0]) + mc * np.array([a, c / 2, 0])) / (ma + mc)
    Jc = J0 - (ma + mc) * (com @ com * np.eye(3) - np.outer(com, com))
    assert np.allclose(rom.frame["origin_in_geometry"], com, atol=1e-15)
    assert np.allclose(rom.mass_properties["inertia"], Jc, rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("planar", [True, False])
def test_bent_bodies_have_exactly_the_rigid_modes_as_zero_modes(planar):
    # a crank web (polyline with two bends) assembled in the body frame: K annihilates the rigid
    # motions, and no other motion is free
    cl = [[0, 0, 0], [0, 0.05, 0], [0.08, 0.05, 0], [0.08, 0.0, 0]] if planar else \
        [[0, 0, 0], [0, 0.05, 0], [0.08, 0.05, 0.02], [0.08, 0.0, 0.04]]
    body = build_beam_model(beam_scene(planar=planar, rc="free", centerline=cl, elements=9), "bar")
    R = rigid_modes(body.kind, body.nodes)
    K = body.K.toarray()
    assert np.abs(K @ R).max() < 1e-9 * np.abs(K).max()
    lam = np.linalg.eigvalsh(K)
    assert np.sum(np.abs(lam) < 1e-8 * lam.max()) == R.shape[1]
    lam_m, _, _ = constrained_modes(body.K, body.M, np.eye(body.n_dofs), 3, R)
    assert lam_m.min() > 1.0


def test_l_shaped_bar_converges():
    cl = [[0, 0, 0], [0.4, 0, 0], [0.4, 0.3, 0]]
    f = [rom_of(planar=True, rc="clamped", centerline=cl, elements=n, modes=4)[0].frequencies_hz for n in (14, 28, 56)]
    e1, e2 = np.abs(f[0] / f[2] - 1).max(), np.abs(f[1] / f[2] - 1).max()
    assert e2 < 3e-5 and e1 / e2 > 10                         # h⁴: 16 per halving


@pytest.mark.parametrize("planar", [True, False])
def test_pinned_sliding_on_an_oblique_chord_is_the_rotated_rod(planar):
    # the same rod turned by 30° about z (and, spatially, tilted out of the plane): the chord is no
    # body axis, B2 is a per-node null-space basis; frequencies and rotated invariants are unchanged
    a = np.deg2rad(30.0)
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    if not planar:
        b = np.deg2rad(20.0)
        Rz = Rz @ np.array([[np.cos(b), 0, -np.sin(b)], [0, 1, 0], [np.sin(b), 0, np.cos(b)]])
    cl = np.array([[-L / 2, 0, 0], [L / 2, 0, 0]])
    straight, _ = rom_of(planar=planar, rc="pinned-sliding", elements=12, modes=4, section={"circle": 0.02})
    turned, info = rom_of(planar=planar, rc="pinned-sliding", elements=12, modes=4, section={"circle": 0.02},
                          centerline=(cl @ Rz.T).tolist())
    assert info["B2"].shape[1] == info["model"].n_dofs - (3 if planar else 6)
    assert np.allclose(turned.frequencies_hz, straight.frequencies_hz, rtol=1e-10)
    assert np.allclose(turned.invariants["P0"], Rz @ straight.invariants["P0"] @ Rz.T, atol=1e-14)
    tr = lambda inv: np.einsum("kkab->ab", inv["P2"])   # noqa: E731
    assert np.allclose(tr(turned.invariants), np.eye(4), atol=1e-12)
    end = turned.interfaces["end"]["Phi_t"]
    d = Rz @ [1.0, 0, 0]
    assert np.allclose(end - np.outer(d, d @ end), 0.0, atol=1e-12)   # the end moves along the chord only
    assert np.abs(turned.interfaces["start"]["Phi_t"]).max() < 1e-14


def test_polyline_corners_are_interfaces():
    rom, _ = rom_of(rc="clamped", centerline=[[0, 0, 0], [0.4, 0, 0], [0.4, 0.3, 0], [0.4, 0.3, 0.2]], elements=9)
    assert {"start", "end", "mid", "vertex1", "vertex2"} <= set(rom.interfaces)
    assert np.allclose(rom.interfaces["vertex2"]["center"], [0.4, 0.3, 0]) and \
        np.allclose(rom.interfaces["mid"]["center"], [0.4, 0.05, 0])


# ---------------------------------------------------------------- beam against the solid route

def _face(x):
    return {"center": [x, 0.0, 0.0], "select": {"plane": {"point": [x, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}}}


def _end_sign(rom, x_end=(L / 2, 0, 0)):
    i = int(np.argmin(np.linalg.norm(rom.nodes - np.asarray(x_end) + rom.frame["origin_in_geometry"], axis=1)))
    rows = rom.modes[3 * i:3 * i + 3]
    return np.sign(rows[np.argmax(np.abs(rows), axis=0), np.arange(rom.n_modes)])


@pytest.mark.parametrize("rc", ["free", "clamped"])
def test_beam_agrees_with_the_solid_route(tmp_path, rc):
    # The same 1 m steel bar 20 x 12 mm as P2 solid (h = 6 mm, 40k DOFs) and as 40 beam elements.
    # Euler–Bernoulli omits shear and rotary inertia, which lower the solid's frequencies by about
    # (β r_g)²: 0.8 % for the third in-plane free–free mode (r_g = 5.8 mm); the 1 % holds
    # for the first three modes of each bending plane. Invariants of the matched modes agree to 1 %
    # of their scale; the rigid ones (mass, s0, P0) to round-off (P2 tets integrate a box exactly).
    from reduce import reduce_body
    red = {"method": "free-free", "modes": 8} if rc == "free" else \
        {"method": "modes", "modes": 8, "fix": {"A": ["x", "y", "z", "rx", "ry", "rz"]}}
    solid = scene_from_dict(scene_dict(solid_body(
        geometry={"box": [L, B, H]}, material={"E": E, "nu": NU, "rho": RHO}, size=0.006, order=2,
        interfaces={} if rc == "free" else {"A": _face(-L / 2)}, reduction=red)))
    s = read_rom(reduce_body(solid, "bar", build_dir=tmp_path)["rom"])
    b, _ = rom_of(rc=rc, elements=40, modes=8)
    fs, fb = s.frequencies_hz, b.frequencies_hz
    print(rc, np.round(fs, 2), np.round(fb, 2), np.round(fb / fs - 1, 4))
    for plane in "yz":
        assert np.allclose(_bending(b, plane)[:3], _bending(s, plane)[:3], rtol=0.01)
    assert np.allclose(fb, fs, rtol=0.01)
    assert np.isclose(b.invariants["mass"], s.invariants["mass"], rtol=1e-12)
    assert np.allclose(b.invariants["s0"], s.invariants["s0"], atol=1e-12)
    assert np.allclose(b.invariants["P0"], s.invariants["P0"], rtol=1e-9, atol=1e-14)
    sign = _end_sign(b) * _end_sign(s)                      # align the mode signs at the free end
    ib, is_ = b.invariants, s.invariants
    root_m = np.sqrt(s.invariants["mass"])                  # natural scales of M-orthonormal modes
    for k, natural in (("I3", root_m), ("P1", root_m * L / 2)):
        vb, vs = ib[k] * sign, is_[k]
        assert np.abs(vb - vs).max() <= 0.01 * max(np.abs(vs).max(), 0.1 * natural), k
    P2b = ib["P2"] * sign[:, None] * sign[None, :]
    assert np.abs(P2b - is_["P2"]).max() <= 0.01                # modal masses are 1


# ---------------------------------------------------------------- pipeline, scenes, bad input

def test_beam_rom_is_cached_by_hash_and_round_trips(tmp_path):
    scene = scene_from_dict({"scene": {"planar": True}, "bodies": [beam_body(rc="pinned-sliding", modes=2)]})
    rom = body_roms(scene, tmp_path)["bar"]
    path = cache_path(tmp_path, "bar", rom.input_hash, "rom")
    stamp = path.stat().st_ino                     # a rewrite is a new file (temporary + rename)
    again = body_roms(scene, tmp_path)["bar"]
    assert path.stat().st_ino == stamp and again.input_hash == rom.input_hash
    assert rom.method == "modes" and rom.order == 0 and len(rom.cells) == 0
    assert set(rom.interfaces) >= {"start", "end", "mid"}
    assert np.allclose(rom.interfaces["mid"]["center"], 0.0)
    assert np.abs(rom.interfaces["start"]["Phi_t"]).max() == 0 and np.abs(rom.interfaces["end"]["Phi_t"][1]).max() == 0
    assert np.abs(rom.interfaces["mid"]["Phi_t"][1]).max() > 0
    ref = read_rom(path)
    assert np.array_equal(ref.modes, rom.modes) and np.array_equal(ref.invariants["P2"], rom.invariants["P2"])
    scene.bodies[0]["elements"] = 12                         # a changed input rebuilds
    assert body_roms(scene, tmp_path)["bar"].input_hash != rom.input_hash
    scene.data["scene"]["planar"] = False                    # so does the element kind
    assert body_roms(scene, tmp_path)["bar"].n_modes == 2


def test_named_points_become_interfaces_attached_to_the_nearest_section():
    pts = {"A": [-L / 2, 0.0, 0.0], "off": [0.1, 0.05, 0.0], "q": [0.1, 0.0, 0.0]}
    rom, info = rom_of(rc="clamped", elements=10, modes=4, points=pts)
    body = info["model"]
    j, xi, c = body.nearest(pts["off"])
    T, R = body.rows_at(j, xi)
    Phi = info["Phi"]
    d = np.array(pts["off"]) - c
    assert np.allclose(rom.interfaces["off"]["Phi_t"], T @ Phi + np.cross(R @ Phi, d, axisa=0, axisb=0).T)
    assert np.allclose(rom.interfaces["q"]["Phi_t"], T @ Phi)
    assert np.allclose(rom.interfaces["A"]["Phi_t"], 0.0) and np.allclose(rom.interfaces["A"]["Phi_r"], 0.0)


def test_slider_crank_beam_scene_runs(tmp_path):
    # the full 0.1 s runs in bench/slider_crank_beam_vs_solid.py; here 2 ms of it
    scene = load_scene(ROOT / "scenes" / "slider_crank_beam.toml")
    scene.data["scene"]["t_end"] = 0.002
    out = simulate_scene(scene, tmp_path / "out", tmp_path / "build")
    assert out["steps"] == 200 and out["max_constraint_violation"] < 1e-10
    header = (tmp_path / "out" / "sensors.csv").read_text().splitlines()[0]
    assert header == "t,rod_mid.x,rod_mid.y,rod_mid.z,rod_mid.dx,rod_mid.dy,rod_mid.dz,slider.x,slider.y,slider.z"
    # the scene's ROM, and for its error estimate: 2x the modes, stiffened, 6 and 4 elements
    built = sorted((r.n_modes, bool(r.geometric_stiffness)) for r in map(read_rom, (tmp_path / "build").glob(
        "rod-*.rom.h5")))
    assert built == [(2, False), (2, False), (2, False), (2, True), (4, False)]
    rom = read_rom(cache_path(tmp_path / "build", "rod", built_inputs(scene, scene.body("rod"))[1], "rom"))
    assert np.allclose(rom.frequencies_hz, [203.19, 812.97], rtol=1e-4)


@pytest.mark.parametrize("change, field", [
    ({"reference_conditions": None}, "bodies.bar.reference_conditions"),
    ({"reduction": {"method": "modes", "modes": 2, "fix": {"start": ["x"]}}, "reference_conditions": "free"},
     "bodies.bar.reduction.fix"),
    ({"reduction": {"method": "modes", "modes": 2, "fix": {"start": ["x", "y", "z"]}}}, "bodies.bar.reduction.fix"),
    ({"reduction": {"method": "modes", "modes": 2, "fix": {"start": ["x", "y", "z", "rx", "ry", "rz"],
                                                           "end": ["y"]}}}, "bodies.bar.reduction.fix"),
    ({"reduction": {"method": "modes", "modes": 2, "fix": {"tip": ["x"]}}}, "bodies.bar.reduction.fix.tip"),
    ({"reduction": {"method": "modes", "modes": 2, "fix": {"start": ["x", "q"]}}}, "bodies.bar.reduction.fix.start"),
    ({"reduction": {"method": "craig-bampton", "modes": 2}}, "bodies.bar.reduction.method"),
    ({"reduction": {"method": "modes", "modes": 2, "geometric_stiffening": "yes"}},
     "bodies.bar.reduction.geometric_stiffening"),
    ({"reduction": {"method": "modes", "modes": 500}}, "bodies.bar.reduction.modes"),
    ({"section": {"A": 1e-4, "Iy": 1e-9}}, "bodies.bar.section.Iz"),
    ({"section": {"rectangle": [0.01, 0.01], "Iy": 1e-9}}, "bodies.bar.section.Iy"),
    ({"centerline": [[0, 0, 0], [0, 0, 0]]}, "bodies.bar.centerline"),
    ({"centerline": [[0, 0, 0], [1, 0, 0], [1, 1, 0]], "elements": 1}, "bodies.bar.elements"),
    ({"elements": None}, "bodies.bar.elements"),
])
def test_bad_beam_input_names_the_field(change, field):
    body = beam_body(rc=None if "fix" in change.get("reduction", {}) else "clamped", elements=16)
    for k, v in change.items():
        if v is None:
            body.pop(k, None)
        else:
            body[k] = v
    with pytest.raises(InputError) as e:
        build_beam_rom(scene_from_dict({"bodies": [body]}), "bar")
    assert e.value.field == field, str(e.value)


def test_planar_scene_refuses_a_centreline_out_of_plane():
    with pytest.raises(InputError, match="z = const"):
        rom_of(planar=True, centerline=[[0, 0, 0], [1, 0, 0.1]])


def test_cli_exit_code_2_for_a_bad_beam(tmp_scene, tmp_path):
    text = (ROOT / "scenes" / "slider_crank_beam.toml").read_text().replace('"pinned-sliding"', '"free"') \
        .replace('method = "modes"', 'method = "modes", fix = { start = ["x"] }')
    p = run_ffrf("simulate", tmp_scene(text), "--out", tmp_path / "out", "--build-dir", tmp_path / "b")
    assert p.returncode == 2 and "bodies.rod.reduction.fix" in p.stderr, p.stderr
    assert not (tmp_path / "out").exists()
